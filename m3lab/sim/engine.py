"""The discrete-event simulator: one agent per robot over an in-memory network.

The simulator owns the truth (which tiles are really placed, how long each placement takes);
the agents see only their events. A run is deterministic for a given seed.

It checks every constraint the plan encodes against the truth, at the moment each placement
starts: the tile's supports stand (`violations`), and every tile that hangs under it in the
placing robot's current tree has been placed (`order_violations`; a placement that left
nothing counts as placed here, the supports check is the one that sees what stands). And a run
always ends: once every tile stands, every robot must stop within `ending_bound_s`, or the run
fails naming each robot still running and what it waits for.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
import statistics
import time
from dataclasses import dataclass, field

from m3lab.progress import Progress
from m3lab.coordinator.agent import AgentSettings, AssemblyAgent, Build, PlacementDone, StartSignal, TimerFired
from m3lab.coordinator.correction import Check, Checked
from m3lab.coordinator.inspector import InspectorAgent, Scan, ScanDone
from m3lab.coordinator.messages import Message
from m3lab.errors import ConfigError, M3labError
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.planning.roots import ring_neighbours
from m3lab.sim.network import Network, NetworkSettings
from m3lab.sim.sensing import PERFECT, SensingModel
from m3lab.sim.takeaway import TakeAways, TakeAwaySpec
from m3lab.sim.zones import FaceZones, ZoneQueues

#: from this many tiles, a run shows its progress on a terminal (stderr)
BIG_RUN = 5_000


@dataclass(frozen=True)
class PlacementFaults:
    """Missed placements for the error correction of section 3.5: a placement the robot believes
    done leaves no tile, as when the paper's experimenters removed tiles during the assembly."""

    probability: float = 0.0                 # each placement fails with this probability
    first_fails: frozenset[int] = frozenset()  # these tiles' first placements fail
    scan_s: float = 10.0                     # the scanning robot's time to inspect the tiles reported
    take_away: TakeAwaySpec = TakeAwaySpec()  # tiles the world takes away during the run
    check_s: float = 1.0                     # a robot's look at a spot before placing (rebuilds, or all)
    sensing: SensingModel = PERFECT          # the scanning robot's answers (m3lab.sim.sensing)
    # scan k (from 0) takes the k-th of these (a lab run's, measured), later ones scan_s (simulator only)
    scan_durations_s: tuple[float, ...] = ()
    # scan k's inspection after its last view (a lab run's, measured; later ones their median): a
    # tile that stood before that view and was not asked about is answered too, when it is seen
    # (the lab's patrol judges it by the views taken since, m3lab.behaviours.scanner); none: not at all
    scan_inspect_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if any(not s > 0.0 for s in (self.scan_s, *self.scan_durations_s)):
            raise ConfigError(f"a scan's duration must be more than 0 s: {(self.scan_s, *self.scan_durations_s)}")

    def scan_time_s(self, k: int) -> float:
        """How long scan number `k` (from 0) takes."""
        return self.scan_durations_s[k] if k < len(self.scan_durations_s) else self.scan_s

    def late_answers_before(self, k: int, done_at: float) -> float | None:
        """Scan `k` ending at `done_at` answers for the tiles that stood by this time (None: for none)."""
        if not self.scan_inspect_s:
            return None
        inspect = self.scan_inspect_s[k] if k < len(self.scan_inspect_s) else statistics.median(self.scan_inspect_s)
        return done_at - inspect

    @property
    def longest_scan_s(self) -> float:
        return max((self.scan_s, *self.scan_durations_s))

    @property
    def any(self) -> bool:
        return self.probability > 0 or bool(self.first_fails) or self.take_away.any

    def leaves_nothing(self, seed: int, tile: int, attempt: int) -> bool:
        """Whether placement number `attempt` (1, 2, ...) of `tile` leaves no tile.

        A function of (seed, tile, attempt) alone, not of the order in which placements happen:
        two methods run from one seed miss the same placements of the same tiles, so their
        makespans compare on the same misses."""
        if attempt == 1 and tile in self.first_fails:
            return True
        if self.probability <= 0:
            return False
        return random.Random(f"miss:{seed}:{tile}:{attempt}").random() < self.probability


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
    order_violations: int = 0
    all_standing_at: float | None = None   # when the last tile came to stand
    taken: list[tuple[float, int]] = field(default_factory=list)   # (time, tile) the world took away
    not_taken: list[int] = field(default_factory=list)   # named take-aways whose moment never came
    placed_on_standing: int = 0   # placements onto a tile already standing (a second tile): must stay 0


