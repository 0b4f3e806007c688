"""What a session is: :class:`SessionMeta`, given to every sink when a session opens.

The meta is stored three times in a recording: as the MCAP metadata record ``session``
(strings only), as the attachment ``session_meta.json`` (exact JSON) and in
``manifest.json``. Floats go through JSON as ``repr`` and so round-trip bit for bit.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import importlib.metadata
import json
import platform
import re
import time
from pathlib import Path
from typing import Any

#: Distributions whose versions are stored with every recording.
_VERSIONED = (
    "ddpmi-console",
    "numpy",
    "qpsolvers",
    "daqp",
    "mujoco",
    "rerun-sdk",
    "mcap",
    "mcap-ros2-support",
    "av",
    "opencv-python-headless",
)


def software_versions() -> dict[str, str]:
    """Versions of Python and of the packages that shape a recording (``"missing"`` if absent)."""
    out = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


@dataclasses.dataclass(frozen=True)
class SessionMeta:
    """Everything about a session that is fixed when it starts."""

    robot: str
    """Robot name, e.g. ``"endowrist5"``, ``"cm3"`` or ``"dvrk-PSM1"``."""
    scene: str
    """Scene name (a built-in name or the scene file's stem)."""
    seed: int
    """Random seed of the session (camera perturbation, noise, targets)."""
    method: str
    """Control method, e.g. ``"ddpmi"`` or ``"yip"``."""
    config: dict[str, Any]
    """The resolved configuration (JSON-serialisable), enough to rebuild the controller."""
    joint_names: tuple[str, ...]
    """Names of the ``n`` controlled inputs, in the order of ``StepRecord.theta``."""
    marker_names: tuple[str, ...] = ()
    """Names of the ``M`` tracked points, in the order of ``StepRecord.points``."""
    arm_namespace: str = "PSM1"
    """CRTK namespace of the arm: topics are ``/<arm_namespace>/measured_js`` etc."""
    scene_text: str = ""
    """Contents of the scene file (stored as an attachment); empty when there is none."""
    scene_file_name: str = "scene.toml"
    """File name under which ``scene_text`` is attached."""
    versions: dict[str, str] = dataclasses.field(default_factory=software_versions)
    """Software versions (``python``, ``numpy``, ``rerun-sdk`` ...)."""
    start_time_s: float = dataclasses.field(default_factory=time.time)
    """Unix time at which the session started, s."""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.arm_namespace):
            raise ValueError(
                f"arm_namespace must be a ROS name such as 'PSM1', got {self.arm_namespace!r}"
            )
        if not self.joint_names:
            raise ValueError("SessionMeta.joint_names is empty: a session needs n >= 1 inputs")
        try:
            json.dumps(self.config, allow_nan=True)
        except TypeError as exc:
            raise ValueError(f"SessionMeta.config is not JSON-serialisable: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SessionMeta:
        """Inverse of :meth:`to_dict`; unknown keys are ignored (newer writers)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for key in ("joint_names", "marker_names"):
            if key in kw:
                kw[key] = tuple(kw[key])
        return cls(**kw)

    @property
    def n_joints(self) -> int:
        """``n``, the number of controlled inputs."""
        return len(self.joint_names)


def _slug(text: str) -> str:
    stem = Path(text).stem if ("/" in text or "." in text) else text
    return re.sub(r"[^A-Za-z0-9_-]+", "_", stem).strip("_") or "unnamed"


def recording_dir_name(meta: SessionMeta) -> str:
    """``<UTC timestamp>-<robot>-<scene>``, e.g. ``20260112T091500Z-endowrist5-free``."""
    stamp = dt.datetime.fromtimestamp(meta.start_time_s, tz=dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"{stamp}-{_slug(meta.robot)}-{_slug(meta.scene)}"


def iso_utc(t_s: float) -> str:
    """Unix time as ISO 8601 UTC with microseconds, e.g. ``2026-01-12T09:15:00.123456Z``."""
    return dt.datetime.fromtimestamp(t_s, tz=dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
