"""Phase detector on synthetic bodies (blocked tip, slack after reversals, noise) and scoring."""

from __future__ import annotations

import numpy as np

from app.control.body_motion import BodyMotion
from app.control.phase_scoring import intervals_from_flags, merge_close, pool, score_detection
from app.control.phases import CONTACT, CONVERGED, CONVERGING, LEARNING, PhaseDetector


class Body:
    """A linear body of ``M`` tracked points driven by 3 inputs, with pixel noise, a
    backlash (slack) of ``slack`` input units per input and an optional blocked tip."""

    def __init__(self, seed: int, *, slack: float = 0.0, noise: float = 0.3, M: int = 5):
        self.rng = np.random.default_rng(seed)
        along = np.linspace(0.2, 1.0, M)  # distal points move most, as on a bending robot
        shape = self.rng.normal(0.0, 1.0, (2, 3)) + 0.3 * self.rng.normal(0.0, 1.0, (M, 2, 3))
        self.A = shape * along[:, None, None] * 40.0  # px per input unit
        self.theta = np.zeros(3)
        self.eff = np.zeros(3)  # what the body sees after the backlash
        self.slack, self.noise, self.M = slack, noise, M
        self.blocked_from = M  # points with index >= this are held where they are
        self.held: np.ndarray | None = None

    def true_points(self) -> np.ndarray:
        return np.einsum("mdn,n->md", self.A, self.eff) + 100.0

    def block_tip(self, points: int = 2) -> None:
        self.blocked_from = self.M - points
        self.held = self.true_points()[self.blocked_from :].copy()

    def release(self) -> None:
        self.blocked_from, self.held = self.M, None

    def step(self, dtheta: np.ndarray) -> np.ndarray:
        self.theta = self.theta + dtheta
        self.eff = np.clip(self.eff, self.theta - self.slack, self.theta + self.slack)
        x = self.true_points()
        if self.held is not None:
            x[self.blocked_from :] = self.held
        return x + self.rng.normal(0.0, self.noise, x.shape)


def _drive(
    det: PhaseDetector,
    body: Body,
    steps: int,
    *,
    period: int = 60,
    size=0.05,
    probing: bool = False,
    reverse: bool = False,
) -> list[str]:
    """Move the inputs along a direction that turns every ``period`` steps (reversing some
    inputs; ``reverse``: all of them, back and forth) and feed the detector; the labels."""
    out = []
    for _ in range(steps):
        k = getattr(body, "_k", 0)
        body._k = k + 1
        if k % period == 0:
            fresh = body.rng.choice([-1.0, 1.0], 3) * body.rng.uniform(0.5, 1.0, 3)
            body._dir = -body._dir if reverse and k else fresh
        x = body.step(size * body._dir)
        upd = det.update(
            dgamma=np.zeros(2),
            prediction=np.zeros(2),
            theta=body.theta.copy(),
            points=x,
            probing=probing,
            step_scale=np.full(3, size),  # the controller's step box, as the engine passes it
            backlash=np.full(3, 2.0 * body.slack) if body.slack else None,  # the drive's play
        )
        out.append(upd.phase)
    return out


def test_free_motion_with_noise_and_reversals_raises_no_alarm():
    det = PhaseDetector()
    labels = _drive(det, Body(0), 1500)
    assert det.armed and CONTACT not in labels


def test_slack_after_every_reversal_is_not_contact():
    """Backlash of 6 to 12 steps' travel on every input, the inputs moving back and forth:
    after each reversal nothing moves for a while, which looks blocked but is slack."""
    det = PhaseDetector()
    labels = _drive(det, Body(1, slack=0.15), 1500, reverse=True)
    assert det.armed and CONTACT not in labels


def test_blocked_tip_is_contact_within_five_steps_and_release_ends_it():
    det = PhaseDetector()
    body = Body(2)
    assert CONTACT not in _drive(det, body, 100)
    body.block_tip()
    blocked = _drive(det, body, 40)
    assert CONTACT in blocked[:6]
    body.release()
    released = _drive(det, body, 60)
    assert released[-1] == CONVERGING


def test_probing_shows_learning_and_learning_comes_first():
    det = PhaseDetector()
    body = Body(3)
    assert set(_drive(det, body, 30, probing=True)) == {LEARNING}
    assert _drive(det, body, 30)[-1] == CONVERGING


