"""A stand-in for the world in the sensors' tests: a WorldSnapshot built by hand from a structure."""

from __future__ import annotations

import math

import numpy as np

from m3lab.world.snapshot import Box2, RobotSnapshot, TileSnapshot, WorldSnapshot

ROBOT_BOX = Box2(-0.165, -0.165, 0.165, 0.165)


def structure_tiles(structure, pose=(0.0, 0.0, 0.0), standing=None, state="standing"):  # type: ignore[no-untyped-def]
    """TileSnapshots of a structure's tiles (all, or `standing`) placed at `pose` on the floor."""
    x0, y0, yaw0 = pose
    c, s = math.cos(yaw0), math.sin(yaw0)
    tiles = []
    for tile_id in sorted(structure.tiles if standing is None else standing):
        tile = structure.tiles[tile_id]
        kind = structure.tile_types[tile.type]
        fp = np.asarray(kind.footprint)
        px, py, pz = tile.position
        centre = (x0 + c * px - s * py, y0 + s * px + c * py, pz + kind.height / 2)
        size = (*(fp.max(axis=0) - fp.min(axis=0)).tolist(), kind.height)
        tiles.append(TileSnapshot(tile_id, state, centre, tile.yaw + yaw0, size, tile.type,  # type: ignore[arg-type]
                                  tuple(map(tuple, fp.tolist()))))
    return tiles


def robot(robot_id, pose, tag_id, role="assembly", tag_size=0.10, tag_height=0.42):  # type: ignore[no-untyped-def]
    T = ((1.0, 0.0, 0.0, 0.05), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, tag_height), (0.0, 0.0, 0.0, 1.0))
    return RobotSnapshot(robot_id, tuple(pose), role, tag_id, tag_size, ROBOT_BOX, tag_height_m=tag_height, T_base_tag=T)


def snapshot(robots, tiles, time_s=0.0, structure_pose=(0.0, 0.0, 0.0)):  # type: ignore[no-untyped-def]
    return WorldSnapshot(time_s, {r.id: r for r in robots}, tuple(tiles), structure_pose=structure_pose)
