"""The flat face in front of the laser (a parts cache's front, the base tiles' edge) from one scan.

Pure numpy on a scan's angles and ranges (metres, REP-103: x forward, y left, angles
counter-clockwise), so it is tested on synthetic scans and runs on the real URG's unchanged.
A line is found by RANSAC among the points in a window ahead, then refined by a total least
squares fit of its inliers: the alignment needs the face's distance and its angle to a
centimetre and a degree, and a cache's side faces or the wall behind must not pull the fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FaceWindow:
    """Where the face is looked for, in the laser's frame."""

    max_range_m: float = 1.5      # farther points (the arena wall) are ignored
    half_width_m: float = 0.40    # |y| of the points kept
    inlier_m: float = 0.01        # a point within this of the line belongs to it
    min_points: int = 12
    iterations: int = 60
    seed: int = 0


@dataclass(frozen=True)
class Face:
    """The face as a line n·p = distance, its unit normal n pointing away from the laser.

    `yaw_rad` is the normal's angle from the laser's x axis: 0 when the laser faces the face
    squarely, positive when the face's normal points to the left (turn left to square up).
    `lateral_m` is the y of the middle of the seen stretch of the face, and `width_m` that
    stretch's length: when the whole face is in view they are its centre and its width.
    """

    distance_m: float
    yaw_rad: float
    lateral_m: float
    width_m: float
    points: int
    rms_m: float

    def to_json(self) -> dict[str, float | int]:
        return {"distance_m": self.distance_m, "yaw_rad": self.yaw_rad, "lateral_m": self.lateral_m,
                "width_m": self.width_m, "points": self.points, "rms_m": self.rms_m}


def find_face(angles: np.ndarray, ranges: np.ndarray, window: FaceWindow = FaceWindow()) -> Face | None:
    """The face ahead, or None when too few points in the window lie on one line."""
    r = np.asarray(ranges, dtype=float)
    a = np.asarray(angles, dtype=float)
    ok = np.isfinite(r) & (r > 0) & (r <= window.max_range_m)
    pts = np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)
    pts = pts[(pts[:, 0] > 0) & (np.abs(pts[:, 1]) <= window.half_width_m)]
    if len(pts) < window.min_points:
        return None
    inliers = _ransac_inliers(pts, window)
    if inliers.sum() < window.min_points:
        return None
    return _fit(pts[inliers])


def _ransac_inliers(pts: np.ndarray, window: FaceWindow) -> np.ndarray:
    rng = np.random.default_rng(window.seed)
    best = np.zeros(len(pts), dtype=bool)
    for _ in range(window.iterations):
        i, j = rng.choice(len(pts), size=2, replace=False)
        d = pts[j] - pts[i]
        norm = math.hypot(d[0], d[1])
        if norm < 1e-6:
            continue
        n = np.array([-d[1], d[0]]) / norm
        inliers = np.abs((pts - pts[i]) @ n) <= window.inlier_m
        if inliers.sum() > best.sum():
            best = inliers
    return best


def _fit(pts: np.ndarray) -> Face:
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    n = vt[1]  # the direction of least spread: the line's normal
    c = float(n @ centre)
    if c < 0:
        n, c = -n, -c
    residuals = (pts - centre) @ n
    t = np.array([-n[1], n[0]])
    along = (pts - centre) @ t  # the ends, not the mean: rays crowd where the face is nearest
    middle = centre + (along.min() + along.max()) / 2 * t
    return Face(distance_m=c, yaw_rad=math.atan2(n[1], n[0]), lateral_m=float(middle[1]),
                width_m=float(along.max() - along.min()), points=len(pts),
                rms_m=float(np.sqrt(np.mean(residuals ** 2))))
