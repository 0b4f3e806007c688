"""Click ray -> image pixel, and the inverse projection the browser tests rely on."""

from __future__ import annotations

import math

import numpy as np
import pytest
import viser.transforms as vtf
from hypothesis import given, settings
from hypothesis import strategies as st

from app.ui.pixel import ImagePlane, ViewerPose, project_to_screen, ray_to_pixel

unit = st.floats(-1.0, 1.0, allow_nan=False)


def _plane(q, pos) -> ImagePlane:
    wxyz = np.asarray(q, float)
    wxyz = wxyz / np.linalg.norm(wxyz)
    return ImagePlane((320, 240), render_width=0.4, position=tuple(pos), wxyz=tuple(wxyz))


@settings(deadline=None, max_examples=200)
@given(
    q=st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1),
    pos=st.tuples(unit, unit, unit),
    u=st.floats(0.01, 319.99),
    v=st.floats(0.01, 239.99),
    eye=st.tuples(unit, unit, st.floats(0.2, 3.0)),
)
def test_a_ray_through_a_pixel_maps_back_to_it(q, pos, u, v, eye):
    plane = _plane(q, pos)
    target = plane.pixel_to_world(u, v)
    # A viewer anywhere on the viewing side (local z < 0) of the plane.
    local_eye = np.array([eye[0], eye[1], -eye[2]])
    origin = plane.rotation() @ local_eye + np.asarray(pos)
    hit = ray_to_pixel(origin, target - origin, plane)
    assert hit is not None and hit.inside
    assert math.isclose(hit.u, u, abs_tol=1e-6) and math.isclose(hit.v, v, abs_tol=1e-6)


def test_rays_that_cannot_hit_the_image_give_none_or_outside():
    plane = ImagePlane((320, 240))
    R = plane.rotation()
    eye = -0.5 * R[:, 2]
    assert ray_to_pixel(eye, R[:, 0], plane) is None  # parallel to the plane
    assert ray_to_pixel(eye, -R[:, 2], plane) is None  # pointing away from it
    assert ray_to_pixel(eye, (np.nan, 0, 1), plane) is None
    off = plane.pixel_to_world(330.0, 120.0)  # 10 px right of the image
    hit = ray_to_pixel(eye, off - eye, plane)
    assert hit is not None and not hit.inside and math.isclose(hit.u, 330.0, abs_tol=1e-9)


def test_top_left_corner_is_pixel_zero_and_axes_point_right_and_down():
    plane = ImagePlane((320, 240), render_width=0.32)
    centre = plane.pixel_to_world(160, 120)
    np.testing.assert_allclose(centre, plane.position, atol=1e-12)
    right = plane.pixel_to_world(161, 120) - centre
    down = plane.pixel_to_world(160, 121) - centre
    np.testing.assert_allclose(right, [0.001, 0, 0], atol=1e-12)  # world +x
    np.testing.assert_allclose(down, [0, 0, -0.001], atol=1e-12)  # world -z (z is up)


@pytest.mark.parametrize("aspect", [0.6, 1.0, 4 / 3, 2.0])
def test_the_preset_view_fits_the_whole_image_and_projects_consistently(aspect):
    plane = ImagePlane((320, 240))
    fov = 0.8
    pose = plane.viewer_pose(fov, aspect)
    size = (900.0 * aspect, 900.0)
    corners = [plane.pixel_to_world(u, v) for u, v in ((0, 0), (320, 0), (0, 240), (320, 240))]
    xy = np.array([project_to_screen(p, pose, fov, size) for p in corners])
    assert (
        np.all(xy >= -1e-6)
        and np.all(xy[:, 0] <= size[0] + 1e-6)
        and np.all(xy[:, 1] <= size[1] + 1e-6)
    )
    # The tighter dimension fills the canvas up to the margin.
    span = max(
        (xy[:, 0].max() - xy[:, 0].min()) / size[0], (xy[:, 1].max() - xy[:, 1].min()) / size[1]
    )
    assert 0.9 < span < 1.0
    # Ray from the camera through a projected pixel lands on that pixel.
    x, y = project_to_screen(plane.pixel_to_world(70.25, 30.5), pose, fov, size)
    f = (size[1] / 2) / math.tan(fov / 2)
    fwd = (pose.look_at - pose.position) / np.linalg.norm(pose.look_at - pose.position)
    right = np.cross(fwd, pose.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    d = fwd * f + right * (x - size[0] / 2) - up * (y - size[1] / 2)
    hit = ray_to_pixel(pose.position, d, plane)
    assert (
        hit is not None
        and math.isclose(hit.u, 70.25, abs_tol=1e-6)
        and math.isclose(hit.v, 30.5, abs_tol=1e-6)
    )


def test_plane_orientation_keeps_the_world_z_up():
    R = vtf.SO3(np.asarray(ImagePlane((320, 240)).wxyz)).as_matrix()
    np.testing.assert_allclose(R @ [0, -1, 0], [0, 0, 1], atol=1e-12)  # image "up" is world +z
    assert isinstance(ImagePlane((320, 240)).viewer_pose(0.8, 1.5), ViewerPose)
