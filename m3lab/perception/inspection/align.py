"""Point-to-plane alignment of a view's readings to S_a, with the degrees of freedom it may move.

The floor correction fixes the Kinect's height, roll and pitch from the frame itself; the ICP
must not undo that, or clutter pulls a view a whole tile layer down (issue 15: 42 mm with a
robot 8 cm from the structure). So the inspection's ICP moves only x, y and yaw.

Open3D's `registration_icp` cannot hold degrees of freedom, so this is a small Gauss-Newton
point-to-plane solver: correspondences are the closest points of S_a's meshes (open3d's
`RaycastingScene`, exact) or, for the search, those of a grid of cells cached per S_a (on a
plane the cell's closest point and normal give the same point-to-plane residual as the exact
one). Correspondences further than the stage's distance are dropped and the rest weighted by
Tukey's biweight, so readings that belong to no tile (another robot, a tile in a gripper) do
not pull the alignment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["IcpStage", "SurfaceField", "icp", "near_surface", "pose_search", "yaw_about"]



class SurfaceField:
    """Closest points and face normals of S_a's tile meshes: exact, or from a cached grid."""

    def __init__(self, scene, lo: np.ndarray, hi: np.ndarray, cell_m: float = 0.01, reach_m: float = 0.08) -> None:
        import open3d as o3d

        self._o3d = o3d
        self._scene = scene  # an open3d RaycastingScene holding the tiles only
        self.cell_m = cell_m
        self.origin = np.asarray(lo, dtype=np.float64) - reach_m
        top = np.asarray(hi, dtype=np.float64) + reach_m
        self.shape = np.maximum(np.ceil((top - self.origin) / cell_m).astype(int), 1)
        axes = [self.origin[k] + cell_m * (np.arange(self.shape[k]) + 0.5) for k in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        self._grid_points, self._grid_normals = self.closest(centres)
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)
        self._grid_distance = np.append(np.linalg.norm(centres - self._grid_points, axis=1), np.inf).astype(np.float32)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact: each point's closest point on S_a and that face's normal."""
        query = self._o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32))
        hit = self._scene.compute_closest_points(query)
        return hit["points"].numpy().astype(np.float64), hit["primitive_normals"].numpy().astype(np.float64)

    def _cells(self, points: np.ndarray) -> np.ndarray:
        """Each point's cell index, or -1 outside the grid."""
        index = np.floor((points - self.origin) * (1.0 / self.cell_m)).astype(np.int64)
        flat = index @ self._strides
        flat[~np.all((index >= 0) & (index < self.shape), axis=1)] = -1
        return flat

    def cell_distance(self, points: np.ndarray) -> np.ndarray:
        """The distance from each point's cell centre to S_a (inf outside the grid): within half a
        cell's diagonal of the point's own, and one gather, for scoring many poses."""
        return self._grid_distance[self._cells(points)]

    def closest_cached(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From the grid: the closest point and normal of each point's cell, and which points fall in the grid."""
        index = np.floor((points - self.origin) * (1.0 / self.cell_m)).astype(np.int64)
        inside = np.all((index >= 0) & (index < self.shape), axis=1)
        flat = index @ self._strides
        flat[~inside] = 0
        return self._grid_points[flat], self._grid_normals[flat], inside


@dataclass(frozen=True)
class IcpStage:
    distance_m: float   # correspondences further than this are dropped
    iterations: int
    exact: bool = False  # exact closest points (else the cached grid)


def icp(points: np.ndarray, field: SurfaceField, T: np.ndarray, stages: Sequence[IcpStage],
        damping: float = 1e-6, tolerance: float = 1e-5) -> np.ndarray:
    """The transform T' (starting from T, applied to the world points) that aligns them to S_a by
    moving x, y and yaw only: height, roll and pitch stay T's.

    Each step solves the weighted point-to-plane least squares in (yaw, x, y): a turn by w
    about the vertical through the points' centre c and a shift t moves the residual
    r = n . (p - q) by ((p - c) x n)_z w + n_x t_x + n_y t_y.
    """
    T = np.array(T, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    for stage in stages:
        for _ in range(stage.iterations):
            moved = points @ T[:3, :3].T + T[:3, 3]
            if stage.exact:
                q, n = field.closest(moved)
                usable = np.ones(len(moved), bool)
            else:
                q, n, usable = field.closest_cached(moved)
            offset = moved - q
            usable &= np.einsum("ij,ij->i", offset, offset) < stage.distance_m**2
            if usable.sum() < 10:
                return T
            p, nn, off = moved[usable], n[usable], offset[usable]
            r = np.einsum("ij,ij->i", off, nn)
            w = (1 - (r / stage.distance_m) ** 2) ** 2  # Tukey's biweight with the stage's distance as its scale
            centre = p.mean(axis=0)
            J = np.empty((len(p), 3))
            J[:, 0] = (p[:, 0] - centre[0]) * nn[:, 1] - (p[:, 1] - centre[1]) * nn[:, 0]
            J[:, 1:] = nn[:, :2]
            Jw = J * w[:, None]
            H = Jw.T @ J
            H += damping * np.trace(H) / 3 * np.eye(3)
            yaw, tx, ty = np.linalg.solve(H, -Jw.T @ r)
            c, s = math.cos(yaw), math.sin(yaw)
            inc = np.eye(4)
            inc[:2, :2] = ((c, -s), (s, c))
            inc[:2, 3] = centre[:2] - inc[:2, :2] @ centre[:2] + (tx, ty)
            T = inc @ T
            if abs(yaw) < tolerance and math.hypot(tx, ty) < tolerance:
                break
    return T


def near_surface(points: np.ndarray, field: SurfaceField, distance_m: float) -> np.ndarray:
    """Which points lie within distance_m of S_a, by the field's cached grid (exact on a face's
    plane, up to a cell's size off at its edges)."""
    q, n, inside = field.closest_cached(points)
    offset = points - q
    along = np.abs(np.einsum("ij,ij->i", offset, n))
    return inside & (along < distance_m) & (np.einsum("ij,ij->i", offset, offset) < (distance_m + field.cell_m) ** 2)


def pose_search(points: np.ndarray, field: SurfaceField, pivot_xy: tuple[float, float], yaws_rad: Sequence[float],
                shift_m: float, step_m: float, distance_m: float, keep: int) -> list[tuple[float, np.ndarray]]:
    """The `keep` best poses of a grid of turns about the pivot and shifts in x and y, each
    scored by the share of points whose cell lies within distance_m of S_a: (share, T), best first.

    No ICP runs here, so nothing can pull a pose toward clutter: readings that belong to no
    tile only add the same background to every pose's score, and the right pose stands out.
    """
    offsets = np.arange(-shift_m, shift_m + step_m / 2, step_m)
    shifts = np.array([(dx, dy, 0.0) for dx in offsets for dy in offsets])
    scored: list[tuple[float, np.ndarray]] = []
    for yaw in yaws_rad:
        turn = yaw_about(pivot_xy, yaw)
        turned = points @ turn[:3, :3].T + turn[:3, 3]
        moved = (turned[None, :, :] + shifts[:, None, :]).reshape(-1, 3)
        share = (field.cell_distance(moved) < distance_m).reshape(len(shifts), len(points)).mean(axis=1)
        for k in np.argsort(-share)[:keep]:
            T = turn.copy()
            T[:3, 3] += shifts[k]
            scored.append((float(share[k]), T))
    scored.sort(key=lambda item: -item[0])
    return scored[:keep]


def yaw_about(xy: tuple[float, float], angle: float) -> np.ndarray:
    """A turn by `angle` about the vertical axis through (x, y)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = ((c, -s), (s, c))
    T[:2, 3] = np.array(xy) - T[:2, :2] @ np.array(xy)
    return T
