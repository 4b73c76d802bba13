"""Where a tile goes on the floor, and from where a robot places it (sans I/O).

A structure file gives each tile's pose in the structure's frame: the centre of its bottom face
(x, y, z up from the base's top) and its yaw. The lab file gives the structure frame's pose on
the floor (`structure.pose`: x, y, yaw). This module turns the two into

- the tile's placement point on the floor (world frame) and its yaw there;
- the face of the structure's base the robot places it from, the robot's approach pose in front
  of that face, and the point in that face's own frame (`FacePoint`: behind the face, along it,
  height) that the placement behaviour aims at once the laser has aligned the robot to the face;
- the gripper's yaw about the vertical, relative to the robot squared up to that face.

The base's faces: the structure frame's origin is the middle of its *front* face, x into the
structure, so the front face is the line x = 0 with its inward normal +x. The other three
(back, left, right) are the sides of the base's footprint, taken as the box around the tiles'
footprints and the origin. A tile is placed from the front when the arm reaches it from there
(`reach_m` behind the face), otherwise from the nearest other face. The robot, aligned to a
face, looks along its inward normal, so a tile's yaw relative to the gripper is its yaw in the
structure frame less the normal's; a tile that is symmetric under a half turn (the paper's
square tiles, the blocks) is gripped the same either way, so the yaw is given in (-pi/2, pi/2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from m3lab.behaviours.pickup import FacePoint
from m3lab.structure.model import Structure

Pose2 = tuple[float, float, float]

#: inward normal of each face of the base, in the structure frame
FACE_NORMALS = {"front": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, -1.0), "right": (0.0, 1.0)}
#: how far behind the front face the arm reaches a tile (the default arm aligned at PICKUP_DISTANCE_M)
DEFAULT_REACH_M = 0.25
#: the approach pose's distance in front of a face: where the laser sees the whole face
DEFAULT_STANDOFF_M = 1.1


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def half_turn(angle: float) -> float:
    """`angle` modulo pi, in (-pi/2, pi/2]: a gripper yaw for a tile symmetric under a half turn."""
    a = math.remainder(angle, math.pi)
    return math.pi / 2 if math.isclose(a, -math.pi / 2) else a


def to_floor(structure_pose: Pose2, x: float, y: float) -> tuple[float, float]:
    """A point of the structure frame on the floor."""
    sx, sy, syaw = structure_pose
    c, s = math.cos(syaw), math.sin(syaw)
    return sx + c * x - s * y, sy + s * x + c * y


def from_floor(structure_pose: Pose2, x: float, y: float) -> tuple[float, float]:
    """A point of the floor in the structure frame."""
    sx, sy, syaw = structure_pose
    c, s = math.cos(syaw), math.sin(syaw)
    dx, dy = x - sx, y - sy
    return c * dx + s * dy, -s * dx + c * dy


@dataclass(frozen=True)
class Face:
    """One face of the base: its middle (structure frame) and inward normal."""

    name: str
    middle: tuple[float, float]
    normal: tuple[float, float]

    @property
    def yaw(self) -> float:
        """The direction of the inward normal in the structure frame: a robot facing the face looks along it."""
        return math.atan2(self.normal[1], self.normal[0])

    def point(self, x: float, y: float, z: float) -> FacePoint:
        """A structure-frame point as the face sees it: behind it, along it (to the left), up."""
        nx, ny = self.normal
        dx, dy = x - self.middle[0], y - self.middle[1]
        return FacePoint(behind_m=dx * nx + dy * ny, along_m=-dx * ny + dy * nx, z_m=z)


def base_faces(structure: Structure) -> dict[str, Face]:
    """The base's four faces: the front at the origin, the others on the box around the tiles."""
    xs, ys = [0.0], [0.0]
    for tile in structure.tiles.values():
        for fx, fy in structure.tile_types[tile.type].footprint:
            c, s = math.cos(tile.yaw), math.sin(tile.yaw)
            xs.append(tile.position[0] + c * fx - s * fy)
            ys.append(tile.position[1] + s * fx + c * fy)
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    return {"front": Face("front", (0.0, 0.0), FACE_NORMALS["front"]),
            "back": Face("back", (x1, (y0 + y1) / 2), FACE_NORMALS["back"]),
            "left": Face("left", ((x0 + x1) / 2, y1), FACE_NORMALS["left"]),
            "right": Face("right", ((x0 + x1) / 2, y0), FACE_NORMALS["right"])}


@dataclass(frozen=True)
class TilePlacement:
    """Where one tile goes and how the robot gets there."""

    tile: int
    floor_xyz: tuple[float, float, float]   # the tile's bottom centre on the floor (world), z up from the base's top
    floor_yaw_rad: float                    # its yaw in the world
    face: str                               # the base's face it is placed from
    approach: Pose2                         # the robot's world pose in front of that face, facing it
    target: FacePoint                       # the point the placement aims at, in the face's frame
    gripper_yaw_rad: float                  # the tile's yaw relative to the robot squared up to the face


def place_tile(structure: Structure, tile_id: int, structure_pose: Pose2, base_top_z_m: float = 0.05,
               reach_m: float = DEFAULT_REACH_M, standoff_m: float = DEFAULT_STANDOFF_M,
               faces: dict[str, Face] | None = None) -> TilePlacement:
    """The placement of `tile_id` with the structure at `structure_pose` on the floor."""
    faces = faces or base_faces(structure)
    tile = structure.tiles[tile_id]
    x, y, z = tile.position
    face = faces["front"] if x <= reach_m else _nearest_face(faces, x, y)
    mx, my = to_floor(structure_pose, *face.middle)
    nx, ny = to_floor((0.0, 0.0, structure_pose[2]), *face.normal)
    approach = (mx - standoff_m * nx, my - standoff_m * ny, wrap(structure_pose[2] + face.yaw))
    return TilePlacement(tile_id, (*to_floor(structure_pose, x, y), z), wrap(structure_pose[2] + tile.yaw), face.name,
                         approach, face.point(x, y, base_top_z_m + z), half_turn(tile.yaw - face.yaw))


def _nearest_face(faces: dict[str, Face], x: float, y: float) -> Face:
    others = [f for f in faces.values() if f.name != "front"]
    return min(others, key=lambda f: f.point(x, y, 0.0).behind_m)


def place_all(structure: Structure, structure_pose: Pose2, base_top_z_m: float = 0.05,
              reach_m: float = DEFAULT_REACH_M, standoff_m: float = DEFAULT_STANDOFF_M) -> dict[int, TilePlacement]:
    faces = base_faces(structure)
    return {t: place_tile(structure, t, structure_pose, base_top_z_m, reach_m, standoff_m, faces)
            for t in structure.tiles}


def structure_on_floor(structure: Structure, structure_pose: Pose2) -> Structure:
    """The same structure with its tiles' poses in the world frame (what the inspection renders)."""
    tiles = {t: replace(tile, position=(*to_floor(structure_pose, tile.position[0], tile.position[1]), tile.position[2]),
                        yaw=wrap(structure_pose[2] + tile.yaw))
             for t, tile in structure.tiles.items()}
    return replace(structure, tiles=tiles)
