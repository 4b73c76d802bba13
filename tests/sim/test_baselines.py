"""The reference schedules the figures are compared with, on cases small enough to check by hand."""

from __future__ import annotations

from m3lab.planning.context import PlanningContext
from m3lab.sim.baselines import central_list_completions, lower_bound
from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times
from m3lab.structure.cube import cube


def _cube2(robots: int) -> tuple[PlanningContext, dict[int, float]]:
    s = cube(2)
    ctx = PlanningContext.of(s, expected_times(s, BuildTimeDistribution("fixed", 1.0)))
    return ctx, {t: 1.0 for t in ctx.to_build}


def test_central_list_on_a_two_layer_cube_with_four_robots_finishes_together():
    ctx, times = _cube2(4)
    assert central_list_completions(ctx, times, 4) == [2.0, 2.0, 2.0, 2.0]


def test_central_list_with_three_robots_leaves_one_idle_for_the_last_step():
    # t 0-1: three bottom tiles; 1-2: the fourth bottom tile (longest chain first) and two tops;
    # 2-3: the last two tops, so one robot stops at 2 and the makespan is 3 against LB 8/3.
    ctx, times = _cube2(3)
    done = central_list_completions(ctx, times, 3)
    assert sorted(done) == [2.0, 3.0, 3.0]
    assert max(done) == 3.0  # the makespan
    assert lower_bound(ctx, times, 3) == 8 / 3
