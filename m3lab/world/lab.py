"""The World of a lab file: its structure on the floor, its caches, its robots where they stand."""

from __future__ import annotations

from m3lab.errors import ConfigError
from m3lab.labconfig import LabConfig
from m3lab.world.bodies import CacheBody, RobotBody
from m3lab.world.world import World

#: the scanning robot's body reaches higher (its Kinect mast)
SCANNER_HEIGHT_M = 0.70


def world_from_lab(lab: LabConfig) -> World:
    """The prebuilt tiles stand, every cache holds its first tile (kept stocked), and every robot
    stands at its start pose, else at its park pose (a ConfigError names a robot with neither)."""
    structure = None
    if lab.structure is not None:
        from m3lab.structure.loader import load_structure

        structure = load_structure(lab.structure.file)
    world = World(structure, lab.floor.structure_pose)
    for cache in lab.caches:
        world.tile_type(cache.tile_type)  # an unknown type is refused before anything starts
        world.add_cache(CacheBody(cache.id, tuple(cache.pose), cache.tile_type, tile_yaw=cache.tile_yaw))
    for robot in lab.robots:
        pose = robot.start_pose or lab.park_poses.get(robot.id)
        if pose is None:
            raise ConfigError(f"{lab.path}: robot {robot.id} has no start_pose and no park pose: "
                              "the simulated lab needs to know where it stands")
        world.add_robot(RobotBody(robot.id, robot.role, tuple(float(v) for v in pose), robot.tag_id,  # type: ignore[arg-type]
                                  robot.tag_size, robot.tag_height,
                                  tuple(tuple(float(v) for v in row) for row in robot.T_base_tag),
                                  height_m=SCANNER_HEIGHT_M if robot.role == "scanning" else 0.45))
    return world
