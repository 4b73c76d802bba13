"""Running a behaviour machine on the devices: scans in, wheel commands out.

The machine decides; this loop only moves data. It reads the URG's MD stream (a scan every
100 ms), finds the face, asks the machine for a twist and sends it to the Create, whose
watchdog stops the wheels should this loop ever stall. On any exit, Ctrl-C or an error
included, the wheels are stopped before the exception goes on.

While a device's port is gone (its driver reopening it), the behaviour using it pauses:
`LinkMonitor` says so in one log line and in its `state`, stops the wheels when the Create can
still be told, and holds the machine's clock, so the outage does not count toward its timeouts.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from m3lab.behaviours.align import AlignSettings, LrfAlign
from m3lab.behaviours.cycle import FetchAndPlace, Frames
from m3lab.behaviours.goto import GoalPose, GoTo, GoToSettings
from m3lab.behaviours.lrf_face import Face, FaceWindow, find_face
from m3lab.behaviours.patrol import ScanPatrol
from m3lab.behaviours.pickup import (
    PICKUP_DISTANCE_M,
    CachePickup,
    FacePoint,
    PickupSettings,
    grasp_point,
    point_behind_face,
)
from m3lab.behaviours.place import Placement
from m3lab.drivers.crustcrawler.kinematics import UnreachableError, from_base_link
from m3lab.errors import M3labError
from m3lab.serialio import LinkEvent

log = logging.getLogger(__name__)


class LinkMonitor:
    """Pauses a behaviour while one of its devices is gone, and reports it.

    Attached (as a context manager) to the `link` of each device a behaviour uses. When one is
    lost: a log line, `states[name] = "gone"`, `state == "paused"`, and the wheels stopped if
    the lost device is not the Create itself. A Create whose own port is gone cannot be told
    to stop (its Open Interface has no command timeout): the log says so, and its driver stops
    it as the first thing written once the port is back. The arm needs nothing: its servos hold
    their goals. `clock(t0)` is the time since `t0` less the time paused.
    """

    def __init__(self, create=None, **devices) -> None:  # type: ignore[no-untyped-def]
        self.create = create
        self.devices = {name: d for name, d in (("create", create), *devices.items()) if d is not None}
        self.states = {name: "ok" for name in self.devices}
        self.pauses = 0
        self.paused_s = 0.0  # finished pauses
        self._paused_since: float | None = None
        self._attached: list[tuple[list, Callable[[LinkEvent], None]]] = []

    @property
    def state(self) -> str:
        return "paused" if self._paused_since is not None else "running"

    def clock(self, t0: float) -> float:
        """Seconds since `t0` (monotonic) that the behaviour was not paused."""
        now = time.monotonic()
        current = now - self._paused_since if self._paused_since is not None else 0.0
        return now - t0 - self.paused_s - current

    def __enter__(self) -> "LinkMonitor":
        for name, device in self.devices.items():
            link = getattr(device, "link", None)
            if link is not None:
                listener = self._listener(name)
                link.listeners.append(listener)
                self._attached.append((link.listeners, listener))
        return self

    def __exit__(self, *exc: object) -> None:
        for listeners, listener in self._attached:
            if listener in listeners:
                listeners.remove(listener)
        self._attached.clear()

    def _listener(self, name: str) -> Callable[[LinkEvent], None]:
        return lambda event: self.on_event(name, event)

    def on_event(self, name: str, event: LinkEvent) -> None:
        if event.state == "lost":
            self.states[name] = "gone"
            if self._paused_since is None:
                self._paused_since = time.monotonic()
                self.pauses += 1
            log.warning("robot paused: its %s on %s is gone (%s)", name, event.url, event.detail)
            if name == "create":
                log.warning("the Create cannot be told to stop while its port is gone (its Open Interface has no "
                            "command timeout): it drives on its last command until the port is back, then is stopped")
            elif self.create is not None and self.states.get("create") == "ok":
                try:
                    self.create.stop()
                except M3labError as exc:
                    log.warning("could not stop the wheels: %s", exc)
            return
        self.states[name] = "ok"
        if self._paused_since is not None and all(s == "ok" for s in self.states.values()):
            self.paused_s += time.monotonic() - self._paused_since
            self._paused_since = None
            log.warning("robot resumes: its %s is back after %.2f s", name, event.gone_s)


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
        with LinkMonitor(create, urg=urg) as links:
            for scan in urg.stream(newest=True):  # a loop that fell behind acts on the latest scan
                scans += 1
                face = find_face(scan.angles, scan.ranges, window)
                twist = machine.step(face, links.clock(t0))  # an outage does not count toward its timeouts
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
    """How a pickup or a placement ended."""

    state: str                       # "holding" / "placed", or "failed"
    reason: str
    grasp_point_base_link: list[float]
    gripper_rad: float | None
    elapsed_s: float
    goals_reached: int = 0           # arm goals reached before the end (0: the arm never moved)

    @property
    def holding(self) -> bool:
        return self.state == "holding"

    @property
    def ok(self) -> bool:
        return self.state in ("holding", "placed")

    def to_json(self) -> dict:
        return {"state": self.state, "ok": self.ok, "holding": self.holding, "reason": self.reason,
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
    _run_arm(arm, machine, on_step)
    return PickupOutcome(machine.state, machine.reason, [float(v) for v in point], machine.gripper_rad,
                         time.monotonic() - t0)


def face_middle_seen(face: Face, robot_world: tuple[float, float, float], middle_world: tuple[float, float],
                     laser_mount: tuple[float, float, float]) -> Face:
    """`face` with its middle at the known world point `middle_world`, seen from `robot_world`
    (base_link on the floor) through the laser at `laser_mount`: the line stays the one measured."""
    import dataclasses
    import math

    x, y, yaw = robot_world
    dx, dy = middle_world[0] - x, middle_world[1] - y
    bx, by = math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy
    mx, my, myaw = laser_mount
    lx, ly = bx - mx, by - my
    return dataclasses.replace(face, lateral_m=-math.sin(myaw) * lx + math.cos(myaw) * ly)


def run_place(arm, face: Face, laser_mount: tuple[float, float, float], settings: PickupSettings | None = None,
              holding_rad: float | None = None, on_step: Callable[[Placement], None] | None = None,
              target: FacePoint | None = None) -> PickupOutcome:
    """Put the held tile at `target` behind the `face` the laser sees (default: the same point
    as the pickup's grasp point on a cache), open the gripper and retreat; the arm is held on
    any error."""
    settings = settings or PickupSettings()
    point = (point_behind_face(face, laser_mount, target) if target is not None
             else grasp_point(face, laser_mount, settings))
    machine = Placement(from_base_link(arm.config, point), settings, holding_rad)
    t0 = time.monotonic()
    reached = _run_arm(arm, machine, on_step)
    return PickupOutcome(machine.state, machine.reason, [float(v) for v in point], arm.gripper_position(),
                         time.monotonic() - t0, reached)


def _lift_clear(arm, face: Face | None, laser_mount: tuple[float, float, float],
                settings: PickupSettings | None) -> tuple[bool, str]:
    """After an empty pickup: the open gripper lifted above the grasp point, clear of the cache,
    before the base moves again."""
    settings = settings or PickupSettings()
    if face is None:
        return False, "no cache face to lift clear of"
    machine = CachePickup(from_base_link(arm.config, grasp_point(face, laser_mount, settings)), settings)
    try:
        with LinkMonitor(arm=arm):
            arm.move_tool(machine._tool(settings.lift_m), gripper=settings.open_rad)
    except UnreachableError as exc:
        return False, f"lifting the arm clear: {exc}"
    return True, ""


def _run_arm(arm, machine, on_step) -> int:  # type: ignore[no-untyped-def]
    """Carry out an arm machine's goals (`goal()`, `report(gripper_rad)`, `abort(reason)`) until it ends;
    while the arm's bus is gone, its driver reopens it and the servos hold (LinkMonitor reports it)."""
    with LinkMonitor(arm=arm):
        return _run_arm_goals(arm, machine, on_step)


def _run_arm_goals(arm, machine, on_step) -> int:  # type: ignore[no-untyped-def]
    """The goals reached (0: the arm never moved)."""
    reached = 0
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
        reached += 1
        machine.report(where)
        if on_step is not None:
            on_step(machine)
    return reached


KEEPALIVE_S = 0.1  # resend an unchanged twist this often, well inside the Create's 0.5 s watchdog


@dataclass
class GoToOutcome:
    state: str                  # "arrived" or "failed"
    reason: str
    pose: tuple[float, float, float]   # odometry pose at the end
    elapsed_s: float

    @property
    def arrived(self) -> bool:
        return self.state == "arrived"

    def to_json(self) -> dict:
        return {"state": self.state, "arrived": self.arrived, "reason": self.reason,
                "x_m": self.pose[0], "y_m": self.pose[1], "yaw_rad": self.pose[2], "elapsed_s": self.elapsed_s}


def odometry_pose(create) -> tuple[float, float, float]:
    p = create.pose
    return p.x, p.y, p.yaw


#: a camera pose older than this (by its picture's stamp) is paired with the odometry of now
PAIR_AGE_MAX_S = 1.0


def odometry_at(create, stamp: float | None) -> tuple[float, float, float]:
    """The odometry pose when a picture stamped `stamp` (time.time()'s clock) was taken: a camera
    pose paired with the odometry of its arrival was off by the robot's motion meanwhile (a robot
    turning at 2 rad/s, its pose 0.15 s late, headed 16 degrees wrong to a cache 2 m away). The
    current pose for no stamp, a stamp from the future or older than PAIR_AGE_MAX_S (clocks that
    disagree: the lab's hosts keep theirs in step, NTP), or a driver without a history."""
    if stamp is None or not hasattr(create, "pose_at"):
        return odometry_pose(create)
    age = time.time() - stamp
    if not 0 < age <= PAIR_AGE_MAX_S:
        return odometry_pose(create)
    p = create.pose_at(time.monotonic() - age)
    return p.x, p.y, p.yaw


def world_frames(create, world_start: tuple[float, float, float] | Frames) -> Frames:
    """World <-> odometry for a robot whose world pose is `world_start` now (or the Frames of an
    earlier behaviour, whose odometry goes on). Starts the odometry stream if it is not running
    and waits for its first reading, so that the odometry pose it is tied to is a real one."""
    if create.latest is None:
        create.stream()
        create.next_reading(timeout_s=1.0)
    return world_start if isinstance(world_start, Frames) else Frames(world_start, odometry_pose(create))


def run_goto(create, goal: GoalPose, settings: GoToSettings | None = None) -> GoToOutcome:
    """Drive the Create to `goal` (odometry frame) on its streamed odometry; the wheels stop on
    any exit. Starts the odometry stream if it is not running."""
    machine = GoTo(goal, settings)
    if create.latest is None:
        create.stream()
    t0 = time.monotonic()
    sent: tuple[float, float] | None = None
    sent_at = 0.0
    timeout_s = max(1.0, getattr(create, "timeout_s", 1.0))
    try:
        with LinkMonitor(create) as links:
            while not machine.is_terminated:
                create.next_reading(timeout_s=timeout_s)  # waits through an outage of the Create's port
                now = links.clock(t0)
                twist = machine.step(odometry_pose(create), now)
                if machine.is_terminated:
                    break
                command = (twist.linear_m_s, twist.angular_rad_s)
                if command != sent or now - sent_at >= KEEPALIVE_S:
                    create.twist(*command)
                    sent, sent_at = command, now
    finally:
        create.stop()
    return GoToOutcome(machine.state, machine.reason, odometry_pose(create), time.monotonic() - t0)


@dataclass
class CycleOutcome:
    state: str                          # "done" or "failed"
    reason: str
    steps: list[tuple[str, float]]      # each finished step and its seconds
    elapsed_s: float

    @property
    def done(self) -> bool:
        return self.state == "done"

    def to_json(self) -> dict:
        return {"state": self.state, "done": self.done, "reason": self.reason,
                "steps": [{"step": s, "elapsed_s": t} for s, t in self.steps], "elapsed_s": self.elapsed_s}


def run_fetch_and_place(create, urg, arm, layout, world_start: tuple[float, float, float] | Frames,
                        laser_mount: tuple[float, float, float], settings: PickupSettings | None = None,
                        align_m: float | None = None,
                        on_step: Callable[[FetchAndPlace], None] | None = None,
                        target: FacePoint | None = None, place_align_m: float | None = None,
                        locate: Callable[[], tuple[float, float, float] | None] | None = None) -> CycleOutcome:
    """Fetch one tile from the cache and place it at `target` behind the structure's base face
    (`m3lab.behaviours.cycle`). `world_start` is the robot's world pose now, or the Frames of an
    earlier cycle, whose odometry goes on. `place_align_m`: the laser's distance to the base's
    face for the placement (default: the cache's, `align_m`). With `layout.structure_face_middle`,
    the target is measured along the face from that known point, seen from where the robot is
    (`locate()`: the cameras' pose, if fresh; else odometry in the world frame), not from the middle
    of the stretch the laser sees: on the testbed that stretch grows as level 0's tiles stand."""
    machine = FetchAndPlace()
    align = AlignSettings(target_m=align_m or PICKUP_DISTANCE_M)
    place_align = AlignSettings(target_m=place_align_m) if place_align_m else align
    frames = world_frames(create, world_start)
    face: Face | None = None
    holding_rad: float | None = None
    t0 = time.monotonic()
    while not machine.is_terminated:
        step_t0 = time.monotonic()
        state = machine.state
        may_retry = True
        if state in ("to_structure", "realigning") and locate is not None:
            # the drive to the face ends where the arm must reach every tile from: odometry from the
            # cache leg drifted m3-2 6 cm to the side (two places out of reach), so re-anchor it here
            seen = locate()
            if seen is not None:
                frames = Frames(seen, odometry_pose(create))
        if state in ("to_cache", "to_structure"):
            approach = layout.cache_approach if state == "to_cache" else layout.structure_approach
            went = run_goto(create, frames.to_odom(approach))
            ok, reason = went.arrived, went.reason
        elif state == "backing_out":
            went = run_goto(create, frames.to_odom(layout.cache_approach, reverse=True))
            ok, reason = went.arrived, went.reason
        elif state in ("aligning_to_cache", "aligning_to_structure"):
            aligned = run_alignment(create, urg, align if state == "aligning_to_cache" else place_align)  # odometry counts on
            ok, reason, face = aligned.aligned, aligned.reason, aligned.face
        elif state == "picking":
            picked = run_pickup(arm, face, laser_mount, settings)
            ok, reason, holding_rad = picked.holding, picked.reason, picked.gripper_rad
        elif state == "clearing":  # the pickup came up empty: arm up and open, back out, align again
            ok, reason = _lift_clear(arm, face, laser_mount, settings)
            if ok:
                went = run_goto(create, frames.to_odom(layout.cache_approach, reverse=True))
                ok, reason = went.arrived, went.reason
        elif state == "realigning":  # the place was out of reach: back to the approach, align again
            went = run_goto(create, frames.to_odom(layout.structure_approach, reverse=True))
            ok, reason = went.arrived, went.reason
        else:  # placing
            if layout.structure_face_middle is not None and face is not None:
                here = (locate() if locate is not None else None) or frames.to_world(odometry_pose(create))
                face = face_middle_seen(face, here, layout.structure_face_middle, laser_mount)
            placed = run_place(arm, face, laser_mount, settings, holding_rad, target=target)
            ok, reason = placed.ok, placed.reason
            may_retry = placed.goals_reached == 0   # out of reach before the arm moved: the tile is still held
        machine.outcome(ok, time.monotonic() - step_t0, reason, may_retry)
        if on_step is not None:
            on_step(machine)
    return CycleOutcome(machine.state, machine.reason, machine.steps, time.monotonic() - t0)


@dataclass
class PatrolOutcome:
    state: str                                   # "done" or "failed"
    reason: str
    views: list[dict]                            # per viewpoint: planned and odometry-believed world pose
    elapsed_s: float

    @property
    def done(self) -> bool:
        return self.state == "done"

    def to_json(self) -> dict:
        return {"state": self.state, "done": self.done, "reason": self.reason, "views": self.views,
                "elapsed_s": self.elapsed_s}


#: a viewpoint is reached within 5 cm and 3 degrees: a view is taken with the pose odometry believes
#: there, not the one planned, so the centimetre a placement needs only lengthened each stop's
#: slow end (a sixth of the demo's patrol)
PATROL_GOTO = GoToSettings(tolerance_m=0.05, tolerance_rad=0.05)


def run_patrol(create, plan, world_start: tuple[float, float, float],
               capture: Callable[[int, tuple[float, float, float]], object],
               on_view: Callable[[ScanPatrol], None] | None = None,
               before_leg: Callable[[tuple[float, float, float], tuple[float, float, float]], None] | None = None,
               reverse: bool = False) -> PatrolOutcome:
    """Visit each viewpoint of `plan` (last to first when `reverse`) with the Create and call
    `capture(index, world pose)` there (the pose the robot believes it has: its start pose carried
    on odometry). `before_leg(here, viewpoint)` is called before each leg is driven (the scanning
    robot takes the zones it crosses)."""
    machine = ScanPatrol(plan, reverse)
    frames = world_frames(create, world_start)
    views: list[dict] = []
    t0 = time.monotonic()
    while not machine.is_terminated:
        target = machine.goal()
        if before_leg is not None:
            before_leg(frames.to_world(odometry_pose(create)), target)
        went = run_goto(create, frames.to_odom(target), PATROL_GOTO)
        machine.arrived(went.arrived, went.reason)
        if machine.is_terminated:
            break
        believed = frames.to_world(odometry_pose(create))
        capture(machine.index, believed)
        views.append({"index": machine.index, "planned": list(target), "believed": list(believed)})
        machine.captured()
        if on_view is not None:
            on_view(machine)
    return PatrolOutcome(machine.state, machine.reason, views, time.monotonic() - t0)
