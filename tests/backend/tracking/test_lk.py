"""LucasKanadeTracker on a synthetically moving textured patch."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from app.backend.session.video import SESSION_LK
from app.backend.tracking import (
    ColorMarker,
    LucasKanadeConfig,
    LucasKanadeTracker,
    MarkerTracker,
    TrackerRedetector,
)
from app.backend.tracking.synthetic import Band, draw_bands, textured_background, textured_patch
from app.interfaces.camera import Frame
from app.interfaces.tracker import PointStatus, Tracker

W, H = 320, 240
BG = textured_background(W, H, seed=3)
PATCH = textured_patch(64)
ON_PATCH = np.array([[20, 20], [44, 20], [20, 44], [44, 44], [32, 32]], float)
"""Points in patch coordinates (pixel-centre convention: a point moves with the patch)."""


def patch_frame(offset: np.ndarray, index: int, background: np.ndarray = BG) -> Frame:
    """The patch translated by ``offset`` px (sub-pixel, bilinear) over ``background``."""
    shift = np.float32([[1, 0, offset[0]], [0, 1, offset[1]]])
    canvas = cv2.warpAffine(PATCH, shift, (W, H), flags=cv2.INTER_LINEAR).astype(np.float32)
    alpha = cv2.warpAffine(np.ones(PATCH.shape[:2], np.float32), shift, (W, H))[..., None]
    image = canvas * alpha + background.astype(np.float32) * (1 - alpha)
    return Frame(np.clip(image, 0, 255).astype(np.uint8), index / 30, index)


def test_implements_the_tracker_protocol_and_starts_uninitialised():
    tracker = LucasKanadeTracker(5)
    assert isinstance(tracker, Tracker) and tracker.num_points == 5
    result = tracker.track(patch_frame(np.zeros(2), 0))
    assert result.status == (PointStatus.UNINITIALISED,) * 5
    assert np.isnan(result.points).all()


def test_follows_a_moving_patch_within_half_a_pixel():
    start, velocity = np.array([100.0, 80.0]), np.array([1.37, -0.61])
    tracker = LucasKanadeTracker(len(ON_PATCH))
    tracker.reset(ON_PATCH + start)
    worst = 0.0
    for k in range(40):
        offset = start + velocity * k
        result = tracker.track(patch_frame(offset, k))
        assert result.all_valid, (k, result.status)
        worst = max(worst, float(np.abs(result.points - (ON_PATCH + offset)).max()))
    assert worst < 0.5


@pytest.mark.parametrize("background", ["textured", "flat"])
def test_patch_disappearing_is_lost_not_drift(background):
    start = np.array([100.0, 80.0])
    tracker = LucasKanadeTracker(len(ON_PATCH))
    tracker.reset(ON_PATCH + start)
    for k in range(3):
        assert tracker.track(patch_frame(start + k, k)).all_valid
    empty = BG if background == "textured" else np.full_like(BG, 128)
    result = tracker.track(Frame(empty, 0.1, 3))
    assert result.status == (PointStatus.LOST,) * len(ON_PATCH)
    assert np.isnan(result.points).all()
    # lost points stay lost (no silent recovery onto whatever is there) until reset
    assert not tracker.track(patch_frame(start + 3, 4)).valid.any()


def occluded_frames(start: np.ndarray, frames: int):
    """The still patch with a flat 14 px bar sweeping over it from the left, 2 px a frame."""
    for k in range(frames):
        image = patch_frame(start, k).image.copy()
        image[:, 80 + 2 * k : 94 + 2 * k] = (96, 84, 80)
        yield Frame(image, k / 30, k)


@pytest.mark.parametrize("config", [LucasKanadeConfig(), SESSION_LK], ids=["default", "session"])
def test_an_occluder_sweeping_over_points_loses_them_instead_of_dragging_them(config):
    start = np.array([100.0, 80.0])
    truth = ON_PATCH + start

    def sweep(cfg: LucasKanadeConfig) -> tuple[float, np.ndarray]:
        tracker = LucasKanadeTracker(len(ON_PATCH), cfg)
        tracker.reset(truth)
        worst, ever_lost = 0.0, np.zeros(len(ON_PATCH), bool)
        for frame in occluded_frames(start, 60):
            result = tracker.track(frame)
            ok = result.valid
            if ok.any():
                worst = max(worst, float(np.abs(result.points[ok] - truth[ok]).max()))
            ever_lost |= ~ok
        return worst, ever_lost

    worst, ever_lost = sweep(config)
    assert ever_lost.all()  # the bar covered every point: each was reported, none followed it
    assert worst < 2.0
    # Without the appearance gate the bar's edge drags the points along.
    dragged, _ = sweep(dataclasses.replace(config, appearance_lag_frames=0))
    assert dragged > 4.0


def test_appearance_gate_config_is_validated():
    with pytest.raises(ValueError, match="appearance"):
        LucasKanadeConfig(appearance_ncc_min=1.5)
    with pytest.raises(ValueError, match="appearance"):
        LucasKanadeConfig(appearance_lag_frames=-1)


def test_points_leaving_the_image_are_out_of_frame():
    tracker = LucasKanadeTracker(2)
    start = np.array([30.0, 90.0])
    tracker.reset(ON_PATCH[[0, 3]] + start)  # left and right columns of the patch
    statuses = []
    for k in range(25):
        result = tracker.track(patch_frame(start + (-3.0 * k, 0.0), k))
        statuses.append(result.status[0])
        if result.valid[0]:
            assert np.abs(result.points[0] - (ON_PATCH[0] + start + (-3.0 * k, 0.0))).max() < 0.5
    # OK while its 15 px window fits (u >= 8), then out of frame for good
    assert statuses[:15] == [PointStatus.OK] * 15
    assert set(statuses[15:]) == {PointStatus.OUT_OF_FRAME}


def test_redetection_hook_recovers_a_lost_point():
    """A colour marker under a point: when LK loses it, the marker tracker finds it again."""
    marker = ColorMarker.from_rgb("tip", (230, 0, 0))
    hook = TrackerRedetector(MarkerTracker([marker]))
    tracker = LucasKanadeTracker(1, LucasKanadeConfig(channel="saturation"), redetect=hook)
    tracker.reset(np.array([[150.0, 100.0]]))
    flat = np.full_like(BG, 128)
    result = tracker.track(Frame(draw_bands(flat, [Band((150.0, 100.0), (230, 0, 0))]), 0.0, 0))
    assert result.all_valid
    moved = Band((190.0, 140.0), (230, 0, 0))
    result = tracker.track(Frame(draw_bands(flat, [moved]), 0.1, 1))  # 57 px: LK cannot follow
    assert result.all_valid
    assert np.linalg.norm(result.points[0] - moved.center) < 0.5


def test_reset_validates_and_rejects_resolution_changes():
    tracker = LucasKanadeTracker(2)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        tracker.reset(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="both coordinates"):
        tracker.reset(np.array([[1.0, np.nan], [2.0, 3.0]]))
    tracker.reset(np.array([[50.0, 50.0], [np.nan, np.nan]]))
    result = tracker.track(patch_frame(np.array([20.0, 20.0]), 0))
    assert result.status == (PointStatus.OK, PointStatus.UNINITIALISED)
    with pytest.raises(ValueError, match="size changed"):
        tracker.track(Frame(np.zeros((120, 160, 3), np.uint8), 0.1, 1))
    with pytest.raises(ValueError, match="odd"):
        LucasKanadeConfig(win_px=16)
