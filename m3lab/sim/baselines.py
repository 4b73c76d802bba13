"""Reference schedules computed from the same draws: the lower bound and an ideal central scheduler."""

from __future__ import annotations

import heapq

from m3lab.planning.context import PlanningContext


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
