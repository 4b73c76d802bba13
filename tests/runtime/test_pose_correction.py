"""Odometry corrected by the cameras: re-anchored beyond the noise, kept within it, never on a stale pose."""

from __future__ import annotations

import math

import pytest

from m3lab.behaviours.cycle import Frames
from m3lab.runtime.pose import PoseCorrector


class Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_drifted_frame_is_fixed_on_the_camera_pose() -> None:
    clock = Clock()
    fix = PoseCorrector(clock=clock)
    frames = Frames((1.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    odom = (0.5, 0.0, 0.0)                       # odometry believes the robot is at (1.5, 1.0)
    fix.seen((1.6, 1.1, 0.2), odom)              # the cameras see it 14 cm and 0.2 rad off
    new = fix.anchor(frames)
    assert new is not frames and fix.reanchored == 1
    assert new.to_world(odom) == pytest.approx((1.6, 1.1, 0.2))
    # odometry goes on from there in the new frame: 10 cm ahead along the robot's heading
    x, y, yaw = new.to_world((0.6, 0.0, 0.0))
    assert (x, y) == pytest.approx((1.6 + 0.1 * math.cos(0.2), 1.1 + 0.1 * math.sin(0.2)))


def test_within_the_noise_the_frame_is_kept() -> None:
    clock = Clock()
    fix = PoseCorrector(noise_m=0.05, clock=clock)
    frames = Frames((1.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    fix.seen((1.53, 1.01, 0.02), (0.5, 0.0, 0.0))
    assert fix.anchor(frames) is frames and fix.reanchored == 0


def test_a_stale_pose_changes_nothing_and_the_first_one_makes_the_frame() -> None:
    clock = Clock()
    fix = PoseCorrector(max_age_s=1.0, clock=clock)
    assert fix.anchor(None) is None
    fix.seen((2.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    first = fix.anchor(None)
    assert first is not None and first.to_world((0.0, 0.0, 0.0)) == pytest.approx((2.0, 0.0, 1.0))
    frames = Frames((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    clock.t = 1.5
    assert fix.anchor(frames) is frames
