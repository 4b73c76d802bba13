"""Overhead camera frames rendered from a known camera, for tests and the benchmark.

Flat textured patches (official tag images, calibration boards) are placed at known poses and
imaged through the camera's own model, OpenCV's pinhole with distortion:

1. each patch is warped with its exact plane homography into an ideal (undistorted) image,
   supersampled and area-averaged so that edges are anti-aliased;
2. the ideal image is resampled at the undistorted position of every real pixel, which applies
   the lens distortion exactly as `cv2.projectPoints` models it;
3. Gaussian blur and Gaussian grey-level noise are added.

A patch's frame has its origin at the patch centre, x along the texture's columns (to the
right), y along its rows upwards and z out of the printed face: for a tag this is the official
tag frame of `m3lab.drivers.overhead_cams.tags`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist

import cv2
import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration, project
from m3lab.drivers.overhead_cams.pose import UNDISTORT_CRITERIA
from m3lab.drivers.overhead_cams.tags import BLACK_CELLS, TAG_CELLS, tag_corners_local

#: Texture grey levels for the tag's black and white cells, and the floor's.
DARK, LIGHT, FLOOR = 30.0, 225.0, 110.0


@dataclass(frozen=True)
class Patch:
    """A flat printed texture of `width`×`height` metres at pose `T_world_patch`."""

    texture: np.ndarray  # uint8 or float grey image; values are used as they are
    width: float
    height: float
    T_world_patch: np.ndarray


def floor_pose(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """A 4×4 pose lying flat (z up) at (x, y, z), turned by yaw about the floor's z axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1.0]])


def tag_patch(official_image: np.ndarray, size: float, T_world_tag: np.ndarray, upscale: int = 16) -> Patch:
    """An official 10×10 tag image, nearest-neighbour upscaled, whose black square is `size` wide."""
    gray = official_image if official_image.ndim == 2 else cv2.cvtColor(official_image, cv2.COLOR_BGRA2GRAY)
    big = cv2.resize(gray, None, fx=upscale, fy=upscale, interpolation=cv2.INTER_NEAREST)
    texture = np.where(big > 127, LIGHT, DARK).astype(np.float32)
    full = size * TAG_CELLS / BLACK_CELLS
    return Patch(texture, full, full, np.asarray(T_world_tag, float))


def overhead_camera(
    K: np.ndarray,
    dist: np.ndarray,
    image_size: tuple[int, int],
    position: tuple[float, float, float],
    tilt: float = 0.0,
    tilt_axis_angle: float = 0.0,
) -> CameraCalibration:
    """A camera looking straight down from `position`, then tilted by `tilt` about a horizontal axis.

    Looking straight down, the image's right is the floor's +x and the image's up is +y.
    """
    looking_down = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])
    axis = np.array([np.cos(tilt_axis_angle), np.sin(tilt_axis_angle), 0.0]) * tilt
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(axis)[0] @ looking_down
    T[:3, 3] = position
    return CameraCalibration(tuple(image_size), np.asarray(K, float), np.asarray(dist, float), T, "<rendered>")


def true_tag_corners(camera: CameraCalibration, T_world_tag: np.ndarray, size: float) -> np.ndarray:
    """The exact pixel corners (official order TL, TR, BR, BL) of a tag at a pose."""
    local = np.hstack([tag_corners_local(size), np.ones((4, 1))])
    return project(camera, (local @ np.asarray(T_world_tag).T)[:, :3])


