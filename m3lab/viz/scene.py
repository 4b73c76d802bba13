"""The tiles as 3D prisms for Foxglove's scene: each tile's footprint extruded by its height,
coloured by its state (m3lab.viz.style), in the structure's frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

from m3lab.structure.model import Structure
from m3lab.viz.events import TilePose
from m3lab.viz.style import rgba

#: the frame the tiles are drawn in; a transform from "world" places it (identity by default)
STRUCTURE_FRAME = "structure"
#: the frame of a tile's own pose (TileChange.pose: a fallen tile where it lies) and of the robots
WORLD_FRAME = "world"


@dataclass(frozen=True, slots=True)
class TileShape:
    """What the scene needs of a tile: where the structure puts it, its footprint (m, in the
    tile's frame) and its height (m)."""

    pose: TilePose
    footprint: tuple[tuple[float, float], ...]
    height_m: float
    kind: str


def tile_shapes(structure: Structure) -> dict[int, TileShape]:
    out = {}
    for tid, tile in structure.tiles.items():
        tt = structure.tile_types[tile.type]
        out[tid] = TileShape(TilePose(*tile.position, tile.yaw), tuple(tt.footprint), tt.height, tile.type)
    return out


def prism_triangles(footprint: tuple[tuple[float, float], ...], height_m: float) -> list[tuple[float, float, float]]:
    """A convex footprint extruded from z 0 to `height_m`, as a triangle list (three points a
    triangle): the bottom and top as fans, each side as two triangles."""
    pts = list(footprint)
    n = len(pts)
    tris: list[tuple[float, float, float]] = []
    for i in range(1, n - 1):
        (ax, ay), (bx, by), (cx, cy) = pts[0], pts[i], pts[i + 1]
        tris += [(ax, ay, 0.0), (cx, cy, 0.0), (bx, by, 0.0)]
        tris += [(ax, ay, height_m), (bx, by, height_m), (cx, cy, height_m)]
    for i in range(n):
        (ax, ay), (bx, by) = pts[i], pts[(i + 1) % n]
        tris += [(ax, ay, 0.0), (bx, by, 0.0), (bx, by, height_m)]
        tris += [(ax, ay, 0.0), (bx, by, height_m), (ax, ay, height_m)]
    return tris


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """x, y, z, w of a rotation by `yaw_rad` about z."""
    return (0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2))


class TileScene:
    """Makes the tiles' SceneEntities; each tile's triangles are built once and reused."""

    def __init__(self, shapes: dict[int, TileShape]) -> None:
        import foxglove.messages as fm

        self.fm = fm
        self.shapes = shapes
        self._points: dict[int, list] = {}

    def entity(self, tile: int, state: str, pose: TilePose | None, t: float):  # type: ignore[no-untyped-def]
        """A Foxglove SceneEntity for one tile in its state, where the structure puts it, or at
        `pose` in the world frame (a fallen tile lies elsewhere)."""
        fm = self.fm
        shape = self.shapes[tile]
        points = self._points.get(tile)
        if points is None:
            points = [fm.Point3(x=x, y=y, z=z) for x, y, z in prism_triangles(shape.footprint, shape.height_m)]
            self._points[tile] = points
        where = pose or shape.pose
        qx, qy, qz, qw = yaw_quaternion(where.yaw_rad)
        r, g, b, a = rgba(state)
        body = fm.TriangleListPrimitive(
            pose=fm.Pose(position=fm.Vector3(x=where.x_m, y=where.y_m, z=where.z_m),
                         orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw)),
            points=points, color=fm.Color(r=r, g=g, b=b, a=a))
        label = fm.TextPrimitive(
            pose=fm.Pose(position=fm.Vector3(x=where.x_m, y=where.y_m, z=where.z_m + shape.height_m + 0.01),
                         orientation=fm.Quaternion(w=1.0)),
            billboard=True, font_size=12.0, scale_invariant=True, color=fm.Color(r=1.0, g=1.0, b=1.0, a=1.0),
            text=f"{tile} {state}")
        return fm.SceneEntity(timestamp=fm.Timestamp.from_epoch_secs(t), frame_id=STRUCTURE_FRAME if pose is None else WORLD_FRAME, id=f"tile/{tile}",
                              triangles=[body], texts=[label])
