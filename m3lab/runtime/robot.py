"""`m3lab robot --lab LAB --robot ID`: one robot of the lab, on its own machine.

The process opens the robot's devices (an assembly robot's Create, URG and arm; the scanning
robot's Create and Kinect), joins the lab's Zenoh network, declares its liveliness token on
`<prefix>/control/robot/<id>/alive`, and serves the operator (m3lab.runtime.control):

- **Assign** (a run's structure text and plan): the planning context, and exactly the agent the
  simulator runs (AssemblyAgent, or the scanning robot's InspectorAgent) under WallClockRunner,
  linked over Zenoh on the run's keys, signed and intake-checked (m3lab.runtime.robot_run).
- **Start**: from the robot's world pose (the overhead cameras', else the lab file's start pose)
  the runner goes; an assembly robot's placer is BehaviourPlacer (fetch and place on the real
  drivers) with each tile's cache and face approaches (m3lab.runtime.placement), the approach
  zones reserved over the network (m3lab.runtime.zone_service), the world frame re-anchored on
  the cameras between cycles (m3lab.runtime.pose); the scanning robot's scans are the patrol
  and the real inspection (m3lab.behaviours.scanner).
- **Stop**: the placement in hand is finished, then the robot drives to its park pose: "parked".
- **Estop** (on `<prefix>/control/estop`, from the operator or any `m3lab estop`): the wheels stop
  at once (in Zenoh's thread, before anything else), the arm holds (the gripper closed on what
  it holds), "estopped"; motion is refused until an Assign with `resume`.

Status (state, tile, battery, pose, last error, rejected records) goes out on every change and
every STATUS_PERIOD_S; every delivery, placement start and end and behaviour transition goes
out as an Event in the run log's shape, so the operator writes the log as it goes. The process's
Safeguard makes the devices safe on signals and uncaught errors, and two Deadmen on a lost peer
and a lost pose (after `deadman_s`) do the same and say so in the status.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from dataclasses import dataclass, field

from m3lab.coordinator.auth import Rejected
from m3lab.errors import ConfigError, M3labError
from m3lab.labconfig import LabConfig
from m3lab.runtime.control import (
    ESTOP_SENDER,
    OPERATOR_SENDER,
    STATUS_PERIOD_S,
    Assign,
    ControlKeys,
    ControlOpener,
    ControlSealer,
    Estop,
    Event,
    Start,
    Status,
    Stop,
)
from m3lab.runtime.motion import MotionLimits
from m3lab.runtime.network import lab_key
from m3lab.runtime.pose import PoseCorrector
from m3lab.runtime.robot_run import RobotRun, link_run, prepare_run, run_stats
from m3lab.runtime.taps import FrameTap, ScanTap
from m3lab.runtime.safety import Deadman, Safeguard

log = logging.getLogger(__name__)

#: the Create's stream: odometry and the battery (voltage is in the odometry set already)
BATTERY_PACKETS = (25, 26)
#: a robot runs for hours: a servo's status packet that did not come is asked for again this many
#: times before the transaction (and the cycle) fails (`m3lab behave` keeps the driver's 1)
ARM_RETRIES = 3


@dataclass(frozen=True)
class RobotSettings:
    deadman_s: float = 10.0               # no peer, or no pose once there was one, this long: devices made safe
    base_top_z_m: float = 0.05            # the structure base's top in base_link
    listen: tuple[str, ...] = ()          # Zenoh endpoints to listen on (none: Zenoh's default)
    status_period_s: float = STATUS_PERIOD_S


@dataclass
class Devices:
    create: object
    urg: object = None
    arm: object = None
    kinect: object = None
    closers: list = field(default_factory=list)

    def close(self) -> None:
        for close in reversed(self.closers):
            try:
                close()
            except Exception as exc:  # noqa: BLE001 (close every device whatever one does)
                log.warning("closing a device: %s", exc)


class RobotProcess:
    def __init__(self, lab: LabConfig, robot_id: str, key: bytes, guard: Safeguard, limits: MotionLimits,
                 settings: RobotSettings | None = None) -> None:
        self.lab, self.guard, self.limits = lab, guard, limits
        self.settings = settings or RobotSettings()
        self.robot = lab.robot(robot_id)
        self.ids = lab.robot_ids()
        self.me = self.ids.index(robot_id)
        self.key = key
        self.keys = ControlKeys(lab.network.prefix)
        self.sealer = ControlSealer(key, self.me)
        self.opener = ControlOpener(key)
        self._commands: queue.Queue = queue.Queue()
        self._changed = threading.Event()
        self._lock = threading.RLock()
        self.state, self.error, self.tile, self.tiles_placed = "idle", "", None, 0
        self.waiting_for = ""
        self.estopped = False
        self.stopping = False
        self.run: RobotRun | None = None
        self.devices: Devices | None = None
        self.corrector = PoseCorrector()
        self.frames = None          # the world frame of the run (m3lab.behaviours.cycle.Frames)
        self.placer = None
        self.scanner = None
        self._busy = threading.Event()  # a placement (or scan) in hand
        self._deadmen: list[Deadman] = []
        self._pose_deadman: Deadman | None = None
        self._trips_seen = 0
        self._camera_pose: tuple[float, float, float] | None = None
        self._pose_intake = None
        self.session = None
        self.zones = None
        self._closers: list = []
        self._zones_of: dict[int, tuple[str, str]] = {}
        from m3lab.coordinator.intake import IntakeStats

        self.intake_stats = IntakeStats()   # the run's agent messages accepted and rejected

    # -- setting up ----------------------------------------------------------------------------
    def open_devices(self) -> Devices:
        from m3lab.runtime.devices import arm_config, open_arm, open_create, open_urg

        spec = self.robot.devices
        if spec.create is None:
            raise ConfigError(f"{self.lab.path}: robot {self.robot.id} has no devices.create")
        create = open_create(self.guard, spec.create.url, spec.create.model, self.limits)
        devices = Devices(create, closers=[create.close])
        try:
            create.safe()
            from m3lab.drivers.create_oi.device import ODOMETRY_STREAM

            create.stream([*ODOMETRY_STREAM[spec.create.model], *BATTERY_PACKETS])
            create.next_reading(timeout_s=2.0)
            if self.robot.role == "assembly":
                if spec.urg is None or spec.arm is None:
                    raise ConfigError(f"{self.lab.path}: assembly robot {self.robot.id} needs devices.urg and devices.arm")
                devices.urg = open_urg(spec.urg.url).open()
                devices.closers.append(devices.urg.close)
                devices.arm = open_arm(self.guard, spec.arm.url, arm_config(self.robot.arm_config), self.limits,
                                       ARM_RETRIES, spec.arm.latency_timer_ms).open()
                devices.closers.append(devices.arm.close)
            else:
                if spec.kinect is None:
                    raise ConfigError(f"{self.lab.path}: scanning robot {self.robot.id} needs devices.kinect")
                from m3lab.drivers.kinect_freenect.source import open_kinect

                devices.kinect = open_kinect(spec.kinect.url)
                devices.closers.append(devices.kinect.close)
        except BaseException:
            devices.close()
            raise
        self.devices = devices
        return devices

    def connect(self) -> None:
        """Join the lab's network: liveliness, the operator's channel, the poses, the zones."""
        import json

        import zenoh

        from m3lab.behaviours.where import PoseIntake, camera_pose_limits, pose_key
        from m3lab.runtime.zone_service import ZoneService

        cfg = zenoh.Config()
        cfg.insert_json5("mode", '"peer"')
        if self.settings.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(list(self.settings.listen)))
        cfg.insert_json5("connect/endpoints", json.dumps(list(self.lab.network.endpoints)))
        if self.lab.network.endpoints:
            cfg.insert_json5("scouting/multicast/enabled", "false")  # the lab names its peers (zenoh #113)
        self.session = session = zenoh.open(cfg)
        self._closers.append(session.close)
        me = self.robot.id
        self._status_pub = session.declare_publisher(self.keys.status(me))
        self._event_pub = session.declare_publisher(self.keys.event(me))
        self._pose_intake = PoseIntake(self.key, me, camera_pose_limits(self.limits.wheel_speed_mps, self.lab.time_dilation))
        subs = [session.declare_subscriber(self.keys.cmd(me), self._on_cmd),
                session.declare_subscriber(self.keys.estop(), self._on_estop),
                session.declare_subscriber(pose_key(me, self.lab.network.prefix), self._on_pose)]
        self.zones = ZoneService(session, self.keys, self.ids, self.me, self.sealer, self.opener)
        self._token = session.liveliness().declare_token(self.keys.alive(me))
        self._closers[1:1] = [self._token.undeclare, self.zones.close, *(s.undeclare for s in subs)]
        log.info("robot %s (%s) on the lab network, prefix %s", me, self.robot.role, self.keys.prefix)

    def close(self) -> None:
        self._end_run()
        for close in reversed(self._closers):
            try:
                close()
            except Exception as exc:  # noqa: BLE001
                log.debug("closing: %s", exc)
        self._closers.clear()
        if self.devices is not None:
            self.devices.close()

    # -- the main loop -------------------------------------------------------------------------
    def serve(self, until: threading.Event | None = None) -> None:
        """Serve commands and publish the status until `until` is set (or a signal ends the process)."""
        from m3lab.behaviours.base import transitions_to

        with transitions_to(_TransitionEvents(self)):
            last_status = 0.0
            self._changed.set()
            while until is None or not until.is_set():
                try:
                    command = self._commands.get(timeout=0.05)
                except queue.Empty:
                    command = None
                if command is not None:
                    self._command(command)
                self._watch()
                now = time.monotonic()
                if self._changed.is_set() or now - last_status >= self.settings.status_period_s:
                    self._changed.clear()
                    self.publish_status()
                    last_status = now

    def _set(self, state: str | None = None, error: str | None = None) -> None:
        with self._lock:
            if state is not None:
                self.state = state
            if error is not None:
                self.error = error
        self._changed.set()

    def publish_status(self) -> None:
        rejected = dict(self.opener.rejected)
        if self._pose_intake is not None:
            rejected.update({f"pose_{k}": v for k, v in self._pose_intake.rejected.items() if v})
        battery_v = battery_pct = None
        latest = getattr(self.devices.create, "latest", None) if self.devices else None
        if latest is not None:
            values = latest.values
            if values.get("voltage_mv") is not None:
                battery_v = values["voltage_mv"] / 1000.0
            capacity = values.get("battery_capacity_mah") or 0
            if capacity:
                battery_pct = 100.0 * values.get("battery_charge_mah", 0) / capacity
        with self._lock:
            status = Status(robot=self.robot.id, state=self.state, run_id=self.run.assign.run_id if self.run else "",
                            tile=self.tile, tiles_placed=self.tiles_placed, battery_v=battery_v,
                            battery_pct=battery_pct, pose=self.world_pose(), error=self.error[:500],
                            stamp=time.time(), waiting_for=self.waiting_for, rejected=rejected)
        self._status_pub.put(self.sealer.seal(status))

    def event(self, record: dict, always: bool = False) -> None:
        """A run-log record to the operator (outside a run only when `always`: an estop's timing)."""
        if self.run is None and not always:
            return
        run_id = self.run.assign.run_id if self.run is not None else ""
        self._event_pub.put(self.sealer.seal(Event(robot=self.robot.id, run_id=run_id, record=record)))

    # -- what arrives (Zenoh's threads: quick, and never raise) ---------------------------------
    def _on_cmd(self, sample) -> None:  # type: ignore[no-untyped-def]
        try:
            record = self.opener.open(bytes(sample.payload.to_bytes()), (Assign, Start, Stop), (OPERATOR_SENDER,))
        except Rejected as exc:
            log.warning("a control record refused (%s)", exc)
            self._changed.set()
            return
        self._commands.put(record)

    def _on_estop(self, sample) -> None:  # type: ignore[no-untyped-def]
        received = time.monotonic()
        try:
            record = self.opener.open(bytes(sample.payload.to_bytes()), (Estop,), (OPERATOR_SENDER, ESTOP_SENDER))
        except Rejected as exc:
            log.warning("an estop record refused (%s)", exc)
            self._changed.set()
            return
        self.estop(f"estop{': ' + record.reason if record.reason else ''}", received)

    def _on_pose(self, sample) -> None:  # type: ignore[no-untyped-def]
        try:
            self._pose(sample)
        except Exception:  # noqa: BLE001 (Zenoh's thread: say it, never raise)
            log.exception("a pose from the cameras could not be used")

    def _pose(self, sample) -> None:  # type: ignore[no-untyped-def]
        from m3lab.behaviours.runner import odometry_at

        pose = self._pose_intake.offer(bytes(sample.payload.to_bytes())) if self._pose_intake else None
        if pose is None or self.devices is None:
            return
        self._camera_pose = pose
        self.corrector.seen(pose, odometry_at(self.devices.create, self._pose_intake.last_stamp))  # type: ignore[union-attr]
        if self._pose_deadman is not None:
            self._pose_deadman.feed()
        elif self.state in ("running", "stopping") and self.run is not None:
            self._watch_poses()

    def _watch_poses(self) -> None:
        """Once the cameras have given a pose, a run without one for `deadman_s` makes the devices safe."""
        with self._lock:
            if self._pose_deadman is None:
                self._pose_deadman = Deadman(self.guard, self.settings.deadman_s, "pose from the overhead cameras")
                self._deadmen.append(self._pose_deadman)

    def _feed_peers(self, _msg=None) -> None:  # type: ignore[no-untyped-def]
        for d in self._deadmen:
            if d is not self._pose_deadman:
                d.feed()

    # -- safety --------------------------------------------------------------------------------
    def estop(self, reason: str, received: float | None = None) -> None:
        """Wheels first, then everything else; the run's agent halted; motion latched off."""
        received = time.monotonic() if received is None else received
        self.estopped = True  # first: what the stop does to a behaviour thread is the estop's, not a failure
        if self.devices is not None:
            try:
                self.devices.create.make_safe()
            except M3labError as exc:
                log.error("the Create could not be stopped: %s", exc)
        stopped = time.monotonic()
        failures = self.guard.make_safe(reason)
        log.warning("%s: received at monotonic %.6f s, the Create stopped and passive at %.6f s (%.2f ms)", reason,
                    received, stopped, 1e3 * (stopped - received))
        if self.run is not None and self.run.runner is not None:
            self.run.runner.halt()
        self.event({"kind": "estop", "robot": self.robot.id, "reason": reason, "t": self._t(),
                    "received_monotonic_s": received, "create_safe_monotonic_s": stopped}, always=True)
        self._set("estopped", reason + ("; failed: " + "; ".join(failures) if failures else ""))

    def _unlatch(self) -> None:
        """Motion allowed again (an Assign with resume after an estop or a deadman)."""
        d = self.devices
        if d is None:
            return
        d.create.motion_refused = None
        d.create.safe()
        if d.arm is not None:
            d.arm.motion_refused = None
        self.estopped = False
        self._trips_seen = len(self.guard.trips)

    def _watch(self) -> None:
        """The deadmen's trips, the runner's and placer's ends and errors, the peers' presence."""
        if self.zones is not None and self.zones.present():
            self._feed_peers()
        trips = self.guard.trips
        if len(trips) > self._trips_seen:
            self._trips_seen = len(trips)
            _, reason = trips[-1]
            if not self.estopped and reason.startswith("no "):
                self.estopped = True
                if self.run is not None and self.run.runner is not None:
                    self.run.runner.halt()
                self._set("estopped", f"deadman: {reason}: devices made safe")
        run = self.run
        if run is None or run.runner is None or self.estopped:
            return
        runner = run.runner
        if self.state == "running" and runner.thread.ident is not None and not runner.thread.is_alive():
            if runner.error is not None:
                self._fail(f"the agent stopped: {runner.error}")
            else:
                self.event(run_stats(run))
                self._set("done")
                self._end_run(keep=True)
            return
        error = getattr(self.placer or self.scanner, "error", None)
        if error is not None and self.state in ("running", "stopping"):
            self._fail(str(error))

    def _fail(self, why: str) -> None:
        log.error("robot %s: %s", self.robot.id, why)
        self.guard.make_safe(f"failed: {why}")
        self._trips_seen = len(self.guard.trips)
        self.estopped = True
        if self.run is not None and self.run.runner is not None:
            self.run.runner.halt()
        self._set("failed", why)

    # -- commands ------------------------------------------------------------------------------
    def _command(self, record: object) -> None:
        try:
            if isinstance(record, Assign):
                self._assign(record)
            elif isinstance(record, Start):
                self._start(record)
            elif isinstance(record, Stop):
                self._stop(record)
        except (Rejected, M3labError) as exc:
            what = type(record).__name__
            log.warning("%s refused: %s", what, exc)
            self._set(error=f"{what} refused: {exc}")

    def _assign(self, assign: Assign) -> None:
        if self.state in ("running", "stopping") and not self.estopped:
            raise Rejected("not_allowed", f"busy with run {self.run.assign.run_id if self.run else '?'}")
        if self.estopped and not assign.resume:
            raise Rejected("not_allowed", f"{self.state}: motion stays refused until an Assign with resume")
        run = prepare_run(assign, self.robot.id)
        if (self.robot.role == "scanning") != run.scanning:
            raise Rejected("garbage", f"robot {self.robot.id} is a {self.robot.role} robot; the run has it at "
                                      f"index {run.me} of {assign.robots}")
        self._end_run()
        if self.estopped:
            self._unlatch()
        link_run(run, self.session, self.key, self.keys.prefix, self.intake_stats, self._on_delivery,
                 self._feed_peers, self._cache_xy(run))
        self.run, self.tiles_placed, self.tile, self.stopping = run, 0, None, False
        self._set("assigned", "")

    def _start(self, start: Start) -> None:
        run = self.run
        if run is None or self.state != "assigned" or start.run_id != run.assign.run_id:
            raise Rejected("not_allowed", f"Start of run {start.run_id} in state {self.state}"
                                          f"{' of run ' + run.assign.run_id if run else ''}")
        self.frames = self._initial_frames()
        if run.scanning:
            self.scanner = self._scanner(run)
            run.runner.scanner = self.scanner  # type: ignore[attr-defined]
        else:
            self.placer = self._placer(run)
            run.runner.placer = self._place  # type: ignore[attr-defined]
            run.runner.checker = _cannot_check  # type: ignore[attr-defined]
        if len(run.assign.robots) > 1:
            self._deadmen.append(Deadman(self.guard, self.settings.deadman_s, "peer message or presence"))
        if self._camera_pose is not None:
            self._watch_poses()
        run.t0 = time.monotonic()
        self._set("running", "")
        run.runner.start(go=(run.me == 0))  # type: ignore[attr-defined]

    def _initial_frames(self):  # type: ignore[no-untyped-def]
        """The world frame from a fresh camera pose, else the lab file's start pose."""
        from m3lab.behaviours.cycle import Frames
        from m3lab.behaviours.runner import odometry_pose, world_frames

        assert self.devices is not None
        world_frames(self.devices.create, (0.0, 0.0, 0.0))  # the odometry stream is running
        seen = self.corrector.fresh()
        if seen is not None:
            return Frames(seen.camera, seen.odometry)
        if self.robot.start_pose is not None:
            return Frames(self.robot.start_pose, odometry_pose(self.devices.create))
        raise ConfigError(f"no pose of robot {self.robot.id}: no fresh pose from the overhead cameras and no "
                          f"start_pose in {self.lab.path}")

    def _stop(self, stop: Stop) -> None:
        if self.run is None or stop.run_id != self.run.assign.run_id or self.state not in ("running", "assigned"):
            raise Rejected("not_allowed", f"Stop of run {stop.run_id} in state {self.state}")
        self.stopping = True
        self._set("stopping")
        if not self._busy.is_set():
            self._park()

    def _end_run(self, keep: bool = False) -> None:
        for d in self._deadmen:
            d.close()
        self._deadmen.clear()
        self._pose_deadman = None
        run = self.run
        if run is not None and run.runner is not None:
            run.runner.halt()  # type: ignore[attr-defined]
            if run.transport is not None:
                try:
                    run.transport.close()  # type: ignore[attr-defined]
                except Exception:  # noqa: BLE001 (a closed session)
                    pass
                run.transport = None
        if self.scanner is not None:
            self.scanner.scanner.close()  # its inspection's child process
        self.placer = self.scanner = None
        if not keep:
            self.run = None

    # -- the robot's work ------------------------------------------------------------------------
    def _t(self) -> float:
        return self.run.clock() if self.run is not None else 0.0

    def _on_delivery(self, msg, now: float) -> None:  # type: ignore[no-untyped-def]
        from m3lab.sim.runlog import message_line

        run = self.run
        if run is not None:
            self.event(message_line(run.ids, {"t": now, **msg.to_dict()}))

    def _cache_xy(self, run: RobotRun) -> tuple[float, float] | None:
        from m3lab.runtime.placement import from_floor

        if not self.lab.caches:
            return None
        return from_floor(self._structure_pose(), *self.lab.caches[0].pose[:2])

    def _home_of(self, robot):  # type: ignore[no-untyped-def]
        """Where `robot` belongs (its park pose, else its start pose; None: neither): the side its
        caches are chosen and it leaves the face toward."""
        return self.lab.park_poses.get(robot.id) or robot.start_pose

    def _structure_pose(self) -> tuple[float, float, float]:
        return tuple(self.lab.floor.structure_pose)  # type: ignore[return-value]

    def _placer(self, run: RobotRun):  # type: ignore[no-untyped-def]
        from m3lab.behaviours.cycle import Layout
        from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT
        from m3lab.behaviours.placer import BehaviourPlacer
        from m3lab.behaviours.pickup import PICKUP_DISTANCE_M, PickupSettings
        from m3lab.runtime.placement import cache_for, leave_path, place_alignment_m, place_all

        if not self.lab.caches:
            raise ConfigError(f"{self.lab.path}: no parts cache (caches:) for robot {self.robot.id} to fetch from")
        places = place_all(run.structure, self._structure_pose(), self.settings.base_top_z_m)
        home = self._home_of(self.robot)
        home_xy = None if home is None else (float(home[0]), float(home[1]))
        layouts, self._zones_of, leave = {}, {}, {}
        for t, p in places.items():
            tile_type = run.structure.tiles[t].type
            cache = cache_for(self.lab.caches, tile_type, home_xy)
            layouts[t] = Layout(tuple(cache.approach), p.approach, p.face_middle_floor)  # type: ignore[arg-type]
            leave[t] = leave_path(p.approach, home_xy)
            self._zones_of[t] = (f"cache-{cache.id}", f"face-{p.face}")
        d = self.devices
        assert d is not None
        mount = self.robot.laser_mount or DEFAULT_LASER_MOUNT
        mine = [places[t].target for t in places if t not in run.structure.prebuilt]
        align = place_alignment_m(mine, d.arm.config, mount, PickupSettings().approach_m, PICKUP_DISTANCE_M)
        log.info("robot %s places from %.2f m before the base's face (the laser's distance)", self.robot.id, align)
        return BehaviourPlacer(d.create, ScanTap(d.urg, self._say_sensed), d.arm, next(iter(layouts.values())), self.frames,
                               mount, {t: p.target for t, p in places.items()},
                               layouts=layouts, hooks=_CycleZones(self), place_align_m=align,
                               locate=self._still_pose, leave_to=leave)

    def _still_pose(self, wait_s: float = 5.0) -> tuple[float, float, float] | None:
        """The overhead cameras' pose of this robot, still where it stands now: the second sighting
        to arrive from now on (the localizer grabs a frame after it sent the last pose, so that one
        was taken after this call), carried on odometry to this instant; None when none comes in
        `wait_s`. A robot that has just squared up to a face turned in the last second: a pose
        from before that put the testbed's tile 3 16.6 mm off by the truth."""
        from m3lab.behaviours.cycle import Frames
        from m3lab.behaviours.runner import odometry_pose

        t0, arrivals, last = time.monotonic(), 0, None
        while time.monotonic() - t0 < wait_s and arrivals < 2 and not self.estopped:
            seen = self.corrector.fresh()
            if seen is not None and seen.at > t0 and seen is not last:
                arrivals, last = arrivals + 1, seen
            time.sleep(0.02)
        if last is None or self.devices is None:
            return None
        return Frames(last.camera, last.odometry).to_world(odometry_pose(self.devices.create))

    def _place(self, tile: int, done) -> None:  # type: ignore[no-untyped-def]
        """The runner's placer: BehaviourPlacer, unless the robot is stopping."""
        if self.stopping or self.estopped or self.placer is None:
            return
        self._busy.set()
        started = self._t()

        def placed() -> None:
            from m3lab.sim.runlog import placement_line

            run = self.run
            with self._lock:
                self.tiles_placed += 1
                self.tile = None
            self._busy.clear()
            if run is not None:
                self.event(placement_line(run.ids, run.me, tile, started, self._t(), run.plan.owner[tile]))  # type: ignore[attr-defined]
            self._changed.set()
            done()
            if self.stopping:
                self._park()

        with self._lock:
            self.tile = tile
        self._changed.set()
        self.event({"kind": "placement_start", "robot": self.robot.id, "tile": tile, "t": started})
        self.placer(tile, placed)

    def _scanner(self, run: RobotRun):  # type: ignore[no-untyped-def]
        from m3lab.behaviours.patrol import PatrolPlan
        from m3lab.behaviours.scanner import PatrolScanner
        from m3lab.perception.inspection.views import KinectMount
        from m3lab.runtime.patrol_zones import face_corridors
        from m3lab.runtime.placement import place_all, structure_on_floor

        d = self.devices
        assert d is not None
        world = structure_on_floor(run.structure, self._structure_pose())
        m = self.robot.kinect_mount
        mount = KinectMount() if m is None else KinectMount(m.x_m, m.y_m, m.z_m, m.pitch_rad)
        centre = world.centroid()
        home = self._home_of(self.robot)
        first = math.pi if home is None else math.atan2(home[1] - centre[1], home[0] - centre[0])  # begin near home
        scanner = PatrolScanner(d.create, FrameTap(d.kinect, self._say_sensed), world, PatrolPlan(centre, 1.0, 6, first_angle_rad=first, keep_out_m=0.5),
                                self.frames, mount=mount, in_child=True)
        homes = [self._home_of(r) for r in self.lab.robots if r.role == "assembly"]
        return _Scans(self, scanner, face_corridors(
            place_all(run.structure, self._structure_pose(), self.settings.base_top_z_m).values(),
            [(float(h[0]), float(h[1])) for h in homes if h is not None]))

    def _say_sensed(self, record: dict) -> None:
        """A tap's record (m3lab.runtime.taps) to the operator's live view; never raises into a behaviour."""
        try:
            self.event({**record, "robot": self.robot.id, "t": self._t()})
        except Exception:  # noqa: BLE001 (a view's record is never worth a placement)
            log.debug("a sensor record for the live view was not sent", exc_info=True)

    def _park(self) -> None:
        threading.Thread(target=self._drive_to_park, name="park", daemon=True).start()

    def _drive_to_park(self) -> None:
        from m3lab.behaviours.runner import run_goto

        if self.run is not None and self.run.runner is not None:
            self.run.runner.halt()  # type: ignore[attr-defined]
        park = self.lab.park_poses.get(self.robot.id)
        if park is None:
            self._set("parked", f"no park pose for {self.robot.id} in {self.lab.path}: stopped where it stands")
            return
        try:
            frames = self.corrector.anchor(self.frames) or self._initial_frames()
            went = run_goto(self.devices.create, frames.to_odom(park))  # type: ignore[union-attr]
        except M3labError as exc:
            if not self.estopped:
                self._set("failed", f"driving to the park pose: {exc}")
            return
        if not self.estopped:
            self._set("parked", "" if went.arrived else f"park pose not reached: {went.reason}")

    def world_pose(self) -> tuple[float, float, float] | None:
        from m3lab.behaviours.runner import odometry_pose

        seen = self.corrector.fresh()
        if seen is not None:
            return seen.camera
        if self.frames is not None and self.devices is not None:
            return self.frames.to_world(odometry_pose(self.devices.create))
        return None


def _cannot_check(tile: int, done) -> None:  # type: ignore[no-untyped-def]
    """The agent's look at a spot before placing (Check, with `check_before_placing`): an M3
    robot's laser scans one plane, so it cannot see a spot above the floor; the robot's agent runs
    with `look_before_rebuild` off (robot_run.make_agent), and a look asked for anyway ends the run
    with this error rather than a guess."""
    raise M3labError(f"tile {tile}: a look at its spot before placing it needs a sensor that sees the structure's "
                     "levels, which an M3 robot (one laser plane) does not have")


class _Scans:
    """The scanning robot's scanner as the runner calls it: the world frame re-anchored on the
    cameras before each patrol, the scan's start and end as events, and a stop after it."""

    def __init__(self, robot: RobotProcess, scanner, corridors) -> None:  # type: ignore[no-untyped-def]
        self.robot, self.scanner, self.corridors = robot, scanner, corridors

    @property
    def error(self) -> BaseException | None:
        return self.scanner.error

    def __call__(self, tiles, done) -> None:  # type: ignore[no-untyped-def]
        r = self.robot
        if r.stopping or r.estopped:
            return
        r._busy.set()
        threading.Thread(target=self._patrol, args=(tuple(tiles), done), name="scan", daemon=True).start()

    def _patrol(self, tiles: tuple[int, ...], done) -> None:  # type: ignore[no-untyped-def]
        """The patrol circles the structure and holds a face's zone only on the legs that pass the
        face's corridor (m3lab.runtime.patrol_zones), so no assembly robot works at a face or
        drives to one while the scanning robot passes, and they place from it while the patrol is
        on the other sides. Each view is inspected against the tiles reported placed by the time
        it was taken."""
        r = self.robot
        faces = _PatrolFaces(r, self.corridors)
        try:
            self.scanner._frames = r.corrector.anchor(self.scanner._frames or r.frames)
            tiles = self._with_reported(tiles)
            r.event({"kind": "scan_start", "robot": r.robot.id, "tiles": list(tiles), "t": r._t()})
            present = r.zones is not None and r.zones.present()
            sensed = tuple(sorted(self.scanner.scan(tiles, faces.before_leg if present else None,
                                                    self._reported, faces.views_taken).items()))
        except BaseException as exc:  # the host loop sees it and stops the robot
            self.scanner.error = exc  # its faces stay held: it stands somewhere on its patrol
            return
        finally:
            r._busy.clear()
        faces.release_all()
        r.event({"kind": "scan", "robot": r.robot.id, "t": r._t(), "sensed": [list(s) for s in sensed],
                 **faces.times()})
        done(sensed)
        if r.stopping:
            r._park()

    def _reported(self) -> set[int]:
        run = self.robot.run
        if run is None:
            return set()
        return run.runner.read(lambda agent: set(agent.reported))  # type: ignore[union-attr]  # between its steps

    def _with_reported(self, tiles: tuple[int, ...]) -> tuple[int, ...]:
        """The scan's tiles and every tile reported placed by now: the scan was asked for before
        the faces' zones were free, and a tile put down meanwhile is left out of what the inspection
        believes built. On the demo lab, tile 5 standing unbelieved made the inspection call tile 7
        under it missing (asked about too, every tile came out right); in a take-away run tile 4
        was called present with its spot empty in a scan that began as tile 5 was put down. The
        inspector takes an answer for any reported tile."""
        return tuple(sorted(set(tiles) | self._reported()))




class _HeldZones:
    """The zones one of this robot's activities holds: each taken through the zone service
    (waiting, as the run log's `zone_wait`, until every peer has let it in) and freed once."""

    def __init__(self, robot: RobotProcess) -> None:
        self.robot = robot
        self.held: list[str] = []

    def take(self, zone: str) -> None:
        robot = self.robot
        assert robot.zones is not None

        def waiting(name: str, others: set[int]) -> None:
            robot.waiting_for = name
            robot.event({"kind": "zone_wait", "robot": robot.robot.id, "zone": name, "t": robot._t(),
                         "holders_ids": [robot.ids.name(o) for o in sorted(others)]})
            robot._changed.set()

        if not robot.zones.acquire(zone, lambda: robot.estopped or robot.stopping, waiting):
            raise M3labError(f"waiting for zone {zone}: the robot was stopped")
        robot.waiting_for = ""
        self.held.append(zone)
        robot.event({"kind": "zone", "robot": robot.robot.id, "zone": zone, "t": robot._t()})
        robot._changed.set()

    def leave(self, zone: str) -> None:
        if zone in self.held:
            self.held.remove(zone)
            assert self.robot.zones is not None
            self.robot.zones.release(zone)

    def release_all(self) -> None:
        for zone in list(self.held):
            self.leave(zone)


class _CycleZones:
    """BehaviourPlacer's hooks: the world frame re-anchored on the cameras before each cycle; the
    cache's zone held from the start to the structure's leg, then the face's until the tile is down
    (a cache's zone is always taken before a face's, and a face's never waits for a cache's)."""

    def __init__(self, robot: RobotProcess) -> None:
        self.robot = robot
        self.zones = _HeldZones(robot)

    def frames(self, tile: int, current):  # type: ignore[no-untyped-def]
        fix = self.robot.corrector
        before = fix.reanchored
        frames = fix.anchor(current or self.robot.frames)
        if fix.reanchored > before:
            log.info("tile %d: the world frame re-anchored on the cameras (odometry was %.3f m off)", tile,
                     fix.last_error_m)
        return frames

    def begin(self, tile: int) -> None:
        self.zones.take(self.robot._zones_of[tile][0])

    def step(self, tile: int, machine) -> None:  # type: ignore[no-untyped-def]
        cache, face = self.robot._zones_of[tile]
        if machine.state == "to_structure" and face not in self.zones.held:
            self.zones.take(face)
            self.zones.leave(cache)

    def end(self, tile: int, outcome) -> None:  # type: ignore[no-untyped-def]
        """A placement done frees its zones. One that failed keeps them: the robot stands where it
        failed, and another robot let into its zone drove up to it (a take-away run: m3-2 failed at
        the face, freed it, and m3-1's next placement there came within 10 cm of it)."""
        if outcome is None or not outcome.done:
            if self.zones.held:
                log.warning("tile %d failed: %s stays held while this robot stands there", tile,
                            ", ".join(self.zones.held))
            return
        self.zones.release_all()


class _PatrolFaces:
    """The face zones of one patrol, taken and freed leg by leg, when it first asked for one and
    last freed one, and when its views were taken (the scan's line in the run log: the simulator
    holds the faces as long, and answers for the tiles placed before the views were taken)."""

    def __init__(self, robot: RobotProcess, corridors) -> None:  # type: ignore[no-untyped-def]
        self.robot, self.corridors = robot, corridors
        self.zones = _HeldZones(robot)
        self.asked: float | None = None
        self.freed: float | None = None
        self.views: float | None = None

    def before_leg(self, here, goal) -> None:  # type: ignore[no-untyped-def]
        from m3lab.runtime.patrol_zones import faces_for_leg

        need = faces_for_leg(here[:2], goal[:2], self.corridors)
        for zone in [z for z in self.zones.held if z not in need]:
            self._free(zone)
        for zone in need:
            if zone not in self.zones.held:
                if self.asked is None:
                    self.asked = self.robot._t()
                self.zones.take(zone)

    def views_taken(self) -> None:
        self.views = self.robot._t()

    def _free(self, zone: str) -> None:
        self.zones.leave(zone)
        self.freed = self.robot._t()

    def release_all(self) -> None:
        for zone in list(self.zones.held):
            self._free(zone)

    def times(self) -> dict[str, float]:
        """The scan event's views_taken, faces_asked and faces_freed (absent: not taken, or the
        patrol took no face)."""
        out = {} if self.views is None else {"views_taken": self.views}
        if self.asked is not None and self.freed is not None:
            out.update(faces_asked=self.asked, faces_freed=self.freed)
        return out


class _TransitionEvents:
    """Every behaviour machine's transitions, as run-log events."""

    def __init__(self, robot: RobotProcess) -> None:
        self.robot = robot

    def after_transition(self, event: str, source, target, machine) -> None:  # type: ignore[no-untyped-def]
        r = self.robot
        r.event({"kind": "transition", "robot": r.robot.id, "t": r._t(), "machine": type(machine).__name__,
                 "event": str(event), "from": source.id, "to": target.id, "reason": getattr(machine, "reason", "") or ""})


def run_robot(lab_path: str, robot_id: str, settings: RobotSettings,
              ready=None) -> None:  # type: ignore[no-untyped-def]
    """The whole process: checks (lab file, robot, motion, key) before any device opens, then the
    devices under the Safeguard, the network, and the service until a signal ends it."""
    import sys

    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.motion import require_motion

    lab = load_lab_config(lab_path)
    lab.robot(robot_id)
    limits = require_motion("m3lab robot", lab_path)
    key = lab_key(lab)
    with Safeguard() as guard:
        robot = RobotProcess(lab, robot_id, key, guard, limits, settings)
        try:
            robot.open_devices()
            robot.connect()
            print(f"m3lab robot: {robot_id} ({robot.robot.role}) ready on {robot.keys.cmd(robot_id)}",
                  file=sys.stderr, flush=True)
            if ready is not None:
                ready(robot)
            robot.serve()
        finally:
            guard.make_safe("leaving")
            robot.close()
