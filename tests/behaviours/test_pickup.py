"""Cache pickup: the grasp point from what the laser saw, the machine's steps, and the whole
behaviour on the simulated robot, whose gripper stalls on a tile only where the tile really is."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from m3lab.behaviours.align import AlignSettings
from m3lab.behaviours.lrf_face import Face
from m3lab.behaviours.pickup import (
    DEFAULT_LASER_MOUNT,
    CachePickup,
    PickupSettings,
    grasp_point,
)
from m3lab.behaviours.runner import run_alignment, run_pickup
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.errors import ConfigError
from m3lab.mocks.fake_robot import FakeRobot, Tile


def face(distance=0.13, yaw=0.0, lateral=0.0):
    return Face(distance, yaw, lateral, 0.3, 200, 0.0)


def test_the_grasp_point_is_behind_the_middle_of_the_seen_face():
    s = PickupSettings(behind_face_m=0.04, grasp_z_m=0.05)
    assert grasp_point(face(0.13, 0.0, 0.02), (0.12, 0.0, 0.0), s) == pytest.approx([0.29, 0.02, 0.05])
    # a face turned by 0.1 rad: its middle 0.02 m along it, then 0.04 m along its normal
    n, t = np.array([math.cos(0.1), math.sin(0.1)]), np.array([-math.sin(0.1), math.cos(0.1)])
    middle = 0.13 * n + 0.02 * t
    f = Face(0.13, 0.1, float(middle[1]), 0.3, 200, 0.0)
    expected = 0.13 * n + 0.02 * t + 0.04 * n + np.array([0.12, 0.0])
    assert grasp_point(f, (0.12, 0.0, 0.0), s)[:2] == pytest.approx(expected)


def test_the_machine_opens_comes_down_grips_and_lifts():
    m = CachePickup(np.array([0.29, 0.0, 0.05]))
    goals = []
    for gripper in (0.6, 0.6, 0.6, 0.1, 0.1):     # the grip stalls at 0.1 rad: a tile
        goals.append(m.goal())
        m.report(gripper)
    assert m.holding.is_active
    assert [g.tool.z if g.tool else None for g in goals] == pytest.approx([0.11, 0.11, 0.05, None, 0.15])
    assert goals[3].grip and goals[3].gripper_rad == m.settings.close_rad
    assert goals[4].gripper_rad is None              # lifting holds the gripper where it stalled


def test_closing_on_nothing_fails_and_says_so():
    m = CachePickup(np.array([0.29, 0.0, 0.05]))
    for gripper in (0.6, 0.6, 0.6, -0.25):
        m.report(gripper)
    assert m.failed.is_active and "nothing between the fingers" in m.reason


def test_bad_pickup_settings_are_refused_by_name():
    with pytest.raises(ConfigError, match="lift_m"):
        PickupSettings(lift_m=0.0)
    with pytest.raises(ConfigError, match="close_rad"):
        PickupSettings(close_rad=0.7)


NEAR = (0.95, 0.78, 0.05)  # a short approach, for the cases that are about the grasp


def pick(tiles=None, start=(0.3, 0.75, 0.15)):
    with FakeRobot.build(start=start, tiles=tiles) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg:
            create.safe()
            aligned = run_alignment(create, urg, AlignSettings(target_m=0.13))
        assert aligned.aligned, aligned.reason
        # the simulated bus runs in this process, behind the GIL: a status packet may miss the 34 ms
        # on a loaded host, as one can on a real bus; the robot process asks 3 times (runtime.check)
        with Arm(robot.paths["arm"], retries=3) as arm:
            outcome = run_pickup(arm, aligned.face, DEFAULT_LASER_MOUNT)
        return outcome, robot.arm.tiles


def test_on_the_simulated_robot_the_tile_is_taken_and_lifted():
    outcome, tiles = pick()
    assert outcome.holding, outcome.reason
    assert tiles[0].held and tiles[0].position[2] == pytest.approx(0.15, abs=0.01)   # lifted 10 cm
    assert tiles[0].position[:2] == pytest.approx([1.39, 0.8], abs=0.015)
    assert 0.05 < outcome.gripper_rad < 0.15                                        # stalled on its sides


def test_with_no_tile_on_the_cache_the_gripper_closes_on_nothing():
    outcome, _ = pick(tiles=[], start=NEAR)
    assert outcome.state == "failed" and "nothing between the fingers" in outcome.reason


def test_a_tile_off_where_the_cache_says_is_missed():
    outcome, tiles = pick(tiles=[Tile(np.array([1.39, 0.86, 0.05]))], start=NEAR)   # 6 cm to the side
    assert outcome.state == "failed" and not tiles[0].held


def test_the_cli_picks_the_tile_and_reports_json_and_logs_every_transition(behave_on_fake_robot, tmp_path):
    log = tmp_path / "pickup.jsonl"
    proc = behave_on_fake_robot("0.95,0.8,0.05", "pickup", "--json", "--log", str(log), arm=True)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["align"]["aligned"] and result["pickup"]["holding"]
    assert "pickup: holding" in proc.stderr
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert [(x["machine"], x["to"]) for x in lines][-6:] == [
        ("LrfAlign", "aligned"), ("CachePickup", "above"), ("CachePickup", "descending"),
        ("CachePickup", "closing"), ("CachePickup", "lifting"), ("CachePickup", "holding")]
    assert [x["t"] for x in lines] == sorted(x["t"] for x in lines)


def test_a_log_that_exists_is_never_overwritten(tmp_path):
    from m3lab.behaviours.base import transition_log

    log = tmp_path / "old.jsonl"
    log.write_text("kept\n")
    with pytest.raises(ConfigError, match="exists"), transition_log(log):
        pass
    assert log.read_text() == "kept\n"
