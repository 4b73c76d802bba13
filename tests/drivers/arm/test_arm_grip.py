"""The gripper: `Arm.grip` stops where a tile stalls the fingers, and the simulated servo stalls
as an AX does (still "moving", with a load, short of its goal)."""

from __future__ import annotations

import pytest

from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.crustcrawler.kinematics import UnreachableError
from m3lab.mocks.fake_arm import AxBus, AxServo


def test_a_servo_against_an_obstacle_stops_at_its_edge_still_moving_and_loaded():
    servo = AxServo(6, obstacle=(0.0, 480.0))
    servo.set("torque_enable", 1)
    servo.set("goal_position", 400)
    servo.advance(0.0)
    servo.advance(2.0)   # reaches the edge
    servo.advance(2.5)   # and stays there, pushing
    assert servo.get("present_position") == 480
    assert servo.get("moving") == 1 and servo.get("present_speed") == 0
    assert ct.LOAD.to_si(servo.get("present_load")) == pytest.approx(0.6, abs=0.01)
    servo.obstacle = None
    servo.advance(4.0)
    assert servo.get("present_position") == 400 and servo.get("moving") == 0


def test_grip_without_a_tile_reaches_its_goal(arm: Arm) -> None:
    assert arm.grip(-0.25) == pytest.approx(-0.25, abs=0.01)


def test_grip_on_a_tile_returns_where_the_fingers_stalled(arm: Arm, bus: AxBus) -> None:
    arm.grip(0.6)
    edge = ct.AX["goal_position"].from_si(0.1)
    bus.servo(6).obstacle = (0.0, float(edge))
    assert arm.grip(-0.25) == pytest.approx(0.1, abs=0.01)
    assert bus.servo(6).get("moving") == 1          # the servo still pushes: a plain move() would wait for ever


def test_a_grip_outside_the_limits_is_refused_before_anything_moves(arm: Arm, bus: AxBus) -> None:
    with pytest.raises(UnreachableError, match="gripper"):
        arm.grip(2.0)
    assert bus.servo(6).get("torque_enable") == 0
