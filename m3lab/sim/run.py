"""One simulated experiment, from a structure to Appendix A's quantities."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field, replace

import m3lab
from m3lab.coordinator.agent import AgentSettings
from m3lab.coordinator.messages import ERROR_CORRECTION, MsgType
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.planning.planner import PlannerSettings, make_plan
from m3lab.sim.baselines import central_list_completions, lower_bound
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, BuildTimeDistribution, actual_times, expected_times
from m3lab.sim.engine import PlacementFaults, RunTrace, simulate
from m3lab.sim.network import NetworkSettings
from m3lab.structure.model import Structure


@dataclass
class SimConfig:
    robots: int = 7
    seed: int = 0
    distribution: BuildTimeDistribution = PAPER_DISTRIBUTION
    network: NetworkSettings = field(default_factory=NetworkSettings)
    agent: AgentSettings = field(default_factory=AgentSettings)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    slowdown: dict[int, float] = field(default_factory=dict)  # robot -> factor on its placement times
    faults: PlacementFaults = field(default_factory=PlacementFaults)  # missed placements (error correction)
    check_invariants: bool = False  # every agent's check_invariants() after each event (the chaos runs)
    fail: dict[int, float] = field(default_factory=dict)  # robot -> when it goes silent (m3lab.coordinator.failure)


def prepare(structure: Structure, cfg: SimConfig) -> tuple[PlanningContext, Plan]:
    ctx = PlanningContext.of(structure, expected_times(structure, cfg.distribution))
    return ctx, make_plan(ctx, cfg.robots, cfg.planner).plan


def run(structure: Structure, cfg: SimConfig, prepared: tuple[PlanningContext, Plan] | None = None,
        record_log: bool = False, sink=None) -> tuple[dict, RunTrace]:
    ctx, plan = prepared or prepare(structure, cfg)
    actual = actual_times(structure, cfg.distribution, cfg.seed)
    trace = simulate(ctx, plan, actual, cfg.seed, cfg.agent, cfg.network, record_log=record_log, sink=sink,
                     slowdown=cfg.slowdown, faults=cfg.faults, check_invariants=cfg.check_invariants,
                     fail=cfg.fail)
    return summarize(structure, ctx, cfg, actual, trace), trace


def summarize(structure: Structure, ctx: PlanningContext, cfg: SimConfig, actual: dict[int, float], trace: RunTrace) -> dict:
    m = cfg.robots
    built = [0] * m
    busy = [0.0] * m
    completion = [0.0] * m
    builder: dict[int, int] = {}
    for p in trace.placements:
        built[p.robot] += 1
        busy[p.robot] += p.end - p.start
        completion[p.robot] = max(completion[p.robot], p.end)
        builder[p.tile] = p.robot
    makespan = max(completion)
    # the part of each robot's wait after during which others still started tiles: work that
    # existed but was not ready, or not given to it; the rest is others finishing what they began
    last_start = sorted(((p.start, p.robot) for p in trace.placements), reverse=True)
    stranded = [max(0.0, next((t for t, r in last_start if r != robot), 0.0) - completion[robot]) for robot in range(m)]
    traded = sorted({t for agent in trace.agents for t in agent.traded_to}
                    | {t for t, r in builder.items() if r != trace.initial_owner[t]})
    stats = [a.link.stats for a in trace.agents] + ([trace.inspector.link.stats] if trace.inspector else [])
    correction_types = {int(t) for t in ERROR_CORRECTION}
    sent = sum(sum(v for k, v in s.sent.items() if k != int(MsgType.ACK) and k not in correction_types) for s in stats)
    correction_sent = sum(sum(v for k, v in s.sent.items() if k in correction_types) for s in stats)
    misses = {t: trace.failed.count(t) for t in set(trace.failed)}
    for _, t in trace.taken:  # a tile taken away stands again only if placed once more
        misses[t] = misses.get(t, 0) + 1
    present = set(ctx.structure.prebuilt) | {t for t, c in trace.placed_count.items() if c > misses.get(t, 0)}
    lb = lower_bound(ctx, actual, m)
    central = central_list_completions(ctx, actual, m)
    return {
        "structure": structure.name,
        "structure_size": len(ctx.to_build),
        "robots": m,
        "seed": cfg.seed,
        "trading": cfg.agent.trading,
        "split": cfg.agent.split,
        "built_batch": cfg.agent.built_batch,
        "loss": cfg.network.loss,
        "build_time": str(cfg.distribution),
        "nodes_per_robot_mean": statistics.fmean(built),
        "nodes_per_robot_std": statistics.stdev(built) if m > 1 else 0.0,
        "nodes_traded": len(traded),
        "wait_during_mean": statistics.fmean(c - b for c, b in zip(completion, busy)),
        "wait_after_mean": statistics.fmean(makespan - c for c in completion),
        "wait_after_stranded_mean": statistics.fmean(stranded),
        "completion_mean": statistics.fmean(completion),
        "makespan": makespan,
        "lower_bound": lb,
        "makespan_over_lb": makespan / lb if lb else 0.0,
        "central_list_makespan": max(central),
        "central_list_wait_after_mean": statistics.fmean(max(central) - c for c in central),
        "messages_sent": sent,
        "messages_by_type": {str(k): sum(s.sent.get(k, 0) for s in stats) for k in sorted({k for s in stats for k in s.sent})},
        "acks_sent": sum(s.acks for s in stats),
        "retransmissions": sum(s.retransmissions for s in stats),
        "broadcasts": sum(s.broadcasts for s in stats),
        "messages_unacked": sum(len(a.link.unacked) for a in trace.agents),
        "placements_failed": len(trace.failed),
        "missing_detected": len(trace.inspector.missing_found) if trace.inspector else 0,
        "tiles_reawarded": len(trace.inspector.awards) if trace.inspector else 0,
        "error_correction_messages": correction_sent,
        **correction_summary(trace),
        **failure_summary(trace.agents, cfg.fail),
        "robots_gave_up_ending": sum(1 for a in trace.agents if a.gave_up),
        "violations": trace.violations,
        "order_violations": trace.order_violations,
        # every tile in place at the end, placed once besides the placements that failed or were taken away
        "built_once": set(ctx.to_build) <= present and len(trace.placed_count) == len(ctx.to_build)
                      and all(c == 1 + misses.get(t, 0) for t, c in trace.placed_count.items()),
        "nodes_built": built,
        "sim_wall_s": trace.sim_wall_s,
        "events": trace.events,
        "version": m3lab.__version__,
    }


def no_trading(cfg: SimConfig) -> SimConfig:
    return replace(cfg, agent=replace(cfg.agent, trading=False, split=False))


def failure_summary(agents: list, fail: dict[int, float]) -> dict:
    """Robot failures: which robots failed, when their N1 neighbours declared them failed
    (per failure, from its time to the last live neighbour's declaration), heartbeats sent.
    `agents` are the assembly robots' agents (the simulator's, or a team's over Zenoh)."""
    detected = []
    for robot, at in sorted(fail.items(), key=lambda kv: (kv[1], kv[0])):
        declared = {a.me: a.detector.declared[robot] for a in agents
                    if a.me not in fail and a.detector is not None and robot in a.detector.declared}
        by_n1 = [declared[r] for r in agents[robot].n1 if r in declared]
        times = by_n1 or list(declared.values())
        detected.append(max(times) - at if times else None)
    return {
        "robots_failed": sorted(fail),
        "failure_detected_s": detected,
        "heartbeats": sum(a.detector.heartbeats_sent for a in agents if a.detector is not None),
    }


def correction_summary(trace: RunTrace) -> dict:
    """Take-aways, the scanning robot's patrols and the robots' looks before placing."""
    found = sorted(trace.inspector.missing_found) if trace.inspector else []
    after = []
    for at, tile in trace.taken:
        later = [t for t, x in found if x == tile and t >= at]
        if later:
            after.append(later[0] - at)
    checks = [a.checks for a in trace.agents]
    return {
        "taken_away": len(trace.taken),
        "taken_away_ids": [tile for _, tile in trace.taken],
        "not_taken_ids": list(trace.not_taken),
        "taken_away_found_after_s": after,
        "patrols": trace.inspector.patrols if trace.inspector else 0,
        "checks_before_placing": sum(c.made for c in checks),
        "checks_found_standing": sum(c.found_standing for c in checks),
        "checks_found_support_missing": sum(c.found_support_missing for c in checks),
        "placed_on_standing": trace.placed_on_standing,
    }
