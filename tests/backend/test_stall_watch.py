"""The unreachable-goal check's pure parts: which inputs are at a limit, and the window."""

from __future__ import annotations

import numpy as np

from app.backend.engine.stall_watch import StallWatch, limit_sides

STEP = (0.01, 0.01, 0.02)


def test_limit_sides_names_the_side_whose_limit_cuts_the_step_box() -> None:
    lb = np.array([-0.01, -0.004, -0.02])  # yaw: 4 mrad above its lower limit
    ub = np.array([0.0, 0.01, 0.02])  # pitch: at its upper limit
    assert limit_sides(STEP, lb, ub) == ["upper", "lower", None]
    assert any(limit_sides(STEP, lb, ub))


def test_inside_the_limits_or_without_bounds_no_input_is_at_a_limit() -> None:
    lb, ub = -np.array(STEP), np.array(STEP)
    assert limit_sides(STEP, lb, ub) == [None, None, None]
    assert not any(limit_sides(STEP, lb, ub))
    assert limit_sides(STEP, None, ub) == [] and not any(limit_sides(None, lb, ub))


def test_the_window_counts_steps_without_progress_and_those_at_a_limit() -> None:
    watch = StallWatch(window_steps=4, progress=0.05)
    watch.update(10.0)
    for k in range(3):
        v = watch.update(9.8, predicted=0.1, boundary=k < 2)
        assert not v.stalled
    v = watch.update(9.9, boundary=False)
    assert v.stalled and v.steps == 4 and v.boundary_steps == 2 and v.at_boundary
    assert not watch.update(9.0).stalled  # 10 % better than the best: a new window
