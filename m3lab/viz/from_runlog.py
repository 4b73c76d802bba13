"""A run log's lines (m3lab.sim.runlog) as the event stream, as they come or after the run.

What a run log says becomes: each robot's planned tiles (`Allocation`, and the tiles `planned`),
each placement (the tile `building` from its start, then `standing`, or `missing` when it left
no tile), the scanning robot's findings (a standing tile reported missing, type 13, turns
`missing`; an award, type 15, gives the tile to its winner), each robot's state (placing a
tile, idle) and every line itself (`RunMessage`). A take-away the simulator made is given by
its time (`taken_away`); a log alone does not record it, so replayed from a log a taken tile
turns `missing` when the scanning robot reports it. A run log has no poses, scans or images:
the discrete-event simulator and `m3lab team` move no robot.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping

from m3lab.coordinator.messages import MsgType
from m3lab.ids import RobotIds
from m3lab.sim.runlog import RunLog, message_line, placement_line
from m3lab.structure.model import Structure
from m3lab.viz.events import Allocation, EventSink, RobotState, RunMessage, TileChange


class RunLogEvents:
    """Turns run-log lines into events on `sink`. Call `start` with the preplan first, then
    `line` for each line (or, as a run's sink, `message` / `placement` with robots as indices,
    as m3lab.sim.runlog.RunLogWriter takes them). With `tiles_from_log` False the tiles' states
    come from elsewhere (a simulated lab's truth, m3lab.viz.from_world): the log then gives
    the allocation, each placement's start (`building`, by whom), the robots' states and the
    lines; where a tile ends up, and what goes, is the truth's to say."""

    def __init__(self, sink: EventSink, ids: RobotIds, structure: Structure, tiles_from_log: bool = True) -> None:
        self.sink = sink
        self.tiles_from_log = tiles_from_log
        self.ids = ids
        self.structure = structure
        self.state: dict[int, str] = {}
        self._lock = threading.RLock()

    def _tile(self, t: float, tile: int, state: str, robot: str | None = None, said: bool = False) -> None:
        """A tile's state by the log; `said` events are the log's own (the plan, a placement's
        start), the others judge the world and are left to the truth without `tiles_from_log`."""
        self.state[tile] = state
        if self.tiles_from_log or said:
            self.sink.emit(TileChange(t, tile, state, robot))  # type: ignore[arg-type]

    def start(self, plan_order: Mapping[str, Iterable[int]], t: float = 0.0) -> None:
        """The preplan: each robot's tiles in the order it is to build them; tiles laid
        beforehand stand from the start."""
        for tile in sorted(self.structure.prebuilt):
            self._tile(t, tile, "standing")
        for robot, tiles in plan_order.items():
            tiles = tuple(tiles)
            self.sink.emit(Allocation(t, robot, tiles))
            for tile in tiles:
                self._tile(t, tile, "planned", robot, said=True)
            self.sink.emit(RobotState(t, robot, "idle"))

    def line(self, line: dict) -> None:
        """One line of a run log (robots by id); the head and summary lines carry no event."""
        kind = line.get("kind")
        if kind == "message":
            self._message(line)
        elif kind == "placement":
            self._placement(line)

    def _message(self, line: dict) -> None:
        t = float(line["t"])
        self.sink.emit(RunMessage(t, line))
        kind, data = int(line["type"]), line.get("data") or []
        if kind == MsgType.MISSING and data and self.state.get(data[0]) == "standing":
            self._tile(t, int(data[0]), "missing")
        elif kind == MsgType.AWARD and len(data) >= 3 and self.state.get(data[0]) != "planned":
            winner = self.ids.name(int(data[2]))
            self.sink.emit(Allocation(t, winner, (int(data[0]),)))
            self._tile(t, int(data[0]), "planned", winner)

    def _placement(self, line: dict) -> None:
        robot, tile = str(line["robot"]), int(line["tile"])
        start, end = float(line["start"]), float(line["end"])
        self._tile(start, tile, "building", robot, said=True)
        self.sink.emit(RobotState(start, robot, "placing", tile))
        self._tile(end, tile, "missing" if line.get("left_no_tile") else "standing", robot)
        self.sink.emit(RobotState(end, robot, "idle"))
        self.sink.emit(RunMessage(end, line))

    def taken_away(self, t: float, tile: int) -> None:
        """The world took `tile` away at `t` (the simulator's truth)."""
        self._tile(t, tile, "taken-away")

    # a run's sink, as RunLogWriter is one: robots as indices; a team's robots call from their threads
    def message(self, entry: dict) -> None:
        with self._lock:
            self._message(message_line(self.ids, entry))

    def placement(self, robot: int, tile: int, start: float, end: float, planned_owner: int,
                  left_no_tile: bool = False) -> None:
        with self._lock:
            self._placement(placement_line(self.ids, robot, tile, start, end, planned_owner, left_no_tile))

    def summary(self, result: dict) -> None:
        pass


class RunSinks:
    """Several run sinks as one (a run log and the views): each delivery, placement and summary to each."""

    def __init__(self, *sinks) -> None:  # type: ignore[no-untyped-def]
        self.sinks = [s for s in sinks if s is not None]

    def message(self, entry: dict) -> None:
        for s in self.sinks:
            s.message(entry)

    def placement(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        for s in self.sinks:
            s.placement(*args, **kwargs)

    def summary(self, result: dict) -> None:
        for s in self.sinks:
            s.summary(result)


def plan_order(plan, ids: RobotIds) -> dict[str, list[int]]:
    """A Plan's build order per robot, keyed by robot id (the rows of the paper's Table 2)."""
    return {ids.name(r): list(plan.order.get(r) or plan.tiles_of(r)) for r in range(plan.robots)}


def replan(log: RunLog, structure: Structure) -> dict[str, list[int]]:
    """The preplan a logged run started from, made again from its settings (planning is
    deterministic: the structure, the robots and the build-time distribution decide it)."""
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times

    dist = BuildTimeDistribution.parse(log.settings["build_time"])
    ctx = PlanningContext.of(structure, expected_times(structure, dist))
    return plan_order(make_plan(ctx, int(log.settings["robots"])).plan, log.ids)


def feed_run_log(events: RunLogEvents, log: RunLog, order: Mapping[str, Iterable[int]],
                 taken: Iterable[tuple[float, int]] = ()) -> None:
    """A whole run log, in time order, onto `events`: the preplan, then deliveries, placements
    and take-aways (time, tile) merged by time."""
    events.start(order)
    timed: list[tuple[float, int, object]] = []
    timed += [(float(m["t"]), 1, m) for m in log.messages]
    timed += [(float(p["start"]), 2, p) for p in log.placements]
    timed += [(float(t), 0, int(tile)) for t, tile in taken]
    for t, _, item in sorted(timed, key=lambda x: (x[0], x[1])):
        if isinstance(item, int):
            events.taken_away(t, item)
        else:
            events.line(item)


def feed_sim_run(events: RunLogEvents, settings: dict, result: dict, trace, plan, faults, seed: int) -> None:
    """A finished run of the discrete-event simulator (m3lab.sim.run.run) onto `events`: its run
    log, with the placements that left no tile (`faults`, a PlacementFaults, decides each from
    the seed, the tile and the attempt) and the moments the world took tiles away, which only
    the simulator knows."""
    attempts: dict[int, int] = {}
    missed = []
    for p in sorted(trace.placements, key=lambda p: p.start):
        attempts[p.tile] = attempts.get(p.tile, 0) + 1
        if faults.leaves_nothing(seed, p.tile, attempts[p.tile]):
            missed.append((p.tile, p.start))
    log = RunLog.recorded(settings, result, trace.log, ((p.robot, p.tile, p.start, p.end) for p in trace.placements),
                          trace.initial_owner, missed)
    feed_run_log(events, log, plan_order(plan, log.ids), taken=trace.taken)
