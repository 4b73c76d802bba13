"""Reference schedules computed from the same draws: the lower bound and an ideal central scheduler."""

from __future__ import annotations

import heapq

import numpy as np

from m3lab.planning.context import PlanningContext
from m3lab.sim.buildtimes import BuildTimeDistribution


def critical_path(ctx: PlanningContext, times: dict[int, float]) -> float:
    """The longest chain of constraints in G_C, weighted by `times`."""
    g_c = ctx.structure.constraint_graph
    longest: dict[int, float] = {}
    order = _topological(ctx)
    for t in order:
        longest[t] = times[t] + max((longest[p] for p in g_c.predecessors(t) if p in longest), default=0.0)
    return max(longest.values(), default=0.0)


def lower_bound(ctx: PlanningContext, times: dict[int, float], robots: int) -> float:
    """LB = max(W / m, L): no schedule on m robots can finish sooner."""
    return max(sum(times.values()) / robots, critical_path(ctx, times))


def central_list_completions(ctx: PlanningContext, times: dict[int, float], robots: int) -> list[float]:
    """Each robot's last finish under a central list scheduler that sees all robots and knows
    only expected times; the makespan is the largest.

    Whenever a robot is free it takes the ready tile with the longest expected remaining chain
    (critical-path priority). It ignores tree access order, so it is an optimistic reference.
    """
    g_c = ctx.structure.constraint_graph
    build = ctx.to_build
    tail: dict[int, float] = {}
    for t in reversed(_topological(ctx)):
        tail[t] = ctx.expected[t] + max((tail[s] for s in g_c.successors(t) if s in build), default=0.0)
    waiting = {t: sum(1 for p in g_c.predecessors(t) if p in build) for t in build}
    ready = [(-tail[t], t) for t in build if waiting[t] == 0]
    heapq.heapify(ready)
    running: list[tuple[float, int, int]] = []
    free = list(range(robots - 1, -1, -1))
    completion = [0.0] * robots
    now = 0.0
    while ready or running:
        while free and ready:
            _, t = heapq.heappop(ready)
            heapq.heappush(running, (now + times[t], t, free.pop()))
        now, t, robot = heapq.heappop(running)
        completion[robot] = now
        free.append(robot)
        for s in g_c.successors(t):
            if s in build:
                waiting[s] -= 1
                if waiting[s] == 0:
                    heapq.heappush(ready, (-tail[s], s))
    return completion


def _topological(ctx: PlanningContext) -> list[int]:
    import networkx as nx

    g = ctx.structure.constraint_graph.subgraph(ctx.to_build)
    return list(nx.lexicographical_topological_sort(g))


def wait_after_floor(dist: BuildTimeDistribution, robots: int, runs: int = 20_000, seed: int = 0,
                     horizon_s: float = 300.0) -> np.ndarray:
    """The mean wait after of `runs` end games in which no robot is ever short of ready work until
    the work runs out for all of them at once: each robot places draws back to back, and none
    starts another after `horizon_s`. Each robot's last placement is then a length-biased draw
    that a scheduler knowing only expected times could not pick out in advance; a list schedule
    that is never short of ready work ends at about this level, chains and trees only add to it,
    and the ideal central list schedule approaches it on a large structure. One value per run.
    """
    rng = np.random.default_rng([seed, robots, 0x666C6F6F72])
    per_robot = int(horizon_s / max(dist.mean, 1e-9) * 3) + 16   # enough draws to pass the horizon
    draws = dist.sample(rng, runs * robots * per_robot).reshape(runs, robots, per_robot)
    ends = np.cumsum(draws, axis=2)
    past = ends > horizon_s
    if not past[:, :, -1].all():
        raise ValueError("wait_after_floor: too few draws to pass the horizon")
    last = np.take_along_axis(ends, past.argmax(axis=2)[:, :, None], axis=2)[:, :, 0]   # first end past it
    return (last.max(axis=1, keepdims=True) - last).mean(axis=1)


def window_pass_rate(values: np.ndarray, window: int, bar: float, trials: int = 20_000, seed: int = 0) -> float:
    """How often the mean of `window` runs drawn from `values` is within `bar`."""
    rng = np.random.default_rng([seed, window, 0x77696E])
    picks = rng.choice(values, size=(trials, window))
    return float((picks.mean(axis=1) <= bar).mean())
