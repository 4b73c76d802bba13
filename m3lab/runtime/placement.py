"""Where a tile goes on the floor, and from where a robot places it (sans I/O).

A structure file gives each tile's pose in the structure's frame: the centre of its bottom face
(x, y, z up from the base's top) and its yaw. The lab file gives the structure frame's pose on
the floor (`structure.pose`: x, y, yaw). This module turns the two into

- the tile's placement point on the floor (world frame) and its yaw there;
- the face of the structure's base the robot places it from, the robot's approach pose in front
  of that face, and the point in that face's own frame (`FacePoint`: behind the face, along it,
  height) that the placement behaviour aims at once the laser has aligned the robot to the face;
- the gripper's yaw about the vertical, relative to the robot squared up to that face.

The base's faces. A structure that holds its own base (prebuilt tiles, as the testbed's tiles
1 and 2) is measured from the floor: its z is up from the floor, and the face the laser sees is
the base's own front edge, the box around the prebuilt tiles' footprints (the testbed's origin
is the middle of its base, 8.5 cm behind that edge). A structure without one stands on a base
outside it: its origin is the middle of that base's *front* face, x into the structure, so the
front face is the line x = 0, and its z is up from the base's top (`base_top_z_m`, in base_link).
The other three faces (back, left, right) are the sides of the box around the tiles' footprints
and the front. A tile is placed from the front when the arm reaches it from there
(`reach_m` behind the face), otherwise from the nearest other face. A robot places from the
face's *station*: the point of the face halfway along the stretch its tiles span, which is not
the face's middle when the tiles stand to one side of it (the testbed's span -12 to +21 cm of
its base's middle: from the middle, tile 9 was in the arm's reach only with the robot less than
9 mm to its right, from the station 5.4 cm, docs/demo.md row 39). The robot, aligned to a
face, looks along its inward normal, so a tile's yaw relative to the gripper is its yaw in the
structure frame less the normal's; a tile that is symmetric under a half turn (the paper's
square tiles, the blocks) is gripped the same either way, so the yaw is given in (-pi/2, pi/2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from m3lab.behaviours.pickup import FacePoint
from m3lab.errors import M3labError
from m3lab.structure.model import Structure
from m3lab.world.bodies import GRASP_ABOVE_BOTTOM_M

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

    def along(self, x: float, y: float) -> float:
        """How far a structure-frame point lies along the face from its middle (to the left, seen from before it)."""
        nx, ny = self.normal
        return -(x - self.middle[0]) * ny + (y - self.middle[1]) * nx

    def moved_along(self, d: float) -> "Face":
        """The same face line with its middle `d` along it."""
        nx, ny = self.normal
        return replace(self, middle=(self.middle[0] - d * ny, self.middle[1] + d * nx))

    def point(self, x: float, y: float, z: float) -> FacePoint:
        """A structure-frame point as the face sees it: behind it, along it (to the left), up."""
        nx, ny = self.normal
        dx, dy = x - self.middle[0], y - self.middle[1]
        return FacePoint(behind_m=dx * nx + dy * ny, along_m=-dx * ny + dy * nx, z_m=z)


def _footprint_box(structure: Structure, tiles) -> tuple[float, float, float, float]:  # type: ignore[no-untyped-def]
    """x0, x1, y0, y1 of the box around the footprints of `tiles` (structure frame)."""
    xs, ys = [], []
    for t in tiles:
        tile = structure.tiles[t]
        for fx, fy in structure.tile_types[tile.type].footprint:
            c, s = math.cos(tile.yaw), math.sin(tile.yaw)
            xs.append(tile.position[0] + c * fx - s * fy)
            ys.append(tile.position[1] + s * fx + c * fy)
    return min(xs), max(xs), min(ys), max(ys)


def base_faces(structure: Structure) -> dict[str, Face]:
    """The base's four faces: the front where the laser sees the base (the prebuilt base's front
    edge, else the line x = 0), the others on the box around the tiles and the front."""
    if structure.prebuilt:
        bx0, _, by0, by1 = _footprint_box(structure, structure.prebuilt)
        front = (bx0, (by0 + by1) / 2)
    else:
        front = (0.0, 0.0)
    x0, x1, y0, y1 = _footprint_box(structure, structure.tiles)
    x0, x1, y0, y1 = min(x0, front[0]), max(x1, front[0]), min(y0, front[1]), max(y1, front[1])
    return {"front": Face("front", front, FACE_NORMALS["front"]),
            "back": Face("back", (x1, (y0 + y1) / 2), FACE_NORMALS["back"]),
            "left": Face("left", ((x0 + x1) / 2, y1), FACE_NORMALS["left"]),
            "right": Face("right", ((x0 + x1) / 2, y0), FACE_NORMALS["right"])}


def face_stations(structure: Structure, reach_m: float = DEFAULT_REACH_M) -> dict[str, Face]:
    """The base's faces, each with its middle moved to its station: halfway along the stretch the
    centres of the tiles placed from it span (a face no tile is placed from keeps its middle).
    Placement targets and approach poses are measured from the station, so the arm's reach is
    shared evenly between the tiles at the stretch's two ends."""
    faces = base_faces(structure)
    spans: dict[str, list[float]] = {}
    for t, tile in structure.tiles.items():
        if t in structure.prebuilt:
            continue
        face = _face_for(faces, tile.position[0], tile.position[1], reach_m)
        spans.setdefault(face.name, []).append(face.along(tile.position[0], tile.position[1]))
    return {name: face.moved_along((min(spans[name]) + max(spans[name])) / 2) if name in spans else face
            for name, face in faces.items()}


