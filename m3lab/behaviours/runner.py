"""Running a behaviour machine on the devices: scans in, wheel commands out.

The machine decides; this loop only moves data. It reads the URG's MD stream (a scan every
100 ms), finds the face, asks the machine for a twist and sends it to the Create, whose
watchdog stops the wheels should this loop ever stall. On any exit, Ctrl-C or an error
included, the wheels are stopped before the exception goes on.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from m3lab.behaviours.align import AlignSettings, LrfAlign
from m3lab.behaviours.lrf_face import Face, FaceWindow, find_face
from m3lab.behaviours.pickup import CachePickup, PickupSettings, grasp_point
from m3lab.drivers.crustcrawler.kinematics import UnreachableError, from_base_link


@dataclass
class AlignOutcome:
    state: str                 # "aligned" or "failed"
    reason: str
    face: Face | None          # the last face seen
    elapsed_s: float
    scans: int

    @property
    def aligned(self) -> bool:
        return self.state == "aligned"

    def to_json(self) -> dict:
        return {"state": self.state, "aligned": self.aligned, "reason": self.reason, "elapsed_s": self.elapsed_s,
                "scans": self.scans, "face": None if self.face is None else self.face.to_json()}


def run_alignment(create, urg, settings: AlignSettings | None = None, window: FaceWindow | None = None,
                  on_scan: Callable[[LrfAlign, Face | None], None] | None = None) -> AlignOutcome:
    """Align the robot to the face ahead with its Create (`create.twist`, `create.stop`) and its
    URG (`urg.stream`). Returns when the machine ends, aligned or failed."""
    machine = LrfAlign(settings)
    window = window or FaceWindow()
    t0 = time.monotonic()
    scans = 0
    try:
        for scan in urg.stream():
            scans += 1
            face = find_face(scan.angles, scan.ranges, window)
            twist = machine.step(face, time.monotonic() - t0)
            if on_scan is not None:
                on_scan(machine, face)
            if machine.is_terminated:
                break
            create.twist(twist.linear_m_s, twist.angular_rad_s)
    finally:
        create.stop()
    return AlignOutcome(machine.state, machine.reason, machine.last_face, time.monotonic() - t0, scans)


@dataclass
class PickupOutcome:
    state: str                       # "holding" or "failed"
    reason: str
    grasp_point_base_link: list[float]
    gripper_rad: float | None
    elapsed_s: float

    @property
    def holding(self) -> bool:
        return self.state == "holding"

    def to_json(self) -> dict:
        return {"state": self.state, "holding": self.holding, "reason": self.reason,
                "grasp_point_base_link_m": self.grasp_point_base_link, "gripper_rad": self.gripper_rad,
                "elapsed_s": self.elapsed_s}


def run_pickup(arm, face: Face, laser_mount: tuple[float, float, float], settings: PickupSettings | None = None,
               on_step: Callable[[CachePickup], None] | None = None) -> PickupOutcome:
    """Take the tile from the cache whose front `face` the laser (at `laser_mount` in base_link)
    sees, with `arm` (`move_tool`, `grip`, `gripper_position`); the arm is held on any error."""
    settings = settings or PickupSettings()
    point = grasp_point(face, laser_mount, settings)
    machine = CachePickup(from_base_link(arm.config, point), settings)
    t0 = time.monotonic()
    while not machine.is_terminated:
        goal = machine.goal()
        try:
            if goal.grip:
                where = arm.grip(goal.gripper_rad)
            else:
                arm.move_tool(goal.tool, gripper=goal.gripper_rad)
                where = arm.gripper_position()
        except UnreachableError as exc:
            machine.abort(f"{machine.state}: {exc}")
            break
        machine.report(where)
        if on_step is not None:
            on_step(machine)
    return PickupOutcome(machine.state, machine.reason, [float(v) for v in point], machine.gripper_rad,
                         time.monotonic() - t0)
