"""The simulated lab's truth as events: robots' true poses and the tiles' states from the World's
snapshots, take-aways from its listener, beside a run log that no longer says where tiles are."""

from __future__ import annotations

import math

from m3lab.ids import RobotIds
from m3lab.structure.loader import load_structure
from m3lab.viz.events import EventLog, Pose2D, RobotPose, TileChange
from m3lab.viz.from_runlog import RunLogEvents
from m3lab.viz.from_world import WorldEvents
from m3lab.world import World

POSE = (1.5, 1.0, 0.0)


def test_world_snapshots_become_poses_and_tile_states():
    from m3lab.world.bodies import GRASP_ABOVE_BOTTOM_M, RobotBody

    world = World(load_structure("testbed"), POSE)
    world.add_robot(RobotBody("1", "assembly", (0.5, 1.0, 0.0)))
    log = EventLog()
    follow = WorldEvents(log)
    world.listeners.append(follow.on_world_event)
    follow.update(world.snapshot())
    follow.update(world.snapshot())  # nothing moved: nothing said twice
    assert [e.pose for e in log.of(RobotPose)] == [Pose2D(0.5, 1.0, 0.0)]
    assert {(e.tile, e.state) for e in log.of(TileChange)} == {(1, "standing"), (2, "standing")}
    world.move_robot("1", (0.6, 1.0, 0.0))
    key = world.add_tile("long_rectangle", (0.0, 0.0, 0.3))
    world.grasp("1", key)
    x, y, z = world.planned(3).position
    rx, ry, ryaw = world.robot_pose("1")
    tile = world.held_by("1")
    tile.grip = (math.cos(-ryaw) * (x - rx) - math.sin(-ryaw) * (y - ry),
                 math.sin(-ryaw) * (x - rx) + math.cos(-ryaw) * (y - ry), -ryaw)
    world.carry("1", (*tile.grip[:2], z + GRASP_ABOVE_BOTTOM_M))
    assert world.release("1").state == "standing"
    follow.update(world.snapshot())
    world.take_away(3)
    follow.update(world.snapshot())
    assert [(e.tile, e.state) for e in log.of(TileChange)][-2:] == [(3, "standing"), (3, "taken-away")]
    assert log.of(RobotPose)[-1].pose == Pose2D(0.6, 1.0, 0.0)


def test_without_tiles_from_the_log_a_placement_says_only_who_began_it():
    log = EventLog()
    events = RunLogEvents(log, RobotIds.default(2), load_structure("testbed"), tiles_from_log=False)
    events.start({"1": [3, 6], "2": [7]})
    events.line({"kind": "placement", "robot": "1", "tile": 3, "start": 1.0, "end": 9.0, "planned_owner": "1"})
    events.line({"kind": "message", "t": 12.0, "src": "scanner", "dst": "1", "type": 13, "seq": 1, "data": [3, 1]})
    changes = [(e.t, e.tile, e.state) for e in log.of(TileChange)]
    assert (1.0, 3, "building") in changes
    assert not any(state in ("standing", "missing") and tile == 3 for _, tile, state in changes)