def test_lost_points_hold_the_label_and_restart_the_window():
    det = PhaseDetector()
    body = Body(4)
    _drive(det, body, 100)
    x = body.step(np.zeros(3))
    x[0] = np.nan
    u = det.update(dgamma=np.zeros(2), prediction=np.zeros(2), theta=body.theta, points=x)
    assert u.phase == CONVERGING and np.isnan(u.r_parallel)


def test_converged_flag_wins_and_noise_around_eps_does_not_flip_it():
    det = PhaseDetector()
    body = Body(5)
    _drive(det, body, 100)

    def once(converged: bool) -> str:
        x = body.step(np.zeros(3))
        return det.update(
            dgamma=np.zeros(2),
            prediction=np.zeros(2),
            theta=body.theta,
            points=x,
            converged=converged,
        ).phase

    assert once(True) == CONVERGED
    assert [once(k % 2 == 1) for k in range(30)] == [CONVERGED] * 30
    assert [once(False) for _ in range(3)] == [CONVERGED, CONVERGED, CONVERGING]


def test_without_points_the_controller_prediction_is_used():
    det = PhaseDetector()
    pred = np.array([3.0, -2.0])
    for _ in range(20):
        det.update(dgamma=pred, prediction=pred)
    assert det.armed
    labels = [det.update(dgamma=0.1 * pred, prediction=pred).phase for _ in range(6)]
    assert CONTACT in labels


def test_body_motion_learns_the_points_jacobian():
    body = Body(6, noise=0.0)
    model = BodyMotion()
    for k in range(400):
        d = 0.05 * np.sin(0.1 * k * (1.0 + 0.37 * np.arange(3)) + np.arange(3))  # 3 frequencies
        x = body.step(d)
        win = model.observe(body.theta, x)
        if win is not None:
            model.learn(win)
    err = np.abs(model.jacobian - body.A.reshape(-1, 3)).max()
    assert err < 0.01 * np.abs(body.A).max()


def test_intervals_and_merging():
    flags = [0, 1, 1, 0, 0, 1, 0, 1, 1, 1]
    assert intervals_from_flags(map(bool, flags)) == [(1, 2), (5, 5), (7, 9)]
    assert merge_close([(1, 2), (5, 5), (7, 9)], gap=1) == [(1, 2), (5, 9)]
    assert intervals_from_flags([]) == []


def test_detection_score():
    truth = [(10, 30), (60, 80)]
    detected = [(12, 28), (100, 105)]
    s = score_detection(truth, detected, 200, tolerance=3)
    assert (s.true_contacts, s.detected, s.false_alarms, s.delays) == (2, 1, 1, (2,))
    assert s.recall == 0.5 and s.precision == 0.5
    assert s.contact_free_steps == 200 - 21 - 21
    both = pool([s, score_detection([], [], 100)])
    assert both.true_contacts == 2 and both.contact_free_steps == 158 + 100
    assert score_detection([], [], 50).recall == 1.0


def test_a_homing_jump_before_control_does_not_keep_the_monitor_from_arming():
    """The engine's first sample can be the pose before homing: one window moves the inputs
    by tens of step boxes. It is no control step; the monitor still learns and arms."""
    det = PhaseDetector()
    body = Body(6)
    x = body.step(np.zeros(3))
    det.update(dgamma=np.zeros(2), prediction=np.zeros(2), theta=body.theta.copy(), points=x)
    body.step(np.array([0.9, -0.6, 1.2]))  # homing: 12-24 boxes of 0.05
    labels = _drive(det, body, 60)
    assert det.armed and labels[-1] == CONVERGING


def test_a_reversal_without_declared_play_does_not_mask_the_contact_after_it():
    """Slack is an actuator fact: an input the drive declares no play for (the EndoWrist's)
    reverses, and a contact right after it is seen as promptly as any other."""
    det = PhaseDetector()
    body = Body(7)
    _drive(det, body, 100, period=30)
    body._dir = -body._dir  # every input reverses ...
    body.block_tip()  # ... into an obstacle
    blocked = _drive(det, body, 20, period=1000)
    assert CONTACT in blocked[:8]