#: the queue's address for the world's own events (take-aways), which no agent handles
WORLD = -1


@dataclass(frozen=True)
class _AtFace:
    """A robot placing `tile` has done its work alone and asks for its face (FaceZones)."""

    tile: int


@dataclass(frozen=True)
class _ScanAtFaces:
    """The scanning robot's patrol has come to the faces and asks for them (FaceZones)."""


@dataclass(frozen=True)
class _FacesFreed:
    """The scanning robot's patrol is past the faces and frees them before the scan ends (FaceZones)."""


def _with_late_answers(done: ScanDone, now: float, faults: PlacementFaults, seed: int, scans: int, began: float,
                       finished_at: dict[int, float], prebuilt) -> ScanDone:  # type: ignore[no-untyped-def]
    """A scan's findings, ending `now`, with the tiles that stood between its start and its last
    view and that it was not asked about, each said present when the sensing sees it."""
    until = faults.late_answers_before(scans - 1, now)
    if until is None:
        return done
    asked = {t for t, _ in done.sensed}
    late = sorted(t for t, when in finished_at.items() if began <= when <= until and t not in asked and t not in prebuilt)
    seen = tuple((t, 1) for t in late if faults.sensing.answer(seed, scans, t, True) == 1)
    return ScanDone(done.sensed + seen) if seen else done


class SimulationError(M3labError):
    """A run could not complete (a deadlock, or the time limit was reached)."""


def ending_bound_s(settings: AgentSettings, robots: int, faults: PlacementFaults | None = None) -> float:
    """How long after the last tile stands every robot has stopped, at the latest.

    The robot that placed it finishes once the scanning robot has seen it (a scan, perhaps a
    rescan, and the sighting's retransmissions, each within `retry.max_timeout_s`); a finished
    robot stops `grace_s` after it knows that every robot has finished, or `end_give_up_s`
    after the last news of a robot finishing (each robot's news can come at most robots - 1
    times, and every news resets that clock, hence the product). The scanning robot stops
    `give_up_s` after its last news at the latest, which the same product covers.
    """
    scan = 0.0
    if settings.error_correction:
        scan = (faults.longest_scan_s if faults else 10.0) + 2.0 + 4 * settings.retry.max_timeout_s
    return scan + robots * settings.end_give_up_s + settings.grace_s + 2 * settings.end_repeat_s


def _lose_placement(robot: int, tile: int, placed: dict[int, int], placements: list[Placement],
                    started: dict[tuple[int, int], float]) -> None:
    """A robot failed while placing `tile`: the placement never happened."""
    placed[tile] -= 1
    if not placed[tile]:
        del placed[tile]
    for i in range(len(placements) - 1, -1, -1):
        if placements[i].robot == robot and placements[i].tile == tile:
            del placements[i]
            break
    started.pop((robot, tile), None)


