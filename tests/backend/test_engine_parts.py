"""The engine's collaborators on their own: the state machine, the command table, the snapshot."""

from __future__ import annotations

import dataclasses

import pytest

from app.backend.engine import commands as c
from app.backend.engine.state import TRANSITIONS, IllegalTransition, StateMachine
from app.backend.engine.telemetry import EngineState
from app.interfaces.arm import ArmState, OperatingState

S = EngineState


def _machine_in(state: EngineState) -> StateMachine:
    m = StateMachine()
    path = {
        S.DISABLED: [],
        S.ENABLED: [S.ENABLED],
        S.HOMED: [S.ENABLED, S.HOMED],
        S.RUNNING: [S.ENABLED, S.HOMED, S.RUNNING],
        S.PAUSED: [S.ENABLED, S.HOMED, S.RUNNING, S.PAUSED],
        S.CONVERGED: [S.ENABLED, S.HOMED, S.RUNNING, S.CONVERGED],
    }
    if state is S.FAULT:
        m.fault("test")
        return m
    for s in path[state]:
        m.to(s)
    return m


@pytest.mark.parametrize("start", list(S))
@pytest.mark.parametrize("new", [s for s in S if s is not S.FAULT])
def test_only_the_table_s_transitions_happen(start: EngineState, new: EngineState) -> None:
    m = _machine_in(start)
    assert m.state is start
    if start in TRANSITIONS[new]:
        m.to(new)
        assert m.state is new
    else:
        with pytest.raises(IllegalTransition):
            m.to(new)
        assert m.state is start  # a refused transition changes nothing


def test_a_fault_keeps_its_first_reason_until_enable() -> None:
    m = _machine_in(S.RUNNING)
    assert m.fault("tracking lost") and not m.fault("solver failed")
    assert (m.state, m.fault_reason) == (S.FAULT, "tracking lost")
    with pytest.raises(IllegalTransition):
        m.to(S.FAULT)
    m.estop()  # an E-stop names itself whatever came before
    assert m.fault_reason == "E-STOP"
    m.to(S.ENABLED)
    assert (m.state, m.fault_reason) == (S.ENABLED, "")


@pytest.mark.parametrize(
    ("arm", "homed", "expected"),
    [
        (ArmState.FAULT, False, S.FAULT),
        (ArmState.ENABLED, True, S.HOMED),
        (ArmState.ENABLED, False, S.ENABLED),
        (ArmState.DISABLED, False, S.DISABLED),
        (ArmState.PAUSED, True, S.DISABLED),
    ],
)
def test_a_new_session_takes_the_arm_s_state(arm, homed, expected) -> None:
    m = _machine_in(S.RUNNING)
    m.follow_arm(OperatingState(arm, homed, False))
    assert m.state is expected and m.fault_reason == ""


def _commands() -> set[type[c.Command]]:
    out, todo = set(), [c.Command]
    while todo:
        for sub in todo.pop().__subclasses__():
            out.add(sub)
            todo.append(sub)
    return out


def test_every_command_has_a_handler(engine_factory) -> None:
    engine = engine_factory()
    assert set(engine.handlers.table) == _commands()


def test_the_snapshot_is_frozen_and_reads_the_engine(engine_factory) -> None:
    engine = engine_factory()
    snap = engine.snapshot()
    assert snap.state is engine.state and snap.robot == "endowrist5"
    assert snap.joint_names == tuple(engine.parts.arm.joint_names)
    with pytest.raises(dataclasses.FrozenInstanceError):
        snap.state = S.RUNNING  # type: ignore[misc]
    assert engine.snapshot(events=0).events == ()
