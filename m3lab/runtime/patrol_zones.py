"""Which faces' zones a leg of the scanning robot's patrol needs: the faces whose corridor it passes.

An assembly robot holding a face's zone drives to the face's approach pose and in to the face,
then backs out to the approach and drives sideways to its leave pose (m3lab.runtime.robot). The
patrol circles the structure and crosses that corridor on a few legs only, so the scanning robot holds a face's zone on the legs (and at the viewpoints they end at)
that come within `PATROL_CLEARANCE_M` of the corridor, and frees it once it is past: robots place
from a face while the patrol is on the structure's other sides. Held for the whole patrol, the
testbed's one face was the demo's bottleneck (each assembly robot waited 123 s of a 395 s run for
it, docs/demo.md row 35).

Waiting never forms a cycle: an assembly robot holds at most one face and waits for nothing
while it does, and the scanning robot, the only robot that holds more than one, takes them in the
one order of FACE_ZONES and holds no cache's.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from m3lab.runtime.placement import TilePlacement, leave_path
from m3lab.world.bodies import CREATE_RADIUS_M
from m3lab.world.world import SAFETY_DISTANCE_M

XY = tuple[float, float]
#: the zones of the structure's faces (m3lab.runtime.placement.FACE_NORMALS), in the one order they are taken
FACE_ZONES = tuple(f"face-{name}" for name in ("back", "front", "left", "right"))
#: a leg this close to a face's corridor (centre lines) needs its zone: two bodies, the world's
#: safety distance and 0.2 m for the robots' drift off their lines
PATROL_CLEARANCE_M = 2 * CREATE_RADIUS_M + SAFETY_DISTANCE_M + 0.2


def face_corridors(placements: Iterable[TilePlacement],
                   homes: Iterable[XY] = ()) -> dict[str, tuple[tuple[XY, XY], ...]]:
    """For each face some tile is placed from, in FACE_ZONES order: its zone -> the segments on the
    floor an assembly robot drives holding it: from the approach to the face's station, and from
    the approach to its leave pose (runtime.placement.leave_path), for each robot's home in `homes`."""
    out: dict[str, tuple[tuple[XY, XY], ...]] = {}
    for p in placements:
        zone = f"face-{p.face}"
        if p.face_middle_floor is None or zone in out:
            continue
        legs = [((p.approach[0], p.approach[1]), p.face_middle_floor)]
        for home in homes:  # the way out each robot drives, leg by leg
            path = [(x, y) for x, y, _ in leave_path(p.approach, home)]
            legs += zip(path, path[1:])
        out[zone] = tuple(legs)
    return {zone: out[zone] for zone in FACE_ZONES if zone in out}


def _point_segment(p: XY, a: XY, b: XY) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    length2 = ax * ax + ay * ay
    s = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
    return math.hypot(p[0] - a[0] - s * ax, p[1] - a[1] - s * ay)


def _crosses(a0: XY, a1: XY, b0: XY, b1: XY) -> bool:
    def side(p: XY, q: XY, r: XY) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return side(a0, a1, b0) * side(a0, a1, b1) < 0 and side(b0, b1, a0) * side(b0, b1, a1) < 0


def segment_distance(a0: XY, a1: XY, b0: XY, b1: XY) -> float:
    """The least distance between the segments a0-a1 and b0-b1 on the floor (0 when they cross)."""
    if _crosses(a0, a1, b0, b1):
        return 0.0
    return min(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1),
               _point_segment(b0, a0, a1), _point_segment(b1, a0, a1))


def faces_for_leg(start: XY, goal: XY, corridors: Mapping[str, tuple[tuple[XY, XY], ...]],
                  clearance_m: float = PATROL_CLEARANCE_M) -> tuple[str, ...]:
    """The face zones a straight leg from `start` to `goal` needs, in the order they are taken."""
    return tuple(zone for zone, segments in corridors.items()
                 if any(segment_distance(start, goal, a, b) < clearance_m for a, b in segments))
