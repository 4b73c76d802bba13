"""The discrete-event simulator against a lab run: the same plan, the lab's measured times.

Issue 16: "the discrete-event simulator, given the demo's measured placement durations, gives the
same allocation and a completion time within 10 % of the demo's". The run log of a lab run holds
each placement (robot, tile, start, end on one clock) and every message the agents were handed.
This module plans the structure as `m3lab run` did (m3lab.runtime.operator: the paper's expected
times, the lab's assembly robots), runs the agents with the run's settings (error correction
when a scanning robot took part: a tile is built only on supports it has seen), and compares who
built each tile and when the last placement ended.

A placement measured on a lab holds more than the robot's work: its wait for the structure's face,
which the other assembly robot or the scanning robot held (m3lab.runtime.robot: one face for the
testbed, held by the scanning robot while its patrol passes it). Given those durations
as they are, the simulator would count the waits twice where it makes them and miss them where it
does not. So `lab_times` takes the lab's own times apart, and the simulator makes the waits itself
with `m3lab.sim.zones.FaceZones`. `m3lab run` logs each zone a robot got (when it asked, when it
held it) and each scan (when its patrol first asked for a face and last freed one, its
findings): from those lines each tile's face, its work alone (start to asking for the face) and
its time at the face (holding it to the end), and each scan's time alone, holding the faces and
in all (less its waits for them), are measured. A log without them (written before they were, as the demo b8's) is
estimated from its placements and messages alone:
- the face is freed when a placement ends (the robot backs away first) and when a scan ends, which
  is when the scanning robot's findings (types 12, 13) are delivered;
- a placement that a freeing fell inside waited for the face and got it then: its time at the face
  is its end less that moment; every tile's time at the face is the median of these (a scan that
  found nothing to say frees the face unseen, and would make one of them look long);
- a placement that nothing freed the face inside did not wait: its duration is all work, and less
  the time at the face, its work alone (driving to its cache, picking); a placement that may have
  waited is given the median work alone plus the time at the face (at most its duration);
- a scan holds the faces from the last freeing before its findings to them: its duration.
The simulator is then given each tile's work (alone, then at the face), the face, and each scan's
duration in order (later scans: their median), with its window at the faces and its inspection
after its last view: a tile that stood before that view is answered too, as the lab's patrol
says present a tile reported during it and seen by the views since.

And it is given the run's faults (`run_faults`), from the simulated lab's event log beside the run
log (`world.jsonl`, written by `m3lab fake lab --log`; absent on a real lab): each tile taken away,
at its time on the run's clock, and each tile placed more than once that was not taken away, whose
first placement left nothing (it fell: put onto a support taken away since it was seen).
"""

from __future__ import annotations

import logging
import statistics
from dataclasses import dataclass
from pathlib import Path

from m3lab.coordinator.messages import MsgType

#: the scanning robot's findings, sent at the end of a scan
FINDINGS = (int(MsgType.SENSED_PRESENT), int(MsgType.MISSING))
#: deliveries of one scan's findings to the robots arrive within this of each other
SAME_SCAN_S = 1.0
#: a freeing of the face this close to a placement's start is the robot's own previous placement
OWN_END_S = 0.5


@dataclass(frozen=True)
class LabTimes:
    """A lab run's times taken apart (`lab_times`)."""

    work_s: dict[int, float]      # each tile's first placement without its wait for the face
    at_face_s: dict[int, float]   # the part of it at the face (the end of it)
    face_of: dict[int, str]       # the face each tile was placed from (measured only)
    scans_s: tuple[float, ...]    # each scan's time holding the faces, in order
    measured: bool                # from the log's zone and scan lines; else estimated (see the module)
    scan_faces_s: tuple[float, ...] = ()        # each scan's time holding the faces
    scan_faces_from_s: tuple[float, ...] = ()   # each scan's time before its patrol asked for them
    scan_inspect_s: tuple[float, ...] = ()      # each scan's inspection after its last view (() : not logged)

    def alone_s(self) -> float:
        """The median work before the face (driving to the cache, picking)."""
        return statistics.median(self.work_s[t] - self.at_face_s[t] for t in self.work_s) if self.work_s else 0.0

    def at_face_median_s(self) -> float:
        return statistics.median(self.at_face_s.values()) if self.at_face_s else 0.0


