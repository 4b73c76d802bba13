"""The report's tables, computed from a run's events as the paper's section 6 lays them out.

- `initial_allocation`: Table 2, each robot's tiles in the order it is to place them;
- `allocation_updates`: Table 3, each robot's placements in time order with the tiles it had
  placed that were then found gone ("Removed tile X"), so the reallocation shows;
- `manipulation_times`: the figures behind Table 4, each robot's measured times per phase of a
  fetch-and-place (travel, align, pick, place) from its behaviour transitions, or, where a run
  has none (the discrete-event simulator, `m3lab team`), each placement's duration;
- `run_criteria`: Table 4's criteria from a run's summary, where it has them.
"""

from __future__ import annotations

import statistics
from collections.abc import Mapping
from dataclasses import dataclass

from m3lab.structure.model import Structure
from m3lab.viz.events import Allocation, BehaviourTransition, EventLog, TileChange

#: FetchAndPlace's states (m3lab.behaviours.cycle) grouped into the phases a cycle's time is spent in
PHASES: dict[str, tuple[str, ...]] = {
    "travel": ("to_cache", "backing_out", "to_structure"),
    "align": ("aligning_to_cache", "aligning_to_structure"),
    "pick": ("picking", "clearing"),
    "place": ("placing", "realigning"),
}
#: states of a tile that mean a placement it had is gone
GONE = frozenset({"missing", "taken-away", "fallen"})
#: Table 4's criteria: (summary key, label)
CRITERIA = (("structure_size", "Structure Size"), ("nodes_per_robot_mean", "Ave. # of nodes"),
            ("nodes_per_robot_std", "St. Dev. of # of nodes"), ("nodes_traded", "Total # of nodes traded"),
            ("wait_during_mean", "Ave. wait time during construction (s)"),
            ("wait_after_mean", "Ave. wait time after construction (s)"),
            ("completion_mean", "Ave. completion time (s)"), ("makespan", "Makespan (s)"),
            ("messages_sent", "# of messages sent"), ("violations", "Placements before their supports"))


def tile_name(structure: Structure | None, tile: int) -> str:
    """A tile's type as the paper's tables write it ("Long Rectangle")."""
    if structure is None or tile not in structure.tiles:
        return "Tile"
    return structure.tiles[tile].type.replace("_", " ").title()


def initial_allocation(events: EventLog, structure: Structure | None) -> dict[str, list[tuple[str, int]]]:
    """Table 2: robot -> [(tile type, tile id)] in build order, from the first allocations."""
    allocations = events.of(Allocation)
    if not allocations:
        return {}
    first = allocations[0].t
    return {a.robot: [(tile_name(structure, t), t) for t in a.tiles] for a in allocations if a.t == first}


@dataclass(frozen=True)
class UpdateRow:
    t: float
    robot: str
    text: str
    tile: int
    removed: bool


def allocation_updates(events: EventLog, structure: Structure | None) -> list[UpdateRow]:
    """Table 3: each placement a robot began (at its start), and, on the row of the robot that had
    placed it, each tile found gone ("Removed tile X", at the time it went)."""
    rows: list[UpdateRow] = []
    placed_by: dict[int, str] = {}
    for e in events.of(TileChange):
        if e.state == "building" and e.robot is not None:
            placed_by[e.tile] = e.robot
            rows.append(UpdateRow(e.t, e.robot, f"{tile_name(structure, e.tile)} {e.tile}", e.tile, False))
        elif e.state in GONE and e.tile in placed_by:
            rows.append(UpdateRow(e.t, placed_by.pop(e.tile), f"Removed tile {e.tile}", e.tile, True))
    return rows


@dataclass(frozen=True)
class PhaseTimes:
    """One robot's measured times (s) of one phase: the median over `n` and the range."""

    n: int
    median_s: float
    min_s: float
    max_s: float

    @classmethod
    def of(cls, values: list[float]) -> PhaseTimes | None:
        if not values:
            return None
        return cls(len(values), statistics.median(values), min(values), max(values))


def phase_spans(events: EventLog) -> list[tuple[str, str, float, float]]:
    """(robot, phase, start, end) of each FetchAndPlace state a robot went through, by time. A
    state's time runs from the transition into it (a transition with `source` "" starts the
    machine) to the one out of it."""
    spans = []
    entered: dict[tuple[str, str], tuple[str, float]] = {}
    phase_of = {state: phase for phase, states in PHASES.items() for state in states}
    for e in events.of(BehaviourTransition):
        if e.machine != "FetchAndPlace":
            continue
        key = (e.robot, e.machine)
        before = entered.get(key)
        if before is not None and before[0] == e.source and e.source in phase_of:
            spans.append((e.robot, phase_of[e.source], before[1], e.t))
        entered[key] = (e.target, e.t)
    return spans


def manipulation_times(events: EventLog) -> tuple[str, dict[str, dict[str, PhaseTimes | None]]]:
    """Each robot's times per phase: ("phases", robot -> phase -> times) from the FetchAndPlace
    transitions when the run has them (`phase_spans`), else ("placement", robot ->
    {"placement": times}) from its placements' start and end."""
    spans: dict[str, dict[str, list[float]]] = {}
    for robot, phase, t0, t1 in phase_spans(events):
        spans.setdefault(robot, {}).setdefault(phase, []).append(t1 - t0)
    if spans:
        return "phases", {r: {p: PhaseTimes.of(v.get(p, [])) for p in PHASES} for r, v in spans.items()}
    started: dict[int, tuple[str, float]] = {}
    durations: dict[str, list[float]] = {}
    for e in events.of(TileChange):
        if e.state == "building" and e.robot is not None:
            started[e.tile] = (e.robot, e.t)
        elif e.state in ("standing", "missing") and e.tile in started:
            robot, t0 = started.pop(e.tile)
            durations.setdefault(robot, []).append(e.t - t0)
    return "placement", {r: {"placement": PhaseTimes.of(v)} for r, v in durations.items()}


def run_criteria(summary: Mapping) -> list[tuple[str, float]]:
    """Table 4's criteria that the run's summary has, with their values."""
    return [(label, float(summary[key])) for key, label in CRITERIA
            if isinstance(summary.get(key), (int, float)) and not isinstance(summary.get(key), bool)]
