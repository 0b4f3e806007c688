"""Camera: frames are not black and show every marker (segmentation and colour masks agree
with the ground-truth projection); drops and latency follow the scene; 640 x 480 works."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sim import ROBOTS, SimWorld, list_scenes

from .conftest import ready_world


def colour_mask(image_rgb: np.ndarray, marker) -> np.ndarray:
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    mask = np.zeros(hsv.shape[:2], dtype=bool)
    for lo, hi in marker.hsv:
        mask |= cv2.inRange(hsv, np.array(lo), np.array(hi)) > 0
    return mask


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("scene", list_scenes())
def test_frame_shows_every_marker(scene, robot):
    world = SimWorld(scene, robot=robot, seed=1)
    frame = world.camera.read()
    assert (
        frame is not None and frame.image.shape == (240, 320, 3) and frame.image.dtype == np.uint8
    )
    assert frame.image.mean() > 40 and frame.image.std() > 10, "black or blank frame"
    seg = world.camera.render_segmentation()
    truth = world.true_points()
    errors = []
    for k, marker in enumerate(world.markers):
        band = world.model.geom(f"band_{marker.name}").id
        seg_px = np.argwhere(seg == band)
        assert len(seg_px) >= 8, f"{marker.name} band hidden ({len(seg_px)} px)"
        mask = colour_mask(frame.image, marker)
        # the colour window selects exactly the band (flat-shaded saturated material): no
        # phantom, floor or other band shares its hue
        assert (mask & (seg == band)).sum() >= 0.9 * len(seg_px)
        assert (mask & (seg != band)).sum() <= 2, f"{marker.name}: colour also found off the band"
        centroid = seg_px.mean(axis=0)[::-1] + 0.5  # (row, col) -> (u, v), pixel centres
        errors.append(np.linalg.norm(centroid - truth[k]))
    # true_points is the visible-band centroid (the axis projection is 1-3 px off)
    assert np.mean(errors) < 0.8 and np.max(errors) < 2.0, errors
    world.close()


def test_640x480_and_ground_truth_scale():
    small = SimWorld("free", robot="cm3", seed=2)
    big = SimWorld("free", robot="cm3", seed=2, resolution=(640, 480))
    frame = big.camera.read()
    assert frame.image.shape == (480, 640, 3)
    assert np.allclose(big.true_points(), 2 * small.true_points(), atol=1e-6)
    small.close()
    big.close()


def test_lockstep_frames_render_the_current_state(tmp_path):
    world = ready_world("free", "endowrist5", seed=0)
    first = world.camera.read()
    q = world.arm.setpoint_js().position + np.array([0.25, 0.0, 0.0])
    world.arm.servo_jp(q)
    world.arm.advance(0.6)
    second = world.camera.read()
    assert second.index == first.index + 1 and second.stamp_s == pytest.approx(world.sim_time_s)
    assert np.abs(second.image.astype(int) - first.image.astype(int)).sum() > 0
    world.close()


def _noisy_scene(tmp_path, drop: float, latency: int):
    from sim.scene import scene_path

    text = (
        scene_path("free")
        .read_text()
        .replace(
            "[noise]\npixel_sigma_px = 0.3",
            f"[noise]\npixel_sigma_px = 0.3\nframe_drop_rate = {drop}\nlatency_frames = {latency}",
        )
    )
    path = tmp_path / "noisy.toml"
    path.write_text(text)
    return path


def test_latency_delivers_old_frames(tmp_path):
    world = SimWorld(_noisy_scene(tmp_path, 0.0, 2), robot="cm3", seed=0)
    assert world.camera.read() is None and world.camera.read() is None
    stamps = []
    for _ in range(3):
        world.arm.advance(0.1)
        stamps.append(world.camera.read().stamp_s)
    assert stamps[0] == pytest.approx(0.0) and stamps[-1] < world.sim_time_s - 0.15
    world.close()


def test_frame_drops_are_seeded(tmp_path):
    path = _noisy_scene(tmp_path, 0.5, 0)
    runs = []
    for _ in range(2):
        world = SimWorld(path, robot="cm3", seed=11)
        runs.append([world.camera.read() is None for _ in range(24)])
        world.close()
    assert runs[0] == runs[1] and 3 <= sum(runs[0]) <= 21


def test_noisy_points_have_the_scene_sigma():
    world = SimWorld("free", robot="cm3", render=False)
    rng = np.random.default_rng(0)
    err = np.concatenate([world.noisy_points(rng) - world.true_points() for _ in range(200)])
    assert np.std(err) == pytest.approx(0.3, rel=0.1)
    world.close()


def test_real_time_frames_from_another_thread_and_close_from_this_one():
    import threading

    world = SimWorld("free", robot="endowrist5", realtime=True)
    frames = []
    reader = threading.Thread(target=lambda: frames.extend(world.camera.read() for _ in range(3)))
    reader.start()
    reader.join()
    assert len(frames) == 3 and all(f is not None for f in frames)
    assert frames[-1].stamp_s >= frames[0].stamp_s and frames[-1].index == 2
    assert world.camera.read().index == 3  # and from this thread too
    world.close()  # frees the renderer made on the GL thread: no EGL_BAD_ACCESS
    with pytest.raises(RuntimeError, match="closed"):
        world.camera.read()
