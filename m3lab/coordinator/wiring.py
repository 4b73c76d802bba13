"""How one robot's agent is made and linked to the network: the same for every robot of a
`m3lab team` (all in one process) and for the one robot of `m3lab robot` (its own machine)."""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence

from m3lab.coordinator.agent import AgentSettings, AssemblyAgent
from m3lab.coordinator.auth import Signer, Verifier, envelope_limit
from m3lab.coordinator.intake import Intake, IntakeStats, KeySpace, MessageCheck
from m3lab.coordinator.messages import Message
from m3lab.coordinator.runtime import WallClockRunner, ZenohTransport
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan


def assembly_agent(robot: int, ctx: PlanningContext, plan: Plan, n1: Sequence[tuple[int, ...]],
                   settings: AgentSettings, cache_xy: tuple[float, float] | None = None) -> AssemblyAgent:
    """Assembly robot `robot`'s agent; with error correction, it reports to the scanning robot
    (index `plan.robots`) and bids from its cache at `cache_xy` (structure frame)."""
    agent = AssemblyAgent(robot, ctx, plan, n1[robot], settings)
    agent.n1_of = {q: n1[q] for q in range(plan.robots)}
    if settings.error_correction:
        agent.inspector, agent.cache_xy = plan.robots, cache_xy
    return agent


def signed_link(session, runner: WallClockRunner, robot: int, key: bytes, keys: KeySpace, tiles: Collection[int],
                nodes: int, accepts, stats: IntakeStats,  # type: ignore[no-untyped-def]
                on_accepted: Callable[[Message], None] | None = None) -> ZenohTransport:
    """Robot `robot`'s Zenoh link on the run's keys: its messages signed as `robot` under `key`,
    every arriving one checked by its intake (signature, replay, shape, tiles, robots, types)."""
    check = MessageCheck(frozenset(tiles), nodes, accepts)
    intake = Intake(robot, keys, Verifier(key, keys.run_id, envelope_limit(len(tiles))), check, stats)
    return ZenohTransport(robot, session, runner.deliver, keys, Signer(key, keys.run_id, robot), intake,
                          on_accepted=on_accepted)