def render(
    camera: CameraCalibration,
    patches: list[Patch],
    blur_sigma: float = 0.8,
    noise_sigma: float = 2.0,
    rng: np.random.Generator | None = None,
    supersample: int = 4,
    background: float = FLOOR,
    fast_noise: bool = False,
) -> np.ndarray:
    """An 8-bit grey frame of the patches (drawn in order) on a uniform floor, as `camera` sees it.

    Only the regions that patches cover are supersampled (each region a union of overlapping
    patches' boxes, aligned to whole pixels, so the area average is the whole canvas's); the rest
    is the floor. `fast_noise` draws the grey-level noise from a 256-step table of the Gaussian's
    quantiles (one random byte a pixel, ten times cheaper) instead of a float normal: for the
    simulated lab's live cameras, where a frame's cost is its frame rate.
    """
    map_x, map_y, ox, oy, cw, ch = _distortion_map(camera)
    s = supersample
    T_camera_world = np.linalg.inv(camera.require_pose())
    to_canvas = np.array([[s, 0, (0.5 - ox) * s - 0.5], [0, s, (0.5 - oy) * s - 0.5], [0, 0, 1]])
    warps = []  # (texture, H, box in canvas px: x0, y0, x1, y1)
    for patch in patches:
        T = T_camera_world @ patch.T_world_patch
        th, tw = patch.texture.shape[:2]
        corners = np.array([[sx * patch.width / 2, sy * patch.height / 2, 0, 1] for sx in (-1, 1) for sy in (-1, 1)])
        if np.any((corners @ T.T)[:, 2] <= 1e-6):
            raise ValueError("a patch lies (partly) behind the camera")
        texel_to_local = np.array(
            [[patch.width / tw, 0, patch.width * (0.5 / tw - 0.5)], [0, -patch.height / th, patch.height * (0.5 - 0.5 / th)], [0, 0, 1]]
        )
        H = to_canvas @ camera.camera_matrix @ T[:3, [0, 1, 3]] @ texel_to_local
        texels = np.array([[-0.5, -0.5, 1], [tw - 0.5, -0.5, 1], [-0.5, th - 0.5, 1], [tw - 0.5, th - 0.5, 1]]) @ H.T
        xy = texels[:, :2] / texels[:, 2:]
        x0, y0 = (max(int(np.floor(v)) - 2, 0) for v in xy.min(axis=0))
        x1 = min(int(np.ceil(xy[:, 0].max())) + 3, cw * s)
        y1 = min(int(np.ceil(xy[:, 1].max())) + 3, ch * s)
        if x1 > x0 and y1 > y0:  # else out of view
            warps.append((patch.texture.astype(np.float32), H, (x0, y0, x1, y1)))
    ideal = np.full((ch, cw), background, np.float32)
    for X0, Y0, X1, Y1 in _regions([box for _, _, box in warps], s):
        canvas = np.full((Y1 - Y0, X1 - X0), background, np.float32)
        for texture, H, (x0, y0, x1, y1) in warps:
            if X0 <= x0 and x1 <= X1 and Y0 <= y0 and y1 <= Y1:
                shift = np.array([[1.0, 0, -x0], [0, 1, -y0], [0, 0, 1]])
                cv2.warpPerspective(texture, shift @ H, (x1 - x0, y1 - y0), dst=canvas[y0 - Y0:y1 - Y0, x0 - X0:x1 - X0],
                                    flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_TRANSPARENT)
        ideal[Y0 // s:Y1 // s, X0 // s:X1 // s] = cv2.resize(canvas, ((X1 - X0) // s, (Y1 - Y0) // s),
                                                               interpolation=cv2.INTER_AREA)
    image = cv2.remap(ideal, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if blur_sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur_sigma)
    if noise_sigma > 0:
        rng = rng if rng is not None else np.random.default_rng()
        if fast_noise:
            image = image + _GAUSSIAN_TABLE[rng.integers(0, 256, image.shape, dtype=np.uint8)] * np.float32(noise_sigma)
        else:
            image = image + rng.normal(0.0, noise_sigma, image.shape).astype(np.float32)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


#: the standard normal's quantiles at (k + 0.5) / 256: `fast_noise`'s table
_GAUSSIAN_TABLE = np.array([NormalDist().inv_cdf((k + 0.5) / 256) for k in range(256)], np.float32)


