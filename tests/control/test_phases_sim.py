"""The phase monitor on recorded simulator sessions: a rigid plate is seen, free space is not.

The inputs are two lockstep sessions that ``ddpmi bench phases record`` logged on a89be82
(``--seeds 100 --robots cm3 --scenes rigid_flat`` and ``--seeds 101 --robots endowrist5
--scenes free``, ``tests/control/data/``). They are replayed through a fresh detector, so a
change of the controller cannot move them: how often the closed loop's labels are right
over many runs is the battery's figure (docs/report), and
``tests/bench/test_phases_bench.py`` checks that the engine's online labels equal the
replayed ones.
"""

from __future__ import annotations

import pathlib

from app.bench.phases import load_runs, replay, row_of
from app.control.phases import CONTACT, LEARNING

DATA = pathlib.Path(__file__).parent / "data"


def _recorded(robot: str, scene: str) -> dict:
    (run,) = [
        r for r in load_runs(DATA) if (r["meta"]["robot"], r["meta"]["scene"]) == (robot, scene)
    ]
    return run


def _overlap(a: list, b: list) -> bool:
    return any(s <= te and e >= ts for s, e in a for ts, te in b)


def test_pressing_on_a_rigid_plate_is_labelled_contact():
    run = _recorded("cm3", "rigid_flat")
    row = row_of(run, replay(run))
    assert row["contacts_true"], "the recorded target needs contact on the way"
    assert _overlap(row["contacts_detected"], row["contacts_true"])


def test_free_space_has_no_contact_label_after_learning():
    run = _recorded("endowrist5", "free")
    labels = replay(run)
    assert not row_of(run, labels)["contacts_true"]
    assert labels[0] == LEARNING and CONTACT not in labels
