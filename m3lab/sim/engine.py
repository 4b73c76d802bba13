"""The discrete-event simulator: one agent per robot over an in-memory network.

The simulator owns the truth (which tiles are really placed, how long each placement takes);
the agents see only their events. A run is deterministic for a given seed.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
import time
from dataclasses import dataclass, field

from m3lab.progress import Progress
from m3lab.coordinator.agent import AgentSettings, AssemblyAgent, Build, PlacementDone, StartSignal, TimerFired
from m3lab.coordinator.inspector import InspectorAgent, Scan, ScanDone
from m3lab.coordinator.messages import Message
from m3lab.errors import ConfigError, M3labError
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.planning.roots import ring_neighbours
from m3lab.sim.network import Network, NetworkSettings

#: from this many tiles, a run shows its progress on a terminal (stderr)
BIG_RUN = 5_000


ERROR_CORRECTION_WITH_TRADING = (
    "error correction runs with the preplanned plan (--no-trading), as in the paper's own experiments "
    "(section 6); together with node trading it is not supported yet: in stress runs trades and splits "
    "of tiles waiting for the scanning robot deadlocked or built a tile twice")


@dataclass(frozen=True)
class PlacementFaults:
    """Missed placements for the error correction of section 3.5: a placement the robot believes
    done leaves no tile, as when the paper's experimenters removed tiles during the assembly."""

    probability: float = 0.0                 # each placement fails with this probability
    first_fails: frozenset[int] = frozenset()  # these tiles' first placements fail
    scan_s: float = 10.0                     # the scanning robot's time to inspect the tiles reported

    @property
    def any(self) -> bool:
        return self.probability > 0 or bool(self.first_fails)


def cache_positions(ctx: PlanningContext, plan: Plan, margin_m: float = 1.0) -> list[tuple[float, float]]:
    """Each robot's parts cache: out from the structure's centre past its edge, in the direction of its root."""
    tiles = ctx.structure.tiles
    cx = sum(t.position[0] for t in tiles.values()) / len(tiles)
    cy = sum(t.position[1] for t in tiles.values()) / len(tiles)
    out = []
    for root in plan.roots:
        x, y = tiles[root].position[:2]
        a = math.atan2(y - cy, x - cx)
        r = ctx.radius + margin_m
        out.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return out


@dataclass
class Placement:
    robot: int
    tile: int
    start: float
    end: float


@dataclass
class RunTrace:
    """What happened in one run: placements, per-robot agents and network counters."""

    placements: list[Placement]
    agents: list[AssemblyAgent]
    violations: int
    placed_count: dict[int, int]
    sim_wall_s: float
    events: int
    end_time: float
    initial_owner: dict[int, int]
    log: list[dict] = field(default_factory=list)
    inspector: InspectorAgent | None = None
    failed: list[int] = field(default_factory=list)   # tiles whose placement left nothing, once per miss


class SimulationError(M3labError):
    """A run could not complete (a deadlock, or the time limit was reached)."""


