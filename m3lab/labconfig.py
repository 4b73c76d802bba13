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
Later sections (each robot's role, devices, mounts, speeds and start pose; the parts caches,
park poses, structure, network, allow_motion and motion_limits) are optional: examples/lab.yaml
shows them all and docs/lab_file.md explains them.

The keys are declared in m3lab/schema/lab.py (docs/config/lab.md): unknown keys are refused, in
every section; a part of the project that needs its own section adds it there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from m3lab.config import load_config
from m3lab.drivers.overhead_cams.calibration_file import rigid_transform
from m3lab.errors import ConfigError
from m3lab.ids import SCANNER_ID, RobotIds
from m3lab.schema.lab import (
    CacheSpec,
    CameraSpec,
    DevicesSpec,
    KinectMountSpec,
    LabFile,
    MotionLimitsSpec,
    NetworkSpec,
    RobotSpec,
    SpeedsSpec,
)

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
    role: str = "assembly"
    devices: DevicesSpec = DevicesSpec()
    arm_config: Path | None = None  # the arm config file, resolved against the lab file's folder
    laser_mount: tuple[float, float, float] | None = None
    kinect_mount: KinectMountSpec | None = None
    speeds: SpeedsSpec = SpeedsSpec()
    start_pose: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class FloorConfig:
    structure_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class StructureConfig:
    file: str  # a path (resolved against the lab file's folder) or a built-in structure's name
    pose: tuple[float, float, float]


@dataclass(frozen=True)
class LabConfig:
    path: Path
    cameras: list[CameraConfig]
    robots: list[RobotConfig]
    floor: FloorConfig
    caches: tuple[CacheSpec, ...] = ()
    park_poses: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    structure: StructureConfig | None = None
    network: NetworkSpec = NetworkSpec()
    key_file: Path | None = None  # network.key_file, resolved against the lab file's folder
    allow_motion: bool = False
    motion_limits: MotionLimitsSpec = MotionLimitsSpec()
    time_dilation: float = 1.0  # a simulated lab's: the robots' time runs this many times faster than the host's

    def robot_by_tag(self) -> dict[int, RobotConfig]:
        return {r.tag_id: r for r in self.robots}

    def robot(self, robot_id: str, where: str = "--robot") -> RobotConfig:
        """The robot of id `robot_id`; a ConfigError naming the lab's ids otherwise."""
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise ConfigError(f"{where} {robot_id!r}: no such robot in {self.path} "
                          f"(its robots: {', '.join(r.id for r in self.robots)})")

    def robot_ids(self) -> RobotIds:
        """The lab's ids in the internal order: the assembly robots as listed, then the scanning robot."""
        scanning = [r.id for r in self.robots if r.role == "scanning"]
        return RobotIds.from_names([r.id for r in self.robots if r.role == "assembly"],
                                   scanning[0] if scanning else SCANNER_ID)


def load_lab_config(path: str | Path) -> LabConfig:
    """Read and check a lab config; every problem names the file, the line and the key."""
    path = Path(path)
    where = str(path)
    spec = load_config(path, LabFile, "lab config")
    base = path.parent
    cameras = [_camera(c, base) for c in spec.cameras]
    robots = [_robot(r, f"{where}.robots[{i}]", base) for i, r in enumerate(spec.robots)]
    _unique([c.name for c in cameras], f"{where}.cameras", "name")
    _unique([r.id for r in robots], f"{where}.robots", "id")
    _unique([r.tag_id for r in robots], f"{where}.robots", "tag_id")
    _unique([c.id for c in spec.caches], f"{where}.caches", "id")
    scanning = [r.id for r in robots if r.role == "scanning"]
    if len(scanning) > 1:
        raise ConfigError(f"{where}.robots: one scanning robot at most, found {', '.join(scanning)}")
    ids = {r.id for r in robots}
    for robot_id in spec.park_poses:
        if robot_id not in ids:
            raise ConfigError(f"{where}.park_poses.{robot_id}: no robot has this id (its robots: {', '.join(sorted(ids))})")
    if spec.structure is not None and spec.floor.structure_pose is not None:
        raise ConfigError(f"{where}: floor.structure_pose and structure.pose both say where the structure is: keep one")
    structure = None
    if spec.structure is not None:
        structure = StructureConfig(_resolve_if_file(spec.structure.file, base), tuple(spec.structure.pose))
    pose = structure.pose if structure else tuple(spec.floor.structure_pose or (0.0, 0.0, 0.0))
    key_file = _relative_to(spec.network.key_file, base)
    return LabConfig(path, cameras, robots, FloorConfig(pose), tuple(spec.caches), dict(spec.park_poses),
                     structure, spec.network, key_file, spec.allow_motion, spec.motion_limits, spec.time_dilation)


def with_absolute_paths(doc: dict, base: Path) -> dict:
    """A lab file's document (as read) with its paths made absolute from `base`, its folder: the
    cameras' calibrations, a structure file, the network's key file, the arms' configs. A lab
    file written elsewhere from it (a subset of its robots, its network moved) finds them still."""
    for camera in doc.get("cameras") or []:
        if camera.get("calibration"):
            camera["calibration"] = str(_relative_to(camera["calibration"], base))
    structure = doc.get("structure")
    if structure and structure.get("file"):
        structure["file"] = _resolve_if_file(structure["file"], base)
    network = doc.get("network")
    if network and network.get("key_file"):
        network["key_file"] = str(_relative_to(network["key_file"], base))
    for robot in doc.get("robots") or []:
        arm = (robot.get("devices") or {}).get("arm")
        if arm and arm.get("config"):
            arm["config"] = str(_relative_to(arm["config"], base))
    return doc


def _relative_to(name: str | None, base: Path) -> Path | None:
    """A path from the lab file, relative to the lab file's folder."""
    if name is None:
        return None
    p = Path(name).expanduser()
    return p if p.is_absolute() else base / p


def _resolve_if_file(name: str, base: Path) -> str:
    """A structure that names a file (a path, or a YAML) is resolved like every path; a built-in name is kept."""
    if "/" in name or name.endswith((".yaml", ".yml")):
        return str(_relative_to(name, base))
    return name


def _camera(c: CameraSpec, base: Path) -> CameraConfig:
    calibration = Path(c.calibration)
    return CameraConfig(c.name, c.device, calibration if calibration.is_absolute() else base / calibration,
                        c.focus, c.exposure)


def _robot(r: RobotSpec, where: str, base: Path) -> RobotConfig:
    T = rigid_transform(r.T_base_tag, f"{where}.T_base_tag")
    if np.arccos(np.clip(T[2, 2], -1, 1)) > MAX_TAG_TILT_RAD:
        raise ConfigError(f"{where}.T_base_tag: the tag must lie flat, face up (its z axis along base_link's z)")
    arm_config = _relative_to(r.devices.arm.config, base) if r.devices.arm is not None else None
    return RobotConfig(str(r.id), r.tag_id, r.tag_size, r.tag_height, T, r.role, r.devices, arm_config,
                       r.mounts.laser, r.mounts.kinect, r.speeds, r.start_pose)


def _unique(values: list, where: str, key: str) -> None:
    seen = set()
    for v in values:
        if v in seen:
            raise ConfigError(f"{where}: two entries have the same {key} {v!r}")
        seen.add(v)
