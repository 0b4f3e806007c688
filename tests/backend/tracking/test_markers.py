"""MarkerTracker on synthetic frames: known centres, occlusion, out of frame, distractors."""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.backend.tracking import ColorMarker, MarkerTracker, MarkerTrackerConfig
from app.backend.tracking.synthetic import MARKER_RGB, Band, marker_frame, textured_background
from app.interfaces.camera import Frame
from app.interfaces.tracker import PointStatus, Tracker, TrackResult

OK, LOST, OCC, OUT, IMPL = (
    PointStatus.OK,
    PointStatus.LOST,
    PointStatus.OCCLUDED,
    PointStatus.OUT_OF_FRAME,
    PointStatus.IMPLAUSIBLE,
)
RGB = list(MARKER_RGB.values())
BG = textured_background(320, 240, seed=5)


class MarkerSpec(NamedTuple):
    """Shaped like the simulator's ``sim.MarkerSpec`` (float rgb in [0, 1])."""

    name: str
    rgb: tuple[float, float, float]
    role: str


def make_tracker(**cfg) -> MarkerTracker:
    specs = [MarkerSpec(n, tuple(c / 255 for c in rgb), "body") for n, rgb in MARKER_RGB.items()]
    return MarkerTracker.from_specs(specs, MarkerTrackerConfig(**cfg))


def frame(bands: list[Band], index: int = 0, extra=None) -> Frame:
    f = marker_frame(320, 240, bands, background=BG, index=index, stamp_s=index / 15)
    if extra is not None:
        extra(f.image)
    return f


def four_bands(offset=(0.0, 0.0)) -> list[Band]:
    centres = [(80.3, 120.6), (130.7, 110.2), (180.1, 100.9), (230.5, 90.4)]
    return [
        Band((u + offset[0], v + offset[1]), rgb, angle_deg=70.0)
        for (u, v), rgb in zip(centres, RGB, strict=True)
    ]


def assert_consistent(result: TrackResult, m: int) -> None:
    """Invalid points are NaN rows with a reason; valid points are finite."""
    assert result.points.shape == (m, 2) and len(result.status) == m
    assert np.all(np.isfinite(result.points[result.valid]))
    assert np.all(np.isnan(result.points[~result.valid]))


def test_implements_the_tracker_protocol():
    assert isinstance(make_tracker(), Tracker)
    assert make_tracker().num_points == 4


@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_finds_known_centres_within_sub_pixel(size):
    """Random bands at random angles: the detected centroid is the drawn centre (+0.5 px rule)."""
    width, height = size
    scale = width / 320
    rng = np.random.default_rng(1)
    background = textured_background(width, height, seed=2)
    errors = []
    for _ in range(8):
        tracker = make_tracker()
        xs = rng.permutation(np.linspace(0.15, 0.85, 4)) * width
        bands = [
            Band(
                (x, rng.uniform(0.2, 0.8) * height), rgb, 6 * scale, 3 * scale, rng.uniform(0, 180)
            )
            for x, rgb in zip(xs, RGB, strict=True)
        ]
        result = tracker.track(marker_frame(width, height, bands, background=background))
        assert result.all_valid, result.status
        errors.append(np.linalg.norm(result.points - [b.center for b in bands], axis=1))
    errors = np.array(errors)
    assert errors.mean() < 0.2 and errors.max() < 0.5


def test_windowed_tracking_follows_moving_bands():
    tracker = make_tracker()
    for k in range(30):
        offset = (1.7 * k - 20, 8 * np.sin(k / 5))
        bands = four_bands(offset)
        result = tracker.track(frame(bands, k))
        assert result.all_valid, (k, result.status)
        assert np.abs(result.points - [b.center for b in bands]).max() < 0.5


