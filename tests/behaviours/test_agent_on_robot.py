"""The whole stack on one simulated robot: the coordinator's agent (the same one the simulator
and the Zenoh team run) asks for tiles, and the fetch-and-place behaviour builds them with the
real drivers. Judged by where the simulator's tiles really end up."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from m3lab.behaviours.cycle import Layout
from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT
from m3lab.behaviours.placer import BehaviourPlacer, structure_targets
from m3lab.coordinator.agent import AssemblyAgent
from m3lab.coordinator.methods import method_settings
from m3lab.coordinator.runtime import NoNetwork, WallClockRunner
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import FakeRobot
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times
from m3lab.structure.loader import load_structure

STRUCTURE = Path(__file__).parent / "data" / "two_blocks.yaml"
BASE_FACE = np.array([1.9, 0.0])   # the default scene's structure footprint: its face toward the robot


@pytest.mark.slow
def test_a_lone_robot_builds_a_two_tile_structure_with_its_behaviours():
    structure = load_structure(str(STRUCTURE))
    ctx = PlanningContext.of(structure, expected_times(structure, BuildTimeDistribution.parse("fixed:40")))
    plan = make_plan(ctx, 1).plan
    agent = AssemblyAgent(0, ctx, plan, (), replace(method_settings("m3lab"), grace_s=0.1, end_repeat_s=0.1))
    start = (0.3, 0.6, 0.2)
    targets = structure_targets(structure, base_top_z_m=0.05)
    with FakeRobot.build(start=start, restock=True, tile_type=structure.tile_types["block"]) as robot:  # its 4 cm blocks
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg, \
                Arm(robot.paths["arm"]) as arm:
            create.safe()
            placer = BehaviourPlacer(create, urg, arm, Layout.default_scene(), start, DEFAULT_LASER_MOUNT, targets)
            runner = WallClockRunner(agent, placer)
            runner.transport = NoNetwork()
            runner.start(go=True)
            deadline = time.monotonic() + 240
            while not runner.join(0.5):
                assert placer.error is None, placer.error
                assert time.monotonic() < deadline, "the robot did not finish"
        tiles = [t for t in robot.arm.tiles if not t.held]
    assert runner.error is None and placer.error is None
    assert [t for t, _ in placer.placed] == plan.order[0]
    for tile_id, point in targets.items():
        want = np.array([BASE_FACE[0] + point.behind_m, BASE_FACE[1] + point.along_m, point.z_m])
        nearest = min(np.linalg.norm(t.position - want) for t in tiles)
        assert nearest <= 0.015, f"tile {tile_id}: nothing within 15 mm of {want}"


@pytest.mark.slow
def test_the_cli_builds_it_on_the_fake_robot(behave_on_fake_robot):
    proc = behave_on_fake_robot("0.3,0.6,0.2", "build", "--structure", str(STRUCTURE), "--start", "0.3,0.6,0.2",
                                "--json", arm=True, fake_args=("--restock",), timeout_s=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert [p["tile"] for p in result["placed"]] == result["order"] and len(result["order"]) == 2
    assert "build: tile" in proc.stderr


@pytest.mark.parametrize("blocks", [True, False])
def test_a_lone_robots_world_settles_the_structures_blocks_side_by_side_and_squares_cut_in(blocks: bool) -> None:
    """The slow builds' premise: the robot's cache holds the structure's 4 cm blocks
    (`tile_type`), so a block let go beside a standing one stands; the default 8.5 cm squares,
    4 cm apart, overlap, and the second falls off the base (it was found on the floor at (1.48, -0.12))."""
    block = load_structure(str(STRUCTURE)).tile_types["block"]
    robot = FakeRobot.build(restock=True, tile_type=block if blocks else None)
    robot.stop()   # its devices' ptys: only its world is asked here
    world = robot.world
    (stock,) = world.tiles.values()
    assert stock.type.name == ("block" if blocks else "square")
    world.add_tile(stock.type.name, (1.94, 0.02, 0.04), state="standing")   # tile 2 on the base, as placed
    beside = world.tiles[world.add_tile(stock.type.name, (1.94, -0.02, 0.04), state="held")]   # tile 1's place
    settled = world.settle(beside)
    assert settled.state == ("standing" if blocks else "floor"), settled.reason
