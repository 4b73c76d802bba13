"""The reference schedules the figures are compared with, on cases small enough to check by hand."""

from __future__ import annotations

from m3lab.planning.context import PlanningContext
from m3lab.sim.baselines import central_list_completions, lower_bound, wait_after_floor, window_pass_rate
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, BuildTimeDistribution, expected_times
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


def test_the_wait_after_floor_is_zero_for_fixed_times_and_for_one_robot():
    assert float(wait_after_floor(BuildTimeDistribution("fixed", 3.0), 7, runs=50).max()) == 0.0
    assert float(wait_after_floor(PAPER_DISTRIBUTION, 1, runs=50).max()) == 0.0


def test_the_wait_after_floor_grows_with_the_robots_and_matches_a_plain_loop():
    import random
    import statistics

    floors = [float(wait_after_floor(PAPER_DISTRIBUTION, m, runs=4000).mean()) for m in (3, 5, 7)]
    assert floors[0] < floors[1] < floors[2]
    rng = random.Random(3)                      # the same end game, written out one draw at a time

    def draw() -> float:
        while (x := rng.gauss(4.0, 8.0)) < 0:
            pass
        return x

    waits = []
    for _ in range(4000):
        ends = []
        for _robot in range(7):
            t = 0.0
            while t <= 300.0:
                t += draw()
            ends.append(t)
        waits.append(statistics.fmean(max(ends) - e for e in ends))
    assert abs(statistics.fmean(waits) - floors[2]) < 0.25   # two Monte Carlo estimates, SE about 0.06 each


def test_window_pass_rate_counts_window_means_within_the_bar():
    import numpy as np

    assert window_pass_rate(np.array([1.0, 2.0]), 10, 2.0) == 1.0
    assert window_pass_rate(np.array([3.0, 4.0]), 10, 2.0) == 0.0
    rate = window_pass_rate(np.array([0.0, 2.0]), 1, 1.0)     # one-run windows: half are 0
    assert 0.45 < rate < 0.55
