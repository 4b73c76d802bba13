"""Placement: put the tile the gripper holds at its place behind the face the laser aligned to.

A python-statemachine machine, sans-I/O like the pickup: `goal()` says where the arm goes next,
`report(gripper_rad)` that it got there. The place is given as the pickup's is, from the
measured face: `behind_face_m` beyond the middle of the face, at `grasp_z_m` (for the
testbed's base tiles, the top of the base). Where a tile of the structure goes relative to
the base is the planner's business; this places it where it is told to.

    above -> descending -> releasing -> retreating -> placed
    any state --failed (out of reach, nothing in the gripper)--> failed
"""

from __future__ import annotations

import numpy as np
from statemachine import State, StateMachine

from m3lab.behaviours.base import ArmMotion
from m3lab.behaviours.pickup import ArmGoal, PickupSettings


class Placement(ArmMotion, StateMachine):
    above = State(initial=True)
    descending = State()
    releasing = State()
    retreating = State()
    placed = State(final=True)
    failed = State(final=True)

    reached = above.to(descending) | descending.to(releasing) | releasing.to(retreating) | retreating.to(placed)
    fail = above.to(failed) | descending.to(failed) | releasing.to(failed) | retreating.to(failed)

    def __init__(self, point_in_arm: np.ndarray, settings: PickupSettings | None = None,
                 holding_rad: float | None = None) -> None:
        """`holding_rad`: where the gripper stalled on the tile when it was picked, if known;
        a gripper closed past it (within the squeeze margin) holds nothing, and nothing is placed."""
        self.settings = settings or PickupSettings()
        self.point = np.asarray(point_in_arm, dtype=float)
        self.reason = ""
        if holding_rad is not None and holding_rad <= self.settings.close_rad + self.settings.holding_margin_rad:
            self.reason = f"the gripper is closed to {holding_rad:.2f} rad: it holds no tile to place"
        super().__init__()
        if self.reason:
            self.send("fail")

    def goal(self) -> ArmGoal:
        s = self.settings
        if self.above.is_active:
            return ArmGoal(self._tool(s.approach_m), None)
        if self.descending.is_active:
            return ArmGoal(self._tool(0.0), None)
        if self.releasing.is_active:
            return ArmGoal(self._tool(0.0), s.open_rad)
        if self.retreating.is_active:
            return ArmGoal(self._tool(s.approach_m), s.open_rad)
        raise RuntimeError(f"no arm goal in state {self.state}")

    def report(self, gripper_rad: float) -> None:
        self.send("reached")
