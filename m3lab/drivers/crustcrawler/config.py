"""The arm config: servo ids, signs, offsets and joint limits, link lengths, and the arm's mount.

Angles are radians in the joint's own sense (REP-103: pitch joints turn about +y, so a positive
pitch tilts the arm forward; yaw turns about +z). A joint angle q maps to the servo's angle
from its centre tick (512) as `servo = sign * q + offset`.

The geometry defaults come from the public CrustCrawler "Smart Arm" URDF (shoulder pitch
0.08 m above the base, elbow 0.18 m from it, wrist 0.07 m): there is no official dimension
sheet for the 5-DOF arm and the forearm length is not in that URDF, so it is taken equal to
the upper arm. ALL OF IT MUST BE MEASURED ON THE LAB'S ARM before the kinematics are trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from m3lab.config import Document, load_document, validate
from m3lab.errors import ConfigError
from m3lab.schema.arm import ArmFile, JointSpec

JOINT_NAMES = ("base_yaw", "shoulder_pitch", "elbow_pitch", "wrist_pitch", "wrist_roll")
#: The chain the kinematics solve: yaw about z, three pitches about y, roll about the tool axis.
JOINT_AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
SERVO_HALF_RANGE_RAD = math.radians(150.0)
UNMEASURED_NOTE = (
    "geometry from the public CrustCrawler Smart Arm URDF, not measured: "
    "measure link lengths, offsets and the mount on the lab's arm"
)


@dataclass(frozen=True)
class ServoJoint:
    """One servo-driven joint: which servo, which way round, where its zero is, how far it may go."""

    name: str
    servo_id: int
    sign: int = 1
    offset_rad: float = 0.0
    limits_rad: tuple[float, float] = (-SERVO_HALF_RANGE_RAD, SERVO_HALF_RANGE_RAD)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def to_servo(self, q: float) -> float:
        return self.sign * q + self.offset_rad

    def from_servo(self, servo_rad: float) -> float:
        return self.sign * (servo_rad - self.offset_rad)

    def within_limits(self, q: float, tol: float = 1e-9) -> bool:
        lo, hi = self.limits_rad
        return lo - tol <= q <= hi + tol


@dataclass(frozen=True)
class Links:
    """Link lengths in metres along the upright zero pose."""

    shoulder_height: float = 0.08  # arm base frame to the shoulder-pitch axis
    upper_arm: float = 0.18  # shoulder pitch to elbow pitch
    forearm: float = 0.18  # elbow pitch to wrist pitch (not in the URDF: taken equal to the upper arm)
    tool: float = 0.07  # wrist pitch to the grasp point between the fingers


@dataclass(frozen=True)
class ArmConfig:
    joints: tuple[ServoJoint, ...]
    gripper: ServoJoint
    links: Links = field(default_factory=Links)
    arm_to_base_link_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arm_to_base_link_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    baudrate: int = 1_000_000
    moving_speed_rad_s: float = 1.0
    measured: bool = False
    source: str = "built-in defaults"

    @property
    def servo_ids(self) -> list[int]:
        return [j.servo_id for j in self.joints] + [self.gripper.servo_id]

    def arm_to_base_link(self) -> np.ndarray:
        """4x4 pose of the arm's base frame in base_link."""
        return pose_matrix(self.arm_to_base_link_xyz, self.arm_to_base_link_rpy)

    def with_offsets(self, offsets: dict[str, float]) -> "ArmConfig":
        joints = tuple(replace(j, offset_rad=offsets.get(j.name, j.offset_rad)) for j in self.joints)
        gripper = replace(self.gripper, offset_rad=offsets.get(self.gripper.name, self.gripper.offset_rad))
        return replace(self, joints=joints, gripper=gripper)


