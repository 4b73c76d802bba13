"""LRF alignment: square up to a face and stop at a set distance from it (section 6.1's laser
alignment to a parts cache or to the structure's base).

A python-statemachine machine, sans-I/O like the coordinator: `step(face, now)` takes what the
laser saw (a Face, or None) and the time, and returns the body velocity to command. The runner
(`m3lab.behaviours.runner`) feeds it scans and drives the Create; tests feed it faces.

    turning --square--> approaching --in_place--> settling --settled--> aligned
       ^                    |                        |
       +-----off_square-----+------------drifted-----+
    any active state --lost / timed_out--> failed
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from statemachine import State, StateMachine

from m3lab.behaviours.base import Behaviour
from m3lab.behaviours.lrf_face import Face
from m3lab.errors import ConfigError


@dataclass(frozen=True)
class Twist:
    linear_m_s: float = 0.0
    angular_rad_s: float = 0.0


STOP = Twist()


@dataclass(frozen=True)
class AlignSettings:
    target_m: float = 0.30          # laser-to-face distance to stop at
    tolerance_m: float = 0.005
    tolerance_rad: float = 0.02     # about 1.1 degrees
    square_gate_rad: float = 0.08   # drive only while this square to the face
    k_angular: float = 1.5          # rad/s per rad of yaw error
    k_linear: float = 0.8           # m/s per m of distance error
    max_angular_rad_s: float = 0.5
    max_linear_m_s: float = 0.15
    min_linear_m_s: float = 0.01    # slowest approach, so that the last centimetres do not crawl
    settle_scans: int = 3           # scans in tolerance, wheels stopped, before declaring aligned
    lost_after_s: float = 1.0       # no face for this long: fail (the robot never searches blind)
    timeout_s: float = 30.0

    def __post_init__(self) -> None:
        for name in ("target_m", "tolerance_m", "tolerance_rad", "square_gate_rad", "k_angular", "k_linear",
                     "max_angular_rad_s", "max_linear_m_s", "min_linear_m_s", "lost_after_s", "timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"alignment setting {name}: must be a positive number, got {value!r}")
        if self.settle_scans < 1:
            raise ConfigError(f"alignment setting settle_scans: must be at least 1, got {self.settle_scans}")


class LrfAlign(Behaviour, StateMachine):
    """Square up, approach to `target_m`, stop, and confirm over a few still scans."""

    turning = State(initial=True)
    approaching = State()
    settling = State()
    aligned = State(final=True)
    failed = State(final=True)

    square = turning.to(approaching)
    off_square = approaching.to(turning) | settling.to(turning)
    in_place = approaching.to(settling)
    drifted = settling.to(approaching)
    settled = settling.to(aligned)
    lost = turning.to(failed) | approaching.to(failed) | settling.to(failed)
    timed_out = turning.to(failed) | approaching.to(failed) | settling.to(failed)

    def __init__(self, settings: AlignSettings | None = None) -> None:
        self.settings = settings or AlignSettings()
        self.started_at: float | None = None
        self.last_face: Face | None = None
        self.last_seen_at: float | None = None
        self.still_scans = 0
        self.reason = ""
        super().__init__()

    def step(self, face: Face | None, now: float) -> Twist:
        """One scan's worth of control: the events this face causes, then the command."""
        s = self.settings
        if self.is_terminated:
            return STOP
        if self.started_at is None:
            self.started_at = now
        if face is not None:
            self.last_face, self.last_seen_at = face, now
        seen_at = self.started_at if self.last_seen_at is None else self.last_seen_at
        if now - seen_at > s.lost_after_s:
            self.reason = f"no face seen for {now - seen_at:.1f} s"
            self.send("lost")
            return STOP
        if now - self.started_at > s.timeout_s:
            self.reason = f"not aligned after {s.timeout_s:g} s"
            self.send("timed_out")
            return STOP
        if face is None:
            return STOP  # hold still until the face is seen again (or lost for good)
        yaw_error = face.yaw_rad
        distance_error = face.distance_m - s.target_m
        square = abs(yaw_error) <= s.square_gate_rad
        in_place = abs(distance_error) <= s.tolerance_m and abs(yaw_error) <= s.tolerance_rad
        if self.turning.is_active and square:
            self.send("square")
        elif not square and not self.turning.is_active:
            self.send("off_square")
        elif self.approaching.is_active and in_place:
            self.still_scans = 0
            self.send("in_place")
        elif self.settling.is_active:
            if not in_place:
                self.send("drifted")
            else:
                self.still_scans += 1
                if self.still_scans >= s.settle_scans:
                    self.send("settled")
                    return STOP
        angular = clip(s.k_angular * yaw_error, s.max_angular_rad_s)
        if self.turning.is_active:
            return Twist(0.0, angular)
        if self.approaching.is_active:
            speed = clip(s.k_linear * distance_error, s.max_linear_m_s)
            return Twist(math.copysign(max(abs(speed), s.min_linear_m_s), distance_error), angular)
        return STOP  # settling: wheels still, watching


def clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
