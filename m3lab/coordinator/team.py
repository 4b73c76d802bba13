"""A whole team of agents in one process, in wall time, talking over Zenoh on loopback.

This is the network path of the real testbed with the placements timed instead of performed:
each robot has its own Zenoh session, and nothing but messages passes between them, each one
signed under the lab's key (or, without one, a key made for this run) and checked on arrival.
"""

from __future__ import annotations

import itertools
import secrets
import socket
import threading
import time
from dataclasses import dataclass, field

from typing import TYPE_CHECKING

from m3lab.coordinator.agent import AgentSettings, PeerLost
from m3lab.coordinator.correction import Checked
from m3lab.coordinator.inspector import InspectorAgent, InspectorSettings
from m3lab.coordinator.auth import new_run_id
from m3lab.coordinator.intake import ASSEMBLY_ACCEPTS, INSPECTOR_ACCEPTS, IntakeStats, KeySpace
from m3lab.coordinator.runtime import WallClockRunner, ZenohTransport, zenoh_config
from m3lab.coordinator.wiring import assembly_agent, signed_link
from m3lab.errors import ConfigError, M3labError
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.planning.roots import ring_neighbours

if TYPE_CHECKING:
    from m3lab.coordinator.agent import AssemblyAgent
    from m3lab.world import World


@dataclass
class TeamRecord:
    """What the placers saw: the truth that the agents themselves never read."""

    placements: dict[int, list[tuple[int, float, float]]] = field(default_factory=dict)  # tile -> (robot, start, end)
    violations: int = 0
    log: list[dict] = field(default_factory=list)  # with record_log: each delivery, {"t", src, dst, type, seq, data}
    failed: list[int] = field(default_factory=list)  # placements that left no tile (error correction)
    missed: list[tuple[int, float]] = field(default_factory=list)  # the same, as (tile, start)
    inspector: InspectorAgent | None = None
    world: World | None = None  # the tiles standing at the end (m3lab.world: the one truth of a lab)
    intake: IntakeStats = field(default_factory=IntakeStats)  # what the robots' intakes accepted and rejected
    run_id: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock)
    # what `m3lab.sim.run`'s summaries read from a simulator's trace, the same here (team clock, wall s)
    agents: list["AssemblyAgent"] = field(default_factory=list)
    order_violations: int = 0       # a tile placed before one that hangs under it in the placer's tree
    placed_on_standing: int = 0     # a placement onto a tile that stands
    taken: list[tuple[float, int]] = field(default_factory=list)    # (time, tile) the world took away
    not_taken: list[int] = field(default_factory=list)
    fail_planned: dict[int, float] = field(default_factory=dict)    # robot -> when its session is to be closed
    failed_at: dict[int, float] = field(default_factory=dict)       # robot -> when its session was closed
    lost: list[int] = field(default_factory=list)   # placements a failed robot was making: no tile


