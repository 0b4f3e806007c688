"""What a session is made of: an arm, a feature source, and what the engine must know of them.

:class:`SessionParts` is built by a :data:`PartsFactory` (simulator or CRTK) and owned by
the engine, which closes it when the session is rebuilt or ends.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from app.interfaces.arm import Arm
from app.interfaces.features import FeatureSource


@dataclasses.dataclass
class SessionParts:
    """The hardware (or simulated) side of one session."""

    robot: str
    """Robot name (``endowrist5``, ``cm3``)."""
    scene: str
    """Scene name or path (simulation), or a label for hardware."""
    seed: int
    """Random seed of the session."""
    arm: Arm
    """The arm the engine commands."""
    source: FeatureSource
    """Where the feature points come from."""
    marker_names: tuple[str, ...]
    """Names of the tracked points, in the source's order."""
    roles: dict[str, tuple[int, ...]]
    """Marker indices per role: ``"tip"`` -> 1 index, ``"curvature"`` -> 3 indices."""
    resolution: tuple[int, int]
    """Image ``(width, height)``, px."""
    arm_kind: str = "sim"
    """``"sim"`` or ``"crtk"``."""
    arm_namespace: str = "PSM1"
    """CRTK namespace used for the recorded topic names."""
    world: Any = None
    """The :class:`sim.SimWorld` in simulation (ground truth, geometry), else None."""
    scene_text: str | None = None
    """The scene file's text (stored with recordings)."""
    lockstep: bool = True
    """True when the engine advances the arm's clock itself (headless simulation)."""
    camera: str = "sim"
    """The camera source as given (``sim``, ``ros:<topic>``, ``opencv:<spec>``), or the 3-D
    sensor (``em``, ``fbg``)."""
    tracker: str = "markers"
    """What finds the points in its frames: ``markers``, ``lk`` or ``none`` (ground truth,
    3-D sensors)."""
    extra_close: tuple[Callable[[], None], ...] = ()
    """Further clean-up callables (threads, connections)."""

    def close(self) -> None:
        """Close the source, the arm and the world; never raises."""
        for fn in (self.source.close, self.arm.close, *self.extra_close):
            try:
                fn()
            except Exception:  # noqa: BLE001 - closing must go on
                pass
        if self.world is not None:
            try:
                self.world.close()
            except Exception:  # noqa: BLE001
                pass


#: Builds the parts of a session from (robot, scene, seed).
PartsFactory = Callable[[str, str, int], SessionParts]