def pose_matrix(xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> np.ndarray:
    """Homogeneous transform from a translation and fixed-axis roll, pitch, yaw (URDF order)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rot = np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = xyz
    return out


_DEFAULT_LIMITS = {
    "base_yaw": (-2.5, 2.5),
    "shoulder_pitch": (-1.8, 1.8),
    "elbow_pitch": (-2.2, 2.2),
    "wrist_pitch": (-1.9, 1.9),
    "wrist_roll": (-2.5, 2.5),
    "gripper": (-0.3, 0.9),
}


def default_config() -> ArmConfig:
    """Ids 1-5 for the joints and 6 for the gripper, sign +1, offset 0 (issue 3's defaults)."""
    joints = tuple(
        ServoJoint(name, i + 1, 1, 0.0, _DEFAULT_LIMITS[name], JOINT_AXES[i]) for i, name in enumerate(JOINT_NAMES)
    )
    gripper = ServoJoint("gripper", 6, 1, 0.0, _DEFAULT_LIMITS["gripper"], (1.0, 0.0, 0.0))
    return ArmConfig(joints, gripper)


def load_config(path: str | Path) -> ArmConfig:
    """Read and check an arm config YAML; every problem names the file and the key."""
    path = Path(path)
    doc = load_document(path, "arm config")
    return parse_config(doc.data, str(path), doc)


def parse_config(data: Any, where: str, doc: Document | None = None) -> ArmConfig:
    """Check a config mapping (as loaded from YAML); `where` names it in every error.

    Keys, types and ranges are the schema's (m3lab/schema/arm.py, with the line from `doc`);
    what follows checks only what a schema cannot say: the chain order, distinct servo ids, the
    servo's range under sign and offset, and the chain's fixed axes.
    """
    spec: ArmFile = validate(data, ArmFile, where, doc)
    base = default_config()
    links = Links(spec.links_m.shoulder_height, spec.links_m.upper_arm, spec.links_m.forearm, spec.links_m.tool)
    mount = spec.arm_to_base_link
    xyz = tuple(mount.xyz_m) if mount is not None else (0.0, 0.0, 0.0)
    rpy = tuple(mount.rpy_rad) if mount is not None else (0.0, 0.0, 0.0)
    joints = tuple(_joint(j, JOINT_NAMES[i], JOINT_AXES[i], f"{where}.joints[{i}] ({JOINT_NAMES[i]})")
                   for i, j in enumerate(spec.joints))
    gripper = _joint(spec.gripper, "gripper", None, f"{where}.gripper")
    ids = [j.servo_id for j in joints] + [gripper.servo_id]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{where}: servo ids must be distinct, got {ids}")
    speed = base.moving_speed_rad_s if spec.moving_speed_rad_s is None else float(spec.moving_speed_rad_s)
    return ArmConfig(joints, gripper, links, xyz, rpy, spec.baudrate, speed, spec.measured, where)


def _joint(spec: JointSpec, name: str, axis: tuple[float, float, float] | None, where: str) -> ServoJoint:
    if spec.name is not None and spec.name != name:
        raise ConfigError(f"{where}.name: expected {name!r} here (joints go in chain order), got {spec.name!r}")
    lower, upper = spec.limits_rad
    if not lower < upper:
        raise ConfigError(f"{where}.limits_rad: lower {lower} must be below upper {upper}")
    for q in (lower, upper):
        servo = spec.sign * q + spec.offset_rad
        if abs(servo) > SERVO_HALF_RANGE_RAD + 1e-9:
            raise ConfigError(
                f"{where}.limits_rad: {q:.3f} rad puts the servo at {math.degrees(servo):.1f} deg, "
                "outside its +-150 deg range"
            )
    joint_axis = axis or (1.0, 0.0, 0.0)
    if spec.axis is not None:
        given_axis = tuple(float(v) for v in spec.axis)
        if axis is not None and given_axis != axis:
            raise ConfigError(
                f"{where}.axis: the kinematics solve a yaw-pitch-pitch-pitch-roll chain, so this joint's axis "
                f"must be {list(axis)} (use sign: -1 for a servo mounted the other way), got {list(given_axis)}"
            )
        joint_axis = given_axis
    return ServoJoint(name, spec.id, spec.sign, float(spec.offset_rad), (float(lower), float(upper)), joint_axis)


def config_to_dict(cfg: ArmConfig) -> dict[str, Any]:
    def joint(j: ServoJoint) -> dict[str, Any]:
        return {
            "name": j.name, "id": j.servo_id, "axis": list(j.axis), "sign": j.sign,
            "offset_rad": round(j.offset_rad, 6), "limits_rad": [float(x) for x in j.limits_rad],
        }

    return {
        "note": UNMEASURED_NOTE if not cfg.measured else "geometry measured on the lab's arm",
        "measured": cfg.measured,
        "baudrate": cfg.baudrate,
        "moving_speed_rad_s": cfg.moving_speed_rad_s,
        "links_m": {
            "shoulder_height": cfg.links.shoulder_height, "upper_arm": cfg.links.upper_arm,
            "forearm": cfg.links.forearm, "tool": cfg.links.tool,
        },
        "arm_to_base_link": {"xyz_m": list(cfg.arm_to_base_link_xyz), "rpy_rad": list(cfg.arm_to_base_link_rpy)},
        "joints": [joint(j) for j in cfg.joints],
        "gripper": joint(cfg.gripper),
    }


def save_config(cfg: ArmConfig, path: str | Path) -> None:
    """Write the config in one step (a temporary file renamed over it); the caller has applied the
    overwrite policy (m3lab.cli.paths.prepare_output)."""
    path = Path(path)
    text = "# m3lab arm config (CrustCrawler 5-DOF arm + gripper on AX servos)\n"
    text += yaml.safe_dump(config_to_dict(cfg), sort_keys=False, default_flow_style=None, width=100)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError as exc:
        raise ConfigError(f"cannot write arm config {path}: {exc.strerror}") from None