class _Placements:
    """The simulator's sink (RunLogWriter's calls): each placement as it ends, kept even when the
    run, every tile placed, fails to end (the ending check raises after the placements)."""

    def __init__(self) -> None:
        self.done: list[tuple[int, int, float]] = []   # (robot, tile, end)

    def message(self, entry: dict) -> None:
        pass

    def placement(self, robot: int, tile: int, start: float, end: float, planned_owner: int,
                  left_no_tile: bool = False) -> None:
        self.done.append((robot, tile, end))


def _first_placements(log) -> dict[int, dict]:  # type: ignore[no-untyped-def]
    first: dict[int, dict] = {}
    for p in sorted(log.placements, key=lambda p: p["start"]):
        first.setdefault(int(p["tile"]), p)
    return first


def scan_ends(log) -> list[float]:  # type: ignore[no-untyped-def]
    """When each scan that found something ended: its findings' first delivery."""
    times = sorted(float(m["t"]) for m in log.messages if m["src"] == log.ids.scanner and int(m["type"]) in FINDINGS)
    ends: list[float] = []
    for t in times:
        if not ends or t - ends[-1] > SAME_SCAN_S:
            ends.append(t)
    return ends


def lab_times(log) -> LabTimes:  # type: ignore[no-untyped-def]
    """The lab's times from its run log: measured, from its zone and scan lines (`m3lab run` writes
    them since they were added), else estimated from its placements and messages (the rules in the
    module's docstring)."""
    return measured_times(log) or estimated_times(log)


def measured_times(log) -> LabTimes | None:  # type: ignore[no-untyped-def]
    """From the zone and scan lines: each tile's face, when its robot asked for the face and when it
    got it, and each scan from the faces held to its end. None when a tile's face line is missing."""
    first = _first_placements(log)
    work, at_face, face_of = {}, {}, {}
    for tile, p in first.items():
        start, end = float(p["start"]), float(p["end"])
        held = [z for z in log.zones if z["robot"] == p["robot"] and str(z["zone"]).startswith("face-")
                and start - OWN_END_S <= float(z["held"]) <= end]
        if not held:
            return None
        zone = held[-1]
        at_face[tile] = end - float(zone["held"])
        work[tile] = max(0.0, float(zone["asked"]) - start) + at_face[tile]
        face_of[tile] = str(zone["zone"]).removeprefix("face-")
    scans, faces, faces_from = [], [], []
    inspect = tuple(float(s["end"]) - float(s["views_taken"]) for s in log.scans if s.get("views_taken") is not None)
    for s in log.scans:
        start, end = float(s["start"]), float(s["end"])
        if s.get("faces_asked") is None:  # every face held from its start (an older log) or to it
            scans.append(end - start)
            faces.append(float(s["faces_freed"] if s.get("faces_freed") is not None else end) - start)
            faces_from.append(0.0)
            continue
        # its patrol's waits for the faces, which the simulator makes itself
        wait = sum(float(z["held"]) - float(z["asked"]) for z in log.zones if z["robot"] == s["robot"]
                   and str(z["zone"]).startswith("face-") and start <= float(z["held"]) <= end)
        scans.append(end - start - wait)
        faces_from.append(float(s["faces_asked"]) - start)
        faces.append(max(0.0, float(s["faces_freed"]) - float(s["faces_asked"]) - wait))
    return LabTimes(work, at_face, face_of, tuple(scans), measured=True, scan_faces_s=tuple(faces),
                    scan_faces_from_s=tuple(faces_from),
                    scan_inspect_s=inspect if len(inspect) == len(log.scans) else ())