def simulate(
    ctx: PlanningContext,
    plan: Plan,
    actual: dict[int, float],
    seed: int,
    agent_settings: AgentSettings,
    network: NetworkSettings,
    time_limit_s: float | None = None,
    record_log: bool = False,
    slowdown: dict[int, float] | None = None,
    faults: PlacementFaults | None = None,
    sink=None,
) -> RunTrace:
    """Run one experiment; `slowdown` multiplies the placement times of the robots it names.

    With `faults`, some placements leave no tile, and the agents need error correction
    (AgentSettings.error_correction): the scanning robot runs as one more node, whose scans
    the simulator answers from the tiles really in place after `faults.scan_s`. `sink` (a
    m3lab.sim.runlog.RunLogWriter) gets each delivery, and each placement as it ends.
    """
    faults = faults or PlacementFaults()
    if faults.any and not agent_settings.error_correction:
        raise SimulationError("placements that fail need error correction in the agents (error_correction)")
    if agent_settings.error_correction and agent_settings.trading:
        raise ConfigError(ERROR_CORRECTION_WITH_TRADING)
    n1 = ring_neighbours(ctx.structure, plan.roots)
    agents = [AssemblyAgent(r, ctx, plan, n1[r], agent_settings) for r in range(plan.robots)]
    for a in agents:
        a.n1_of = {r: n1[r] for r in range(plan.robots)}
    nodes: list = list(agents)
    inspector = None
    if agent_settings.error_correction:
        inspector = InspectorAgent(plan.robots, plan.robots, ctx)
        nodes.append(inspector)
        for a, cache in zip(agents, cache_positions(ctx, plan)):
            a.inspector = inspector.me
            a.cache_xy = cache
    fail_rng = random.Random(seed * 1_000_003 + 17)
    failed: list[int] = []
    net = Network(network, seed)
    preds = ctx.cons_pred
    placed: dict[int, int] = {}
    finished_at: dict[int, float] = {t: 0.0 for t in ctx.structure.prebuilt}
    placements: list[Placement] = []
    violations = 0
    counter = itertools.count()
    queue: list[tuple[float, int, int, object]] = [(0.0, next(counter), 0, StartSignal())]
    limit = time_limit_s if time_limit_s is not None else 50.0 * sum(actual.values()) + 3600.0
    log: list[dict] = []
    started: dict[tuple[int, int], float] = {}
    progress = Progress(len(ctx.to_build), "simulating: placements",
                        enabled=None if len(ctx.to_build) >= BIG_RUN else False)
    events = 0
    now = 0.0
    wall0 = time.perf_counter()
    while queue:
        now, _, robot, event = heapq.heappop(queue)
        if now > limit:
            raise SimulationError(f"simulation passed its time limit of {limit:.0f} s with "
                                  f"{len(ctx.to_build) - len(finished_at) + len(ctx.structure.prebuilt)} tiles unplaced")
        events += 1
        if isinstance(event, Message) and (record_log or sink is not None):
            entry = {"t": now, **event.to_dict()}
            if record_log:
                log.append(entry)
            if sink is not None:
                sink.message(entry)
        out = nodes[robot].handle(event, now)
        if isinstance(event, PlacementDone):
            tile = event.tile
            left_no_tile = (tile in faults.first_fails and placed[tile] == 1) or fail_rng.random() < faults.probability
            if left_no_tile:
                failed.append(tile)  # the robot believes it placed it; nothing is there
            else:
                finished_at[tile] = now
            if sink is not None:
                sink.placement(robot, tile, started.pop((robot, tile)), now, plan.owner[tile], left_no_tile)
            progress.step(note=f"t = {now:.0f} s")
        for msg in out.messages:
            for delay in net.delays():
                heapq.heappush(queue, (now + delay, next(counter), msg.dst, msg))
        for delay, token in out.timers:
            heapq.heappush(queue, (now + delay, next(counter), robot, TimerFired(token)))
        for action in out.actions:
            if isinstance(action, Scan):
                sensed = tuple((t, 1 if t in finished_at else -1) for t in action.tiles)
                heapq.heappush(queue, (now + faults.scan_s, next(counter), robot, ScanDone(sensed)))
            elif isinstance(action, Build):
                tile = action.tile
                placed[tile] = placed.get(tile, 0) + 1
                if any(s not in finished_at for s in preds[tile]):
                    violations += 1
                end = now + actual[tile] * (slowdown.get(robot, 1.0) if slowdown else 1.0)
                placements.append(Placement(robot, tile, now, end))
                started[(robot, tile)] = now
                heapq.heappush(queue, (end, next(counter), robot, PlacementDone(tile)))
        if all(a.stopped for a in nodes):
            break
    progress.close()
    wall = time.perf_counter() - wall0
    unplaced = sorted(t for t in ctx.to_build if t not in placed)
    if unplaced:
        raise SimulationError(
            f"run ended with {len(unplaced)} tiles never placed (a deadlock): {unplaced[:12]}"
        )
    return RunTrace(placements, agents, violations, placed, wall, events, now, dict(plan.owner), log, inspector, failed)
