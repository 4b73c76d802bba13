"""The world's physics: a released tile stands only where it is supported, take_away, near misses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.structure.loader import load_structure
from m3lab.world import World
from m3lab.world.bodies import GRASP_ABOVE_BOTTOM_M, CacheBody, RobotBody
from m3lab.world.world import WorldError

POSE = (1.5, 1.0, 0.0)


def make_world() -> World:
    world = World(load_structure("testbed"), POSE)
    world.add_robot(RobotBody("m3-1", "assembly", (0.5, 1.0, 0.0)))
    return world


def hold(world: World, type_name: str, robot: str = "m3-1") -> int:
    key = world.add_tile(type_name, (0.0, 0.0, 0.3))
    world.grasp(robot, key)
    return key


def let_go_at(world: World, xyz_bottom, yaw: float = 0.0, robot: str = "m3-1"):
    """Carry the held tile to a floor-frame bottom-centre point (and yaw) and open the gripper."""
    x, y, z = xyz_bottom
    rx, ry, ryaw = world.robot_pose(robot)
    c, s = math.cos(-ryaw), math.sin(-ryaw)
    tile = world.held_by(robot)
    tile.grip = (c * (x - rx) - s * (y - ry), s * (x - rx) + c * (y - ry), yaw - ryaw)
    world.carry(robot, (*tile.grip[:2], z + GRASP_ABOVE_BOTTOM_M))
    return world.release(robot)


def planned_bottom(world: World, tile_id: int):
    return world.planned(tile_id).position


def test_the_prebuilt_base_stands_and_the_snapshot_shows_it():
    world = make_world()
    snap = world.snapshot()
    assert snap.standing_ids() == {1, 2}
    base = next(t for t in snap.tiles if t.id == 1)
    assert base.centre == pytest.approx((1.5, 1.0425, 0.02))
    assert base.size == pytest.approx((0.17, 0.085, 0.04))
    assert snap.robots["m3-1"].pose == (0.5, 1.0, 0.0)


def test_a_supported_tile_stands_at_its_place_and_its_error_is_measured():
    world = make_world()
    hold(world, "long_rectangle")
    x, y, z = planned_bottom(world, 3)
    event = let_go_at(world, (x + 0.004, y - 0.003, z + 0.008), 0.02)   # 8 mm above the floor, a bit off
    assert (event.tile_id, event.state) == (3, "standing")
    assert event.error_xy_m == pytest.approx(0.005, abs=1e-6) and event.error_yaw_rad == pytest.approx(0.02)
    tile = next(t for t in world.snapshot().tiles if t.id == 3)
    assert tile.centre[2] == pytest.approx(0.02)                          # snapped down onto the floor
    hold(world, "octagon")                                                # 4 rests on 1 and 3: both stand now
    assert let_go_at(world, planned_bottom(world, 4)).state == "standing"
    assert world.standing_ids() == {1, 2, 3, 4}


def test_a_tile_without_its_support_falls_to_the_floor_clear_of_the_structure_and_stays():
    world = make_world()
    hold(world, "octagon")
    event = let_go_at(world, planned_bottom(world, 4))                    # 3 is not there yet
    assert event.state == "floor" and event.tile_id is None and "without its support 3" in event.reason
    fallen = next(t for t in world.snapshot().tiles if t.type == "octagon")
    assert fallen.state == "floor" and fallen.centre[2] == pytest.approx(0.02)
    base = [t for t in world.snapshot().tiles if t.id in (1, 2)]
    assert math.hypot(fallen.centre[0] - POSE[0], fallen.centre[1] - POSE[1]) > 0.17   # slid off, beside it
    assert fallen.centre[1] > POSE[1]                                      # on the side it was let go
    assert len(base) == 2 and world.standing_ids() == {1, 2}


def test_the_operator_picks_fallen_tiles_off_the_floor_after_a_while():
    from m3lab.world.operator import FloorSweeper

    world = make_world()
    hold(world, "octagon")
    let_go_at(world, planned_bottom(world, 4))                            # 3 is not there: it falls
    segments = len(world.laser_segments())
    assert world.clear_floor(after_s=60.0) == []                          # not yet
    cleared = world.clear_floor(after_s=0.0)
    assert len(cleared) == 1 and not [t for t in world.snapshot().tiles if t.type == "octagon"]
    assert len(world.laser_segments()) < segments                         # the lasers no longer see it
    assert world.standing_ids() == {1, 2} and world.cleared == cleared
    hold(world, "octagon")                                                # a held tile is never swept
    assert world.clear_floor(after_s=0.0) == [] and world.held_by("m3-1") is not None
    with pytest.raises(WorldError, match="positive"):
        FloorSweeper(world, 0.0)


def test_a_tile_let_go_too_high_falls_and_one_laid_on_the_base_stands_unplanned():
    world = make_world()
    hold(world, "long_rectangle")
    assert let_go_at(world, (0.8, 0.5, 0.05)).state == "floor"            # 5 cm above the floor: dropped
    hold(world, "square")
    on_base = let_go_at(world, (1.455, 1.0, 0.04 + 0.005))                # the behaviour's default place
    assert (on_base.state, on_base.tile_id) == ("standing", None)
    assert "not at a planned place" in on_base.reason
    hold(world, "square")
    assert let_go_at(world, (0.5, 0.5, 0.0)).state == "floor"              # laid on the floor: "floor"


def test_a_tile_released_into_a_standing_one_cannot_be_there():
    world = make_world()
    hold(world, "long_rectangle")
    assert let_go_at(world, planned_bottom(world, 1)).state == "floor"     # where base tile 1 stands


def test_take_away_only_what_stands_with_nothing_on_it():
    world = make_world()
    hold(world, "long_rectangle")
    let_go_at(world, planned_bottom(world, 3))
    hold(world, "octagon")
    let_go_at(world, planned_bottom(world, 4))
    with pytest.raises(WorldError, match="tile 4 stands on it"):
        world.take_away(3)
    world.take_away(4)
    assert world.standing_ids() == {1, 2, 3} and world.taken_away[0].tile_id == 4
    with pytest.raises(WorldError, match="not standing"):
        world.take_away(4)
    world.take_away(3)
    hold(world, "octagon")
    assert let_go_at(world, planned_bottom(world, 4)).state == "floor"     # its support was taken away


def test_robots_closing_in_are_near_misses_once_and_never_drive_through_each_other():
    world = make_world()
    world.add_robot(RobotBody("m3-2", "assembly", (1.0, 1.0, 0.0)))
    assert world.move_robot("m3-1", (0.6, 1.0, 0.0))                      # gap 0.07 m: a near miss
    assert world.move_robot("m3-1", (0.61, 1.0, 0.0))                     # still close: no second event
    assert [(m.robot_ids, round(m.gap_m, 3)) for m in world.near_misses] == [(("m3-1", "m3-2"), 0.07)]
    assert not world.move_robot("m3-1", (0.7, 1.0, 0.0))                  # would overlap: refused
    assert world.robot_pose("m3-1") == (0.61, 1.0, 0.0)
    assert world.collisions[0].robot_ids == ("m3-1", "m3-2")
    assert world.move_robot("m3-1", (0.3, 1.0, 0.0))                      # backs off: the near miss ends
    assert world.move_robot("m3-1", (0.6, 1.0, 0.0))
    assert len(world.near_misses) == 2
    assert len(world.snapshot().near_misses) == 2


def test_a_cache_puts_out_its_next_tile_once_the_last_is_lifted_clear():
    world = make_world()
    world.add_cache(CacheBody("cache-a", (0.0, 2.0, 0.0), "square"))
    stock = world.snapshot().tiles_in("cache")
    assert len(stock) == 1 and stock[0].centre == pytest.approx((0.11, 2.0, 0.06))
    key = world.tile_at(np.array([0.11, 2.0, 0.05]), 0.01).key
    world.grasp("m3-1", key)
    assert not world.snapshot().tiles_in("cache")                          # still on the spot
    tile = world.held_by("m3-1")
    world.carry("m3-1", (*tile.grip[:2], 0.15))                            # lifted 10 cm
    assert len(world.snapshot().tiles_in("cache")) == 1 and len(world.snapshot().tiles_in("held")) == 1


def test_the_laser_sees_caches_tiles_and_other_robots_not_itself():
    world = make_world()
    world.add_robot(RobotBody("m3-2", "assembly", (0.5, 0.0, 0.0)))
    segs = world.laser_segments(exclude_robot="m3-1")
    assert len(segs) == 2 * 4 + 16                                         # the two base tiles, m3-2's round body
    assert len(world.laser_segments()) == 2 * 4 + 32


def test_the_operator_takes_a_tile_away_at_its_time_once_nothing_stands_on_it():
    from m3lab.sim.takeaway import TakeAwaySpec
    from m3lab.world.operator import TakeAwayOperator

    clock = [0.0]
    world = World(load_structure("testbed"), POSE, clock=lambda: clock[0])
    world.add_robot(RobotBody("m3-1", "assembly", (0.5, 1.0, 0.0)))
    for tile_id, kind in ((3, "long_rectangle"), (4, "octagon")):
        hold(world, kind)
        let_go_at(world, planned_bottom(world, tile_id))
    operator = TakeAwayOperator(world, TakeAwaySpec(named=((3, 5.0),)))
    clock[0] = 4.0
    assert operator.step() == []                     # not yet its time
    clock[0] = 6.0
    assert operator.step() == []                     # 4 stands on it
    world.take_away(4)
    clock[0] = 7.0
    assert operator.step() == [3] and world.standing_ids() == {1, 2}
    assert [(t.time_s, t.tile_id) for t in world.taken_away] == [(6.0, 4), (7.0, 3)]
