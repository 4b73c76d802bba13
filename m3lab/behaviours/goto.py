"""Go to a pose on odometry: turn toward the goal, drive to it, turn to the goal's heading.

A python-statemachine machine, sans-I/O: `step(pose, now)` takes the odometry pose (x, y, yaw
in the odometry frame, m and rad) and returns the body velocity. It carries a robot between
the places where the laser takes over (the parts cache, the structure's base) and around the
structure on the scan patrol; over such short legs the Create's odometry is good enough, and
the laser alignment at the end takes out what it drifts.

    turning --facing_goal--> driving --at_goal--> heading --settled--> arrived
    driving --off_course--> turning;  any active state --timed_out--> failed
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from statemachine import State, StateMachine

from m3lab.behaviours.align import STOP, Twist, clip
from m3lab.behaviours.base import Behaviour
from m3lab.errors import ConfigError


@dataclass(frozen=True)
class GoalPose:
    x: float
    y: float
    yaw: float | None = None       # None: arrive facing whichever way the drive left it
    reverse: bool = False          # back up to it instead of driving forward


@dataclass(frozen=True)
class GoToSettings:
    tolerance_m: float = 0.01
    tolerance_rad: float = 0.02
    facing_rad: float = 0.15        # drive only while the goal is this close to straight ahead (or behind)
    k_angular: float = 2.0
    k_linear: float = 1.0
    max_angular_rad_s: float = 0.8
    max_linear_m_s: float = 0.25
    min_linear_m_s: float = 0.01
    min_angular_rad_s: float = 0.03
    timeout_s: float = 60.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"go-to setting {name}: must be a positive number, got {value!r}")


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def relative(pose: tuple[float, float, float], forward_m: float, left_m: float = 0.0,
             turn_rad: float | None = None, reverse: bool = False) -> GoalPose:
    """A goal given from `pose`: `forward_m` ahead, `left_m` to the left, heading turned by `turn_rad`."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return GoalPose(x + c * forward_m - s * left_m, y + s * forward_m + c * left_m,
                    None if turn_rad is None else wrap(yaw + turn_rad), reverse)


class GoTo(Behaviour, StateMachine):
    turning = State(initial=True)
    driving = State()
    heading = State()
    arrived = State(final=True)
    failed = State(final=True)

    facing_goal = turning.to(driving)
    off_course = driving.to(turning)
    at_goal = turning.to(heading) | driving.to(heading)
    settled = heading.to(arrived)
    timed_out = turning.to(failed) | driving.to(failed) | heading.to(failed)

    def __init__(self, goal: GoalPose, settings: GoToSettings | None = None) -> None:
        self.goal = goal
        self.settings = settings or GoToSettings()
        self.started_at: float | None = None
        self.reason = ""
        super().__init__()

    def step(self, pose: tuple[float, float, float], now: float) -> Twist:
        s, g = self.settings, self.goal
        if self.is_terminated:
            return STOP
        if self.started_at is None:
            self.started_at = now
        if now - self.started_at > s.timeout_s:
            self.reason = f"not at ({g.x:.3f}, {g.y:.3f}) after {s.timeout_s:g} s"
            self.send("timed_out")
            return STOP
        x, y, yaw = pose
        dx, dy = g.x - x, g.y - y
        distance = math.hypot(dx, dy)
        if not self.heading.is_active and distance <= s.tolerance_m:
            self.send("at_goal")
        if self.heading.is_active:
            if g.yaw is None:
                self.send("settled")
                return STOP
            error = wrap(g.yaw - yaw)
            if abs(error) <= s.tolerance_rad:
                self.send("settled")
                return STOP
            return Twist(0.0, _floor(clip(s.k_angular * error, s.max_angular_rad_s), s.min_angular_rad_s))
        bearing = wrap(math.atan2(dy, dx) - yaw + (math.pi if g.reverse else 0.0))
        if self.turning.is_active and abs(bearing) <= s.facing_rad / 2:
            self.send("facing_goal")
        elif self.driving.is_active and abs(bearing) > s.facing_rad:
            self.send("off_course")
        angular = clip(s.k_angular * bearing, s.max_angular_rad_s)
        if self.turning.is_active:
            return Twist(0.0, _floor(angular, s.min_angular_rad_s))
        ahead = distance * math.cos(bearing)  # along the heading: stop rather than circle a near goal
        speed = _floor(clip(s.k_linear * ahead, s.max_linear_m_s), s.min_linear_m_s)
        return Twist(-speed if g.reverse else speed, angular)


def _floor(value: float, minimum: float) -> float:
    """At least `minimum` in size, same sign: the last centimetres and degrees do not crawl."""
    return math.copysign(max(abs(value), minimum), value) if value else 0.0
