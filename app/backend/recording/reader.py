"""Load a recording folder: manifest, meta, per-step table, events, frames on demand.

``load_recording(dir)`` accepts recordings that were cut short (SIGKILL, power loss): the
MCAP is then read up to its last complete chunk and :attr:`Recording.complete` is False,
with the reason in :attr:`Recording.problems`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from app.backend.engine.telemetry import SessionEvent
from app.backend.recording import msgdefs as md
from app.backend.recording.errors import RecordingDamagedError, RecordingMissingError
from app.backend.recording.manifest import (
    MCAP_FILE,
    RRD_FILE,
    file_name,
    mark_cut,
    needs_cut_mark,
    read_manifest,
)
from app.backend.recording.mcap_read import McapScan, scan
from app.backend.recording.mcap_writer import META_ATTACHMENT
from app.backend.recording.meta import SessionMeta, iso_utc
from app.backend.recording.table import build_table, vector


@dataclasses.dataclass
class Recording:
    """A loaded recording."""

    directory: Path
    """The recording folder."""
    manifest: dict[str, Any]
    """``manifest.json``."""
    meta: SessionMeta
    """The session meta (from the MCAP attachment, exact)."""
    steps: pd.DataFrame
    """The per-step table (see :mod:`.table` for the columns)."""
    events: list[SessionEvent]
    """Events in recorded order (``data`` decoded from JSON)."""
    attachments: dict[str, bytes]
    """MCAP attachments by name (``config.json``, the scene file ...)."""
    complete: bool
    """True when the MCAP was closed properly (summary and footer present)."""
    problems: list[str]
    """What is missing or damaged (empty for a clean recording)."""

    @property
    def mcap_path(self) -> Path:
        """``session.mcap``."""
        return self.directory / MCAP_FILE

    @property
    def rrd_path(self) -> Path | None:
        """``session.rrd`` if present (it is regenerable: ``ddpmi replay --mode view``)."""
        p = self.directory / RRD_FILE
        return p if p.is_file() else None

    def array(self, prefix: str) -> np.ndarray:
        """A vector column group as ``(T, n)`` float64, e.g. ``"theta"``, ``"dtheta"``."""
        return vector(self.steps, prefix)

    def jacobians(self) -> np.ndarray:
        """Ĵ per step, ``(T, N, n)`` float64 (NaN-padded if N changed)."""
        cols = [c for c in self.steps.columns if c.startswith("J_")]
        idx = [tuple(int(x) for x in c.split("_")[1:]) for c in cols]
        rows = 1 + max((k for k, _ in idx), default=-1)
        n = 1 + max((i for _, i in idx), default=-1)
        out = np.full((len(self.steps), rows, n), np.nan)
        for c, (k, i) in zip(cols, idx, strict=True):
            out[:, k, i] = self.steps[c].to_numpy(dtype=np.float64)
        return out

    def iter_frames(self) -> Iterator[tuple[int, float, bytes]]:
        """``(step, stamp_s, jpeg)`` for every recorded frame, in order."""
        for m in scan(self.mcap_path, [md.CAMERA_TOPIC]).messages:
            st = m.msg.header.stamp
            yield m.sequence, st.sec + st.nanosec * 1e-9, bytes(m.msg.data)

    def frame_jpeg(self, step: int) -> bytes | None:
        """The JPEG recorded at ``step``, or None when that step has no new frame."""
        row = self.steps.index[self.steps["step"] == step]
        if len(row) == 0:
            raise KeyError(f"step {step} is not in {self.mcap_path}")
        t = int(self.steps.loc[row[0], "log_time_ns"])
        if self.complete:
            from mcap.reader import make_reader
            from mcap_ros2.decoder import DecoderFactory

            with open(self.mcap_path, "rb") as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                for _, _, msg, ros in reader.iter_decoded_messages(
                    topics=[md.CAMERA_TOPIC], starting_at=t, ending_before=t + 1
                ):
                    if msg.sequence == (step & 0xFFFFFFFF):
                        return bytes(ros.data)
            return None
        return next((j for s, _, j in self.iter_frames() if s == step), None)

    def frame(self, step: int) -> np.ndarray | None:
        """The frame at ``step`` as ``(H, W, 3) uint8`` RGB, or None."""
        from app.backend.rerun_log.video import decode_jpeg

        data = self.frame_jpeg(step)
        return None if data is None else decode_jpeg(data)


def _events(messages: list) -> list[SessionEvent]:
    out = []
    for m in messages:
        if m.topic != md.EVENTS_TOPIC:
            continue
        e = m.msg
        try:
            data = json.loads(e.data_json) if e.data_json else {}
        except json.JSONDecodeError:
            data = {"raw": e.data_json}
        out.append(SessionEvent(int(e.step), float(e.t_s), e.kind, e.level, e.message, data))
    return out


def _meta(attachments: dict[str, bytes], manifest: dict[str, Any], path: Path) -> SessionMeta:
    raw = attachments.get(META_ATTACHMENT)
    if raw is None:
        raise RecordingDamagedError(
            f"{path} has no {META_ATTACHMENT} attachment: the session "
            "meta (config, joint names) is missing"
        )
    try:
        return SessionMeta.from_dict(json.loads(raw))
    except (ValueError, TypeError) as exc:
        raise RecordingDamagedError(f"{path}: {META_ATTACHMENT} is damaged: {exc}") from exc


def load_recording(directory: str | Path) -> Recording:
    """Load ``directory`` (a folder written by :class:`~.recorder.Recorder`).

    Raises:
        RecordingMissingError: the folder, ``manifest.json`` or ``session.mcap`` is missing.
        RecordingDamagedError: a file exists but cannot be read (not MCAP, bad JSON, no meta).
    """
    d = Path(directory)
    if not d.is_dir():
        raise RecordingMissingError(f"recording folder {d} does not exist")
    manifest = read_manifest(d)
    mcap = d / MCAP_FILE
    if not mcap.is_file():
        raise RecordingMissingError(f"{mcap} is missing (the durable record of the session)")
    sc = scan(mcap, decode=lambda topic: topic != md.CAMERA_TOPIC)
    meta = _meta(sc.attachments, manifest, mcap)
    if needs_cut_mark(manifest):
        manifest = mark_cut(d, manifest, _cut(sc))
    inputs = md.input_topics(sc.topics, meta.arm_namespace)
    problems = [sc.problem] if sc.problem else []
    wanted = (*md.arm_topics(meta.arm_namespace)[:2], *inputs, md.FEATURES_TOPIC, md.JACOBIAN_TOPIC)
    missing = [t for t in dict.fromkeys(wanted) if t not in sc.topics]
    if missing and any(sc.topics):
        problems.append(f"{mcap} lacks the topics {', '.join(missing)}")
    rrd = file_name((manifest.get("files") or {}).get("rrd"))
    if not (d / RRD_FILE).is_file() and rrd:
        problems.append(f"{d / RRD_FILE} is missing (regenerate it with ddpmi replay --save)")
    steps = build_table(sc.messages, inputs)
    return Recording(
        d, manifest, meta, steps, _events(sc.messages), sc.attachments, sc.complete, problems
    )


def _cut(sc: McapScan) -> dict[str, Any]:
    """Where a killed session's MCAP ends (for the manifest's ``cut``)."""
    last = max(sc.messages, key=lambda m: m.log_time_ns, default=None)
    steps = {m.sequence for m in sc.messages if m.topic == md.FEATURES_TOPIC}
    return {
        "reason": "the session was never closed: every process writing it was killed "
        "(or the machine stopped)",
        "detected_by": "reader",
        "last_step": None if last is None else int(last.sequence),
        "last_time": None if last is None else iso_utc(last.log_time_ns / 1e9),
        "steps_readable": len(steps),
        "readable_bytes": sc.readable_bytes,
        "file_bytes": sc.file_bytes,
        "problem": sc.problem,
    }
