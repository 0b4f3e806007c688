"""Rebuild :class:`StepRecord` objects from a loaded recording (for replay and re-logging).

Values are the recorded float64s bit for bit; frames are decoded from the recorded JPEGs.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd

from app.backend.engine.telemetry import EngineState, Phase, SessionEvent, StepRecord
from app.backend.recording.reader import Recording
from app.backend.recording.table import vector
from app.interfaces.camera import Frame


def _col(row: pd.Series, name: str, default: object) -> object:
    v = row.get(name, default)
    return default if v is None or (isinstance(v, float) and np.isnan(v)) else v


def _points(row: pd.Series, prefix_u: str, prefix_v: str, m: int) -> np.ndarray:
    return np.array(
        [
            [row.get(f"{prefix_u}_{p}", np.nan), row.get(f"{prefix_v}_{p}", np.nan)]
            for p in range(m)
        ],
        dtype=np.float64,
    ).reshape(m, 2)


def step_records(rec: Recording, *, frames: bool = True) -> Iterator[StepRecord]:
    """The recorded steps in order, with their events and (optionally) frames."""
    from app.backend.rerun_log.video import decode_jpeg

    df = rec.steps
    if df.empty:
        return
    n = rec.meta.n_joints
    vec = {
        k: vector(df, k) for k in ("theta", "theta_ref", "theta_cmd", "dtheta", "gamma", "gamma_d")
    }
    jac = rec.jacobians()
    m = sum(1 for c in df.columns if c.startswith("u_"))
    has_truth = any(c.startswith("true_u_") for c in df.columns)
    events: dict[int, list[SessionEvent]] = {}
    for ev in rec.events:
        events.setdefault(ev.step, []).append(ev)
    frame_iter = rec.iter_frames() if frames else iter(())
    pending = next(frame_iter, None)
    for i, (_, row) in enumerate(df.iterrows()):
        step = int(row["step"])
        frame = None
        while pending is not None and pending[0] < step:
            pending = next(frame_iter, None)
        if pending is not None and pending[0] == step:
            _, stamp_s, jpeg = pending
            # the camera's own clock: frame_stamp_s (format 1 also had it in the image header)
            stamp_s = float(_col(row, "frame_stamp_s", stamp_s))  # type: ignore[arg-type]
            frame = Frame(decode_jpeg(jpeg), stamp_s, int(_col(row, "frame_index", step)), jpeg)
            pending = next(frame_iter, None)
        big_n = int(_col(row, "gamma_dim", vec["gamma"].shape[1]))
        valid = np.array([bool(row.get(f"valid_{p}", False)) for p in range(m)], dtype=bool)
        contact = row.get("contact_true", pd.NA)
        yield StepRecord(
            step=step,
            t_s=float(row["t_s"]),
            wall_time_s=float(row["wall_time_s"]),
            state=EngineState(str(_col(row, "state", "RUNNING"))),
            phase=Phase(str(_col(row, "phase", "idle"))),
            mode=str(_col(row, "mode", "idle")),
            goal_kind=str(_col(row, "goal_kind", "none")),
            theta=vec["theta"][i, :n].copy(),
            theta_ref=vec["theta_ref"][i, :n].copy(),
            theta_cmd=vec["theta_cmd"][i, :n].copy(),
            dtheta=vec["dtheta"][i, :n].copy(),
            points=_points(row, "u", "v", m),
            points_valid=valid,
            gamma=vec["gamma"][i, :big_n].copy(),
            gamma_d=vec["gamma_d"][i, :big_n].copy(),
            ede=float(row.get("ede", np.nan)),
            ymm=float(row.get("ymm", np.nan)),
            jacobian=jac[i, :big_n, :n].copy(),
            controller_status=str(_col(row, "controller_status", "")),
            jacobian_updated=bool(row.get("jacobian_updated", False)),
            loop_hz=float(row.get("loop_hz", np.nan)),
            frame=frame,
            true_points=_points(row, "true_u", "true_v", m) if has_truth else None,
            contact_true=None if pd.isna(contact) else bool(contact),
            events=tuple(events.get(step, ())),
        )
