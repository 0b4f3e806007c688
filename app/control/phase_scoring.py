"""Score online contact detection against the simulator's contact truth.

Intervals are ``[start, end]`` step ranges, inclusive. A true contact counts as
detected when a detected interval starts within ``[start - tolerance, end]``; its delay
is ``max(0, detected_start - true_start)`` steps. A detected interval that overlaps no
true contact (with the same tolerance) is a false alarm.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

Interval = tuple[int, int]


class DetectionScore(NamedTuple):
    """Precision, recall and delay of contact detection for one run (or many, pooled)."""

    true_contacts: int
    """Number of true contact intervals."""
    detected: int
    """True contacts that were detected."""
    false_alarms: int
    """Detected intervals matching no true contact."""
    delays: tuple[int, ...]
    """Detection delay per detected true contact, steps."""
    contact_free_steps: int
    """Steps outside every true contact (the base of the false-alarm rate)."""

    @property
    def recall(self) -> float:
        """Detected / true contacts (1 when there was no contact)."""
        return self.detected / self.true_contacts if self.true_contacts else 1.0

    @property
    def precision(self) -> float:
        """Matched / all detected intervals (1 when nothing was detected)."""
        total = self.detected + self.false_alarms
        return self.detected / total if total else 1.0

    @property
    def false_alarms_per_1000(self) -> float:
        """False alarms per 1000 contact-free steps."""
        return 1000.0 * self.false_alarms / max(1, self.contact_free_steps)


def intervals_from_flags(flags: Iterable[bool]) -> list[Interval]:
    """Runs of True in a per-step flag sequence, as inclusive ``[start, end]`` ranges."""
    out: list[Interval] = []
    start = None
    i = -1
    for i, f in enumerate(flags):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, i))
    return out


def merge_close(intervals: Sequence[Interval], gap: int) -> list[Interval]:
    """Merge intervals separated by at most ``gap`` steps (chattering contact is one contact)."""
    merged: list[list[int]] = []
    for s, e in sorted(intervals):
        if merged and s - merged[-1][1] <= gap + 1:
            merged[-1][1] = max(merged[-1][1], e)
        else:
            merged.append([s, e])
    return [(s, e) for s, e in merged]


def score_detection(
    truth: Sequence[Interval],
    detected: Sequence[Interval],
    total_steps: int,
    *,
    tolerance: int = 3,
) -> DetectionScore:
    """Match detected contact intervals to true ones."""
    delays: list[int] = []
    used: set[int] = set()
    for ts, te in truth:
        for j, (ds, _de) in enumerate(detected):
            if j not in used and ts - tolerance <= ds <= te:
                used.add(j)
                delays.append(max(0, ds - ts))
                break
    false_alarms = 0
    for j, (ds, de) in enumerate(detected):
        if j in used:
            continue
        if not any(ds <= te + tolerance and de >= ts - tolerance for ts, te in truth):
            false_alarms += 1
    in_contact = sum(e - s + 1 for s, e in truth)
    return DetectionScore(
        len(truth), len(delays), false_alarms, tuple(delays), max(0, total_steps - in_contact)
    )


def pool(scores: Iterable[DetectionScore]) -> DetectionScore:
    """Pool several runs' scores into one."""
    t = d = fa = free = 0
    delays: list[int] = []
    for s in scores:
        t += s.true_contacts
        d += s.detected
        fa += s.false_alarms
        free += s.contact_free_steps
        delays.extend(s.delays)
    return DetectionScore(t, d, fa, tuple(delays), free)
