"""The simulator's lab timings: the structure's faces as zones (m3lab.sim.zones) and scans of
measured durations. Placements and scans take turns at a face as `m3lab robot` makes them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from m3lab.coordinator.methods import method_settings
from m3lab.errors import ConfigError
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.sim.engine import PlacementFaults, simulate
from m3lab.sim.network import NetworkSettings
from m3lab.sim.zones import FaceZones, ZoneQueues
from m3lab.structure.loader import load_structure


def test_zones_are_served_first_come_first_served_and_a_holder_of_several_takes_them_in_order() -> None:
    q = ZoneQueues(("back", "front"))
    assert q.ask("m3-1", ("front",))
    assert not q.ask("scanner", ("back", "front"))   # takes back, waits for front (keeping back)
    assert q.holder == {"back": "scanner", "front": "m3-1"}
    assert not q.ask("m3-2", ("front",))             # asked after the scanner: served after it
    assert q.release("m3-1") == ["scanner"]
    assert q.release("scanner") == ["m3-2"]
    assert q.release("m3-2") == [] and q.holder == {"back": None, "front": None}
    with pytest.raises(ValueError):
        q.ask("m3-1", ("front",)) and q.ask("m3-1", ("front",))


def test_a_time_at_the_face_below_zero_and_a_scan_of_no_time_are_refused() -> None:
    with pytest.raises(ConfigError, match="tile 3"):
        FaceZones(at_face_s={3: -1.0})
    with pytest.raises(ConfigError, match="scan's duration"):
        PlacementFaults(scan_durations_s=(5.0, 0.0))


def _run(zones: FaceZones | None, faults: PlacementFaults, work_s: float = 50.0, sink=None):  # type: ignore[no-untyped-def]
    structure = load_structure("testbed")
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, 2).plan
    agents = replace(method_settings("m3lab"), error_correction=True)
    return simulate(ctx, plan, {t: work_s for t in ctx.to_build}, 0, agents, NetworkSettings(), faults=faults,
                    zones=zones, record_log=True, sink=sink)


class _Scans:
    """A sink that keeps the placements, and the scans from the scanning robot's type-12 sends."""

    def __init__(self) -> None:
        self.placements: list[tuple[int, int, float, float]] = []

    def message(self, entry: dict) -> None:
        pass

    def placement(self, robot, tile, start, end, planned_owner, left_no_tile=False) -> None:  # type: ignore[no-untyped-def]
        self.placements.append((robot, tile, start, end))


def test_placements_at_one_face_never_overlap_and_wait_for_each_other() -> None:
    at_face = 20.0
    trace = _run(FaceZones(default_at_face_s=at_face), PlacementFaults(scan_s=1.0))
    faces = sorted((p.end - at_face, p.end) for p in trace.placements)
    assert all(b[0] >= a[1] - 1e-9 for a, b in zip(faces, faces[1:]))  # one robot at the face at a time
    free = _run(None, PlacementFaults(scan_s=1.0))
    assert trace.violations == 0 and max(p.end for p in trace.placements) > max(p.end for p in free.placements)
    waited = [p for p in trace.placements if p.end - p.start > 50.0 + 1e-9]
    assert waited, "two robots that share a face wait for it"


def test_a_scan_holds_every_face_for_its_measured_duration_and_no_placement_is_at_a_face_meanwhile() -> None:
    at_face, durations = 20.0, (12.0, 18.0, 24.0)
    sink = _Scans()
    trace = _run(FaceZones(default_at_face_s=at_face), PlacementFaults(scan_s=8.0, scan_durations_s=durations),
                 sink=sink)
    scanner = trace.inspector.me  # type: ignore[union-attr]
    seen = [e["t"] for e in trace.log if e["src"] == scanner and e["type"] == 12]
    # each scan's findings reach the robots after its duration: the first ones from the list, later ones scan_s
    holds = sorted((p.end - at_face, p.end) for p in trace.placements)
    first_sighting = min(seen)
    first_end = min(p.end for p in trace.placements)
    assert first_sighting >= first_end + durations[0] - 1e-6
    for t in seen:  # no placement was at the face while a scan held it: a sighting is never inside one
        assert not any(a + 1e-6 < t - 1.0 < b - 1e-6 for a, b in holds)
    assert trace.violations == 0 and len({p.tile for p in trace.placements}) == 12


