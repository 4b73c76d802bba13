"""The scanning robot's Scan carried out on the simulated testbed: the patrol with the simulated
Create, views from a simulated Kinect riding on it, and the inspection of section 3.4."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from m3lab.behaviours.patrol import PatrolPlan
from m3lab.behaviours.scanner import PatrolScanner
from m3lab.drivers.create_oi.device import Create
from m3lab.mocks.fake_kinect import MountedVirtualKinect
from m3lab.mocks.fake_robot import FakeRobot
from m3lab.perception.kinect_render import KinectScene, VirtualKinect
from m3lab.structure.loader import load_structure


def _scene(structure, missing):
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(structure, tiles=[t for t in structure.tiles if t not in missing])
    return scene


@pytest.mark.slow
def test_a_scan_patrols_the_testbed_finds_the_missing_tile_and_sees_it_once_placed_again():
    structure = load_structure("testbed")
    plan = PatrolPlan(structure.centroid(), radius_m=0.8, views=4)
    start = plan.viewpoints()[0]
    with FakeRobot.build(start=start) as robot:
        kinect = MountedVirtualKinect(VirtualKinect(_scene(structure, {13}), np.eye(4), rng=1), lambda: robot.pose)
        with Create(robot.paths["create"]) as create:
            create.safe()
            scanner = PatrolScanner(create, kinect, structure, plan, start)
            answered = threading.Event()
            got = {}
            reported = tuple(range(3, 15))            # every tile placed so far, none seen yet
            scanner(reported, lambda sensed: (got.update(sensed), answered.set()))
            assert answered.wait(240), f"no answer: {scanner.error!r}"
            assert set(got) == set(reported)
            assert got[13] == -1                      # reported placed, but not there
            assert all(got[t] != -1 for t in reported if t != 13)   # there: present, or at worst undetermined
            assert sum(got[t] == 1 for t in reported) >= 8
            assert 13 not in scanner.seen_present and {1, 2} <= scanner.seen_present
            # the tile is placed again; the second patrol goes on from where the first ended
            kinect.kinect.scene = _scene(structure, set())
            assert scanner.scan([13]) == {13: 1}


@pytest.mark.slow
@pytest.mark.parametrize("stands", [True, False])
def test_a_tile_reported_during_the_patrol_is_said_present_by_the_views_since_and_never_missing(stands):
    """Robots place while the patrol is on the other sides: a tile reported after the first two
    views is believed by the views taken since; seen there it is said present, and not seen (it
    fell) it is left for the next patrol, never called missing by half a patrol."""
    structure = load_structure("testbed")
    plan = PatrolPlan(structure.centroid(), radius_m=0.8, views=4)
    start = plan.viewpoints()[0]
    asked = tuple(t for t in range(3, 15) if t != 13)
    with FakeRobot.build(start=start) as robot:
        kinect = MountedVirtualKinect(VirtualKinect(_scene(structure, {13}), np.eye(4), rng=1), lambda: robot.pose)
        with Create(robot.paths["create"]) as create:
            create.safe()
            scanner = PatrolScanner(create, kinect, structure, plan, start, seen_present={1, 2})
            legs = []
            reported: set[int] = set()

            def before_leg(here, goal):  # type: ignore[no-untyped-def]
                legs.append(goal)
                if len(legs) == 3:        # two views taken: tile 13 is put down (or falls) and reported
                    if stands:
                        kinect.kinect.scene = _scene(structure, set())
                    reported.add(13)

            got = scanner.scan(asked, before_leg, lambda: set(reported))
    assert set(asked) <= set(got) and all(got[t] != -1 for t in asked)
    assert got.get(13) == (1 if stands else None)


@pytest.mark.slow
def test_the_cli_scan_calls_no_tile_missing_from_views_of_something_else(tmp_path, behave_on_fake_robot):
    import json

    from m3lab.cli.main import main

    rec = tmp_path / "rec"   # frames of the renderer's default scene, not of the testbed
    assert main(["kinect", "render", "--out", str(rec), "--frames", "4", "--json"]) == 0
    proc = behave_on_fake_robot("-0.8,0.056,0", "scan", "--start=-0.8,0.056,0", "--structure", "testbed",
                                "--tiles", "3-14", "--views", "4", "--radius-m", "0.8", "--kinect", str(rec), "--json",
                                with_urg=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert sorted(int(t) for t in out["q"]) == list(range(3, 15))
    assert out["missing"] == [] and out["undetermined"] == list(range(3, 15))
    assert len(out["views_left_out"]) == 4 and "readings near the structure" in out["views_left_out"][0]


def test_the_cli_scan_refuses_tiles_that_are_not_in_the_structure(capsys):
    from m3lab.cli.main import main

    assert main(["behave", "scan", "--start", "0,0,0", "--structure", "testbed", "--tiles", "3-20",
                 "--kinect", "kinect://0", "--create", "loop://"]) == 2
    err = capsys.readouterr().err
    assert "[15, 16, 17, 18, 19, 20]: not tiles of 'testbed'" in err and "Traceback" not in err


def test_the_views_are_inspected_alike_in_a_child_process():
    """A robot process inspects in a child (its device threads keep their deadlines): the same
    states as in the process itself, and a view of nothing stays an InspectionError."""
    from m3lab.perception.inspection.pipeline import InspectionError

    structure = load_structure("testbed")
    plan = PatrolPlan(structure.centroid(), radius_m=0.8, views=4)
    pose = plan.viewpoints()[0]
    scanner = PatrolScanner(None, None, structure, plan, pose, in_child=True)
    T = scanner.mount.T_world_camera(pose)
    depth = VirtualKinect(_scene(structure, {13}), T, rng=1).grab().depth_metres(scanner.calibration)
    views, believed = [(depth, T), (np.zeros_like(depth), T)], sorted(structure.tiles)
    child = scanner._inspect_all(views, believed)
    pool = scanner._pool
    assert scanner._inspect_all(views[:1], believed)[0].states == child[0].states and scanner._pool is pool  # kept
    scanner.close()
    assert scanner._pool is None
    scanner.in_child = False
    here = scanner._inspect_all(views, believed)
    assert child[0].states == here[0].states and child[0].states[13] == here[0].states[13]
    assert isinstance(child[1], InspectionError) and isinstance(here[1], InspectionError)
