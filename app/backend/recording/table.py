"""The per-step table: one row per control step, flat columns, exact float64 values.

Columns (``i`` joint, ``k`` feature, ``p`` point; vectors padded with NaN when their
length changes within a session, e.g. on a switch from a target to a curvature goal):

``step``, ``t_s`` (session time, s), ``wall_time_s`` (Unix time, s), ``log_time_ns``,
``theta_i``, ``theta_ref_i``, ``theta_cmd_i``, ``dtheta_i`` (rad or m), ``gamma_k``,
``gamma_d_k``, ``error_k``, ``gamma_dim``, ``ede``, ``ymm``, ``J_k_i``, ``jacobian_updated``,
``controller_status``, ``phase``, ``state``, ``mode``, ``goal_kind``, ``loop_hz``,
``contact_true`` (nullable bool), ``u_p``, ``v_p``, ``valid_p``, ``true_u_p``, ``true_v_p``
(px), ``frame_index`` (-1 without frame), ``frame_stamp_s``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from app.backend.recording import msgdefs as md
from app.backend.recording.mcap_read import McapMessage

STRING_COLUMNS = ("controller_status", "phase", "state", "mode", "goal_kind")
INT_COLUMNS = ("step", "log_time_ns", "gamma_dim", "frame_index")
BOOL_PREFIXES = ("valid_", "jacobian_updated")


def _vec(row: dict[str, Any], prefix: str, values: Iterable[float]) -> None:
    for i, x in enumerate(values):
        row[f"{prefix}_{i}"] = float(x)


def _apply(row: dict[str, Any], m: McapMessage, arm: md.ArmTopics) -> None:
    msg = m.msg
    if m.topic == arm.measured_js:
        _vec(row, "theta", msg.position)
    elif m.topic == arm.setpoint_js:
        _vec(row, "theta_ref", msg.position)
    elif m.topic == arm.servo_jp:
        _vec(row, "theta_cmd", msg.position)
    elif m.topic == md.FEATURES_TOPIC:
        row["t_s"] = msg.t_s
        _vec(row, "gamma", msg.gamma)
        row["gamma_dim"] = len(msg.gamma)
        _vec(row, "u", msg.u)
        _vec(row, "v", msg.v)
        for p, ok in enumerate(msg.valid):
            row[f"valid_{p}"] = bool(ok)
        _vec(row, "true_u", msg.true_u)
        _vec(row, "true_v", msg.true_v)
        row["frame_index"], row["frame_stamp_s"] = msg.frame_index, msg.frame_stamp_s
    elif m.topic == md.TARGET_TOPIC:
        row["goal_kind"] = msg.goal_kind
        _vec(row, "gamma_d", msg.gamma_d)
    elif m.topic == md.ERROR_TOPIC:
        _vec(row, "error", msg.error)
        row["ede"], row["ymm"] = msg.ede, msg.ymm
    elif m.topic == md.JACOBIAN_TOPIC:
        data = np.asarray(msg.data, dtype=np.float64).reshape(msg.rows, msg.cols)
        for k in range(msg.rows):
            for i in range(msg.cols):
                row[f"J_{k}_{i}"] = float(data[k, i])
        row["jacobian_updated"] = bool(msg.updated)
        _vec(row, "dtheta", msg.dtheta)
        row["controller_status"] = msg.controller_status
    elif m.topic == md.PHASE_TOPIC:
        row["phase"], row["state"], row["mode"] = msg.phase, msg.state, msg.mode
        row["loop_hz"] = msg.loop_hz
        row["contact_true"] = None if msg.contact_true < 0 else bool(msg.contact_true)


def _sort_key(col: str) -> tuple:
    """Fixed order: scalars first as listed, then vectors by prefix and index."""
    head = ["step", "t_s", "wall_time_s", "log_time_ns"]
    if col in head:
        return (0, head.index(col))
    parts = col.split("_")
    idx = tuple(int(p) for p in parts if p.isdigit())
    stem = "_".join(p for p in parts if not p.isdigit())
    return (1, stem, idx)


def build_table(messages: Iterable[McapMessage], arm: md.ArmTopics) -> pd.DataFrame:
    """The per-step table from decoded MCAP messages (rows sorted by step)."""
    per_step = {
        md.FEATURES_TOPIC,
        md.TARGET_TOPIC,
        md.ERROR_TOPIC,
        md.JACOBIAN_TOPIC,
        md.PHASE_TOPIC,
        *arm,
    }
    rows: dict[int, dict[str, Any]] = {}
    for m in messages:
        if m.topic not in per_step:
            continue
        row = rows.setdefault(
            m.sequence,
            {"step": m.sequence, "log_time_ns": m.log_time_ns, "wall_time_s": m.log_time_ns / 1e9},
        )
        _apply(row, m, arm)
    df = pd.DataFrame([rows[k] for k in sorted(rows)])
    if df.empty:
        return pd.DataFrame({"step": pd.Series([], dtype="int64")})
    return coerce(df[sorted(df.columns, key=_sort_key)])


def coerce(df: pd.DataFrame) -> pd.DataFrame:
    """Give every column its dtype (after a CSV or Parquet round trip too)."""
    out = df.copy()
    for col in out.columns:
        if col in INT_COLUMNS:
            out[col] = out[col].astype("int64")
        elif col in STRING_COLUMNS:
            out[col] = out[col].astype("string")
        elif col == "contact_true":
            out[col] = _nullable_bool(out[col])
        elif col.startswith(BOOL_PREFIXES):
            out[col] = _nullable_bool(out[col]).fillna(False).astype(bool)
        else:
            out[col] = out[col].astype("float64")
    return out


def _nullable_bool(s: pd.Series) -> pd.Series:
    if s.dtype == object or pd.api.types.is_string_dtype(s):
        s = s.map(
            {"True": True, "False": False, True: True, False: False, "true": True, "false": False},
            na_action="ignore",
        )
    return s.astype("boolean")


def vector(df: pd.DataFrame, prefix: str) -> np.ndarray:
    """Stack ``prefix_0, prefix_1, ...`` into ``(T, n)`` float64 (e.g. ``"theta"``)."""
    cols = [c for c in df.columns if c.startswith(prefix + "_") and c[len(prefix) + 1 :].isdigit()]
    cols.sort(key=lambda c: int(c[len(prefix) + 1 :]))
    return df[cols].to_numpy(dtype=np.float64)
