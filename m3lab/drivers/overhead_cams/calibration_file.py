"""One camera's calibration file: intrinsics, distortion and its pose on the floor.

```yaml
image_size: [1280, 720]
camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
dist_coeffs: [k1, k2, p1, p2, k3]
T_world_camera: [[...4x4...]]   # optical frame (z forward, x right, y down) in the floor frame
```
`T_world_camera` is optional in a file written by the intrinsic calibration alone; code that
needs it asks with `require_pose()`, which names the file when it is missing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from m3lab.config import load_config, number_list
from m3lab.errors import ConfigError
from m3lab.schema.camera import CameraCalibrationFile

#: Point undistortion (`cv2.undistortPoints`) iterates until it converges, not OpenCV's default
#: fixed 5 steps, which leave a visible error towards the image corners with k1 = -0.1.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-9)
#: How far a rotation may be from orthonormal before it is refused (a typo, not rounding).
ROTATION_TOLERANCE = 1e-4


@dataclass(frozen=True)
class CameraCalibration:
    """A pinhole camera with OpenCV distortion, and optionally its pose in the floor frame."""

    image_size: tuple[int, int]
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    T_world_camera: np.ndarray | None = None
    source: str = field(default="<memory>", compare=False)

    def require_pose(self) -> np.ndarray:
        if self.T_world_camera is None:
            raise ConfigError(
                f"{self.source}: missing key 'T_world_camera' (run `m3lab calibrate extrinsics` first)"
            )
        return self.T_world_camera

    def with_pose(self, T_world_camera: np.ndarray) -> CameraCalibration:
        return CameraCalibration(
            self.image_size, self.camera_matrix, self.dist_coeffs, np.asarray(T_world_camera, float), self.source
        )

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "image_size": [int(v) for v in self.image_size],
            "camera_matrix": _rows(self.camera_matrix),
            "dist_coeffs": [float(v) for v in self.dist_coeffs.ravel()],
        }
        if self.T_world_camera is not None:
            data["T_world_camera"] = _rows(self.T_world_camera)
        return data


def project(camera: CameraCalibration, points_world: np.ndarray) -> np.ndarray:
    """Distorted pixel positions of N×3 floor-frame points (OpenCV's model), N×2."""
    T_camera_world = np.linalg.inv(camera.require_pose())
    rvec = cv2.Rodrigues(T_camera_world[:3, :3])[0]
    px, _ = cv2.projectPoints(
        np.asarray(points_world, float).reshape(-1, 1, 3), rvec, T_camera_world[:3, 3], camera.camera_matrix, camera.dist_coeffs
    )
    return px.reshape(-1, 2)


def load_calibration(path: str | Path) -> CameraCalibration:
    """Read and check a calibration file (m3lab/schema/camera.py); every problem names the file and the key."""
    where = str(path)
    spec = load_config(path, CameraCalibrationFile, "camera calibration")
    K = np.array(spec.camera_matrix, dtype=float)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or np.any(K[2] != [0, 0, 1]) or K[1, 0] != 0 or K[2, 0] != 0:
        raise ConfigError(f"{where}.camera_matrix: expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    dist = np.array(spec.dist_coeffs, dtype=float)
    if dist.size not in (4, 5, 8, 12, 14):
        raise ConfigError(f"{where}.dist_coeffs: expected 4, 5, 8, 12 or 14 numbers (OpenCV's model), got {dist.size}")
    pose = None if spec.T_world_camera is None else rigid_transform(spec.T_world_camera, f"{where}.T_world_camera")
    return CameraCalibration(spec.image_size, K, dist, pose, where)


def save_calibration(path: str | Path, calibration: CameraCalibration, comment: str = "") -> None:
    """Write a calibration file (the caller has applied the overwrite policy, m3lab.cli.paths)."""
    if not Path(path).parent.is_dir():
        raise ConfigError(f"cannot write {path}: the folder {Path(path).parent} does not exist")
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    Path(path).write_text(header + yaml.safe_dump(calibration.to_dict(), sort_keys=False, default_flow_style=None))


def matrix(value: Any, n: int, where: str) -> np.ndarray:
    """Check an n×n nested list of numbers."""
    if not isinstance(value, list) or len(value) != n:
        raise ConfigError(f"{where}: expected a {n}x{n} matrix (a list of {n} rows), got {value!r}")
    return np.array([number_list(row, n, f"{where}[{i}]") for i, row in enumerate(value)])


def rigid_transform(value: Any, where: str) -> np.ndarray:
    """Check a 4×4 homogeneous rigid transform: orthonormal rotation, last row 0 0 0 1."""
    T = matrix(value, 4, where)
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise ConfigError(f"{where}: the last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    if np.abs(R @ R.T - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(R) < 0:
        raise ConfigError(f"{where}: the upper-left 3x3 is not a rotation (orthonormal, det +1)")
    return T


def _rows(m: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(m)]
