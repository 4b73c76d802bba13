"""The scan patrol: the scanning robot visits viewpoints around the structure and takes a Kinect
view at each (section 3.4's inspection starts from these views).

Viewpoints are spaced on a circle around the structure's centre, each facing the centre. The
machine is sans-I/O: `goal()` is where to go next (a go-to in the world frame), `arrived(ok)`
and `captured()` move it on; the runner drives the Create there and calls the capture (a
Kinect frame saved with the pose it was taken from).

    moving --arrived--> capturing --captured--> moving (next viewpoint) ... --> done
    moving --arrived(failed)--> failed
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from statemachine import State, StateMachine

from m3lab.behaviours.base import Behaviour
from m3lab.errors import ConfigError


@dataclass(frozen=True)
class PatrolPlan:
    centre: tuple[float, float]     # the structure's centre on the floor, world frame, m
    radius_m: float = 1.0           # the viewpoints' distance from it
    views: int = 6
    first_angle_rad: float = math.pi  # where the first viewpoint is, around the centre
    keep_out_m: float = 0.0         # the structure's footprint radius plus a margin: no leg may come closer

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ConfigError(f"patrol radius: must be a positive number of metres, got {self.radius_m!r}")
        if self.views < 1:
            raise ConfigError(f"patrol views: need at least 1, got {self.views}")
        # the robot drives straight between viewpoints: each leg's nearest point to the centre
        nearest = self.radius_m * math.cos(math.pi / self.views) if self.views > 2 else 0.0
        if self.views > 1 and nearest < self.keep_out_m:
            raise ConfigError(f"patrol: with {self.views} views on a {self.radius_m:g} m circle the legs pass "
                              f"{nearest:.2f} m from the centre, inside the {self.keep_out_m:g} m keep-out; "
                              f"use more views or a larger radius")

    def viewpoints(self) -> list[tuple[float, float, float]]:
        """(x, y, yaw) of each viewpoint, facing the centre, counter-clockwise from the first."""
        cx, cy = self.centre
        out = []
        for k in range(self.views):
            a = self.first_angle_rad + 2 * math.pi * k / self.views
            x, y = cx + self.radius_m * math.cos(a), cy + self.radius_m * math.sin(a)
            out.append((x, y, math.atan2(cy - y, cx - x)))
        return out


class ScanPatrol(Behaviour, StateMachine):
    moving = State(initial=True)
    capturing = State()
    done = State(final=True)
    failed = State(final=True)

    reached = moving.to(capturing)
    blocked = moving.to(failed)
    next_view = capturing.to(moving, cond="views_left")
    finished = capturing.to(done, unless="views_left")

    def __init__(self, plan: PatrolPlan, reverse: bool = False) -> None:
        self.plan = plan
        self.points = plan.viewpoints()[::-1] if reverse else plan.viewpoints()
        self.index = 0
        self.reason = ""
        super().__init__()

    def views_left(self) -> bool:
        return self.index < len(self.points)

    def goal(self) -> tuple[float, float, float]:
        return self.points[self.index]

    def arrived(self, ok: bool, reason: str = "") -> None:
        if ok:
            self.send("reached")
        else:
            self.reason = f"viewpoint {self.index}: {reason}"
            self.send("blocked")

    def captured(self) -> None:
        self.index += 1
        self.send("next_view" if self.views_left() else "finished")
