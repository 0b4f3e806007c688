"""``--target random``: a target the oracle reaches from the start pose.

The simulator's sampler (:mod:`sim.targets`) returns the settled tip after a slow joint
ramp to a random input, so every target is physically reachable, but not every one is
reachable by *local* control: a redundant robot whose ramp bent around a convex obstacle
can leave the target behind a local minimum of the pixel error that even the true
Jacobian walks into (EndoWrist, rigid convex, seed 3: the oracle stops 12 px short with
all three joints at their limits; docs/method.md). A target no controller can be asked to
reach says nothing about a controller, so a candidate is kept only when the oracle (the
true Jacobian, the same step bounds, the same seed's camera) converges to it within
:attr:`TargetCheck.max_steps`; otherwise the next candidate of the same random stream is
drawn. A seed whose first candidate passes keeps the target it had before the check. A
draw in which the sampler found no candidate at all (an obstructed scene whose contact
targets are rare) counts as a failed candidate, so the seed goes on to the next draw instead
of failing as a whole.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

Pixel = tuple[float, float]


@dataclasses.dataclass(frozen=True)
class TargetCheck:
    """How a sampled target is checked against the oracle."""

    max_steps: int = 600
    """Oracle control steps within which the target must be reached (the oracle's median is
    40-80 steps on the built-in scenes, its p90 below 100)."""
    candidates: int = 6
    """Candidates drawn before giving up (each failed one costs an oracle run)."""


class UnreachableSample(RuntimeError):
    """No sampled candidate was reached by the oracle."""


def target_rng(seed: int) -> np.random.Generator:
    """The random stream ``ddpmi run --seed S --target random`` draws its targets from."""
    return np.random.default_rng([seed, 11])


def reachable_target(
    draw: Callable[[], Pixel | None],
    oracle_reaches: Callable[[Pixel], bool],
    check: TargetCheck = TargetCheck(),
) -> Pixel:
    """The first drawn target the oracle reaches.

    Args:
        draw: Draws the next candidate ``(u, v)`` px (the simulator's sampler on one stream),
            or None when the sampler found none in its tries.
        oracle_reaches: True when the oracle converges to ``(u, v)`` from the start pose.
        check: Candidate count.

    Raises:
        UnreachableSample: none of ``check.candidates`` candidates was reached.
    """
    tried: list[Pixel | None] = []
    for _ in range(check.candidates):
        uv = draw()
        if uv is not None and oracle_reaches(uv):
            return uv
        tried.append(uv)
    shown = ", ".join("(none sampled)" if p is None else f"({p[0]:.1f}, {p[1]:.1f})" for p in tried)
    raise UnreachableSample(
        f"the oracle reached none of {len(tried)} sampled targets within"
        f" {check.max_steps} steps: {shown}"
    )