def test_the_scan_list_is_used_in_order_then_scan_s() -> None:
    faults = PlacementFaults(scan_s=7.0, scan_durations_s=(1.0, 2.0))
    assert [faults.scan_time_s(k) for k in range(4)] == [1.0, 2.0, 7.0, 7.0]
    assert faults.longest_scan_s == 7.0


def test_without_zones_a_run_is_what_it_was() -> None:
    """The zones are a setting: a run without them is unchanged (the same placements, the same ends)."""
    a = _run(None, PlacementFaults(scan_s=10.0))
    b = _run(None, PlacementFaults(scan_s=10.0, scan_durations_s=()))
    assert [(p.robot, p.tile, p.start, p.end) for p in a.placements] == [(p.robot, p.tile, p.start, p.end)
                                                                          for p in b.placements]


def test_a_run_whose_scans_outlast_the_patrol_period_ends() -> None:
    _run(FaceZones(default_at_face_s=20.0), PlacementFaults(scan_s=75.0))


def test_a_scan_holds_the_faces_only_while_its_patrol_passes_them() -> None:
    """`m3lab robot`'s patrol holds a face only on the legs in front of it
    (m3lab.runtime.patrol_zones): placements hold the face while the patrol is on the other sides,
    and the run is shorter than with every face held for the whole scan."""
    held_to_end = _run(FaceZones(default_at_face_s=20.0), PlacementFaults(scan_s=30.0))
    windowed = _run(FaceZones(default_at_face_s=20.0, scan_faces_s=(8.0,) * 40, scan_faces_from_s=(10.0,) * 40),
                    PlacementFaults(scan_s=30.0))
    assert FaceZones(scan_faces_s=(8.0,), scan_faces_from_s=(10.0,)).scan_window(0, 30.0) == (10.0, 8.0)
    assert FaceZones(scan_faces_s=(10.0,)).scan_window(0, 30.0) == (0.0, 10.0)
    assert FaceZones(scan_faces_s=(10.0, 14.0)).scan_window(5, 30.0) == (0.0, 12.0)  # past them: the medians
    assert FaceZones().scan_window(0, 30.0) == (0.0, 30.0)
    assert FaceZones(scan_faces_s=(40.0,), scan_faces_from_s=(25.0,)).scan_window(0, 30.0) == (25.0, 5.0)
    assert windowed.violations == 0 and len({p.tile for p in windowed.placements}) == 12
    assert max(p.end for p in windowed.placements) < max(p.end for p in held_to_end.placements)


def test_a_scan_answers_for_the_tiles_that_stood_before_its_last_view_as_the_lab_patrol_does() -> None:
    """The lab's patrol says present a tile reported during it and seen by the views since
    (m3lab.behaviours.scanner): the simulator given each scan's inspection time after its views
    answers for the tiles standing by then, so what stands on them waits one scan less."""
    zones = FaceZones(default_at_face_s=10.0, scan_faces_s=(6.0,) * 40, scan_faces_from_s=(6.0,) * 40)
    asked_only = _run(zones, PlacementFaults(scan_s=20.0))
    late = _run(zones, PlacementFaults(scan_s=20.0, scan_inspect_s=(1.0,)))
    for trace in (asked_only, late):
        assert trace.violations == 0 and len({p.tile for p in trace.placements}) == 12
    assert max(p.end for p in late.placements) < max(p.end for p in asked_only.placements)
    assert PlacementFaults(scan_inspect_s=(1.0, 3.0)).late_answers_before(7, 50.0) == 48.0   # past them: the median
    assert PlacementFaults().late_answers_before(0, 50.0) is None
