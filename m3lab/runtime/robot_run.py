"""One run on one robot, from the operator's Assign: the planning context, the agent (the same
AssemblyAgent or InspectorAgent the simulator runs), its wall-clock runner, and its signed,
intake-checked Zenoh link on the run's keys (`m3lab.coordinator.wiring`, as `m3lab team` makes
them).

The Assign names the run's robots in the internal order: the assembly robots (as many as the
plan has, `plan.robots`), then the scanning robot when the run has error correction. The
structure comes as its file's text, so every robot builds the same one; the tiles already
standing (`built`) are taken as prebuilt, and the plan is the operator's plan of what is left,
made with the paper's build times (m3lab.runtime.operator.with_standing, PAPER_DISTRIBUTION).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from m3lab.coordinator.auth import Rejected, check_key_chunk
from m3lab.ids import SCANNER_ID, RobotIds
from m3lab.runtime.control import Assign, plan_from_json
from m3lab.structure.model import Structure

def structure_from_text(text: str, name: str) -> Structure:
    """The structure of a structure file's text, checked as a file is (schema, admissibility);
    an empty text names a generated structure (`cube:N`), never a file on this machine."""
    from m3lab.errors import M3labError
    from m3lab.structure.loader import CUBE_SPEC, load_structure

    if not text:
        if not CUBE_SPEC.fullmatch(name):
            raise Rejected("garbage", f"an Assign without a structure's text names {name!r}, not a cube:N")
        try:
            return load_structure(name)
        except M3labError as exc:
            raise Rejected("garbage", f"the structure {name!r} of the Assign: {exc}") from None
    with tempfile.TemporaryDirectory(prefix="m3lab-assign-") as tmp:
        path = Path(tmp) / "structure.yaml"
        path.write_text(text, encoding="utf-8")
        try:
            structure = load_structure(str(path))
        except M3labError as exc:
            raise Rejected("garbage", f"the structure {name!r} of the Assign: {str(exc).replace(str(path), 'its text')}") \
                from None
    return structure


@dataclass
class RobotRun:
    """What one robot needs of a run: the agent and runner are made here; the placer (or
    scanner) is given to the runner when the run starts, from where the robot is then."""

    assign: Assign
    structure: Structure
    ctx: object
    plan: object
    ids: RobotIds              # the run's robots, as the run log names them
    me: int                    # this robot's index in the run
    correcting: bool
    runner: object = None
    transport: object = None
    t0: float = 0.0            # time.monotonic() at Start: the run's clock, the run log's "t"

    @property
    def scanning(self) -> bool:
        return self.me == self.plan.robots  # type: ignore[attr-defined]

    def clock(self) -> float:
        return time.monotonic() - self.t0 if self.t0 else 0.0


def prepare_run(assign: Assign, robot_id: str) -> RobotRun:
    """Check an Assign and make its planning context; Rejected("garbage") names what is wrong."""
    from m3lab.planning.context import PlanningContext
    from m3lab.runtime.operator import with_standing
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times

    try:
        check_key_chunk(assign.run_id, "the run id")
    except Exception as exc:  # noqa: BLE001 (ConfigError or ValueError: either way not a run id)
        raise Rejected("garbage", str(exc)) from None
    structure = structure_from_text(assign.structure, assign.structure_name)
    if assign.built:
        unknown = sorted(set(assign.built) - set(structure.tiles))
        if unknown:
            raise Rejected("garbage", f"built tiles {unknown} are not tiles of {structure.name!r}")
    plan = plan_from_json(assign.plan)
    # as the operator planned it (m3lab.runtime.operator): the standing tiles prebuilt, the paper's times
    structure = with_standing(structure, assign.built)
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    planned = set(plan.owner)
    if planned != set(ctx.to_build):
        raise Rejected("garbage", f"the plan owns tiles {sorted(planned ^ set(ctx.to_build))[:10]} that the "
                                  "structure does not have left to build, or misses them")
    if any(not 0 <= r < plan.robots for r in plan.owner.values()):
        raise Rejected("garbage", f"the plan gives tiles to robots outside 0..{plan.robots - 1}")
    if len(assign.robots) not in (plan.robots, plan.robots + 1) or len(set(assign.robots)) != len(assign.robots):
        raise Rejected("garbage", f"the run names robots {assign.robots} for a plan of {plan.robots} assembly robots")
    if robot_id not in assign.robots:
        raise Rejected("not_allowed", f"robot {robot_id!r} is not in run {assign.run_id} ({assign.robots})")
    correcting = len(assign.robots) == plan.robots + 1
    ids = RobotIds.from_names(assign.robots[:plan.robots], assign.robots[plan.robots] if correcting else SCANNER_ID)
    return RobotRun(assign, structure, ctx, plan, ids, assign.robots.index(robot_id), correcting)


#: how long a lab robot keeps answering once it knows every robot has finished: the simulator's
#: 30 s covers a lossy network, and on a lab it kept every robot "running" 30 s after the last tile
#: stood (the demo's wall time). The lab's transport is reliable (Zenoh over TCP), and a finished
#: robot repeats its end broadcast every 1-2 s (AgentSettings.end_repeat_s), so a peer that missed
#: the complete list hears it twice within this, and says its own, which is answered at once.
LAB_GRACE_S = 5.0


def agent_settings(method: str, correcting: bool, split: bool | None = None, built_batch: int | None = None,
                   no_trading: bool = False):  # type: ignore[no-untyped-def]
    """The AgentSettings of a run on a lab (its Assign, or its run log's settings): the method's,
    error correction when a scanning robot takes part; ConfigError for a method or batch that is wrong."""
    from m3lab.coordinator.methods import method_settings
    from m3lab.errors import ConfigError

    settings = replace(method_settings(method), error_correction=correcting)
    if split is not None:
        settings = replace(settings, split=split)
    if built_batch is not None:
        if built_batch < 1:
            raise ConfigError(f"built_batch {built_batch}: need at least 1")
        settings = replace(settings, built_batch=built_batch)
    if no_trading:
        settings = replace(settings, trading=False, split=False)  # as `m3lab team --no-trading`
    # an M3 robot's laser scans one plane above the floor: it cannot see whether a tile stands on
    # a higher level, so it rebuilds on the scanning robot's word (its Kinect found the tile missing)
    return replace(settings, look_before_rebuild=False, grace_s=LAB_GRACE_S)


def make_agent(run: RobotRun, cache_xy: tuple[float, float] | None):  # type: ignore[no-untyped-def]
    """The agent the simulator runs: AssemblyAgent, or the InspectorAgent of the scanning robot."""
    from m3lab.coordinator.inspector import InspectorAgent
    from m3lab.coordinator.wiring import assembly_agent
    from m3lab.errors import ConfigError
    from m3lab.planning.roots import ring_neighbours

    a = run.assign
    try:
        settings = agent_settings(a.method, run.correcting, a.split, a.built_batch, a.no_trading)
    except ConfigError as exc:
        raise Rejected("garbage", str(exc)) from None
    plan = run.plan
    if run.scanning:
        return InspectorAgent(plan.robots, plan.robots, run.ctx, None)  # type: ignore[attr-defined]
    n1 = ring_neighbours(run.structure, plan.roots)  # type: ignore[attr-defined]
    return assembly_agent(run.me, run.ctx, plan, n1, settings, cache_xy)  # type: ignore[arg-type]


def link_run(run: RobotRun, session, key: bytes, prefix: str, stats,  # type: ignore[no-untyped-def]
             on_delivery: Callable | None, on_accepted: Callable | None, cache_xy: tuple[float, float] | None) -> None:
    """The run's agent, runner and Zenoh link (messages buffered until the runner starts)."""
    from m3lab.coordinator.intake import ASSEMBLY_ACCEPTS, INSPECTOR_ACCEPTS, KeySpace
    from m3lab.coordinator.runtime import WallClockRunner
    from m3lab.coordinator.wiring import signed_link

    agent = make_agent(run, cache_xy)
    runner = WallClockRunner(agent, None, run.clock, on_delivery)
    nodes = run.plan.robots + (1 if run.correcting else 0)  # type: ignore[attr-defined]
    accepts = INSPECTOR_ACCEPTS if run.scanning else ASSEMBLY_ACCEPTS
    runner.transport = signed_link(session, runner, run.me, key, KeySpace(run.assign.run_id, prefix),
                                   run.structure.tiles, nodes, accepts, stats, on_accepted)
    run.runner, run.transport = runner, runner.transport


def run_stats(run: RobotRun) -> dict:
    """The `stats` Event of a robot whose agent has ended (m3lab.runtime.events.RobotStats): its
    link's counters, which deliveries cannot give, the scanning robot's findings, the order check."""
    agent = run.runner.agent  # type: ignore[attr-defined]
    link = agent.link.stats
    record: dict = {"kind": "stats", "sent": {str(k): v for k, v in sorted(link.sent.items())}, "acks": link.acks,
                    "retransmissions": link.retransmissions, "broadcasts": link.broadcasts,
                    "unacked": len(agent.link.unacked)}
    if run.scanning:
        record.update(missing_found=[[t, tile] for t, tile in agent.missing_found],
                      awards=[[t, tile, run.ids.name(w)] for t, tile, w in agent.awards], patrols=agent.patrols)
    else:
        record.update(traded_to=sorted(agent.traded_to), order_violations=agent.order_violations)
    return record
