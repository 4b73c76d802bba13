"""One tile, fetched and placed: what a robot does when its coordinator says "build X".

The sub-behaviours in order, as a python-statemachine machine: go to the parts cache, align to
it with the laser, take the tile, back out, go to the structure, align to its base, place the
tile. Each step's outcome drives the machine; the first failure ends it with the step named,
except a pickup that came up empty (or out of reach): the arm is lifted clear, the robot backs
to the cache's approach and aligns again, up to `pick_tries` pickups in all (the tile is still in
the cache, and one miss on a crowded machine or a nudged cache should not fail a robot); and a
placement whose first arm goal was out of reach (the arm has not moved, the tile is still held):
the robot backs to the structure's approach and aligns again, up to `place_tries` in all.
The places are given in the lab's world frame by a `Layout` (from the lab config, or the
simulated scene); the robot knows where it is in that frame from a start pose (the overhead
cameras', or the operator's) carried forward on odometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from statemachine import State, StateMachine

from m3lab.behaviours.base import Behaviour
from m3lab.behaviours.goto import GoalPose, wrap


@dataclass(frozen=True)
class Layout:
    """Approach poses (x, y, yaw in the world, m and rad) in front of the cache and of the
    structure's base: from there the laser sees the face ahead."""

    cache_approach: tuple[float, float, float]
    structure_approach: tuple[float, float, float]
    # the point of the base's face (world x, y) that placement targets are measured along from (its
    # station: m3lab.runtime.placement.face_stations); None: from the middle of the stretch the laser
    # sees (which moves when tiles beside the base stand)
    structure_face_middle: tuple[float, float] | None = None

    @classmethod
    def default_scene(cls) -> Layout:
        """The simulated scene's (m3lab.mocks.fake_urg.default_scene): the cache's face at
        x 1.35 m around y 0.8 m, the structure's base face at x 1.9 m around y 0."""
        return cls(cache_approach=(0.8, 0.8, 0.0), structure_approach=(0.8, 0.0, 0.0))


class Frames:
    """World <-> odometry, fixed by the world pose the robot had when its odometry was at `odom_at_start`."""

    def __init__(self, world_start: tuple[float, float, float], odom_at_start: tuple[float, float, float]) -> None:
        wx, wy, wyaw = world_start
        ox, oy, oyaw = odom_at_start
        self.dyaw = wrap(wyaw - oyaw)
        c, s = math.cos(self.dyaw), math.sin(self.dyaw)
        self.tx, self.ty = wx - (c * ox - s * oy), wy - (s * ox + c * oy)

    def to_world(self, odom: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, yaw = odom
        c, s = math.cos(self.dyaw), math.sin(self.dyaw)
        return self.tx + c * x - s * y, self.ty + s * x + c * y, wrap(yaw + self.dyaw)

    def to_odom(self, world: tuple[float, float, float], reverse: bool = False) -> GoalPose:
        x, y, yaw = world
        c, s = math.cos(-self.dyaw), math.sin(-self.dyaw)
        dx, dy = x - self.tx, y - self.ty
        return GoalPose(c * dx - s * dy, s * dx + c * dy, wrap(yaw - self.dyaw), reverse)


class FetchAndPlace(Behaviour, StateMachine):
    to_cache = State(initial=True)
    aligning_to_cache = State()
    picking = State()
    clearing = State()          # a pickup came up empty: lift the arm and back to the cache's approach
    backing_out = State()
    to_structure = State()
    aligning_to_structure = State()
    placing = State()
    realigning = State()        # the place was out of reach: back to the structure's approach
    done = State(final=True)
    failed = State(final=True)

    succeeded = (to_cache.to(aligning_to_cache) | aligning_to_cache.to(picking) | picking.to(backing_out)
                 | clearing.to(aligning_to_cache)
                 | backing_out.to(to_structure) | to_structure.to(aligning_to_structure)
                 | aligning_to_structure.to(placing) | placing.to(done) | realigning.to(aligning_to_structure))
    fail = (to_cache.to(failed) | aligning_to_cache.to(failed) | picking.to(failed) | clearing.to(failed)
            | backing_out.to(failed) | to_structure.to(failed) | aligning_to_structure.to(failed) | placing.to(failed)
            | realigning.to(failed))
    retry = picking.to(clearing) | placing.to(realigning)

    def __init__(self, pick_tries: int = 3, place_tries: int = 2) -> None:
        if pick_tries < 1 or place_tries < 1:
            raise ValueError(f"pick_tries {pick_tries}, place_tries {place_tries}: need at least 1 each")
        self.reason = ""
        self.pick_tries, self.place_tries = pick_tries, place_tries
        self.misses: list[str] = []               # why each pickup that was tried again failed
        self.place_misses: list[str] = []         # why each placement that was tried again failed
        self.steps: list[tuple[str, float]] = []  # (step, seconds) of each finished step
        super().__init__()

    def outcome(self, ok: bool, elapsed_s: float, reason: str = "", may_retry: bool = True) -> None:
        """The current step ended: on to the next, a pickup (or a placement that has not moved the
        arm: `may_retry`) tried again, or failed naming the step."""
        step = self.state
        self.steps.append((step, elapsed_s))
        if ok:
            self.send("succeeded")
        elif step == "picking" and len(self.misses) + 1 < self.pick_tries:
            self.misses.append(reason)
            self.send("retry")
        elif step == "placing" and may_retry and len(self.place_misses) + 1 < self.place_tries:
            self.place_misses.append(reason)
            self.send("retry")
        else:
            self.reason = f"{step}: {reason}"
            self.send("fail")
