"""The scan patrol: viewpoints around the structure, the machine, and a patrol of the simulated
Create that takes a view from a Kinect recording at each viewpoint."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from m3lab.behaviours.patrol import PatrolPlan, ScanPatrol
from m3lab.behaviours.runner import PATROL_GOTO, run_patrol
from m3lab.cli.main import main
from m3lab.drivers.create_oi.device import Create
from m3lab.errors import ConfigError
from m3lab.mocks.fake_robot import FakeRobot


def test_viewpoints_ring_the_centre_and_face_it():
    points = PatrolPlan((2.0, 1.0), radius_m=1.5, views=4).viewpoints()
    assert points[0] == pytest.approx((0.5, 1.0, 0.0), abs=1e-9)
    for x, y, yaw in points:
        assert math.hypot(x - 2.0, y - 1.0) == pytest.approx(1.5)
        assert math.atan2(1.0 - y, 2.0 - x) == pytest.approx(yaw)


def test_a_plan_whose_legs_cut_the_keep_out_is_refused():
    with pytest.raises(ConfigError, match="keep-out"):
        PatrolPlan((0.0, 0.0), radius_m=0.8, views=3, keep_out_m=0.5)
    PatrolPlan((0.0, 0.0), radius_m=0.8, views=6, keep_out_m=0.5)   # 0.69 m: clear


def test_the_machine_visits_every_view_then_ends_and_a_blocked_leg_fails():
    m = ScanPatrol(PatrolPlan((0.0, 0.0), views=3))
    seen = []
    while not m.is_terminated:
        seen.append(m.goal())
        m.arrived(True)
        m.captured()
    assert m.done.is_active and len(seen) == 3
    m = ScanPatrol(PatrolPlan((0.0, 0.0), views=3))
    m.arrived(False, "timed out")
    assert m.failed.is_active and m.reason == "viewpoint 0: timed out"


@pytest.mark.slow
def test_the_simulated_create_goes_round_and_each_view_is_where_it_was_planned():
    start = (1.5, 0.0, 0.0)   # at the first viewpoint, facing the centre
    plan = PatrolPlan((2.2, 0.0), radius_m=0.7, views=4, keep_out_m=0.45)
    truth = []
    with FakeRobot.build(start=start) as robot:
        with Create(robot.paths["create"]) as create:
            create.safe()
            outcome = run_patrol(create, plan, start, lambda i, pose: truth.append(robot.pose))
    assert outcome.done and len(outcome.views) == 4
    for view, (x, y, yaw) in zip(outcome.views, truth):
        px, py, pyaw = view["planned"]
        bx, by, byaw = view["believed"]
        assert math.hypot(bx - x, by - y) <= 0.04                               # odometry over ~3 m of legs
        assert abs(_turn(byaw - yaw)) <= 0.06
        # the go-to stops within the patrol's tolerance of the viewpoint, by odometry (5 cm, 3 degrees)
        assert math.hypot(px - bx, py - by) <= PATROL_GOTO.tolerance_m + 0.005
        assert abs(_turn(pyaw - byaw)) <= PATROL_GOTO.tolerance_rad + 0.01


def _turn(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@pytest.mark.slow
def test_the_cli_patrols_and_saves_a_kinect_view_per_viewpoint(tmp_path, behave_on_fake_robot):
    rec = tmp_path / "rec"
    assert main(["kinect", "render", "--out", str(rec), "--frames", "3", "--json"]) == 0
    out = tmp_path / "views"
    proc = behave_on_fake_robot("1.2,0,0", "patrol", "--start", "1.2,0,0", "--centre", "2.2,0", "--views", "3",
                                "--radius-m", "1.0", "--kinect", str(rec), "--out", str(out), "--json",
                                with_urg=False)
    assert proc.returncode == 0, proc.stderr
    views = json.loads((out / "views.json").read_text())
    assert views["done"] and [c["depth"] for c in views["captured"]] == ["depth_00.npy", "depth_01.npy", "depth_02.npy"]
    assert np.load(out / "depth_01.npy").shape == (480, 640)
