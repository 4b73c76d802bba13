"""LRF alignment end to end: the real Create and URG drivers on the simulated robot, whose laser
rides on its simulated wheels. Only the test reads the simulator's truth (the robot's pose)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from m3lab.behaviours.align import AlignSettings
from m3lab.behaviours.runner import run_alignment
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import DEFAULT_LASER_MOUNT, FakeRobot
from m3lab.mocks.fake_urg import Scene, box, polygon_segments

CACHE_FACE_X = 1.35   # default scene: the parts cache at (1.5, 0.8), 0.3 m square: its front face


def align_from(start, noise_mm=0.0, target=0.30, scene=None):
    with FakeRobot.build(scene, start=start, noise_mm=noise_mm) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg:
            create.safe()
            outcome = run_alignment(create, urg, AlignSettings(target_m=target))
        return outcome, robot.pose


def test_the_robot_squares_up_to_the_cache_and_stops_at_the_distance():
    outcome, (x, y, yaw) = align_from((0.3, 0.75, 0.15))
    assert outcome.aligned, outcome.reason
    laser_x = x + DEFAULT_LASER_MOUNT[0] * math.cos(yaw)
    assert abs(CACHE_FACE_X - laser_x - 0.30) <= 0.008   # the 5 mm tolerance plus the stop
    assert abs(yaw) <= 0.02
    assert abs(outcome.face.distance_m - 0.30) <= 0.005


@pytest.mark.slow
@pytest.mark.parametrize("start", [(0.1, 0.85, -0.3), (0.5, 0.9, -0.1), (0.2, 0.7, 0.25)])
def test_from_other_starts_with_range_noise(start):
    outcome, (x, _, yaw) = align_from(start, noise_mm=10.0)
    assert outcome.aligned, outcome.reason
    assert abs(CACHE_FACE_X - x - DEFAULT_LASER_MOUNT[0] - 0.30) <= 0.012 and abs(yaw) <= 0.03


@pytest.mark.slow
def test_facing_the_back_wall_it_aligns_to_that():
    outcome, (x, _, yaw) = align_from((0.3, 0.0, math.pi - 0.1))   # the arena's back wall is x = -1
    assert outcome.aligned
    assert abs(x - DEFAULT_LASER_MOUNT[0] - (-1.0) - 0.30) <= 0.008 and abs(abs(yaw) - math.pi) <= 0.02


def test_facing_nothing_it_fails_without_moving():
    only_the_cache = Scene(np.array(polygon_segments(box(1.5, 0.8, 0.3, 0.3)), dtype=float))
    outcome, (x, y, yaw) = align_from((0.3, 0.0, math.pi), scene=only_the_cache)
    assert outcome.state == "failed" and "no face" in outcome.reason
    assert math.hypot(x - 0.3, y) < 1e-3 and yaw == pytest.approx(math.pi)


def test_the_cli_aligns_the_fake_robot_and_reports_json(behave_on_fake_robot):
    proc = behave_on_fake_robot("0.4,0.8,0.1", "align", "--target-m", "0.4", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["aligned"] and abs(result["face"]["distance_m"] - 0.4) <= 0.005
    assert "align: settling" in proc.stderr