def _still_running(nodes: list, dead: set[int] = frozenset()) -> str:  # type: ignore[assignment]
    """Which robots have not stopped, and what each waits for."""
    parts = []
    for node in nodes:
        if node.stopped or node.me in dead:
            continue
        if isinstance(node, InspectorAgent):
            parts.append(f"scanning robot {node.me}: awaiting acks from {sorted(node.link.unacked_to())}, "
                         f"finished robots known {sorted(node.finished_robots)}")
        elif node.finished:
            parts.append(f"robot {node.me}: finished, knows {sorted(node.known_finished)} finished")
        else:
            mine = node.own_unbuilt
            parts.append(f"robot {node.me}: not finished, {len(mine)} tiles of its own unbuilt in its model "
                         f"{mine[:6]}, placing {node.building}, unacked to {sorted(node.link.unacked_to())}")
    return "; ".join(parts)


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
    check_invariants: bool = False,
    fail: dict[int, float] | None = None,
    zones: FaceZones | None = None,
) -> RunTrace:
    """Run one experiment; `slowdown` multiplies the placement times of the robots it names.

    With `faults`, some placements leave no tile, and the agents need error correction
    (AgentSettings.error_correction): the scanning robot runs as one more node, whose scans
    the simulator answers from the tiles really in place after `faults.scan_s`. `sink` (a
    m3lab.sim.runlog.RunLogWriter) gets each delivery, and each placement as it ends. With
    `check_invariants`, every agent's `check_invariants()` runs after each of its events.
    `fail` maps assembly robots to the time each goes silent (m3lab.coordinator.failure): from
    then on it handles no event and sends nothing, and the placement it was making is lost.
    With `zones` (m3lab.sim.zones), placements and scans take turns at the structure's faces, as
    on a lab: a placement's last part and every scan wait for the face(s) another holds.
    """
    faults = faults or PlacementFaults()
    if faults.any and not agent_settings.error_correction:
        raise SimulationError("placements that fail need error correction in the agents (error_correction)")
    fail = dict(fail or {})
    if fail and (agent_settings.failure is None or not agent_settings.error_correction):
        raise SimulationError("robot failures need failure detection and error correction in the agents")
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
        if agent_settings.failure is not None:
            inspector.watch_failures(plan.owner, agent_settings.failure, ask_owners=agent_settings.trading)
    dead: set[int] = set()   # robots that have gone silent (fail)
    failed: list[int] = []
    net = Network(network, seed)
    preds = ctx.cons_pred
    placed: dict[int, int] = {}
    finished_at: dict[int, float] = {t: 0.0 for t in ctx.structure.prebuilt}
    placements: list[Placement] = []
    violations = 0
    order_violations = 0
    placed_once: set[int] = set(ctx.structure.prebuilt)   # tiles with a placement finished (tree order)
    unstanding = set(ctx.to_build)
    all_standing_at: float | None = None
    ending_deadline = math.inf
    counter = itertools.count()
    queue: list[tuple[float, int, int, object]] = [(0.0, next(counter), 0, StartSignal())]
    if inspector is not None and agent_settings.failure is not None:
        # the scanning robot watches from the start: a robot that fails before anyone hears a word
        # of it is declared, and one that never heard the start is told to start (InspectorAgent)
        queue.append((0.0, next(counter), inspector.me, StartSignal()))
    takeaways = TakeAways(faults.take_away, ctx.structure, sum(actual.values()) / plan.robots, seed)
    for when in takeaways.times():
        queue.append((when, next(counter), WORLD, None))
    heapq.heapify(queue)
    being_placed: set[int] = set()
    scans = 0
    scan_began = 0.0
    queues = ZoneQueues(zones.faces()) if zones is not None else None
    at_face: dict[int, tuple[Placement, float]] = {}   # robot -> its placement waiting for its face, time there
    scan_asked: tuple[int, ...] = ()                    # the tiles of the scan waiting for the faces

    def granted(who: int, t: float) -> None:
        """`who` holds the face(s) it asked for at `t`: its placement's end, or its scan, is due."""
        if inspector is not None and who == inspector.me:
            sensed = tuple((tile, faults.sensing.answer(seed, scans, tile, tile in finished_at)) for tile in scan_asked)
            duration = faults.scan_time_s(scans - 1)
            before, hold = zones.scan_window(scans - 1, duration) if zones is not None else (0.0, duration)
            if hold < duration - before:
                heapq.heappush(queue, (t + hold, next(counter), who, _FacesFreed()))
            heapq.heappush(queue, (t + duration - before, next(counter), who, ScanDone(sensed)))
            return
        placement, hold_s = at_face.pop(who)
        placement.end = t + hold_s
        heapq.heappush(queue, (placement.end, next(counter), who, PlacementDone(placement.tile)))

    def release(who: int, t: float) -> None:
        if queues is not None:
            for holder in queues.release(who):
                granted(holder, t)
    placed_on_standing = 0   # a placement onto a tile that stands: what the check before a rebuild prevents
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
        if now > ending_deadline:
            raise SimulationError(f"every tile stood at {all_standing_at:.1f} s, yet {now - all_standing_at:.0f} s later "
                                  f"not every robot has stopped: {_still_running(nodes, dead)}")
        events += 1
        if takeaways.pending and not (inspector is not None and inspector.complete_sent):
            for tile in takeaways.due(now, set(finished_at), being_placed):
                del finished_at[tile]  # taken away: nothing stands there now
                unstanding.add(tile)
                all_standing_at, ending_deadline = None, math.inf
        if robot == WORLD:
            continue
        for r, t_fail in fail.items():
            if now >= t_fail:
                dead.add(r)
        if robot in dead:
            if isinstance(event, PlacementDone):  # the placement it was making is lost: no tile
                _lose_placement(robot, event.tile, placed, placements, started)
                release(robot, now)
            if isinstance(event, _AtFace):
                at_face.pop(robot, None)
                _lose_placement(robot, event.tile, placed, placements, started)
            if isinstance(event, (PlacementDone, Checked, _AtFace)):
                being_placed.discard(event.tile)
            continue
        if isinstance(event, _AtFace):
            assert queues is not None and zones is not None
            if queues.ask(robot, (zones.face(event.tile),)):
                granted(robot, now)
            continue
        if isinstance(event, _ScanAtFaces):
            assert queues is not None and zones is not None
            if queues.ask(robot, zones.faces()):
                granted(robot, now)
            continue
        if isinstance(event, _FacesFreed):
            release(robot, now)
            continue
        if isinstance(event, (PlacementDone, ScanDone)):
            release(robot, now)
        if isinstance(event, ScanDone):
            event = _with_late_answers(event, now, faults, seed, scans, scan_began, finished_at, ctx.structure.prebuilt)
        if isinstance(event, Message) and (record_log or sink is not None):
            entry = {"t": now, **event.to_dict()}
            if record_log:
                log.append(entry)
            if sink is not None:
                sink.message(entry)
        out = nodes[robot].handle(event, now)
        if check_invariants:
            try:
                nodes[robot].check_invariants()
            except AssertionError as exc:
                raise SimulationError(f"at {now:.3f} s, after {type(event).__name__} {event}: {exc}") from exc
        if isinstance(event, Checked):
            being_placed.discard(event.tile)  # placed now (a Build below) or not at all
        if isinstance(event, PlacementDone):
            tile = event.tile
            being_placed.discard(tile)
            placed_once.add(tile)
            left_no_tile = faults.leaves_nothing(seed, tile, placed[tile])
            if left_no_tile:
                failed.append(tile)  # the robot believes it placed it; nothing is there
            else:
                finished_at[tile] = now
                unstanding.discard(tile)
                if not unstanding and all_standing_at is None:
                    all_standing_at = now
                    ending_deadline = now + ending_bound_s(agent_settings, plan.robots, faults)
            if sink is not None:
                sink.placement(robot, tile, started.pop((robot, tile)), now, plan.owner[tile], left_no_tile)
            progress.step(note=f"t = {now:.0f} s")
        for msg in out.messages:
            for delay in net.delays(msg.src, msg.dst, now):
                heapq.heappush(queue, (now + delay, next(counter), msg.dst, msg))
        for delay, token in out.timers:
            heapq.heappush(queue, (now + delay, next(counter), robot, TimerFired(token)))
        for action in out.actions:
            if isinstance(action, Scan):
                scans += 1
                scan_began = now
                if queues is not None and zones is not None:
                    scan_asked = action.tiles
                    before, _ = zones.scan_window(scans - 1, faults.scan_time_s(scans - 1))
                    if before > 0:
                        heapq.heappush(queue, (now + before, next(counter), robot, _ScanAtFaces()))
                    elif queues.ask(robot, zones.faces()):
                        granted(robot, now)
                    continue
                sensed = tuple((t, faults.sensing.answer(seed, scans, t, t in finished_at)) for t in action.tiles)
                heapq.heappush(queue, (now + faults.scan_time_s(scans - 1), next(counter), robot, ScanDone(sensed)))
            elif isinstance(action, Check):  # the robot's own look: the world answers
                tile = action.tile
                gone = tuple(s for s in preds[tile] if s not in finished_at)
                answer = Checked(tile, tile in finished_at, gone)
                being_placed.add(tile)  # the robot is at the spot: nothing under it is taken meanwhile
                heapq.heappush(queue, (now + faults.check_s, next(counter), robot, answer))
            elif isinstance(action, Build):
                tile = action.tile
                being_placed.add(tile)
                if tile in finished_at:
                    placed_on_standing += 1
                placed[tile] = placed.get(tile, 0) + 1
                if any(s not in finished_at for s in preds[tile]):
                    violations += 1
                if any(c not in placed_once for c in agents[robot].forest.children.get(tile, ())):
                    order_violations += 1
                end = now + actual[tile] * (slowdown.get(robot, 1.0) if slowdown else 1.0)
                placement = Placement(robot, tile, now, end)
                placements.append(placement)
                started[(robot, tile)] = now
                if zones is not None:
                    alone, hold = zones.split(tile, end - now)
                    at_face[robot] = (placement, hold)
                    heapq.heappush(queue, (now + alone, next(counter), robot, _AtFace(tile)))
                else:
                    heapq.heappush(queue, (end, next(counter), robot, PlacementDone(tile)))
        if all(a.stopped or i in dead for i, a in enumerate(nodes)):
            break
    progress.close()
    wall = time.perf_counter() - wall0
    unplaced = sorted(t for t in ctx.to_build if t not in placed)
    if unplaced:
        raise SimulationError(
            f"run ended with {len(unplaced)} tiles never placed (a deadlock): {unplaced[:12]}"
        )
    return RunTrace(placements, agents, violations, placed, wall, events, now, dict(plan.owner), log, inspector, failed,
                    order_violations, all_standing_at, takeaways.taken, takeaways.not_taken(), placed_on_standing)
