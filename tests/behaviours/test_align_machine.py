"""The LRF alignment machine on its own: faces in, twists out, driving an ideal robot in front of a wall."""

from __future__ import annotations

import math

import pytest

from m3lab.behaviours.align import STOP, AlignSettings, LrfAlign
from m3lab.behaviours.lrf_face import Face
from m3lab.errors import ConfigError

WALL_X = 1.5  # the face: the line x = 1.5 in the world, normal +x


def seen_from(x: float, yaw: float) -> Face:
    """What the laser at (x, ·, yaw) sees of the wall: distance along its normal, normal angle."""
    return Face(distance_m=(WALL_X - x) * math.cos(yaw), yaw_rad=-yaw, lateral_m=0.0, width_m=0.3, points=100, rms_m=0.0)


def drive(machine: LrfAlign, x: float, yaw: float, dt: float = 0.1, steps: int = 600, blind=lambda t: False):
    states = []
    for k in range(steps):
        now = k * dt
        twist = machine.step(None if blind(now) else seen_from(x, yaw), now)
        if not states or states[-1] != machine.state:
            states.append(machine.state)
        if machine.is_terminated:
            break
        x += twist.linear_m_s * math.cos(yaw) * dt
        yaw += twist.angular_rad_s * dt
    return x, yaw, states


@pytest.mark.parametrize("x, yaw", [(0.5, 0.3), (0.9, -0.2), (1.35, 0.0), (1.0, 0.05)])
def test_it_squares_up_then_stops_at_the_target_distance(x, yaw):
    machine = LrfAlign(AlignSettings(target_m=0.3))
    x_end, yaw_end, states = drive(machine, x, yaw)
    assert machine.aligned.is_active
    assert abs(WALL_X - x_end - 0.3) <= 0.005 and abs(yaw_end) <= 0.02
    assert states[-2:] == ["settling", "aligned"]
    assert states[1] == "approaching" if abs(yaw) > 0.08 else states[0] == "approaching"


def test_too_close_it_backs_off():
    machine = LrfAlign(AlignSettings(target_m=0.3))
    x, _, _ = drive(machine, 1.4, 0.0)
    assert machine.aligned.is_active and abs(WALL_X - x - 0.3) <= 0.005


def test_a_face_lost_for_longer_than_allowed_fails_and_stops():
    machine = LrfAlign(AlignSettings(lost_after_s=0.5))
    _, _, states = drive(machine, 0.5, 0.0, blind=lambda t: t >= 1.0)
    assert machine.failed.is_active and "no face seen" in machine.reason
    assert machine.step(seen_from(0.5, 0.0), 99.0) == STOP   # a finished machine never moves again


def test_a_short_dropout_only_holds_the_robot_still():
    machine = LrfAlign(AlignSettings(lost_after_s=0.5))
    assert machine.step(seen_from(0.5, 0.0), 0.0).linear_m_s > 0
    assert machine.step(None, 0.3) == STOP and not machine.is_terminated
    assert machine.step(seen_from(0.5, 0.0), 0.4).linear_m_s > 0


def test_running_out_of_time_fails():
    machine = LrfAlign(AlignSettings(timeout_s=1.0))
    drive(machine, 0.2, 0.0)
    assert machine.failed.is_active and "not aligned after 1 s" in machine.reason


@pytest.mark.parametrize("bad", [{"target_m": -0.1}, {"tolerance_rad": 0.0}, {"timeout_s": float("nan")}, {"settle_scans": 0}])
def test_bad_settings_are_refused_by_name(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        AlignSettings(**bad)