def estimated_times(log) -> LabTimes:  # type: ignore[no-untyped-def]
    """From the placements and the scanning robot's findings alone (a log without zone lines)."""
    first = _first_placements(log)
    ends = scan_ends(log)
    freed = sorted([float(p["end"]) for p in log.placements] + ends)
    waited: dict[int, float] = {}
    for tile, p in first.items():
        inside = [t for t in freed if float(p["start"]) + OWN_END_S < t < float(p["end"])]
        if inside:
            waited[tile] = max(inside)
    if not waited:  # nobody ever waited: the face never mattered
        at_face = 0.0
    else:
        at_face = statistics.median(float(first[t]["end"]) - w for t, w in waited.items())
    duration = {t: float(p["end"]) - float(p["start"]) for t, p in first.items()}
    alone_free = [duration[t] - at_face for t in first if t not in waited]
    alone = statistics.median(alone_free) if alone_free else 0.0
    # a placement that did not wait is all work; one that did, the usual work (never more than it took)
    work = {t: min(duration[t], alone + at_face) if t in waited else duration[t] for t in first}
    scans = []
    for end in ends:
        before = [t for t in freed if t < end - SAME_SCAN_S]
        scans.append(end - max(before) if before else end)
    return LabTimes(work, {t: min(at_face, work[t]) for t in work}, {}, tuple(scans), measured=False)


def run_faults(log, world_log: Path):  # type: ignore[no-untyped-def]
    """The take-aways and failed first placements of a run on the simulated lab (module docstring).
    The World's clock starts before the run's: its take-away times are moved onto the run's by the
    median gap between a tile's release and its placement's end (the robot backs away between)."""
    import json

    from m3lab.sim.takeaway import TakeAwaySpec

    if not world_log.exists():
        return TakeAwaySpec(), frozenset()
    events = [json.loads(line) for line in world_log.read_text().splitlines() if line.strip()]
    first = _first_placements(log)
    released = {}
    for e in events:
        if e.get("event") == "Release" and e.get("state") == "standing" and e.get("tile_id") is not None:
            released.setdefault(int(e["tile_id"]), float(e["time_s"]))
    gaps = [released[t] - float(p["end"]) for t, p in first.items() if t in released]
    offset = statistics.median(gaps) if gaps else 0.0
    taken = tuple((int(e["tile_id"]), max(0.0, float(e["time_s"]) - offset)) for e in events
                  if e.get("event") == "TakenAway")
    placed: dict[int, int] = {}
    for p in log.placements:
        placed[int(p["tile"])] = placed.get(int(p["tile"]), 0) + 1
    fell = frozenset(t for t, n in placed.items() if n > 1 and t not in {tile for tile, _ in taken})
    return TakeAwaySpec(named=taken) if taken else TakeAwaySpec(), fell