def _regions(boxes: list[tuple[int, int, int, int]], step: int) -> list[tuple[int, int, int, int]]:
    """Boxes grown to multiples of `step` and merged while any two overlap: regions drawn apart."""
    regions = [(x0 // step * step, y0 // step * step, -(-x1 // step) * step, -(-y1 // step) * step) for x0, y0, x1, y1 in boxes]
    merged = True
    while merged:
        merged = False
        for i in range(len(regions)):
            for j in range(i + 1, len(regions)):
                a, b = regions[i], regions[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    regions[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                    del regions[j]
                    merged = True
                    break
            if merged:
                break
    return regions


def _distortion_map(camera: CameraCalibration) -> tuple[np.ndarray, np.ndarray, int, int, int, int]:
    key = (camera.image_size, camera.camera_matrix.tobytes(), camera.dist_coeffs.tobytes())
    return _cached_map(key)


@lru_cache(maxsize=8)
def _cached_map(key: tuple) -> tuple[np.ndarray, np.ndarray, int, int, int, int]:
    """For every real pixel, its ideal-image position in a canvas with a margin (map_x, map_y, origin, size)."""
    (width, height), K_bytes, dist_bytes = key
    K = np.frombuffer(K_bytes).reshape(3, 3)
    dist = np.frombuffer(dist_bytes)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pts, K, dist, P=K, criteria=UNDISTORT_CRITERIA).reshape(height, width, 2)
    ox, oy = int(np.floor(ideal[..., 0].min())) - 2, int(np.floor(ideal[..., 1].min())) - 2
    cw = int(np.ceil(ideal[..., 0].max())) - ox + 3
    ch = int(np.ceil(ideal[..., 1].max())) - oy + 3
    map_x = (ideal[..., 0] - ox).astype(np.float32)
    map_y = (ideal[..., 1] - oy).astype(np.float32)
    return map_x, map_y, ox, oy, cw, ch


def board_patch(board_image: np.ndarray, width: float, height: float, T_world_board: np.ndarray) -> Patch:
    """A printed board image of `width`×`height` metres (its white margin included)."""
    return Patch(board_image.astype(np.float32) * ((LIGHT - DARK) / 255.0) + DARK, width, height, T_world_board)


def board_view_poses(
    camera: CameraCalibration,
    width: float,
    height: float,
    n: int,
    rng: np.random.Generator,
    distance: tuple[float, float] = (0.3, 0.55),
    max_tilt: float = np.radians(40),
    margin_px: float = -120,
) -> list[np.ndarray]:
    """`n` board poses spread over the image, tilted up to `max_tilt`, in view to `margin_px`.

    A negative margin lets the board's white margin and outer squares leave the image, as they
    do when calibrating a real camera into its corners (a ChArUco board is found in part).

    The board centres aim at the cells of a 4×3 grid over the image in turn (then at random
    inside the cell), so that across the views the board reaches the edges and the corners.
    """
    w, h = camera.image_size
    T_world_camera = camera.require_pose()
    facing = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # upright, face towards the camera
    poses: list[np.ndarray] = []
    for _attempt in range(50 * n):
        if len(poses) == n:
            return poses
        cell = np.array([len(poses) % 4, (len(poses) // 4) % 3])
        target = (cell + rng.uniform(0, 1, 2)) / [4, 3] * [w, h]
        depth = rng.uniform(*distance)
        tilt = cv2.Rodrigues(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0]) * max_tilt)[0]
        roll = cv2.Rodrigues(np.array([0, 0, rng.uniform(-0.4, 0.4)]))[0]
        T_camera_board = np.eye(4)
        T_camera_board[:3, :3] = tilt @ roll @ facing
        for _ in range(6):  # slide the board along the image until it is in view
            ray = cv2.undistortPoints(target.reshape(1, 1, 2), camera.camera_matrix, camera.dist_coeffs).ravel()
            T_camera_board[:3, 3] = np.append(ray, 1.0) * depth
            T = T_world_camera @ T_camera_board
            corners = np.array([[sx * width / 2, sy * height / 2, 0, 1] for sx in (-1, 1) for sy in (-1, 1)]) @ T.T
            if np.any((corners @ np.linalg.inv(T_world_camera).T)[:, 2] < 0.1):
                break
            px = project(camera, corners[:, :3])
            low = np.clip(margin_px - px.min(axis=0), 0, None)
            high = np.clip(px.max(axis=0) - ([w, h] - np.array(margin_px)), 0, None)
            if not low.any() and not high.any():
                poses.append(T)
                break
            target = target + low - high
    if len(poses) < n:
        raise ValueError(f"could not place {n} board views in the image with margin {margin_px} px")
    return poses
