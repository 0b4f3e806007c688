"""The default viewer layout: the camera with overlays beside EDE, YMM, phase, Ĵ and events.

Entity paths (the contract between :mod:`.step_logger` and this layout)::

    camera/image                    frame (VideoStream or EncodedImage)
    camera/image/{features,truth,target,trace,circle}   overlays (children of the image)
    metrics/{ede,ymm}               Scalars
    joints/{theta,dtheta}           Scalars, one series per input
    jacobian/J                      Scalars, one series per entry J[i,j]
    status/{phase,state,contact}    StateChange lanes
    events                          TextLog
"""

from __future__ import annotations

import rerun.blueprint as rrb

CAMERA = "camera/image"
EDE, YMM = "metrics/ede", "metrics/ymm"
THETA, DTHETA = "joints/theta", "joints/dtheta"
JACOBIAN = "jacobian/J"
PHASE, STATE, CONTACT = "status/phase", "status/state", "status/contact"
EVENTS = "events"


def default_blueprint(resolution: tuple[int, int] | None = None) -> rrb.Blueprint:
    """The layout the viewer opens with (time panel on the ``step`` timeline).

    Args:
        resolution: camera ``(width, height)`` px; the camera view then frames the image
            (overlays such as a large fitted circle do not zoom it out).
    """
    bounds = None
    if resolution is not None:
        w, h = resolution
        bounds = rrb.VisualBounds2D(x_range=[0, w], y_range=[0, h])
    camera = rrb.Spatial2DView(
        origin=CAMERA, contents=[f"{CAMERA}/**"], name="Camera", visual_bounds=bounds
    )
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin=EDE, name="EDE (px)"),
        rrb.TimeSeriesView(origin=YMM, name="YMM"),
        rrb.StateTimelineView(origin="status", name="Phase"),
        row_shares=[2, 2, 1],
    )
    right = rrb.Vertical(
        rrb.TimeSeriesView(origin="jacobian", name="Ĵ entries"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin=THETA, name="θ"), rrb.TimeSeriesView(origin=DTHETA, name="Δθ")
        ),
        rrb.TextLogView(origin=EVENTS, name="Events"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(camera, plots, right, column_shares=[3, 2, 2]),
        rrb.TimePanel(timeline="step"),
        collapse_panels=True,
    )
