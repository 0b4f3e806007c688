"""``--target random`` keeps only targets the oracle reaches (app/backend/session/reachable_goal.py)."""

from __future__ import annotations

import pytest

from app.backend.session.headless import random_target
from app.backend.session.reachable_goal import TargetCheck, UnreachableSample, reachable_target
from sim import SimWorld


def test_the_first_candidate_the_oracle_reaches_is_kept_and_the_rest_not_drawn():
    drawn = iter([(10.0, 20.0), (30.0, 40.0), (50.0, 60.0)])
    asked: list[tuple[float, float]] = []

    def reaches(uv: tuple[float, float]) -> bool:
        asked.append(uv)
        return uv == (30.0, 40.0)

    assert reachable_target(lambda: next(drawn), reaches) == (30.0, 40.0)
    assert asked == [(10.0, 20.0), (30.0, 40.0)]
    assert next(drawn) == (50.0, 60.0)  # the third was never drawn


def test_no_reached_candidate_is_an_error_naming_every_target_tried():
    drawn = iter([(1.0, 2.0), (3.0, 4.0)])
    with pytest.raises(UnreachableSample, match=r"none of 2 .*\(1\.0, 2\.0\), \(3\.0, 4\.0\)"):
        reachable_target(lambda: next(drawn), lambda uv: False, TargetCheck(candidates=2))


def test_a_seed_whose_first_candidate_the_oracle_reaches_keeps_its_unchecked_target():
    with SimWorld("free", "endowrist5", seed=1, render=False) as world:
        first = random_target("endowrist5", "free", 1, world, check=False)
    with SimWorld("free", "endowrist5", seed=1, render=False) as world:
        checked = random_target("endowrist5", "free", 1, world)
    assert checked == pytest.approx(first)


def test_a_draw_in_which_the_sampler_found_nothing_moves_on_to_the_next_draw():
    # endowrist5/rigid_flat seed 14: the oracle missed the first candidate and the second
    # draw's 100 tries found no contact target; the seed then failed for every method.
    drawn = iter([(1.0, 2.0), None, (5.0, 6.0)])
    assert reachable_target(lambda: next(drawn), lambda uv: uv == (5.0, 6.0)) == (5.0, 6.0)
    drawn = iter([None, None])
    with pytest.raises(UnreachableSample, match=r"\(none sampled\), \(none sampled\)"):
        reachable_target(lambda: next(drawn), lambda uv: True, TargetCheck(candidates=2))
