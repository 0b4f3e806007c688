"""Joint maps: built-ins load, the mapping round-trips, malformed files name the problem."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.backend.crtk.jointmap import JointMapError, builtin_joint_maps, load_joint_map, outer_name


def test_builtin_maps_load_with_their_joint_counts() -> None:
    counts = {name: len(load_joint_map(name).joints) for name in builtin_joint_maps()}
    assert counts == {"cm3_discs": 7, "needle_driver8mm": 6, "snake5mm": 8}


def test_snake_names_in_both_dvrk_styles() -> None:
    jm = load_joint_map("snake5mm")
    assert jm.names("plain")[4:] == ("wrist_pitch1", "wrist_yaw1", "wrist_yaw2", "wrist_pitch2")
    assert jm.names("outer")[:4] == ("outer_yaw", "outer_pitch", "outer_insertion", "outer_roll")
    assert outer_name("disc_1") == "disc_1"  # PID joints keep their names


@settings(deadline=None, max_examples=50)
@given(st.lists(st.floats(-1.29, 1.29), min_size=3, max_size=3))
def test_snake_inputs_round_trip_and_pairs_are_equal(u: list[float]) -> None:
    jm = load_joint_map("snake5mm")
    q = jm.to_joints(np.array(u), jm.home)
    assert q[4] == q[7] and q[5] == q[6]
    assert q[4] == pytest.approx(0.30208 * u[0])  # the map's scale of the pitch pair
    np.testing.assert_allclose(jm.to_inputs(q), u, atol=1e-12)
    np.testing.assert_array_equal(q[:3], jm.home[:3])  # yaw, pitch, insertion held


def test_input_limits_and_steps_follow_the_scales() -> None:
    jm = load_joint_map("snake5mm")
    np.testing.assert_allclose(jm.input_limits.upper, [0.3927 / 0.30208, 0.3927 / 0.30208, 4.538])
    np.testing.assert_allclose(jm.input_max_step, [0.02 / 0.30208, 0.02 / 0.30208, 0.02])
    cm3 = load_joint_map("cm3_discs")
    np.testing.assert_allclose(cm3.input_limits.upper[:2], [0.002, 0.002])
    np.testing.assert_allclose(cm3.input_max_step[:2], [1e-4, 1e-4])


def test_cm3_cable_pair_coupling_is_in_the_input_limits() -> None:
    limits = load_joint_map("cm3_discs").input_limits
    np.testing.assert_allclose(limits.A, [[-1.0, -1.0, 0.0]])
    q = limits.clip(np.array([0.0, 0.0, 0.5]))  # both cables paid out: raised onto the edge
    assert q[0] + q[1] == pytest.approx(0.0003) and q[2] == 0.5
    assert load_joint_map("snake5mm").input_limits.A is None


def _write(tmp_path, text: str):
    p = tmp_path / "map.toml"
    p.write_text(text)
    return p


JOINT = 'name = "{n}"\nlower = -1.0\nupper = 1.0\nmax_step = {s}\ntolerance = 0.4\n'


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[[joint]]\n" + JOINT.format(n="a", s=0.01), "expected one or more [[input]]"),
        (
            "[[joint]]\n" + JOINT.format(n="a", s=0.2) + '[[input]]\nname="x"\njoints=["a"]\n',
            "'max_step' must be in (0, 0.25 x tolerance",
        ),
        (
            "[[joint]]\n" + JOINT.format(n="a", s=0.01) + '[[input]]\nname="x"\njoints=["b"]\n',
            "unknown joint(s) ['b']",
        ),
        (
            "[[joint]]\n"
            + JOINT.format(n="a", s=0.01)
            + '[[input]]\nname="x"\njoints=["a"]\nscale=[0]\n',
            "'scale' must be 1 non-zero numbers",
        ),
        (
            "[[joint]]\nname = 'a'\nlower = 1.0\nupper = 0.0\nmax_step = 0.01\ntolerance = 0.4\n",
            "'lower' must be below 'upper'",
        ),
        (
            "[[joint]]\n"
            + JOINT.format(n="a", s=0.01)
            + '[[input]]\nname="x"\njoints=["a"]\n[[coupling]]\ncoefficients={y=1.0}\nbound=0\n',
            "'coefficients' must name inputs of ['x']",
        ),
        ("[[joint]]\nname = 'a'\nupper = 1.0\n", "missing key 'lower'"),
        ("[[joint]\n", "not valid TOML"),
    ],
)
def test_malformed_maps_name_file_key_and_expectation(tmp_path, text: str, needle: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(JointMapError) as err:
        load_joint_map(path)
    assert needle in str(err.value)
    assert str(path) in str(err.value)


def test_unknown_builtin_lists_the_known_ones() -> None:
    with pytest.raises(JointMapError, match="snake5mm"):
        load_joint_map("no_such_map")
