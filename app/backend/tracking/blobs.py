"""Colour blobs: a windowed centroid and a full-frame connected-components search.

Pixel convention (see :mod:`app.interfaces.camera`): pixel ``i`` covers ``[i, i + 1)``, so the
centroid of a set of pixel indices is shifted by ``+0.5`` px:

.. math:: u = \\frac{1}{A}\\sum_{(i, j) \\in \\text{blob}} i + 0.5, \\qquad
          v = \\frac{1}{A}\\sum_{(i, j) \\in \\text{blob}} j + 0.5
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from app.backend.tracking.color import ColorMarker

PIXEL_CENTRE = 0.5
"""Offset from a pixel's index to its centre, px."""


class Blob(NamedTuple):
    """One detected marker blob."""

    u: float
    """Centroid, px to the right of the image's left edge."""
    v: float
    """Centroid, px below the image's top edge."""
    area: int
    """Number of mask pixels."""
    touches_border: bool
    """The blob reaches the image's outermost row or column: it may be cut off (biased centroid)."""
    extent: int
    """Larger side of the blob's bounding box, px (sizes the next search window)."""


class RoiResult(NamedTuple):
    """Outcome of a windowed search."""

    blob: Blob | None
    """The centroid of every mask pixel in the window, or None when fewer than ``min_area``."""
    spilled: bool
    """Mask pixels touch a window edge inside the image: something extends beyond the window."""


def roi_bounds(
    center: tuple[float, float], size: int, width: int, height: int
) -> tuple[int, int, int, int]:
    """Window ``(x0, y0, x1, y1)`` (half-open, px) of side ``size`` around ``center``, clipped."""
    half = size // 2
    x0 = int(np.floor(center[0])) - half
    y0 = int(np.floor(center[1])) - half
    return max(x0, 0), max(y0, 0), min(x0 + size, width), min(y0 + size, height)


def find_in_roi(
    rgb: np.ndarray,
    marker: ColorMarker,
    center: tuple[float, float],
    *,
    size: int,
    min_area: int,
) -> RoiResult:
    """Windowed centroid: threshold only a ``size`` x ``size`` window around ``center``.

    Every mask pixel of the window counts (a band split in two by a link in front of
    it still gives its centre). If the mask reaches a window edge that is not the image
    edge, the blob (or a same-coloured neighbour) is larger than the window and
    ``spilled`` is set: the caller then searches the full frame.

    Args:
        rgb: ``(H, W, 3) uint8`` RGB frame.
        marker: The colour window.
        center: ``(u, v)`` px, the previous detection.
        size: Window side, px.
        min_area: Fewer mask pixels than this count as empty.
    """
    height, width = rgb.shape[:2]
    x0, y0, x1, y1 = roi_bounds(center, size, width, height)
    if x1 <= x0 or y1 <= y0:
        return RoiResult(None, False)
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[y0:y1, x0:x1]), cv2.COLOR_RGB2HSV)
    mask = marker.mask(hsv)
    moments = cv2.moments(mask, binaryImage=True)
    area = int(round(moments["m00"]))
    if area < min_area:
        return RoiResult(None, False)
    rows, cols = mask.any(axis=1), mask.any(axis=0)
    r, c = np.flatnonzero(rows), np.flatnonzero(cols)
    extent = int(max(r[-1] - r[0], c[-1] - c[0])) + 1
    spilled = bool(
        (rows[0] and y0 > 0)
        or (rows[-1] and y1 < height)
        or (cols[0] and x0 > 0)
        or (cols[-1] and x1 < width)
    )
    touches = bool(
        (rows[0] and y0 == 0)
        or (rows[-1] and y1 == height)
        or (cols[0] and x0 == 0)
        or (cols[-1] and x1 == width)
    )
    u = x0 + moments["m10"] / moments["m00"] + PIXEL_CENTRE
    v = y0 + moments["m01"] / moments["m00"] + PIXEL_CENTRE
    return RoiResult(Blob(float(u), float(v), area, touches, extent), spilled)


def find_components(mask: np.ndarray, *, min_area: int, max_area: int | None) -> list[Blob]:
    """8-connected components of a full-frame mask with ``min_area <= area <= max_area``.

    Args:
        mask: ``(H, W) uint8`` binary mask.
        min_area: Smallest accepted component, px (stray pixels are dropped).
        max_area: Largest accepted component, px, or None for no limit (a large
            same-coloured object is not a marker).

    Returns:
        Blobs, largest first.
    """
    height, width = mask.shape
    # Label only the bounding box of the mask pixels: labelling a whole, mostly empty
    # 640x480 frame costs ~3 ms, the box a fraction of that.
    x0, y0, box_w, box_h = cv2.boundingRect(mask)
    if box_w == 0 or box_h == 0:
        return []
    box = np.ascontiguousarray(mask[y0 : y0 + box_h, x0 : x0 + box_w])
    count, _, stats, centroids = cv2.connectedComponentsWithStats(box, connectivity=8)
    centroids = centroids + (x0, y0)
    blobs = []
    for label in range(1, count):  # label 0 is the background
        x, y, w, h, area = (int(s) for s in stats[label])
        x, y = x + x0, y + y0
        if area < min_area or (max_area is not None and area > max_area):
            continue
        touches = x == 0 or y == 0 or x + w == width or y + h == height
        cu, cv = centroids[label]
        u, v = float(cu) + PIXEL_CENTRE, float(cv) + PIXEL_CENTRE
        blobs.append(Blob(u, v, area, touches, max(w, h)))
    blobs.sort(key=lambda b: -b.area)
    return blobs