def test_full_occlusion_then_reappearance():
    tracker = make_tracker()
    bands = four_bands()
    tracker.track(frame(bands))

    def cover_m2(img):
        cv2.rectangle(img, (115, 95), (146, 126), (90, 90, 90), -1)

    result = tracker.track(frame(bands, 1, cover_m2))
    assert result.status == (OK, OCC, OK, OK)
    assert_consistent(result, 4)
    result = tracker.track(frame(bands, 2))
    assert result.all_valid
    assert np.linalg.norm(result.points[1] - bands[1].center) < 0.5


def test_sudden_partial_occlusion_is_not_a_position():
    """A cover over most of a band would shift its centroid by px: report OCCLUDED instead."""
    tracker = make_tracker()
    bands = four_bands()
    for k in range(3):
        tracker.track(frame(bands, k))
    u, v = bands[2].center

    def cover_most_of_m3(img):  # the band runs at 70 deg: cover all but its lower tip
        cv2.rectangle(img, (int(u) - 8, int(v) - 10), (int(u) + 8, int(v) + 3), (90, 90, 90), -1)

    result = tracker.track(frame(bands, 3, cover_most_of_m3))
    assert result.status[2] is OCC
    assert_consistent(result, 4)


def test_marker_leaving_the_image_is_out_of_frame_never_a_clipped_centroid():
    tracker = make_tracker()
    statuses = []
    for k in range(15):
        bands = four_bands((-6.0 * k, 0.0))  # m1 starts at u = 80 and exits on the left
        result = tracker.track(frame(bands, k))
        assert_consistent(result, 4)
        if result.valid[0]:  # whenever m1 is reported, it is exact
            assert np.linalg.norm(result.points[0] - bands[0].center) < 0.5
        statuses.append(result.status[0])
    assert statuses[:13] == [OK] * 13
    assert statuses[13] is OUT  # u = 2.3: cut by the border (60 of 70 px visible)
    assert statuses[14] is OUT  # u = -3.7: gone, last seen at the border


def test_distractor_far_away_is_ignored_then_rejected_when_marker_hides():
    """A saturated red object (a phantom) has the tip's hue."""
    tracker = make_tracker()
    bands = four_bands()
    tracker.track(frame(bands))

    def red_phantom(img):
        cv2.circle(img, (60, 40), 22, (235, 10, 10), -1)

    result = tracker.track(frame(bands, 1, red_phantom))
    assert result.all_valid
    assert np.linalg.norm(result.points[3] - bands[3].center) < 0.5

    def phantom_and_hidden_tip(img):
        red_phantom(img)
        u, v = bands[3].center
        cv2.rectangle(img, (int(u) - 9, int(v) - 9), (int(u) + 9, int(v) + 9), (90, 90, 90), -1)

    for k in range(2, 6):
        result = tracker.track(frame(bands, k, phantom_and_hidden_tip))
        assert result.status[3] in (IMPL, OCC)  # never the phantom's centroid
        assert_consistent(result, 4)


def test_distractor_touching_the_marker_is_a_merge():
    tracker = make_tracker()
    bands = four_bands()
    for k in range(3):
        tracker.track(frame(bands, k))
    u, v = bands[3].center

    def phantom_touching_tip(img):
        cv2.circle(img, (int(u) + 20, int(v)), 17, (235, 10, 10), -1)

    result = tracker.track(frame(bands, 3, phantom_touching_tip))
    assert result.status[3] is IMPL
    assert_consistent(result, 4)


def test_no_history_with_a_distractor_is_ambiguous_unless_the_area_gate_rules_it_out():
    bands = four_bands()

    def red_phantom(img):
        cv2.circle(img, (60, 40), 22, (235, 10, 10), -1)

    result = make_tracker().track(frame(bands, 0, red_phantom))
    assert result.status[3] is IMPL
    gated = make_tracker(max_area_px=400).track(frame(bands, 0, red_phantom))
    assert gated.status[3] is OK
    assert np.linalg.norm(gated.points[3] - bands[3].center) < 0.5


def test_two_markers_on_one_blob_are_both_implausible():
    same = ColorMarker.from_rgb("a", (0, 200, 0))
    tracker = MarkerTracker([same, ColorMarker.from_rgb("b", (0, 200, 0))])
    result = tracker.track(frame([Band((100.0, 100.0), (0, 200, 0))]))
    assert result.status == (IMPL, IMPL)
    assert_consistent(result, 2)


