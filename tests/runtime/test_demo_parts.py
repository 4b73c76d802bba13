"""The demo's own parts that need no simulated lab: the truth read from a World log, fewer robots."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from m3lab.errors import ConfigError
from m3lab.runtime.demo import EXAMPLE_LAB, lab_with_robots, truth


def test_the_truth_counts_what_stands_at_the_end(tmp_path: Path) -> None:
    events = [{"event": "Release", "time_s": 10, "robot_id": "m3-1", "tile_id": 3, "state": "standing",
               "error_xy_m": 0.004, "error_yaw_rad": 0.01, "reason": ""},
              {"event": "Release", "time_s": 12, "robot_id": "m3-2", "tile_id": 7, "state": "standing",
               "error_xy_m": 0.010, "error_yaw_rad": 0.0, "reason": ""},
              {"event": "TakenAway", "time_s": 20, "tile_id": 7},
              {"event": "Release", "time_s": 25, "robot_id": "m3-2", "tile_id": None, "state": "floor",
               "error_xy_m": None, "error_yaw_rad": None, "reason": "fell"},
              {"event": "NearMiss", "time_s": 26, "robot_ids": ["m3-1", "m3-2"], "gap_m": 0.03},
              {"event": "Collision", "time_s": 27, "robot_ids": ["m3-1", "m3-2"]}]
    log = tmp_path / "world.jsonl"
    log.write_text("".join(json.dumps(e) + "\n" for e in events))
    t = truth(log)
    assert t["standing_ids"] == [3] and t["near_misses"] == 1 and t["collisions"] == 1
    assert t["placement_error_max_m"] == 0.010


def test_fewer_robots_keep_the_scanning_robot_and_their_park_poses(tmp_path: Path) -> None:
    doc = yaml.safe_load(lab_with_robots(EXAMPLE_LAB, 1, tmp_path).read_text())
    assert [r["id"] for r in doc["robots"]] == ["m3-1", "scanner"] and set(doc["park_poses"]) == {"m3-1", "scanner"}
    with pytest.raises(ConfigError, match="--robots 3"):
        lab_with_robots(EXAMPLE_LAB, 3, tmp_path)


def test_the_simulator_given_a_runs_own_durations_gives_its_allocation_and_completion(tmp_path: Path) -> None:
    """The comparison's own check: a simulated run's log, fed back, is reproduced exactly; a log
    short of tiles is said to be so, not compared."""
    import subprocess

    from m3lab.runtime.demo_sim import simulator_comparison
    from m3lab.runtime.simlab import CLI

    log = tmp_path / "sim.jsonl"
    subprocess.run([*CLI, "sim", "--structure", "testbed", "--robots", "2", "--log", str(log)], check=True,
                   capture_output=True, timeout=120)
    same = simulator_comparison(log)
    assert same["allocation_same"] and same["completion_difference"] == pytest.approx(0.0, abs=1e-9)
    lines = log.read_text().splitlines()
    short = tmp_path / "short.jsonl"
    short.write_text("\n".join(x for x in lines if '"tile": 14' not in x) + "\n")
    assert simulator_comparison(short) == {"compared": False, "why": "the demo placed no tile [14]"}


def test_the_localization_error_judges_each_pose_by_the_picture_nearest_its_stamp(tmp_path: Path) -> None:
    from m3lab.runtime.demo import localization

    (tmp_path / "truth.jsonl").write_text("".join(json.dumps({"stamp": t, "robots": {"m3-1": [t, 0.0, 0.0]}}) + "\n"
                                                  for t in (100.0, 100.1, 100.2)))
    (tmp_path / "localizer.jsonl").write_text(
        json.dumps({"robot": "m3-1", "stamp": 100.1, "seen": True, "x": 100.102, "y": 0.0, "yaw": 0.0}) + "\n"
        + json.dumps({"robot": "m3-1", "stamp": 100.2, "seen": True, "x": 100.2, "y": 0.001, "yaw": 0.0}) + "\n"
        + '{"robot": "m3-1", "sta')   # a line torn by the localizer's end
    loc = localization(tmp_path)
    assert loc["samples"] == 2 and loc["position_error_max_m"] == pytest.approx(0.002)


def test_a_lab_runs_faces_and_scans_are_taken_from_its_log_and_the_simulator_reproduces_it(tmp_path: Path) -> None:
    """A lab run played by the simulator with faces and scans of its own (m3lab.sim.zones), logged
    as `m3lab run` logs one (robots by id, only placements and deliveries): its times are taken
    apart again from the log alone, and the comparison finds the same allocation and completion."""
    from dataclasses import replace

    from m3lab.coordinator.methods import method_settings
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.runtime.demo_sim import lab_times, simulator_comparison
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.sim.engine import PlacementFaults, simulate
    from m3lab.sim.network import NetworkSettings
    from m3lab.sim.runlog import RunLogWriter, read_run_log
    from m3lab.sim.zones import FaceZones
    from m3lab.structure.loader import load_structure

    structure = load_structure("testbed")
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, 2).plan
    settings = {"runner": "lab", "structure": "testbed", "robots": 2, "method": "m3lab", "lab": "lab.yaml",
                "robot_ids": {"assembly": ["m3-1", "m3-2"], "scanner": "scanner"}, "run_id": "r",
                "error_correction": True}
    path = tmp_path / "lab-run.jsonl"
    with RunLogWriter(path, settings) as writer:
        simulate(ctx, plan, {t: 50.0 for t in ctx.to_build}, 0, replace(method_settings("m3lab"), error_correction=True),
                 NetworkSettings(), faults=PlacementFaults(scan_s=25.0), zones=FaceZones(default_at_face_s=20.0),
                 sink=writer)
    times = lab_times(read_run_log(path))
    assert not times.measured  # no zone lines: estimated from the placements and the findings
    assert times.at_face_median_s() == pytest.approx(20.0, abs=0.1) and times.alone_s() == pytest.approx(30.0, abs=0.1)
    assert times.scans_s and all(s == pytest.approx(25.0, abs=0.1) for s in times.scans_s)
    same = simulator_comparison(path)
    assert same["model"] == "faces and scans" and same["allocation_same"] and same["sim_ended"]
    assert same["completion_difference"] == pytest.approx(0.0, abs=0.005)
    assert same["durations_only"]["completion_difference"] < -0.05  # the waits counted as work, no face shared


def test_the_operator_pairs_the_robots_zone_and_scan_events_into_log_lines() -> None:
    """zone_wait + zone -> a zone line (asked, held); zone alone -> asked = held; scan_start + scan ->
    a scan line; on the run's clock (each robot's offset); another robot's record is refused."""
    from m3lab.ids import RobotIds
    from m3lab.runtime.control import Event
    from m3lab.runtime.events import Rebase
    from m3lab.runtime.tracker import RunTracker

    ids = RobotIds.from_names(["m3-1", "m3-2"], "scanner")
    tracker = RunTracker(ids, ("m3-1", "m3-2", "scanner"), "run", {}, rebase=Rebase({"m3-1": 1.0, "scanner": 2.0}))

    def event(robot: str, **record) -> dict | None:  # type: ignore[no-untyped-def]
        return tracker.on_event(Event(robot=robot, run_id="run", record={"robot": robot, **record}))

    assert event("m3-1", kind="zone_wait", zone="face-front", t=10.0, holders_ids=["scanner"]) is None
    assert event("m3-1", kind="zone", zone="face-front", t=30.0) == {
        "kind": "zone", "robot": "m3-1", "zone": "face-front", "asked": 11.0, "held": 31.0}
    assert event("m3-1", kind="zone", zone="cache-a", t=40.0)["asked"] == 41.0
    assert event("scanner", kind="scan_start", tiles=[3, 7], t=50.0) is None
    assert event("scanner", kind="scan", sensed=[[3, 1], [7, 1]], t=125.0) == {
        "kind": "scan", "robot": "scanner", "tiles": [3, 7], "start": 52.0, "end": 127.0}
    assert event("scanner", kind="scan", sensed=[], t=130.0) is None   # no start heard: nothing to say
    assert event("scanner", kind="scan_start", tiles=[3], t=140.0) is None
    assert event("scanner", kind="scan", sensed=[[3, 1]], t=160.0, faces_freed=150.0)["faces_freed"] == 152.0
    bad = tracker.on_event(Event(robot="m3-2", run_id="run", record={"kind": "zone", "robot": "m3-1", "zone": "x",
                                                                   "t": 1.0}))
    assert bad is None and tracker.bad_events == 1 and len(tracker.timings) == 4