def simulator_comparison(log_path: Path, seed: int = 0) -> dict:
    """`{"compared", "allocation_same", "differing_tiles", "demo_completion_s", "sim_completion_s",
    "completion_difference", ...}` for the run logged at `log_path`: on a lab run, the simulator
    with the lab's faces and scans (`lab_times`), and `durations_only`, the simulator given the
    measured placement durations alone (zone waits inside them, no face shared)."""
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.runtime.robot_run import agent_settings
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.sim.engine import PlacementFaults, SimulationError, simulate
    from m3lab.sim.network import NetworkSettings
    from m3lab.sim.runlog import read_run_log
    from m3lab.sim.zones import FaceZones
    from m3lab.structure.loader import load_structure

    log = read_run_log(log_path)
    ids = log.ids
    structure = load_structure(log.settings["structure"])
    first = _first_placements(log)
    missing = sorted(set(structure.to_build()) - set(first))
    if missing:
        return {"compared": False, "why": f"the demo placed no tile {missing}"}
    demo_builder = {t: str(p["robot"]) for p in log.placements for t in [int(p["tile"])]}
    measured = {t: float(p["end"]) - float(p["start"]) for t, p in first.items()}
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, len(ids.assembly)).plan
    s = log.settings
    on_lab = s.get("runner") == "lab"
    agents = agent_settings(str(s.get("method") or "m3lab"), bool(on_lab and s.get("error_correction", True)),
                            s.get("split"), s.get("built_batch"), bool(s.get("no_trading", False)))
    demo_end = max(float(p["end"]) for p in log.placements)

    def run(actual: dict[int, float], faults: PlacementFaults | None, zones: FaceZones | None) -> dict:
        placements = _Placements()
        ending = ""
        try:
            simulate(ctx, plan, actual, seed, agents, NetworkSettings(), faults=faults, zones=zones, sink=placements)
        except SimulationError as exc:
            if len({t for _, t, _ in placements.done}) < len(first):
                raise
            ending = str(exc)  # every tile placed, and then the run did not end: said, not hidden
        builder = {tile: ids.name(robot) for robot, tile, _ in placements.done}
        end = max(e for _, _, e in placements.done)
        ends: dict[int, float] = {}
        for _, tile, e in placements.done:
            ends.setdefault(tile, e)  # a tile's first placement, as the lab's
        return {"allocation_same": builder == demo_builder, "sim_ended": not ending, "sim_ending_problem": ending,
                "differing_tiles": sorted(t for t in first if builder.get(t) != demo_builder.get(t)),
                "sim_allocation": {r: sorted(t for t, b in builder.items() if b == r) for r in ids.assembly},
                "sim_completion_s": end,
                "tile_ends_s": {str(t): [float(first[t]["end"]), ends.get(t)] for t in sorted(first)},
                "completion_difference": (end - demo_end) / demo_end if demo_end > 0 else None}

    out = {"compared": True, "demo_completion_s": demo_end,
           "demo_allocation": {r: sorted(t for t, b in demo_builder.items() if b == r) for r in ids.assembly}}
    if not (on_lab and agents.error_correction):
        return {**out, **run(measured, None, None), "model": "durations"}
    times = lab_times(log)
    take_away, fell = run_faults(log, log_path.parent / "world.jsonl")
    faults = PlacementFaults(scan_s=statistics.median(times.scans_s) if times.scans_s else 10.0,
                             scan_durations_s=times.scans_s, take_away=take_away or PlacementFaults().take_away,
                             first_fails=fell, scan_inspect_s=times.scan_inspect_s)
    zones = FaceZones(at_face_s=times.at_face_s, face_of=times.face_of, scan_faces_s=times.scan_faces_s,
                      scan_faces_from_s=times.scan_faces_from_s)
    durations_only = run(measured, PlacementFaults(), None)
    return {**out, **run(times.work_s, faults, zones), "model": "faces and scans",
            "times": "measured" if times.measured else "estimated",
            "at_face_s": times.at_face_median_s(), "alone_s": times.alone_s(), "scans_s": list(times.scans_s),
            "taken_away": [list(x) for x in faults.take_away.named], "first_placement_fell": sorted(fell),
            "work_s": {str(t): v for t, v in sorted(times.work_s.items())},
            "durations_only": {k: durations_only[k] for k in
                               ("allocation_same", "differing_tiles", "sim_completion_s", "completion_difference", "sim_ended")}}


#: what `m3lab demo` and bench/bench_demo.py show of the comparison
SUMMARY_KEYS = ("compared", "why", "model", "allocation_same", "differing_tiles", "demo_completion_s",
                "sim_completion_s", "completion_difference", "sim_ended")


def comparison_summary(log_path: Path, seed: int = 0) -> dict:
    """The comparison's main figures for a run log, or `{"compared": False, "why"}` when it cannot be made
    (a run cut short before every tile was placed, a log that does not read)."""
    from m3lab.errors import M3labError

    try:
        full = simulator_comparison(log_path, seed)
    except M3labError as exc:
        return {"compared": False, "why": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a demo's figures are never lost to this one: it says why
        logging.getLogger(__name__).warning("the simulator's comparison failed", exc_info=True)
        return {"compared": False, "why": f"{type(exc).__name__}: {exc}"}
    return {k: full[k] for k in SUMMARY_KEYS if k in full}


def describe(summary: dict) -> str:
    """One line for a terminal."""
    if not summary.get("compared"):
        return f"simulator: not compared ({summary.get('why', 'no run log')})"
    same = "the same" if summary["allocation_same"] else f"differs in tiles {summary['differing_tiles']}"
    ended = "" if summary.get("sim_ended", True) else " (then the simulated run did not end either)"
    return (f"simulator ({summary['model']}): allocation {same}, completion {summary['sim_completion_s']:.0f} s "
            f"against the lab's {summary['demo_completion_s']:.0f} s ({100 * summary['completion_difference']:+.1f} %){ended}")
