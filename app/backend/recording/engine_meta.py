"""Build a :class:`SessionMeta` from a running session engine (what ``open`` needs).

``config`` holds everything ``ddpmi replay --mode recompute`` needs to rebuild the
controller: the controller configuration (``app.backend.session.presets.config_to_dict``),
the engine configuration, the marker roles, the joint limits and the image resolution.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.backend.recording.meta import SessionMeta

if TYPE_CHECKING:
    from app.backend.engine import SessionEngine


def _scene_file_name(scene: str) -> str:
    p = Path(scene)
    return p.name if p.suffix else f"{scene}.toml"


def session_config_dict(engine: SessionEngine) -> dict[str, Any]:
    """The resolved configuration of ``engine`` as JSON-serialisable data."""
    from app.backend.session.presets import config_to_dict

    parts = engine.parts
    limits = parts.arm.joint_limits
    return {
        "method": engine.config.method,
        "controller": config_to_dict(engine.controller_config),
        "engine": dataclasses.asdict(engine.config),
        "roles": {k: list(v) for k, v in parts.roles.items()},
        "resolution": list(parts.resolution),
        "arm_kind": parts.arm_kind,
        # "TrackedSource" (rendered camera + tracker) or "TruthSource" (ground truth + noise)
        "feature_source": type(parts.source).__name__,
        "lockstep": bool(parts.lockstep),
        "camera": parts.camera,
        "appearance": getattr(parts.world, "appearance", None),
        "tracker": parts.tracker,
        # LK: the feature points as picked at the start (later picks: /ddpmi/events "tracking")
        "picked_points": [list(p) for p in getattr(parts.source, "picked", ())],
        "joint_limits": {
            "lower": np.asarray(limits.lower, float).tolist(),
            "upper": np.asarray(limits.upper, float).tolist(),
        },
    }


def meta_from_engine(engine: SessionEngine) -> SessionMeta:
    """The meta of the session ``engine`` runs now (call before its first step)."""
    parts = engine.parts
    return SessionMeta(
        robot=parts.robot,
        scene=str(parts.scene),
        seed=int(parts.seed),
        method=engine.config.method,
        config=session_config_dict(engine),
        joint_names=tuple(parts.arm.joint_names),
        marker_names=tuple(parts.marker_names),
        arm_namespace=parts.arm_namespace,
        scene_text=parts.scene_text or "",
        scene_file_name=_scene_file_name(str(parts.scene)),
    )
