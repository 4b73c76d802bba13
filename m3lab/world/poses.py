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


def polygon_distance(a: Polygon, b: Polygon) -> float:
    """The gap between two convex polygons (0 when they touch or overlap)."""
    if polygons_overlap(a, b):
        return 0.0
    return min(min(_point_segment(p, q0, q1) for p in src for q0, q1 in _sides(dst)) for src, dst in ((a, b), (b, a)))


def _sides(poly: Polygon) -> list[tuple[Point, Point]]:
    return [(poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))]


def _point_segment(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / L2))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)
