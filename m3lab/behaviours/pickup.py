"""Cache pickup: after the LRF alignment, take the tile from the top of the parts cache.

A python-statemachine machine, sans-I/O: `goal()` says what the arm should do next (a tool pose
with a gripper angle, or a grip), `reached(gripper_rad)` reports that it got there and where the
gripper is. The tile's place comes from what the laser measured (the face's distance, angle and
centre), not from any map: the cache's geometry says where on it the tile sits.

    opening -> above -> descending -> closing -> lifting -> holding
    any state --failed (unreachable, the gripper closed on nothing)--> failed
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from statemachine import State, StateMachine

from m3lab.behaviours.base import ArmMotion
from m3lab.behaviours.lrf_face import Face
from m3lab.drivers.crustcrawler.kinematics import ToolPose
from m3lab.errors import ConfigError

#: where the URG sits on base_link (x forward, y left, yaw), m and rad: the simulated robot's
#: mount, and the default until the lab's robot is measured (`m3lab behave pickup --laser-mount`)
DEFAULT_LASER_MOUNT = (0.12, 0.0, 0.0)

#: the alignment distance (laser to the cache's face) that puts a tile 4 cm behind the face at
#: 0.29 m ahead of base_link, inside the default arm's reach with the tool pointing down
PICKUP_DISTANCE_M = 0.13


@dataclass(frozen=True)
class PickupSettings:
    behind_face_m: float = 0.04     # the tile's grasp point behind the cache's front face
    grasp_z_m: float = 0.05         # its height in base_link
    approach_m: float = 0.06        # come down onto it from this far above
    lift_m: float = 0.10            # and lift it this far
    pitch_rad: float = math.pi / 2  # the tool pointing straight down
    open_rad: float = 0.6
    close_rad: float = -0.25        # the squeeze goal: short of it means a tile is between the fingers
    holding_margin_rad: float = 0.08

    def __post_init__(self) -> None:
        for name in ("behind_face_m", "approach_m", "lift_m", "holding_margin_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"pickup setting {name}: must be a positive number, got {value!r}")
        if not self.close_rad < self.open_rad:
            raise ConfigError(f"pickup settings: close_rad {self.close_rad} must be below open_rad {self.open_rad}")


@dataclass(frozen=True)
class FacePoint:
    """A point given in the face's own frame: `behind_m` beyond the face along its normal,
    `along_m` to the left along it from the middle of its seen stretch, `z_m` up in base_link."""

    behind_m: float
    along_m: float = 0.0
    z_m: float = 0.05


def point_behind_face(face: Face, laser_mount: tuple[float, float, float], point: FacePoint) -> np.ndarray:
    """`point` in base_link, the face seen from the laser at `laser_mount` (x, y, yaw in base_link)."""
    n = np.array([math.cos(face.yaw_rad), math.sin(face.yaw_rad)])  # the face's normal, laser frame
    t = np.array([-n[1], n[0]])
    foot = face.distance_m * n
    middle = (face.lateral_m - foot[1]) / t[1]  # the point of the face line whose y is the seen middle's
    p = foot + (middle + point.along_m) * t + point.behind_m * n
    mx, my, myaw = laser_mount
    c, s = math.cos(myaw), math.sin(myaw)
    return np.array([mx + c * p[0] - s * p[1], my + s * p[0] + c * p[1], point.z_m])


def grasp_point(face: Face, laser_mount: tuple[float, float, float], settings: PickupSettings) -> np.ndarray:
    """The tile's grasp point on the cache in base_link: `behind_face_m` behind the middle of
    the cache's face, at `grasp_z_m`."""
    return point_behind_face(face, laser_mount, FacePoint(settings.behind_face_m, 0.0, settings.grasp_z_m))


@dataclass(frozen=True)
class ArmGoal:
    tool: ToolPose | None       # None: leave the joints where they are
    gripper_rad: float | None   # None: keep the gripper where it is (on the tile it stalled on)
    grip: bool = False          # close until the gripper stalls or reaches the angle


class CachePickup(ArmMotion, StateMachine):
    opening = State(initial=True)
    above = State()
    descending = State()
    closing = State()
    lifting = State()
    holding = State(final=True)
    failed = State(final=True)

    reached = opening.to(above) | above.to(descending) | descending.to(closing) | closing.to(lifting) | lifting.to(holding)
    fail = opening.to(failed) | above.to(failed) | descending.to(failed) | closing.to(failed) | lifting.to(failed)

    def __init__(self, point_in_arm: np.ndarray, settings: PickupSettings | None = None) -> None:
        self.settings = settings or PickupSettings()
        self.point = np.asarray(point_in_arm, dtype=float)
        self.reason = ""
        self.gripper_rad: float | None = None
        super().__init__()

    def goal(self) -> ArmGoal:
        s = self.settings
        if self.opening.is_active or self.above.is_active:
            return ArmGoal(self._tool(s.approach_m), s.open_rad)
        if self.descending.is_active:
            return ArmGoal(self._tool(0.0), s.open_rad)
        if self.closing.is_active:
            return ArmGoal(None, s.close_rad, grip=True)
        if self.lifting.is_active:
            # the squeeze goal would leave the stalled servo "moving" for ever: hold where it stopped
            return ArmGoal(self._tool(s.lift_m), None)
        raise RuntimeError(f"no arm goal in state {self.state}")

    def report(self, gripper_rad: float) -> None:
        """The arm got to the goal; the gripper stands at `gripper_rad`."""
        self.gripper_rad = gripper_rad
        if self.closing.is_active and not self.gripped():
            self.reason = (f"the gripper closed to {gripper_rad:.2f} rad, within {self.settings.holding_margin_rad} "
                           f"of its squeeze goal {self.settings.close_rad}: nothing between the fingers")
            self.send("fail")
            return
        self.send("reached")

    def gripped(self) -> bool:
        return self.gripper_rad is not None and self.gripper_rad > self.settings.close_rad + self.settings.holding_margin_rad
