"""A real simulated session that records (rendered camera + tracker, MCAP + .rrd) until it is
killed: ``sim_session_child.py DIR``. Prints ``step N`` after every control step."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.recording.config import RecorderConfig
from app.backend.recording.engine_meta import meta_from_engine
from app.backend.recording.recorder import Recorder
from app.backend.session.factory import SimOptions, sim_parts
from app.backend.session.presets import method_config


def main() -> int:
    directory = Path(sys.argv[1])
    parts = sim_parts("endowrist5", "free", 0, SimOptions(render=True))
    engine = SessionEngine(parts, method_config("paper", "endowrist5", 3), EngineConfig())
    rec = Recorder(RecorderConfig(directory=directory, flush_interval_s=0.2))
    rec.start()
    rec.open(meta_from_engine(engine))
    engine.add_sink(rec)
    rng = np.random.default_rng(1)
    targets = [parts.world.sample_target(rng) for _ in range(3)]
    engine.submit_wait(c.Enable(home=True, source="child"))
    k = 0
    while True:
        u, v = targets[k % len(targets)]
        engine.submit_wait(c.SetTarget(u=float(u), v=float(v), source="child"))
        engine.submit_wait(c.Start(source="child"))
        for _ in range(300):
            r = engine.step()
            print("step", r.step, flush=True)
            if r.state.value != "RUNNING":
                break
        k += 1


if __name__ == "__main__":
    sys.exit(main())
