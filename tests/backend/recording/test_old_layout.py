"""Recordings of format 1 (the controller's inputs on ``/PSM1/*``, file names only in the
manifest) still load, export and rebuild their steps."""

from __future__ import annotations

import json

import numpy as np

from app.backend.cli.export import main as export_main
from app.backend.cli.export import read_table
from app.backend.recording import msgdefs as md
from app.backend.recording.encode import image_message, step_messages
from app.backend.recording.manifest import MCAP_FILE, build_manifest, write_manifest
from app.backend.recording.mcap_writer import McapSessionWriter
from app.backend.recording.reader import load_recording
from app.backend.recording.replay_records import step_records
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps

#: Format 1 wrote the inputs under the arm's names and had no arm joints of its own.
_OLD_NAMES = dict(zip(md.INPUT_TOPICS, md.arm_topics("PSM1"), strict=True))


def _write_format_1(directory, steps) -> None:
    meta = synthetic_meta()
    writer = McapSessionWriter(directory / MCAP_FILE, meta)
    arm = md.arm_topics("PSM1")
    for s in steps:
        for out in step_messages(s, meta.joint_names, meta.marker_names, arm):
            if out.topic in arm:
                continue  # format 1 had no arm joints of its own
            writer.write(out._replace(topic=_OLD_NAMES.get(out.topic, out.topic)))
        writer.write(image_message(s, b"\xff\xd8 not a real jpeg"))
    writer.finish()
    manifest = build_manifest(meta, rrd=False)
    manifest.update(format_version=1, files={"mcap": MCAP_FILE, "rrd": None}, outcome={})
    for key in ("complete", "cut", "writer"):
        del manifest[key]
    manifest["end_time_s"] = manifest["start_time_s"]
    write_manifest(directory, manifest)


def test_a_format_1_recording_loads_and_exports(tmp_path) -> None:
    steps = list(synthetic_steps(30, seed=5))
    _write_format_1(tmp_path, steps)
    rec = load_recording(tmp_path)
    assert rec.complete and rec.problems == []
    assert "cut" not in json.loads((tmp_path / "manifest.json").read_text())  # left as it was
    assert np.array_equal(rec.array("theta"), np.stack([s.theta for s in steps]))
    assert np.array_equal(rec.array("theta_cmd"), np.stack([s.theta_cmd for s in steps]))
    rebuilt = list(step_records(rec, frames=False))
    assert [r.step for r in rebuilt] == [s.step for s in steps]
    assert all(
        np.array_equal(r.theta_ref, s.theta_ref) for r, s in zip(rebuilt, steps, strict=True)
    )
    out = tmp_path / "steps.csv"
    assert export_main([str(tmp_path), "--format", "csv", "--out", str(out)]) == 0
    assert np.array_equal(read_table(out)["theta_0"], [s.theta[0] for s in steps])
