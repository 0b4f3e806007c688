"""Phase detector and contact-detection scoring on synthetic signal sequences."""

from __future__ import annotations

import numpy as np

from app.control.phase_scoring import intervals_from_flags, merge_close, pool, score_detection
from app.control.phases import CONTACT, CONVERGED, CONVERGING, LEARNING, PhaseDetector


def _feed(det: PhaseDetector, ratio: float, steps: int, *, ymm: float = 100.0, noise: float = 0.0,
          rng=None, converged: bool = False) -> list[str]:  # fmt: skip
    out = []
    for _ in range(steps):
        pred = np.array([3.0, -2.0])
        dg = ratio * pred + (noise * rng.standard_normal(2) if noise else 0.0)
        out.append(det.update(dgamma=dg, prediction=pred, ymm=ymm, converged=converged).phase)
    return out


def test_learning_ends_after_consistent_predictions():
    det = PhaseDetector()
    assert _feed(det, 0.2, 10) == [LEARNING] * 10  # predictions wrong: still learning
    phases = _feed(det, 1.0, 4)
    assert phases[-1] == CONVERGING and det.armed


def test_blocked_motion_is_contact_and_release_returns():
    det = PhaseDetector()
    _feed(det, 1.0, 6)
    blocked = _feed(det, 0.1, 5)
    onset = blocked.index(CONTACT)
    assert onset <= 2  # detected within three steps of the onset
    released = _feed(det, 1.8, 6)
    assert CONVERGING in released


def test_ymm_drop_alone_signals_contact():
    det = PhaseDetector()
    _feed(det, 1.0, 10, ymm=100.0)
    assert _feed(det, 1.0, 1, ymm=10.0) == [CONTACT]


def test_free_motion_with_noise_raises_no_alarm():
    rng = np.random.default_rng(0)
    det = PhaseDetector()
    phases = _feed(det, 1.0, 1000, noise=0.3, rng=rng)
    assert CONTACT not in phases[10:]


def test_uninformative_steps_hold_the_label():
    det = PhaseDetector()
    _feed(det, 1.0, 6)
    tiny = det.update(
        dgamma=np.zeros(2), prediction=np.array([0.01, 0.0]), ymm=100.0, converged=False
    )
    assert tiny.phase == CONVERGING and np.isnan(tiny.r_parallel)


def test_converged_flag_wins_and_leaving_it_resumes():
    det = PhaseDetector()
    _feed(det, 1.0, 6)
    assert _feed(det, 1.0, 1, converged=True) == [CONVERGED]
    assert _feed(det, 1.0, 3) == [CONVERGED, CONVERGED, CONVERGING]


def test_noise_around_eps_does_not_flip_the_converged_label():
    det = PhaseDetector()
    _feed(det, 1.0, 6)
    labels = []
    for k in range(30):  # EDE dithering around ε: reported converged every other step
        labels += _feed(det, 1.0, 1, converged=k % 2 == 0)
    assert labels == [CONVERGED] * 30


def test_nan_signals_are_not_informative():
    det = PhaseDetector()
    u = det.update(
        dgamma=np.array([np.nan, 1.0]), prediction=np.array([3.0, 1.0]), ymm=1.0, converged=False
    )
    assert u.phase == LEARNING and np.isnan(u.innovation)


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
