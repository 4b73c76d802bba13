"""Where a released tile ends up: standing where it was let go if it is supported, else on the floor.

The rules (tolerances chosen here, documented in docs/simulated_lab.md):
- A tile released over its planned place in the structure *is* that structure tile: its type is
  the planned one, its footprint covers at least `MATCH_OVERLAP` of the planned footprint, and
  its bottom is within `SUPPORT_TOL_M` of the planned height. It stands (its height snapped to
  the planned one, its x, y and yaw as released) when every tile the structure says supports it
  stands (m3lab.structure's `supports` graph; a floor tile rests on the floor), and it does not
  cut into a standing tile. Its placement error is the released pose against the planned one.
- Any other released tile stands on the highest surface under its footprint's centroid (a
  standing tile's top, a cache's top, the floor) if its bottom is within `SUPPORT_TOL_M` of it:
  "standing" (no structure id) on a tile or a cache, "floor" on the floor.
- Everything else falls and stays on the floor. A tile that falls onto the structure or a cache
  slides off: it lands just clear of them, straight out from their middle, so the laser and the
  cameras see it beside them and the scanning robot finds its planned place empty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from m3lab.structure.geometry import overlap_area
from m3lab.structure.model import TileType
from m3lab.structure.tiletypes import polygon_area, polygon_centroid
from m3lab.world.poses import Polygon, contains, transform_polygon, wrap

SUPPORT_TOL_M = 0.015    # a bottom this close above (or pressed this far below) a surface rests on it
MATCH_OVERLAP = 0.7      # the share of the planned footprint a tile must cover to be that tile
CUT_IN_AREA = 0.1        # a tile overlapping a standing one at its level by this share of its area cannot be there
LANDING_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class Planned:
    """A structure tile's planned place on the floor frame."""

    id: int
    type: TileType
    position: tuple[float, float, float]
    yaw: float
    supports: tuple[int, ...]          # the structure tiles it rests on

    def polygon(self) -> Polygon:
        return transform_polygon((self.position[0], self.position[1], self.yaw), self.type.footprint)


@dataclass(frozen=True)
class Solid:
    """Something a tile can rest on or hit: a standing tile or a cache, its footprint and z-range."""

    polygon: Polygon
    z0: float
    z1: float
    id: int | None = None


@dataclass(frozen=True)
class Settled:
    state: str                                # "standing" or "floor"
    position: tuple[float, float, float]      # bottom-face centre
    yaw: float
    id: int | None = None                     # the structure tile it is
    error_xy_m: float | None = None           # against the planned pose, for a structure tile
    error_yaw_rad: float | None = None
    reason: str = ""


def settle(type_: TileType, position: tuple[float, float, float], yaw: float, planned: list[Planned],
           standing: list[Solid], caches: list[Solid], origin: tuple[float, float]) -> Settled:
    """Where a tile let go at `position` (bottom-face centre) and `yaw` comes to rest.

    `planned`: the structure tiles not standing now; `standing`: the standing tiles (ids where
    they have one); `origin`: the structure's origin on the floor (what a falling tile slides off)."""
    polygon = transform_polygon((position[0], position[1], yaw), type_.footprint)
    area = polygon_area(type_.footprint)
    up = {s.id for s in standing if s.id is not None}
    for p in planned:
        if p.type.name != type_.name or abs(position[2] - p.position[2]) > SUPPORT_TOL_M:
            continue
        if overlap_area(polygon, p.polygon()) < MATCH_OVERLAP * area:
            continue
        missing = [s for s in p.supports if s not in up]
        error = (math.hypot(position[0] - p.position[0], position[1] - p.position[1]), abs(wrap(yaw - p.yaw)))
        if missing:
            why = f"tile {p.id} released without its support{'s' if len(missing) > 1 else ''} {', '.join(map(str, missing))}"
            return _fall(type_, position, yaw, polygon, standing + caches, origin, why, p.id, error)
        blocked = _cut_into(polygon, p.position[2], p.position[2] + type_.height, standing, area)
        if blocked is not None:
            return _fall(type_, position, yaw, polygon, standing + caches, origin,
                         f"tile {p.id} cuts into a standing tile", p.id, error)
        return Settled("standing", (position[0], position[1], p.position[2]), yaw, p.id, *error,
                       reason=f"tile {p.id} stands")
    centroid = _centroid(polygon)
    surface, on = 0.0, None
    for solid in standing + caches:
        if solid.z1 <= position[2] + SUPPORT_TOL_M and solid.z1 > surface and contains(solid.polygon, centroid):
            surface, on = solid.z1, solid
    if position[2] - surface <= SUPPORT_TOL_M and \
            _cut_into(polygon, surface, surface + type_.height, standing, area) is None:
        state = "floor" if on is None else "standing"
        return Settled(state, (position[0], position[1], surface), yaw,
                       reason="on the floor" if on is None else "on a tile or a cache, not at a planned place")
    return _fall(type_, position, yaw, polygon, standing + caches, origin,
                 f"released {position[2] - surface:.3f} m above what is under it")


def _fall(type_: TileType, position, yaw: float, polygon: Polygon, solids: list[Solid], origin,
          why: str, planned_id: int | None = None, error: tuple[float, float] | None = None) -> Settled:
    x, y = position[0], position[1]
    under = [s for s in solids if overlap_area(polygon, s.polygon) > 0.0]
    if under:  # slide off them, straight out from the middle of what it fell on
        vertices = [v for s in under for v in s.polygon]
        cx, cy = (origin if any(s.id is not None for s in under)
                  else (sum(v[0] for v in vertices) / len(vertices), sum(v[1] for v in vertices) / len(vertices)))
        dx, dy = x - cx, y - cy
        norm = math.hypot(dx, dy)
        dx, dy = (dx / norm, dy / norm) if norm > 1e-9 else (1.0, 0.0)
        reach = max(math.hypot(vx - cx, vy - cy) for vx, vy in vertices)
        radius = max(math.hypot(px, py) for px, py in type_.footprint)
        x, y = cx + dx * (reach + radius + LANDING_CLEARANCE_M), cy + dy * (reach + radius + LANDING_CLEARANCE_M)
    return Settled("floor", (x, y, 0.0), yaw, None, None if error is None else error[0],
                   None if error is None else error[1],
                   reason=f"{why}: it fell to the floor" + ("" if planned_id is None else f" (planned as tile {planned_id})"))


def _cut_into(polygon: Polygon, z0: float, z1: float, standing: list[Solid], area: float) -> Solid | None:
    for s in standing:
        if min(z1, s.z1) - max(z0, s.z0) > SUPPORT_TOL_M and overlap_area(polygon, s.polygon) > CUT_IN_AREA * area:
            return s
    return None


def _centroid(polygon: Polygon) -> tuple[float, float]:
    return polygon_centroid(list(polygon))
