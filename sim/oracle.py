"""Oracle Jacobian: the true ``dΓ/dθ`` by finite differences of settled poses (FD-settle).

For each input ``i`` the motors are offset by ``±ε_i`` from the current pose, the physics is
settled (0.8 s by default: every scene is at rest to < 0.02 mm by then), the features are
measured by exact projection and

.. math::
    J_{:, i} = \\frac{\\Gamma(\\theta + \\varepsilon_i e_i) - \\Gamma(\\theta - \\varepsilon_i e_i)}{2 \\varepsilon_i}

(``mode="forward"``/``"backward"`` use the settled current pose as the other end). Near a
make/break of contact, inside the slack dead band or against friction the map is not smooth:
compare one-sided differences there (docs/design/simulator.md). Runs on a private copy of the physics
(:class:`sim.rollout.Rollout`), so the live simulation is untouched. Cost: ~2 n settles.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from sim.rollout import Rollout

if TYPE_CHECKING:
    from sim.world import SimWorld

EPS_M = 5e-5
"""Default step for cable inputs, m (docs/design/simulator.md)."""
EPS_RAD = 0.01
"""Default step for angular inputs, rad (docs/design/simulator.md)."""


def jacobian(
    world: SimWorld,
    feature_fn: Callable[[np.ndarray], np.ndarray],
    *,
    eps: np.ndarray | None = None,
    settle_s: float = 0.8,
    mode: str = "central",
) -> np.ndarray:
    """True combined Jacobian ``(N, n)`` of ``feature_fn(points (M, 2) px) -> Γ (N,)``.

    Args:
        world: The world; its current state is the linearisation point.
        feature_fn: Maps the true marker pixels to the feature vector.
        eps: ``(n,)`` finite-difference steps (m or rad); default 5e-5 m / 0.01 rad.
        settle_s: Physics time to settle each perturbed pose, s.
        mode: ``"central"``, ``"forward"`` or ``"backward"``.
    """
    if mode not in ("central", "forward", "backward"):
        raise ValueError(f"mode must be 'central', 'forward' or 'backward', got {mode!r}")
    data, motor = world.copy_state()
    n = motor.size
    if eps is None:
        eps = np.array([EPS_M if u == "m" else EPS_RAD for u in world.inputs.units])
    eps = np.broadcast_to(np.asarray(eps, float), (n,))

    limits = world.inputs.limits
    box = lambda q: np.clip(q, limits.lower, limits.upper)  # noqa: E731 - the plant's own range

    def gamma(q: np.ndarray) -> np.ndarray:
        r = Rollout(world, data, motor)
        r.drive.motor = q
        r.settle(settle_s)
        return np.asarray(feature_fn(r.points()), dtype=float)

    base = None if mode == "central" else gamma(motor)
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps[i]
        # one-sided at a limit: divide by the step actually taken (the box only: a one-input
        # difference may leave the arm's cable coupling, the plant's response is still defined)
        hi = box(motor + e) if mode != "backward" else motor
        lo = box(motor - e) if mode != "forward" else motor
        step = hi[i] - lo[i]
        if step <= 0:
            raise ValueError(
                f"oracle: input {world.inputs.names[i]} cannot move (at a limit, eps {eps[i]})"
            )
        g_hi = base if hi is motor else gamma(hi)
        g_lo = base if lo is motor else gamma(lo)
        cols.append((g_hi - g_lo) / step)
    return np.column_stack(cols)
