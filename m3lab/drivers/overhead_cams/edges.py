"""Sub-pixel tag corners from straight-line fits to the black square's four outer edges.

OpenCV's ArucoDetector places tag corners from the thresholded contour or from `cornerSubPix`;
on a blurred 40 px tag both sit about 0.4–1 px inside the true square, and the corner's small
window also sees the data cells, which scatters it along the edge. The black square's outer edge
(black border to white ring) is straight and free of other edges for one cell on either side, so
its sub-pixel position along the whole edge is known far better than at the corner: this fits a
line to each edge and intersects neighbouring lines, as AprilTag's own quad fit does. OpenCV's
`CORNER_REFINE_APRILTAG` does the same but took 270 ms of CPU a frame here, 25 times the budget.
"""

from __future__ import annotations

import cv2
import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import UNDISTORT_CRITERIA

#: Sample points along each edge, kept away from the corners where two edges meet.
ALONG = np.linspace(0.15, 0.85, 14)
#: Profile offsets across the edge, in cells of the 8-cell black square (one cell each side is clean).
ACROSS_CELLS = np.linspace(-0.7, 0.7, 29)
#: A corner moved further than this (in cells) is not trusted: the profiles reach only 0.7 cell.
MAX_SHIFT_CELLS = 0.7
#: Passes: the first starts from OpenCV's corners, up to 2.5 px off for a tag at 45°, where its
#: profiles are slanted; the second, started from the first's lines, lands within ~0.1 px.
PASSES = 2


Lens = tuple[np.ndarray, np.ndarray]  # camera matrix, distortion coefficients


def refine_corners(gray: np.ndarray, corners: np.ndarray, lens: Lens | None = None, passes: int = PASSES) -> np.ndarray:
    """Corners (T×4×2: T tags, each in cyclic order) moved to the intersections of the fitted edges.

    With the camera's `lens`, the edge points are undistorted before the lines are fitted (a
    straight edge is straight only in the ideal image: at 120 px a tag's edge bows by up to
    0.7 px near the image corners here) and the corners distorted back to pixels.
    A tag whose edges cannot be measured (e.g. one cut by the image border) keeps its corners.
    """
    refined = np.asarray(corners, np.float64).reshape(-1, 4, 2)
    if len(refined) == 0:  # nothing to refine (cv2.remap refuses an empty map)
        return refined
    for _ in range(passes):
        refined = _refine_once(gray, refined, lens)
    return refined


def _to_ideal(pixels: np.ndarray, lens: Lens) -> np.ndarray:
    K, dist = lens
    flat = pixels.reshape(-1, 1, 2)
    return cv2.undistortPoints(flat, K, dist, P=K, criteria=UNDISTORT_CRITERIA).reshape(pixels.shape)


def _to_pixels(ideal: np.ndarray, lens: Lens) -> np.ndarray:
    K, dist = lens
    normalized = (ideal.reshape(-1, 2) - K[:2, 2]) / [K[0, 0], K[1, 1]]
    rays = np.hstack([normalized, np.ones((len(normalized), 1))]).reshape(-1, 1, 3)
    pixels, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist)
    return pixels.reshape(ideal.shape)


def _refine_once(gray: np.ndarray, corners: np.ndarray, lens: Lens | None) -> np.ndarray:
    a = corners
    b = np.roll(corners, -1, axis=1)
    edge = b - a  # T×4×2
    length = np.linalg.norm(edge, axis=2, keepdims=True)
    cell = length.mean(axis=1, keepdims=True) / 8  # T×1×1
    direction = edge / length
    normal = np.stack([-direction[..., 1], direction[..., 0]], axis=2)
    outward = np.sign(np.einsum("tki,tki->tk", normal, (a + b) / 2 - corners.mean(axis=1, keepdims=True)))
    normal *= outward[..., None]  # from the black border into the white ring
    base = a[:, :, None, :] + ALONG[None, None, :, None] * edge[:, :, None, :]  # T×4×N×2
    offsets = ACROSS_CELLS[None, None, None, :] * cell[..., None]  # T×1×1×M
    samples = base[..., None, :] + offsets[..., None] * normal[:, :, None, None, :]  # T×4×N×M×2
    flat = samples.reshape(-1, len(ACROSS_CELLS), 2).astype(np.float32)
    profile = cv2.remap(gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR).astype(np.float64)
    profile = profile.reshape(samples.shape[:-1])
    rise = np.clip(np.diff(profile, axis=-1), 0, None)  # dark-to-light only
    weight = rise.sum(axis=-1)  # T×4×N
    mid = (offsets[..., :-1] + offsets[..., 1:]) / 2
    shift = (rise * mid).sum(axis=-1) / np.maximum(weight, 1e-9)
    points = base + shift[..., None] * normal[:, :, None, :]  # T×4×N×2
    if lens is not None:
        points = _to_ideal(points, lens)
    centre = points.mean(axis=2)  # T×4×2
    d = points - centre[:, :, None, :]
    scatter = np.einsum("tkni,tknj->tkij", d, d)
    _, vectors = np.linalg.eigh(scatter)
    along = vectors[..., :, 1]  # the largest eigenvalue's direction, T×4×2
    refined = _intersect(np.roll(centre, 1, axis=1), np.roll(along, 1, axis=1), centre, along)
    if lens is not None:
        finite = np.all(np.isfinite(refined), axis=(1, 2))
        refined[finite] = _to_pixels(refined[finite], lens)
    bad = (
        np.any(weight < 1e-6, axis=(1, 2))
        | ~np.all(np.isfinite(refined), axis=(1, 2))
        | (np.linalg.norm(refined - corners, axis=2).max(axis=1) > MAX_SHIFT_CELLS * cell[:, 0, 0])
    )
    refined[bad] = corners[bad]
    return refined


def _intersect(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where the lines p + s·u and q + r·v meet (batched; NaN when parallel)."""
    det = u[..., 0] * (-v[..., 1]) - u[..., 1] * (-v[..., 0])
    w = q - p
    s = (w[..., 0] * (-v[..., 1]) - w[..., 1] * (-v[..., 0])) / np.where(np.abs(det) < 1e-12, np.nan, det)
    return p + s[..., None] * u