def free_tcp_ports(n: int) -> list[int]:
    """Ports on 127.0.0.1 that are free right now (the OS picks them)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def run_team(ctx: PlanningContext, plan: Plan, durations: dict[int, float], settings: AgentSettings,
             base_port: int | None = None, ports: list[int] | None = None, timeout_s: float = 120.0, record_log: bool = False,
             faults=None, inspector_settings: InspectorSettings | None = None, seed: int = 0,
             key: bytes | None = None, prefix: str = "m3lab", run_id: str | None = None,
             join: list[str] | None = None, sink=None, fail: dict[int, float] | None = None) -> TeamRecord:
    """`ports`: one TCP port per robot; else `base_port` and the ports after it; else the OS chooses
    one free port per robot. Every time, in the record and
    in the agents, is seconds on one team clock; `record_log` keeps each delivery, as a run log has it.
    Messages are signed under `key` (None: a random key for this run, which only this process
    holds) on keys under `prefix` and `run_id` (None: a new random id). `join`: Zenoh endpoints of
    another network for the first robot to connect to (two runs on one network, in the tests).

    With error correction (`settings.error_correction`), the scanning robot's coordinator runs as
    one more node over Zenoh; `faults` (m3lab.sim.engine.PlacementFaults) makes placements leave
    no tile, and its scans are answered after `faults.scan_s` from the tiles the placers put down.
    `sink` (a m3lab.sim.runlog.RunLogWriter) gets each delivery and each placement as it ends.

    `fail` maps assembly robots to the team-clock time at which each one's session is closed
    (the placement it is making is lost); every node declares a Zenoh liveliness token and
    watches the others', and a token that goes is the agents' `PeerLost`
    (`settings.failure` with `heartbeats=False`). `faults.take_away` takes tiles away as the
    simulator's world does (`m3lab.sim.takeaway`), with its times on the team clock.
    """
    import zenoh

    from m3lab.sim.engine import PlacementFaults, cache_positions
    from m3lab.sim.takeaway import TakeAways

    fail = dict(fail or {})
    if fail and (settings.failure is None or settings.failure.heartbeats or not settings.error_correction):
        raise ConfigError("robot failures over Zenoh need error correction and failure settings without heartbeats "
                          "(liveliness tokens detect them)")

    faults = faults or PlacementFaults()
    correcting = settings.error_correction
    if faults.any and not correcting:
        raise ConfigError("placements that fail need error correction in the agents (error_correction)")
    nodes = plan.robots + (1 if correcting else 0)

    n1 = ring_neighbours(ctx.structure, plan.roots)
    record = TeamRecord(run_id=run_id or new_run_id(), fail_planned=dict(fail))
    key = key or secrets.token_bytes(32)
    keys = KeySpace(record.run_id, prefix)
    tiles = frozenset(ctx.structure.tiles)

    def link(runner: WallClockRunner, r: int, accepts) -> ZenohTransport:  # type: ignore[no-untyped-def]
        return signed_link(sessions[r], runner, r, key, keys, tiles, nodes, accepts, record.intake)

    from m3lab.world import World

    world = record.world = World(ctx.structure)  # the prebuilt tiles stand; the placers stand the rest
    being_placed: set[int] = set()   # placed or checked now: not taken away from under a robot
    takeaways = TakeAways(faults.take_away, ctx.structure, sum(durations.values()) / plan.robots, seed)
    dead: set[int] = set()
    t0 = time.monotonic()

    def clock() -> float:
        return time.monotonic() - t0

    def log_delivery(msg, now: float) -> None:
        entry = {"t": now, **msg.to_dict()}
        if record_log:
            with record.lock:
                record.log.append(entry)
        if sink is not None:
            sink.message(entry)
    sessions, runners = [], []
    if ports is None:
        ports = free_tcp_ports(nodes) if base_port is None else [base_port + r for r in range(nodes)]
    elif len(ports) != nodes:
        raise M3labError(f"run_team: {len(ports)} ports given for {nodes} robots")
    endpoints = [f"tcp/127.0.0.1:{port}" for port in ports]
    for r in range(nodes):
        sessions.append(zenoh.open(zenoh_config([endpoints[r]], endpoints[:r] or list(join or []))))
    caches = cache_positions(ctx, plan)
    for r in range(plan.robots):
        agent = assembly_agent(r, ctx, plan, n1, settings, caches[r])

        def placer(tile: int, done, robot=r, agent=agent) -> None:
            start = clock()
            with record.lock:
                if any(not world.is_standing(s) for s in ctx.cons_pred[tile]):
                    record.violations += 1
                if any(c not in record.placements for c in agent.forest.children.get(tile, ())):
                    record.order_violations += 1   # read in the agent's own thread, as it places
                if world.is_standing(tile):
                    record.placed_on_standing += 1
                being_placed.add(tile)

            def finish() -> None:
                with record.lock:
                    being_placed.discard(tile)
                    if robot in dead:
                        record.lost.append(tile)   # its session closed while placing: no tile
                        return
                    earlier = len(record.placements.get(tile, []))
                    left_no_tile = faults.leaves_nothing(seed, tile, earlier + 1)
                    if left_no_tile:
                        record.failed.append(tile)  # the robot believes it placed it; nothing is there
                        record.missed.append((tile, start))
                    else:
                        world.stand(tile)
                    end = clock()
                    record.placements.setdefault(tile, []).append((robot, start, end))
                if sink is not None:
                    sink.placement(robot, tile, start, end, plan.owner[tile], left_no_tile)
                done()

            threading.Timer(durations[tile], finish).start()

        def checker(tile: int, done) -> None:
            with record.lock:
                being_placed.add(tile)

            def answer() -> None:
                with record.lock:
                    being_placed.discard(tile)
                    gone = tuple(s for s in ctx.cons_pred[tile] if not world.is_standing(s))
                    checked = Checked(tile, world.is_standing(tile), gone)
                done(checked)

            threading.Timer(faults.check_s, answer).start()

        runner = WallClockRunner(agent, placer, clock, log_delivery if record_log or sink else None, checker=checker)
        runner.transport = link(runner, r, ASSEMBLY_ACCEPTS)
        runners.append(runner)
        record.agents.append(agent)
    if correcting:
        record.inspector = InspectorAgent(plan.robots, plan.robots, ctx, inspector_settings)
        if settings.failure is not None:
            record.inspector.watch_failures(plan.owner, settings.failure, ask_owners=settings.trading)

        scans = itertools.count(1)

        def scanner(tiles: tuple[int, ...], done) -> None:
            def answer() -> None:
                with record.lock:
                    scan = next(scans)  # the sensing model answers, as in the simulator
                    sensed = tuple((t, faults.sensing.answer(seed, scan, t, world.is_standing(t))) for t in tiles)
                done(sensed)

            threading.Timer(faults.scan_s, answer).start()

        runner = WallClockRunner(record.inspector, None, clock, log_delivery if record_log or sink else None, scanner)
        runner.transport = link(runner, plan.robots, INSPECTOR_ACCEPTS)
        runners.append(runner)
    watchers = {r: _watch_liveliness(sessions[r], keys, runners[r]) for r in range(nodes)} \
        if settings.failure is not None else {}
    time.sleep(0.5)  # let the peers connect before the start broadcast
    world_done = threading.Event()
    killers: list[threading.Timer] = []
    try:
        for r, runner in enumerate(runners):
            runner.start(go=(r == 0))
        for r, at in fail.items():  # at team-clock time `at`
            killers.append(threading.Timer(max(at - clock(), 0.0), _close_robot, (r, runners[r], sessions[r], record, dead)))
            killers[-1].start()
        if takeaways.pending:
            threading.Thread(target=_take_away, args=(takeaways, world, being_placed, record, clock, world_done),
                             daemon=True).start()
        deadline = time.monotonic() + timeout_s
        for runner in runners:
            if not runner.join(max(0.0, deadline - time.monotonic())):
                raise M3labError(f"robot {runner.agent.me} did not stop within {timeout_s:.0f} s")
            if runner.error is not None:
                raise runner.error
    finally:
        world_done.set()
        for k in killers:
            k.cancel()
        for r, w in watchers.items():
            if r not in dead:
                w.undeclare()
        for r, runner in enumerate(runners):
            if runner.transport is not None and r not in dead:
                runner.transport.close()
        for r, s in enumerate(sessions):
            if r not in dead:
                s.close()
    record.taken = list(takeaways.taken)
    record.not_taken = takeaways.not_taken()
    record.log.sort(key=lambda e: e["t"])
    return record


def _watch_liveliness(session, keys: KeySpace, runner: WallClockRunner):
    """Declare this node's liveliness token and watch every other node's: a token that goes (its
    session closed, or its lease ran out on a lost link) is the agent's `PeerLost`."""
    import zenoh

    runner.alive_token = session.liveliness().declare_token(keys.alive(runner.agent.me))

    def changed(sample) -> None:  # type: ignore[no-untyped-def]  # in Zenoh's thread: never raises
        peer = keys.robot_alive(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.DELETE and peer is not None and peer != runner.agent.me:
            runner.deliver(PeerLost(peer))

    # with history: a token declared before this subscriber is known to it, so its end is told too
    return session.liveliness().declare_subscriber(keys.alive_all(), changed, history=True)


def _close_robot(robot: int, runner: WallClockRunner, session, record: TeamRecord, dead: set[int]) -> None:
    """`--fail`: robot `robot` stops at once and its Zenoh session closes (its token goes with it)."""
    with record.lock:
        dead.add(robot)
        record.failed_at[robot] = runner.now()
    runner.kill()
    if runner.transport is not None:
        runner.transport.close()
    session.close()


def _take_away(takeaways, world, being_placed: set[int], record: TeamRecord, clock, done: threading.Event) -> None:
    """The stand-in world's take-aways, as the simulator's: until the structure is declared complete."""
    while not done.wait(0.005) and takeaways.pending:
        if record.inspector is not None and record.inspector.complete_sent:
            return
        with record.lock:
            for tile in takeaways.due(clock(), set(world.standing_ids()), being_placed):
                world.take_away(tile)