def test_measured_zone_and_scan_lines_give_each_tiles_face_work_and_the_scans(tmp_path: Path) -> None:
    """A lab log with zone and scan lines is read back (m3lab.sim.runlog) and its times are measured,
    not estimated: work = start to asking for the face + the time holding it; scans end - start."""
    from m3lab.runtime.demo_sim import lab_times
    from m3lab.sim.runlog import read_run_log

    head = {"kind": "run", "log_version": 1, "m3lab": "", "settings": {
        "runner": "lab", "structure": "testbed", "robots": 2, "method": "m3lab", "lab": "lab.yaml", "run_id": "r",
        "robot_ids": {"assembly": ["m3-1", "m3-2"], "scanner": "scanner"}}}
    lines = [head,
             {"kind": "zone", "robot": "m3-1", "zone": "cache-a", "asked": 0.0, "held": 0.0},
             {"kind": "zone", "robot": "m3-1", "zone": "face-front", "asked": 20.0, "held": 20.0},
             {"kind": "placement", "robot": "m3-1", "tile": 3, "start": 0.0, "end": 50.0, "planned_owner": "m3-1"},
             {"kind": "zone", "robot": "m3-2", "zone": "face-left", "asked": 18.0, "held": 50.0},
             {"kind": "placement", "robot": "m3-2", "tile": 7, "start": 0.0, "end": 85.0, "planned_owner": "m3-2"},
             {"kind": "scan", "robot": "scanner", "tiles": [3], "start": 85.0, "end": 160.0}]
    path = tmp_path / "lab.jsonl"
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    log = read_run_log(path)
    assert len(log.zones) == 3 and len(log.scans) == 1 and len(log.placements) == 2
    times = lab_times(log)
    assert times.measured and times.face_of == {3: "front", 7: "left"}
    assert times.at_face_s == {3: 30.0, 7: 35.0} and times.work_s == {3: 50.0, 7: 53.0}
    assert times.scans_s == (75.0,)
    torn = tmp_path / "bad.jsonl"
    torn.write_text(json.dumps(head) + "\n" + json.dumps({"kind": "zone", "robot": "m3-1", "zone": "x"}) + "\n")
    with pytest.raises(ConfigError, match="line 2"):
        read_run_log(torn)


