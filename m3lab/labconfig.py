"""The lab config: one YAML file that says what the testbed has and where it is.

```yaml
cameras:                       # the overhead cameras
  - name: north
    device: 0                  # a V4L2 index, a URL (rtsp://, http://), a video file or an image pattern
    calibration: cams/north.yaml   # relative paths are relative to this file
    focus: 0                   # optional: fixed focus (autofocus off); driver units
    exposure: 150              # optional: fixed exposure (auto exposure off); driver units
robots:
  - id: m3-1
    tag_id: 0
    tag_size: 0.10             # edge of the tag's black square, m
    tag_height: 0.42           # height of the tag's plane above the floor, m
    T_base_tag: [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]   # tag on base_link
floor:
  structure_pose: [1.0, 0.5, 0.0]   # the structure's origin on the floor: x m, y m, yaw rad
```
The keys are declared in m3lab/schema/lab.py (docs/config/lab.md): unknown keys are refused, in
every section; a part of the project that needs its own section adds it there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from m3lab.config import load_config
from m3lab.drivers.overhead_cams.calibration_file import rigid_transform
from m3lab.errors import ConfigError
from m3lab.schema.lab import CameraSpec, LabFile, RobotSpec

#: How far a robot's tag may tilt from horizontal: the plane intersection assumes a flat tag.
MAX_TAG_TILT_RAD = np.radians(1.0)


@dataclass(frozen=True)
class CameraConfig:
    name: str
    device: int | str
    calibration: Path
    focus: float | None = None
    exposure: float | None = None


@dataclass(frozen=True)
class RobotConfig:
    id: str
    tag_id: int
    tag_size: float
    tag_height: float
    T_base_tag: np.ndarray


@dataclass(frozen=True)
class FloorConfig:
    structure_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class LabConfig:
    path: Path
    cameras: list[CameraConfig]
    robots: list[RobotConfig]
    floor: FloorConfig
    allow_motion: bool = False
    #: the motion_limits section, as given (m3lab.runtime.motion reads it)
    motion_limits: dict = field(default_factory=dict)

    def robot_by_tag(self) -> dict[int, RobotConfig]:
        return {r.tag_id: r for r in self.robots}


def load_lab_config(path: str | Path) -> LabConfig:
    """Read and check a lab config; every problem names the file, the line and the key."""
    path = Path(path)
    where = str(path)
    spec = load_config(path, LabFile, "lab config")
    cameras = [_camera(c, path.parent) for c in spec.cameras]
    robots = [_robot(r, f"{where}.robots[{i}]") for i, r in enumerate(spec.robots)]
    _unique([c.name for c in cameras], f"{where}.cameras", "name")
    _unique([r.id for r in robots], f"{where}.robots", "id")
    _unique([r.tag_id for r in robots], f"{where}.robots", "tag_id")
    limits = {} if spec.motion_limits is None else {
        k: v for k, v in msgspec.structs.asdict(spec.motion_limits).items() if v is not None}
    return LabConfig(path, cameras, robots, FloorConfig(tuple(spec.floor.structure_pose)), spec.allow_motion, limits)


def _camera(c: CameraSpec, base: Path) -> CameraConfig:
    calibration = Path(c.calibration)
    return CameraConfig(c.name, c.device, calibration if calibration.is_absolute() else base / calibration,
                        c.focus, c.exposure)


def _robot(r: RobotSpec, where: str) -> RobotConfig:
    T = rigid_transform(r.T_base_tag, f"{where}.T_base_tag")
    if np.arccos(np.clip(T[2, 2], -1, 1)) > MAX_TAG_TILT_RAD:
        raise ConfigError(f"{where}.T_base_tag: the tag must lie flat, face up (its z axis along base_link's z)")
    return RobotConfig(str(r.id), r.tag_id, r.tag_size, r.tag_height, T)


def _unique(values: list, where: str, key: str) -> None:
    seen = set()
    for v in values:
        if v in seen:
            raise ConfigError(f"{where}: two entries have the same {key} {v!r}")
        seen.add(v)
