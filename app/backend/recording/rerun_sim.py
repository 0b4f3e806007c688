"""``ddpmi replay --mode rerun-sim``: run the recorded goal again in the simulator with the
recorded robot, scene, seed, method and controller configuration, and compare outcomes.

The re-run goes through :func:`app.backend.session.headless.run_session`, which takes one goal: a
recording with several goals is compared up to the step of its second goal.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from app.backend.engine.telemetry import EngineState
from app.backend.recording.errors import RecordingError
from app.backend.recording.reader import Recording
from app.backend.recording.recompute import controller_config


def recorded_outcome(rec: Recording, until_step: int | None = None) -> dict[str, Any]:
    """Converged?, steps to convergence (or steps run) and final EDE of the recording."""
    df = rec.steps if until_step is None else rec.steps[rec.steps["step"] < until_step]
    if df.empty:
        raise RecordingError(f"{rec.mcap_path} holds no steps to compare")
    conv = df.index[df["state"] == EngineState.CONVERGED.value]
    first = int(df["step"].iloc[0])
    if len(conv):
        row = df.loc[conv[0]]
        steps, ede = int(row["step"]) - first, float(row["ede"])
    else:
        steps, ede = len(df), float(df["ede"].iloc[-1])
    return {
        "converged": bool(len(conv)),
        "steps": steps,
        "final_ede_px": ede if math.isfinite(ede) else None,
    }


def run_config(rec: Recording, max_steps: int) -> Any:
    """The ``RunConfig`` that re-runs the recording's first goal."""
    from app.backend.session.headless import RunConfig

    goals = [e for e in rec.events if e.kind == "goal" and "gamma_d" in e.data]
    if not goals:
        raise RecordingError(f"{rec.mcap_path} records no goal event: nothing to re-run")
    kind, gd = goals[0].data["goal"], [float(x) for x in goals[0].data["gamma_d"]]
    goal: dict[str, Any]
    if kind == "target":
        goal = {"target": f"{gd[0]!r},{gd[1]!r}"}  # repr: the exact floats
    elif kind == "radius":
        goal = {"radius": gd[0]}
    elif kind == "curvature":
        goal = {"radius": 1.0 / gd[0]}
    else:
        raise RecordingError(f"rerun-sim cannot replay a goal of kind {kind!r}")
    m = rec.meta
    if m.config.get("arm_kind", "sim") != "sim":
        print(
            "rerun-sim: the session ran on a CRTK arm; re-running it in the simulator",
            file=sys.stderr,
        )
    render = m.config.get("feature_source", "TrackedSource") != "TruthSource"
    return RunConfig(
        robot=m.robot,
        scene=m.scene,
        seed=m.seed,
        method=m.method,
        max_steps=max_steps,
        render=render,
        **goal,
        **_video(m.config),
    )


def _video(config: dict[str, Any]) -> dict[str, Any]:
    """The recorded camera, tracker, look and picked points as ``RunConfig`` fields."""
    out: dict[str, Any] = {}
    camera = str(config.get("camera", ""))
    if camera.split(":", 1)[0] in ("sim", "opencv", "ros") and " " not in camera:
        out["camera"] = camera
    if config.get("tracker") in ("markers", "lk"):
        out["tracker"] = config["tracker"]
    if config.get("appearance") in ("markers", "metal"):
        out["appearance"] = config["appearance"]
    points = config.get("picked_points") or []
    if out.get("tracker") == "lk" and points:
        out["points"] = ";".join(f"{float(u)!r},{float(v)!r}" for u, v in points)
    return out


def rerun_sim(rec: Recording) -> tuple[dict[str, Any], dict[str, Any]]:
    """Re-run; returns (recorded outcome, re-run outcome)."""
    from app.backend.session.headless import run_session

    goals = [e for e in rec.events if e.kind == "goal" and "gamma_d" in e.data]
    until = goals[1].step if len(goals) > 1 else None
    if until is not None:
        print(
            f"rerun-sim: {len(goals)} goals recorded; comparing up to step {until}, "
            "where the second goal was set",
            file=sys.stderr,
        )
    want = recorded_outcome(rec, until)
    n = len(rec.steps) if until is None else int((rec.steps["step"] < until).sum())
    result, records = run_session(
        run_config(rec, n), controller_config=controller_config(rec), keep_records=True
    )
    got = {k: result[k] for k in ("converged", "steps", "final_ede_px")}
    # Wall-clock watchdogs (stale arm feedback on a loaded machine) make a run depend on
    # timing; count their holds on both sides so that a difference can be explained.
    want["stale_feedback_steps"] = int((rec.steps["controller_status"] == "stale_feedback").sum())
    got["stale_feedback_steps"] = sum(r.controller_status == "stale_feedback" for r in records)
    return want, got


def _same(want: dict[str, Any], got: dict[str, Any]) -> bool:
    a, b = want["final_ede_px"], got["final_ede_px"]
    ede_ok = a == b or (a is not None and b is not None and abs(a - b) <= 1e-9 * max(1.0, abs(a)))
    return want["converged"] == got["converged"] and want["steps"] == got["steps"] and ede_ok


def main_rerun_sim(rec: Recording) -> int:
    """Print both outcomes; exit code 0 when they agree, 1 when they differ."""
    from app.backend.session.headless import RunError

    try:
        want, got = rerun_sim(rec)
    except RunError as exc:
        raise RecordingError(f"rerun-sim: {exc}") from exc
    same = _same(want, got)
    print(
        f"recorded: {want}\nre-run:   {got}\n"
        f"rerun-sim: {'same outcome' if same else 'the outcome differs'}"
    )
    if not same and (want["stale_feedback_steps"] or got["stale_feedback_steps"]):
        print(
            "rerun-sim: the engine held on stale arm feedback (a wall-clock watchdog) in "
            "one of the runs; on a loaded machine such runs are not repeatable"
        )
    return 0 if same else 1