def test_jump_is_implausible_then_lost_then_reacquired():
    tracker = make_tracker(lost_after_frames=4, max_reacquire_px=60.0)
    bands = four_bands()
    tracker.track(frame(bands))
    jumped = [bands[0], bands[1], bands[2], Band((40.0, 200.0), RGB[3], angle_deg=70.0)]
    seen = [tracker.track(frame(jumped, k)).status[3] for k in range(1, 6)]
    assert seen[:3] == [IMPL, IMPL, IMPL] and seen[3] is LOST
    result = tracker.track(frame(jumped, 6))  # history forgotten: the lone red blob is the tip
    assert result.status[3] is OK
    assert np.linalg.norm(result.points[3] - (40.0, 200.0)) < 0.5


def test_never_seen_marker_is_lost():
    result = make_tracker().track(frame(four_bands()[:3]))
    assert result.status == (OK, OK, OK, LOST)
    assert_consistent(result, 4)


def test_reset_seeds_positions_and_checks_shape():
    tracker = make_tracker()
    tracker.reset(np.array([[80.0, 120.0], [np.nan, np.nan], [180.0, 101.0], [230.0, 90.0]]))
    assert tracker.track(frame(four_bands())).all_valid
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        tracker.reset(np.zeros((3, 2)))


def test_bad_frames_get_clear_errors():
    tracker = make_tracker()
    with pytest.raises(ValueError, match="RGB"):
        tracker.track(Frame(np.zeros((240, 320), np.uint8), 0.0, 0))
    with pytest.raises(ValueError, match="uint8"):
        tracker.track(Frame(np.zeros((240, 320, 3), np.float32), 0.0, 0))
    with pytest.raises(TypeError, match="Frame"):
        tracker.track(np.zeros((240, 320, 3), np.uint8))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.floats(-20, 340), st.floats(-20, 260), st.floats(0, 180)),
        min_size=4,
        max_size=4,
    ),
    st.lists(st.tuples(st.integers(0, 300), st.integers(0, 220)), max_size=3),
    st.booleans(),
)
def test_property_an_ok_point_is_always_the_true_centre(centres, covers, phantom):
    """Random band placements (in, across and outside the image), opaque covers anywhere,
    and maybe a red phantom (larger than max_area_px): every OK point is within 0.5 px of its band's drawn centre
    (bands partly hidden by a cover, the phantom or another band are not checked: a
    first frame has no running area to reveal partial occlusion)."""
    bands = [Band((u, v), rgb, angle_deg=a) for (u, v, a), rgb in zip(centres, RGB, strict=True)]

    def draw(img):
        if phantom:
            cv2.circle(img, (300, 25), 14, (235, 10, 10), -1)
        for x, y in covers:
            cv2.rectangle(img, (x, y), (x + 20, y + 20), (90, 90, 90), -1)

    hidden = np.zeros((240, 320), bool)  # pixels drawn over a band: covers, phantom, later bands
    for x, y in covers:
        hidden[y : y + 21, x : x + 21] = True
    if phantom:
        hidden |= cv2.circle(np.zeros((240, 320), np.uint8), (300, 25), 15, 1, -1).astype(bool)
    solo = np.zeros((240, 320, 3), np.uint8)
    drawn = [marker_frame(320, 240, [b], background=solo).image.any(axis=2) for b in bands]
    result = make_tracker(max_area_px=300).track(frame(bands, 0, draw))
    assert_consistent(result, 4)
    for i, band in enumerate(bands):
        later = np.any(drawn[i + 1 :], axis=0) if i < 3 else np.zeros_like(hidden)
        if not result.valid[i] or np.any(drawn[i] & (hidden | later)):
            continue  # partly hidden bands: partial occlusion has its own test
        assert np.linalg.norm(result.points[i] - band.center) < 0.5, (i, result.status)