def test_the_simulator_is_given_the_runs_take_aways_and_falls_from_the_simulated_labs_log(tmp_path: Path) -> None:
    """Tile 8 taken away at 250 s of the World's clock, which runs 3 s ahead of the run's (each
    release is 3 s after its placement's end there); tile 14 placed twice, not taken: it fell."""
    from types import SimpleNamespace

    from m3lab.runtime.demo_sim import run_faults

    placements = [{"robot": "m3-1", "tile": 3, "start": 0.0, "end": 14.0}, {"robot": "m3-2", "tile": 8, "start": 0.0, "end": 20.0},
                  {"robot": "m3-2", "tile": 14, "start": 20.0, "end": 40.0}, {"robot": "m3-1", "tile": 14, "start": 300.0, "end": 330.0},
                  {"robot": "m3-1", "tile": 8, "start": 260.0, "end": 290.0}]
    world = tmp_path / "world.jsonl"
    world.write_text("\n".join(json.dumps(e) for e in [
        {"event": "Release", "time_s": 17.0, "tile_id": 3, "state": "standing"},
        {"event": "Release", "time_s": 23.0, "tile_id": 8, "state": "standing"},
        {"event": "Release", "time_s": 43.0, "tile_id": None, "state": "floor"},
        {"event": "TakenAway", "time_s": 250.0, "tile_id": 8}]) + "\n")
    take_away, fell = run_faults(SimpleNamespace(placements=placements), world)
    assert take_away.named == ((8, 247.0),) and fell == {14}
    nothing, none = run_faults(SimpleNamespace(placements=placements), tmp_path / "absent.jsonl")  # a real lab
    assert not nothing.any and not none
