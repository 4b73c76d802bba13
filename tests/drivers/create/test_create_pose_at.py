"""The Create's odometry history: a camera pose is paired with the odometry of its picture's time.

A pose paired with the odometry of its arrival was off by the robot's motion meanwhile: at 4x a
demo robot turning 2 rad/s, its pose 0.15 s late, headed 16 degrees wrong to a cache 2 m away
and stopped 0.6 m from it."""

from __future__ import annotations

import time

from m3lab.behaviours.runner import odometry_at, odometry_pose
from m3lab.drivers.create_oi.device import Create
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.pty_device import PtyDevice


def test_pose_at_gives_the_odometry_of_a_past_moment_while_turning() -> None:
    with PtyDevice(FakeCreate()) as dev, Create(dev.path) as create:
        create.stream()
        create.safe()
        def turn(seconds: float) -> None:  # on the spot, the command repeated (the driver's watchdog)
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                create.drive_direct(0.1, -0.1)
                time.sleep(0.1)
        turn(0.3)
        then_wall, then_mono = time.time(), time.monotonic()
        then = odometry_pose(create)
        turn(0.4)
        now = odometry_pose(create)
        paired = odometry_at(create, then_wall)
        create.drive_direct(0.0, 0.0)
    assert abs(now[2] - then[2]) > 0.2                      # it turned meanwhile
    assert abs(paired[2] - then[2]) < 0.05                  # the pose of then, within a frame or two
    past = create.pose_at(then_mono)
    assert abs(past.yaw - then[2]) < 0.05


def test_no_stamp_a_future_one_or_a_stale_one_is_the_pose_of_now() -> None:
    with PtyDevice(FakeCreate()) as dev, Create(dev.path) as create:
        create.stream()
        time.sleep(0.1)
        now = odometry_pose(create)
        assert odometry_at(create, None) == now
        assert odometry_at(create, time.time() + 5.0) == now
        assert odometry_at(create, time.time() - 30.0) == now
