"""SE(2) poses on the floor (x m, y m, yaw rad) and the little geometry the world needs."""

from __future__ import annotations

import math

Pose2 = tuple[float, float, float]
Point = tuple[float, float]
Polygon = tuple[Point, ...]


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def compose(a: Pose2, b: Pose2) -> Pose2:
    """Pose b, given in the frame of pose a, in a's parent frame."""
    ax, ay, ayaw = a
    bx, by, byaw = b
    c, s = math.cos(ayaw), math.sin(ayaw)
    return ax + c * bx - s * by, ay + s * bx + c * by, wrap(ayaw + byaw)


def inverse(a: Pose2) -> Pose2:
    x, y, yaw = a
    c, s = math.cos(yaw), math.sin(yaw)
    return -c * x - s * y, s * x - c * y, wrap(-yaw)


def between(a: Pose2, b: Pose2) -> Pose2:
    """b in the frame of a (the motion that takes a to b, in a's frame)."""
    return compose(inverse(a), b)


def transform_polygon(pose: Pose2, polygon: Polygon) -> Polygon:
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return tuple((x + c * px - s * py, y + s * px + c * py) for px, py in polygon)


def contains(polygon: Polygon, point: Point, margin: float = 0.0) -> bool:
    """Whether a convex counter-clockwise polygon holds the point (within `margin` m of its sides)."""
    px, py = point
    n = len(polygon)
    for i in range(n):
        (x0, y0), (x1, y1) = polygon[i], polygon[(i + 1) % n]
        length = math.hypot(x1 - x0, y1 - y0) or 1.0
        if ((x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)) / length < -margin:
            return False
    return True


def polygons_overlap(a: Polygon, b: Polygon) -> bool:
    """Whether two convex polygons intersect (separating axis theorem)."""
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
            nx, ny = y1 - y0, x0 - x1
            pa = [nx * x + ny * y for x, y in a]
            pb = [nx * x + ny * y for x, y in b]
            if max(pa) <= min(pb) or max(pb) <= min(pa):
                return False
    return True