def _face_for(faces: dict[str, Face], x: float, y: float, reach_m: float) -> Face:
    """The face a tile at (x, y) is placed from: the front if the arm reaches it from there, else the nearest other."""
    return faces["front"] if x - faces["front"].middle[0] <= reach_m else _nearest_face(faces, x, y)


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
    face_middle_floor: tuple[float, float] | None = None   # that face's station on the floor (world): the
    # point targets are measured along from (the face's middle moved to halfway along its tiles' span)


def place_tile(structure: Structure, tile_id: int, structure_pose: Pose2, base_top_z_m: float = 0.05,
               reach_m: float = DEFAULT_REACH_M, standoff_m: float = DEFAULT_STANDOFF_M,
               faces: dict[str, Face] | None = None) -> TilePlacement:
    """The placement of `tile_id` with the structure at `structure_pose` on the floor, from its
    face's station (`faces`: `face_stations(structure, reach_m)`)."""
    faces = faces or face_stations(structure, reach_m)
    tile = structure.tiles[tile_id]
    x, y, z = tile.position
    face = _face_for(faces, x, y, reach_m)
    mx, my = to_floor(structure_pose, *face.middle)
    nx, ny = to_floor((0.0, 0.0, structure_pose[2]), *face.normal)
    approach = (mx - standoff_m * nx, my - standoff_m * ny, wrap(structure_pose[2] + face.yaw))
    return TilePlacement(tile_id, (*to_floor(structure_pose, x, y), z), wrap(structure_pose[2] + tile.yaw), face.name,
                         approach, face.point(x, y, grasp_z_of_level_0(structure, base_top_z_m) + z),
                         half_turn(tile.yaw - face.yaw), (mx, my))


def grasp_z_of_level_0(structure: Structure, base_top_z_m: float) -> float:
    """The fingers' height in base_link for a tile whose bottom is at the structure's z = 0: on the
    floor for a structure that holds its base (the fingers hold a tile 1 cm above its bottom), on
    `base_top_z_m` for one that stands on a base outside it."""
    return GRASP_ABOVE_BOTTOM_M if structure.prebuilt else base_top_z_m


def _nearest_face(faces: dict[str, Face], x: float, y: float) -> Face:
    others = [f for f in faces.values() if f.name != "front"]
    return min(others, key=lambda f: f.point(x, y, 0.0).behind_m)


def place_all(structure: Structure, structure_pose: Pose2, base_top_z_m: float = 0.05,
              reach_m: float = DEFAULT_REACH_M, standoff_m: float = DEFAULT_STANDOFF_M) -> dict[int, TilePlacement]:
    faces = face_stations(structure, reach_m)
    return {t: place_tile(structure, t, structure_pose, base_top_z_m, reach_m, standoff_m, faces)
            for t in structure.tiles}


def structure_on_floor(structure: Structure, structure_pose: Pose2) -> Structure:
    """The same structure with its tiles' poses in the world frame (what the inspection renders)."""
    tiles = {t: replace(tile, position=(*to_floor(structure_pose, tile.position[0], tile.position[1]), tile.position[2]),
                        yaw=wrap(structure_pose[2] + tile.yaw))
             for t, tile in structure.tiles.items()}
    return replace(structure, tiles=tiles)


#: how far to a side of its face's station a robot may stand and still reach every target: by
#: the truth, the drive to the face ended 0.6-3.4 cm to the side in the demos (docs/demo.md rows 28, 38)
PLACE_LATERAL_TOLERANCE_M = 0.04
#: and how far nearer or farther than the alignment's distance (its own tolerance, and some)
PLACE_DISTANCE_TOLERANCE_M = 0.005


