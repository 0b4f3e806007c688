"""The bare-metal instrument: no colour band is rendered, physics and ground truth are unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from sim import SimWorld
from sim.appearance import check_appearance


@pytest.mark.parametrize("robot", ["endowrist5", "cm3"])
def test_metal_hides_the_bands_and_changes_nothing_else(robot: str) -> None:
    worlds = {a: SimWorld("free", robot=robot, appearance=a) for a in ("markers", "metal")}
    try:
        bands = {
            a: {w.model.geom(f"band_{m.name}").id for m in w.markers} for a, w in worlds.items()
        }
        seen = {a: set(np.unique(w.camera.render_segmentation())) for a, w in worlds.items()}
        assert bands["markers"] & seen["markers"]  # the bands are in the banded image
        assert not bands["metal"] & seen["metal"]  # and in no pixel of the metal one
        start = worlds["markers"].data.qpos.copy()
        for w in worlds.values():
            w.arm.enable()
            w.arm.home()
            for _ in range(10):
                q = np.asarray(w.arm.setpoint_js().position, float)
                w.arm.servo_jp(q + 0.01 * (np.asarray(w.arm.joint_limits.upper) - q))
                w.arm.advance(0.1)
        a, b = worlds["markers"], worlds["metal"]
        assert not np.allclose(a.data.qpos, start)  # it moved
        assert np.array_equal(a.data.qpos, b.data.qpos)
        assert np.array_equal(a.true_points(), b.true_points())
    finally:
        for w in worlds.values():
            w.close()


def test_an_unknown_look_is_named() -> None:
    with pytest.raises(ValueError, match="chrome"):
        check_appearance("chrome")
