"""Target paths: file formats, sampling, errors that name the file and line, tracking stats."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from app.backend.goals.paths import (
    PathError,
    TargetPath,
    TrackingStats,
    circle_path,
    load_path,
    parse_path,
    save_path,
)


def test_csv_and_json_round_trip(tmp_path):
    path = circle_path((160.0, 120.0), 20.0, 8.0, samples_per_turn=16)
    for name in ("p.csv", "p.json"):
        save_path(path, tmp_path / name)
        back = load_path(tmp_path / name)
        np.testing.assert_allclose(back.times, path.times, atol=1e-4)
        np.testing.assert_allclose(back.points, path.points, atol=1e-3)
        assert back.units == "px"
    mm = TargetPath([0.0, 1.0], [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], "mm")
    save_path(mm, tmp_path / "m.csv")
    assert (tmp_path / "m.csv").read_text().splitlines()[0] == "t_s,x,y,z"
    assert load_path(tmp_path / "m.csv").dim == 3


def test_sampling_is_linear_with_the_segment_velocity():
    path = TargetPath([0.5, 1.5, 3.5], [[0.0, 0.0], [10.0, 0.0], [10.0, 20.0]])
    assert path.duration_s == 3.0  # shifted to start at 0
    s = path.sample(0.5)
    np.testing.assert_allclose(s.position, [5.0, 0.0])
    np.testing.assert_allclose(s.velocity, [10.0, 0.0])
    s = path.sample(2.0)
    np.testing.assert_allclose(s.position, [10.0, 10.0])
    np.testing.assert_allclose(s.velocity, [0.0, 10.0])
    assert not s.done
    before, after = path.sample(-1.0), path.sample(9.0)
    np.testing.assert_allclose(before.position, [0.0, 0.0])
    np.testing.assert_allclose(after.position, [10.0, 20.0])
    np.testing.assert_allclose(after.velocity, 0.0)
    assert after.done
    assert path.peak_speed() == pytest.approx(10.0)
    assert path.outside((320, 240)) is None
    assert TargetPath([0, 1], [[0.0, 0.0], [400.0, 0.0]]).outside((320, 240)) == 1


def test_circle_path_is_a_circle_in_time():
    c = circle_path((100.0, 50.0), 30.0, 10.0, turns=0.5, start_angle_rad=math.pi / 2)
    np.testing.assert_allclose(np.linalg.norm(c.points - [100.0, 50.0], axis=1), 30.0)
    np.testing.assert_allclose(c.start, [100.0, 80.0], atol=1e-9)
    np.testing.assert_allclose(c.end, [100.0, 20.0], atol=1e-9)
    assert c.duration_s == pytest.approx(5.0)
    # speed of the chords just below 2πr/T
    assert 0.98 * 2 * math.pi * 30 / 10 < c.peak_speed() <= 2 * math.pi * 30 / 10
    with pytest.raises(PathError):
        circle_path((0, 0), -1.0, 10.0)


@pytest.mark.parametrize(
    ("text", "fmt", "message"),
    [
        ("t_s,u,v\n0,1,2\n0,3,4\n", "csv", "increase strictly"),
        ("t_s,u\n0,1\n1,2\n", "csv", "line 1: header"),
        ("# comment\nt_s,u,v\n0,1,2\n1,a,3\n", "csv", "line 4: not numbers"),
        ("t_s,u,v\n0,1,2\n1,2\n", "csv", "line 3: 3 columns"),
        ("t_s,u,v\n0,1,2\n", "csv", "at least two"),
        ("t_s,u,v\n0,1,2\n1,nan,2\n", "csv", "sample 1 is not finite"),
        ("{", "json", "not JSON"),
        ('{"points": [[0, 1, 2], [1, 2]]}', "json", "point 1 needs 3 numbers"),
        ('{"units": "mm", "points": [[0, 1, 2], [1, 2, 3]]}', "json", "needs 4 numbers"),
        ('{"units": "in", "points": []}', "json", "units"),
        ("[[0, 1, 2]]", "json", "expected"),
    ],
)
def test_malformed_paths_are_refused_with_the_place(text, fmt, message):
    with pytest.raises(PathError, match=message):
        parse_path(text, fmt, "p")


def test_files_are_named_in_errors(tmp_path):
    with pytest.raises(PathError, match="nope.csv: cannot read"):
        load_path(tmp_path / "nope.csv")
    bad = tmp_path / "path.txt"
    bad.write_text("t_s,u,v\n")
    with pytest.raises(PathError, match=r"path.txt: path files end in \.csv or \.json"):
        load_path(bad)
    j = tmp_path / "p.json"
    j.write_text(json.dumps({"points": [[0, 1, 2], [0, 1, 2]]}))
    with pytest.raises(PathError, match="p.json: .*increase strictly"):
        load_path(j)


def test_tracking_stats():
    t = TrackingStats()
    assert t.as_dict() == {"n": 0, "rms": None, "max": None}
    for e in (3.0, 4.0, float("nan")):
        t.add(e)
    assert t.n == 2 and t.max == 4.0
    assert t.rms == pytest.approx(math.sqrt(12.5))