def place_alignment_m(targets: list[FacePoint], arm_config, laser_mount: tuple[float, float, float],  # type: ignore[no-untyped-def]
                      approach_m: float, longest_m: float, shortest_m: float = 0.05, step_m: float = 0.01,
                      lateral_m: float = PLACE_LATERAL_TOLERANCE_M,
                      distance_m: float = PLACE_DISTANCE_TOLERANCE_M) -> float:
    """The laser's distance to the base's face from which the arm reaches every target (and the
    point `approach_m` above it) with the tool pointing down, the robot standing up to `lateral_m`
    to either side of the station and `distance_m` nearer or farther: the longest such distance,
    from `longest_m` (the cache's) down to `shortest_m` in steps. The testbed's tiles lie 8.5 cm
    behind its base's edge and 17 cm to either side of its station: from 13 cm, 10 of its 12
    goals are out of the default arm's reach."""
    distance = longest_m
    while distance >= shortest_m - 1e-9:
        if all(_reaches(arm_config, laser_mount, t, distance + dd, side, dz)
               for t in targets for dd in (-distance_m, 0.0, distance_m)
               for side in (-lateral_m, -lateral_m / 2, 0.0, lateral_m / 2, lateral_m) for dz in (0.0, approach_m)):
            return round(distance, 3)
        distance -= step_m
    raise M3labError(f"no alignment distance from {longest_m:g} m down to {shortest_m:g} m puts every tile in the "
                     f"arm's reach with the robot up to {lateral_m * 100:g} cm to a side of its station")


def _reaches(arm_config, laser_mount: tuple[float, float, float], target: FacePoint, distance: float,  # type: ignore[no-untyped-def]
             side: float, dz: float) -> bool:
    """Whether the arm reaches `dz` above `target`, the laser `distance` before the face squarely
    and the robot `side` along the face (to the left) from the station."""
    from m3lab.drivers.crustcrawler.kinematics import ToolPose, UnreachableError, from_base_link, inverse

    mx, my, myaw = laser_mount
    c, s = math.cos(myaw), math.sin(myaw)
    px, py = distance + target.behind_m, target.along_m - side
    bx, by = mx + c * px - s * py, my + s * px + c * py
    try:
        inverse(arm_config, ToolPose(*from_base_link(arm_config, [bx, by, target.z_m + dz]), math.pi / 2))
    except (UnreachableError, M3labError):
        return False
    return True


def cache_for(caches, tile_type: str, home: tuple[float, float] | None):  # type: ignore[no-untyped-def]
    """The parts cache a robot fetches a tile type from: of the caches holding that type, the one
    nearest the robot's home (its park pose, else its start pose), so that a lab with a cache of
    each type on each robot's side keeps every robot's drives on its own side; the first cache
    when no cache holds the type (the lab file's own order)."""
    holding = [c for c in caches if c.tile_type == tile_type]
    if not holding:
        return caches[0]
    if home is None:
        return holding[0]
    return min(holding, key=lambda c: math.hypot(c.pose[0] - home[0], c.pose[1] - home[1]))


#: after its placement a robot backs away from the face's approach by this much, toward its park
#: pose, before it frees the face's zone: the next robot drives to that approach
LEAVE_SIDEWAYS_M = 0.7


def leave_pose(approach: Pose2, home: tuple[float, float] | None, sideways_m: float = LEAVE_SIDEWAYS_M) -> Pose2:
    """Where a robot backs away to from a face: its approach pose moved `sideways_m` along the face
    toward the robot's home (its park pose), facing the face still; the approach itself without a home."""
    ax, ay, ayaw = approach
    if home is None:
        return approach
    tx, ty = -math.sin(ayaw), math.cos(ayaw)
    side = 1.0 if (home[0] - ax) * tx + (home[1] - ay) * ty >= 0 else -1.0
    return (ax + side * sideways_m * tx, ay + side * sideways_m * ty, ayaw)


def leave_path(approach: Pose2, home: tuple[float, float] | None) -> tuple[Pose2, ...]:
    """The poses a robot backs away through from a face, holding its zone: straight back out to
    the approach, then sideways to its leave pose. Backing straight to the leave pose swept the
    diagonal across the structure's side, where the scanning robot may stand waiting for the face
    (m3lab.runtime.patrol_zones: a demo's m3-2 passed it 9.98 cm off, docs/demo.md row 37)."""
    leave = leave_pose(approach, home)
    return (approach,) if leave == approach else (approach, leave)
