"""The robot's world pose: odometry, corrected by the overhead cameras' poses.

A behaviour works in the odometry frame; `Frames` (m3lab.behaviours.cycle) ties it to the world.
Odometry drifts (wheel slip, the Create 1's angle rounding), so between two fetch-and-place
cycles (or two scans) the robot re-anchors: when a good camera pose (checked by
m3lab.behaviours.where.PoseIntake: signed, finite, on the floor, no jump) is at most
`max_age_s` old and the pose odometry carried on to that instant disagrees with it by more than
the cameras' noise (`noise_m`, `noise_rad`), the world frame is fixed again on that camera pose
and the odometry reading the robot had when it came: `Frames(camera, odometry then)`. Within the
noise the frame is kept, so the cameras' jitter never moves the goals of a cycle. Inside a cycle
nothing changes: every goal of its steps is in one frame.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from m3lab.behaviours.cycle import Frames

Pose2 = tuple[float, float, float]


@dataclass(frozen=True)
class Sighting:
    camera: Pose2          # the world pose the cameras saw
    odometry: Pose2        # the odometry pose at the moment it arrived
    at: float              # time.monotonic() then


class PoseCorrector:
    """The latest camera sighting, and the rule that re-anchors a world frame on it."""

    def __init__(self, noise_m: float = 0.05, noise_rad: float = 0.1, max_age_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.noise_m, self.noise_rad, self.max_age_s, self._clock = noise_m, noise_rad, max_age_s, clock
        self._last: Sighting | None = None
        self._lock = threading.Lock()
        self.reanchored = 0
        self.last_error_m = 0.0   # the disagreement found at the last re-anchoring check

    def seen(self, camera: Pose2, odometry: Pose2) -> None:
        with self._lock:
            self._last = Sighting(camera, odometry, self._clock())

    def fresh(self) -> Sighting | None:
        """The last sighting if it is at most `max_age_s` old."""
        with self._lock:
            last = self._last
        if last is None or self._clock() - last.at > self.max_age_s:
            return None
        return last

    def anchor(self, frames: Frames | None) -> Frames | None:
        """`frames`, or a new world frame on a fresh sighting that disagrees beyond the noise (or
        when there is no frame yet)."""
        seen = self.fresh()
        if seen is None:
            return frames
        if frames is not None:
            x, y, yaw = frames.to_world(seen.odometry)
            cx, cy, cyaw = seen.camera
            self.last_error_m = math.hypot(x - cx, y - cy)
            off_rad = abs(math.remainder(yaw - cyaw, math.tau))
            if self.last_error_m <= self.noise_m and off_rad <= self.noise_rad:
                return frames
        self.reanchored += frames is not None
        return Frames(seen.camera, seen.odometry)
