"""One robot builds a whole structure alone (`m3lab behave build`): the coordinator's agent, with
no network, asks for each tile in its order and the fetch-and-place behaviour places it."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from m3lab.behaviours.cycle import Layout
from m3lab.behaviours.placer import BehaviourFailed, BehaviourPlacer, structure_targets
from m3lab.errors import ConfigError
from m3lab.structure.model import Structure


@dataclass
class SoloBuild:
    structure: str
    order: list[int]
    placed: list[tuple[int, float]] = field(default_factory=list)   # (tile, seconds)
    elapsed_s: float = 0.0
    failed: str = ""       # why a cycle did not place its tile ("" when every tile was placed)

    def to_json(self) -> dict:
        return {"structure": self.structure, "tiles": len(self.order), "order": self.order,
                "placed": [{"tile": t, "elapsed_s": s} for t, s in self.placed], "elapsed_s": self.elapsed_s}


def solo_agent(structure: Structure):  # type: ignore[no-untyped-def]
    """The agent of a team of one, and its order (the build times only order the plan)."""
    from m3lab.coordinator.agent import AssemblyAgent
    from m3lab.coordinator.methods import method_settings
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times

    ctx = PlanningContext.of(structure, expected_times(structure, BuildTimeDistribution.parse("fixed:40")))
    plan = make_plan(ctx, 1).plan
    return AssemblyAgent(0, ctx, plan, (), method_settings("m3lab")), plan.order[0]


def build_alone(create, urg, arm, structure: Structure, layout: Layout,  # type: ignore[no-untyped-def]
                start: tuple[float, float, float], laser_mount: tuple[float, float, float], base_top_z_m: float,
                timeout_s: float, on_cycle: Callable | None = None,
                on_order: Callable[[list[int]], None] | None = None) -> SoloBuild:
    """Build `structure` with the opened devices (the Create in safe mode); returns what was placed.
    A cycle that fails ends the build (`failed`); running out of time is a ConfigError."""
    from m3lab.coordinator.runtime import NoNetwork, WallClockRunner

    agent, order = solo_agent(structure)
    if on_order is not None:
        on_order(order)
    result = SoloBuild(structure.name, order)
    placer = BehaviourPlacer(create, urg, arm, layout, start, laser_mount, structure_targets(structure, base_top_z_m),
                             on_cycle=on_cycle)
    runner = WallClockRunner(agent, placer)
    runner.transport = NoNetwork()
    t0 = time.monotonic()
    runner.start(go=True)
    try:
        while not runner.join(0.5):
            if isinstance(placer.error, BehaviourFailed):
                result.failed = str(placer.error)
                return result
            if placer.error is not None:
                raise placer.error
            if time.monotonic() - t0 > timeout_s:
                raise ConfigError(f"--timeout-s {timeout_s:g}: the build did not finish in time")
        if runner.error is not None:
            raise runner.error
    finally:
        runner.halt()
        result.placed = [(t, o.elapsed_s) for t, o in placer.placed]
        result.elapsed_s = time.monotonic() - t0
    return result
