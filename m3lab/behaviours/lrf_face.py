"""The flat face in front of the laser (a parts cache's front, the base tiles' edge) from one scan.

Pure numpy on a scan's angles and ranges (metres, REP-103: x forward, y left, angles
counter-clockwise), so it is tested on synthetic scans and runs on the real URG's unchanged.
A line is found by RANSAC among the points in a window ahead, then refined by a total least
squares fit of its inliers: the alignment needs the face's distance and its angle to a
centimetre and a degree, and a cache's side faces or the wall behind must not pull the fit.

A face is one unbroken stretch: a candidate line scores the points of its longest run, not all
its inliers. Scored by all of them, a line grazing two faces won: on the testbed the base's face
and a tile standing 4 cm behind it beside the base drew a line 10 degrees off, and a robot
driving 0.9 m to the face on it came 3-7 cm to the side (docs/demo.md row 31).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


#: the refit's narrowest band: a side face meeting the face at a corner (a trapezoid beside the
#: testbed's base) leaves it within millimetres; the band is 3 robust sigmas of the residuals above it
MIN_BAND_M = 0.002
#: at most this many refits (each sheds a side face's farthest points: a shallow one takes several)
REFITS = 12


@dataclass(frozen=True)
class FaceWindow:
    """Where the face is looked for, in the laser's frame."""

    max_range_m: float = 1.5      # farther points (the arena wall) are ignored
    half_width_m: float = 0.40    # |y| of the points kept
    inlier_m: float = 0.01        # a point within this of the line belongs to it
    max_gap_m: float = 0.05       # a face is one run of points: a wider gap along the line ends it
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
    for _ in range(REFITS):  # refit, then keep the longest run within a band the residuals set
        if inliers.sum() < window.min_points:
            return None
        centre, n = _tls(pts[inliers])
        residuals = np.abs((pts[inliers] - centre) @ n)
        band = min(window.inlier_m, max(MIN_BAND_M, 3 * 1.4826 * float(np.median(residuals))))
        kept = _longest_run(pts, centre, n, window, band)
        if np.array_equal(kept, inliers):
            break
        inliers = kept
    if inliers.sum() < window.min_points:
        return None
    return _fit(pts[inliers])


def _ransac_inliers(pts: np.ndarray, window: FaceWindow) -> np.ndarray:
    """The longest run of the best of `iterations` lines through two random points (all drawn and
    counted at once; a run is measured only for a line with more inliers than the best run)."""
    rng = np.random.default_rng(window.seed)
    i = rng.integers(len(pts), size=window.iterations)
    j = (i + rng.integers(1, len(pts), size=window.iterations)) % len(pts)
    d = pts[j] - pts[i]
    norm = np.hypot(d[:, 0], d[:, 1])
    keep = norm > 1e-6
    i, normals = i[keep], np.stack([-d[keep, 1], d[keep, 0]], axis=1) / norm[keep, None]
    counts = (np.abs((pts[None, :, :] - pts[i][:, None, :]) @ normals[:, :, None])[..., 0] <= window.inlier_m).sum(axis=1)
    best, best_count = np.zeros(len(pts), dtype=bool), 0
    for k in np.argsort(-counts, kind="stable"):
        if counts[k] <= best_count:
            break  # no line left whose longest run can beat the best one's
        run = _longest_run(pts, pts[i[k]], normals[k], window)
        if run.sum() > best_count:
            best, best_count = run, int(run.sum())
    return best


def _longest_run(pts: np.ndarray, point: np.ndarray, n: np.ndarray, window: FaceWindow,
                 band_m: float | None = None) -> np.ndarray:
    """The points within `band_m` (default `inlier_m`) of the line through `point` with normal `n`,
    cut at every gap along it wider than `max_gap_m`: the longest piece."""
    near = np.flatnonzero(np.abs((pts - point) @ n) <= (window.inlier_m if band_m is None else band_m))
    run = np.zeros(len(pts), dtype=bool)
    if near.size == 0:
        return run
    along = (pts[near] - point) @ np.array([-n[1], n[0]])
    order = np.argsort(along)
    cuts = np.flatnonzero(np.diff(along[order]) > window.max_gap_m) + 1
    pieces = np.split(order, cuts)
    run[near[max(pieces, key=len)]] = True
    return run


def _tls(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total least squares: the points' centre and the line's unit normal."""
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    return centre, vt[1]


def _fit(pts: np.ndarray) -> Face:
    centre, n = _tls(pts)  # n: the direction of least spread, the line's normal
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
