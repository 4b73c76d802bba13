"""Go-to on odometry (an ideal robot), the world/odometry frames, the placement machine, and a
whole fetch-and-place cycle on the simulated robot, judged by where the tile really ends up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.behaviours.cycle import Frames, Layout
from m3lab.behaviours.goto import GoalPose, GoTo, GoToSettings, relative
from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT
from m3lab.behaviours.place import Placement
from m3lab.behaviours.runner import run_fetch_and_place
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.errors import ConfigError
from m3lab.mocks.fake_robot import FakeRobot


def drive(goal: GoalPose, pose=(0.0, 0.0, 0.0), dt=0.02, steps=5000):
    machine = GoTo(goal)
    x, y, yaw = pose
    for k in range(steps):
        twist = machine.step((x, y, yaw), k * dt)
        if machine.is_terminated:
            break
        x += twist.linear_m_s * math.cos(yaw) * dt
        y += twist.linear_m_s * math.sin(yaw) * dt
        yaw += twist.angular_rad_s * dt
    return machine, (x, y, yaw)


@pytest.mark.parametrize("goal", [GoalPose(1.0, 0.0), GoalPose(0.5, -0.5, 0.0), GoalPose(-0.3, 0.4, math.pi),
                                  GoalPose(-0.4, 0.0, None, reverse=True)])
def test_go_to_arrives_within_its_tolerances(goal):
    machine, (x, y, yaw) = drive(goal)
    assert machine.arrived.is_active
    assert math.hypot(goal.x - x, goal.y - y) <= 0.011
    if goal.yaw is not None:
        assert abs(math.atan2(math.sin(goal.yaw - yaw), math.cos(goal.yaw - yaw))) <= 0.021


def test_backing_up_keeps_the_heading():
    machine, (_, _, yaw) = drive(GoalPose(-0.4, 0.0, None, reverse=True))
    assert machine.arrived.is_active and abs(yaw) < 0.05


def test_go_to_times_out():
    machine = GoTo(GoalPose(5.0, 0.0), GoToSettings(timeout_s=1.0))
    machine.step((0.0, 0.0, 0.0), 0.0)
    machine.step((0.0, 0.0, 0.0), 1.5)
    assert machine.failed.is_active and "after 1 s" in machine.reason


def test_relative_goals_and_frames():
    g = relative((1.0, 2.0, math.pi / 2), 0.5, 0.1, turn_rad=math.pi / 2)
    assert (g.x, g.y, g.yaw) == pytest.approx((0.9, 2.5, math.pi))
    frames = Frames(world_start=(0.3, 0.6, 0.2), odom_at_start=(0.1, -0.05, 0.02))
    odom = frames.to_odom((0.3, 0.6, 0.2))
    assert (odom.x, odom.y, odom.yaw) == pytest.approx((0.1, -0.05, 0.02))
    with pytest.raises(ConfigError, match="timeout_s"):
        GoToSettings(timeout_s=0)


def test_placement_goes_down_opens_and_retreats_and_refuses_an_empty_gripper():
    m = Placement(np.array([0.29, 0.0, 0.05]), holding_rad=0.1)
    goals = []
    while not m.is_terminated:
        goals.append(m.goal())
        m.report(0.6)
    assert m.placed.is_active
    assert [g.tool.z for g in goals] == pytest.approx([0.11, 0.05, 0.05, 0.11])
    assert [g.gripper_rad for g in goals] == [None, None, 0.6, 0.6]   # opens only once down
    empty = Placement(np.array([0.29, 0.0, 0.05]), holding_rad=-0.25)
    assert empty.failed.is_active and "holds no tile" in empty.reason


@pytest.mark.parametrize("start", [(0.3, 0.6, 0.2)])
def test_one_tile_fetched_from_the_cache_and_placed_at_the_base(start):
    with FakeRobot.build(start=start) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg, \
                Arm(robot.paths["arm"]) as arm:
            create.safe()
            outcome = run_fetch_and_place(create, urg, arm, Layout.default_scene(), start, DEFAULT_LASER_MOUNT)
        tile = robot.arm.tiles[0]
    assert outcome.done, outcome.reason
    assert [s for s, _ in outcome.steps] == ["to_cache", "aligning_to_cache", "picking", "backing_out",
                                             "to_structure", "aligning_to_structure", "placing"]
    assert not tile.held
    # the place: 4 cm behind the middle of the base's face (x 1.9, y -0.3..0.3), 5 cm up
    assert tile.position == pytest.approx([1.94, 0.0, 0.05], abs=0.01)


def test_an_empty_pickup_is_tried_again_after_the_arm_is_lifted_clear():
    """A pickup that closes on nothing: the arm goes up open, the robot backs to the cache's
    approach and aligns again; the third miss in a row fails the cycle naming the step."""
    from m3lab.behaviours.cycle import FetchAndPlace

    def run(results):
        m = FetchAndPlace(pick_tries=3)
        for ok in results:
            if m.is_terminated:
                break
            m.outcome(ok, 0.1, "" if ok else f"{m.state} missed")
        return m

    m = run([True, True, False, True, True, True, True, True, True, True, True])
    assert m.done.is_active and m.misses == ["picking missed"]
    assert [s for s, _ in m.steps] == ["to_cache", "aligning_to_cache", "picking", "clearing", "aligning_to_cache",
                                      "picking", "backing_out", "to_structure", "aligning_to_structure", "placing"]
    m = run([True, True, False, True, True, False, True, True, False])
    assert m.failed.is_active and m.reason == "picking: picking missed" and len(m.misses) == 2
    assert run([True, True, True, True, False]).reason == "to_structure: to_structure missed"   # no retry elsewhere
    with pytest.raises(ValueError):
        FetchAndPlace(pick_tries=0)


def test_a_cycle_whose_first_pickup_misses_still_places_the_tile(monkeypatch):
    """On the simulated robot: the first pickup is made to miss (the gripper told to close short of
    the tile); the cycle lifts clear, realigns and takes the tile on the second try."""
    import m3lab.behaviours.runner as runner

    real, calls = runner.run_pickup, []

    def first_misses(arm, face, mount, settings=None, on_step=None):
        calls.append(face)
        if len(calls) == 1:
            return runner.PickupOutcome("failed", "closing: nothing between the fingers", [0.0, 0.0, 0.0], -0.25, 0.0)
        return real(arm, face, mount, settings, on_step)

    monkeypatch.setattr(runner, "run_pickup", first_misses)
    start = (0.3, 0.6, 0.2)
    with FakeRobot.build(start=start) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg, \
                Arm(robot.paths["arm"]) as arm:
            create.safe()
            outcome = runner.run_fetch_and_place(create, urg, arm, Layout.default_scene(), start, DEFAULT_LASER_MOUNT)
        tile = robot.arm.tiles[0]
    assert outcome.done, outcome.reason
    assert len(calls) == 2 and [s for s, _ in outcome.steps][2:5] == ["picking", "clearing", "aligning_to_cache"]
    assert tile.position == pytest.approx([1.94, 0.0, 0.05], abs=0.01)


def test_a_placement_out_of_reach_before_the_arm_moved_is_tried_again_from_the_approach():
    from m3lab.behaviours.cycle import FetchAndPlace

    m = FetchAndPlace(place_tries=2)
    for _ in range(6):                      # to the cache ... aligning to the structure
        m.outcome(True, 0.1)
    assert m.state == "placing"
    m.outcome(False, 0.1, "above: out of reach", may_retry=True)
    assert m.state == "realigning" and m.place_misses == ["above: out of reach"]
    m.outcome(True, 0.1)
    assert m.state == "aligning_to_structure"
    m.outcome(True, 0.1)
    m.outcome(False, 0.1, "above: out of reach", may_retry=True)   # the second try is the last
    assert m.failed.is_active and m.reason == "placing: above: out of reach"
    m = FetchAndPlace()
    for _ in range(6):
        m.outcome(True, 0.1)
    m.outcome(False, 0.1, "releasing: servo lost", may_retry=False)   # the arm had moved: no retry
    assert m.failed.is_active
