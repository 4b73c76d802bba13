"""A whole simulated lab in one process (`m3lab fake lab`): every robot's devices served from one World.

From a lab file it builds the lab's `m3lab.world.World` (the structure on the floor with its
prebuilt tiles, the caches kept stocked, every robot at its start or park pose) and serves each
assembly robot's Create, URG and arm bus, and the scanning robot's Create, each on its own pty
behind a stable link (`<folder>/dev/<robot>/<device>`, as udev names the real ones). All of them
act on the one world: a tile that one robot places is what the others' lasers see. Sensors that
are not serial devices (the Kinect, the overhead cameras: m3lab.mocks.lab_sensors) are servers
added with `add_server(name, url, stop)`. `write(path)` writes the lab file of the simulated lab:
the same schema, every device URL pointing at what is served here, `allow_motion: true`.

`speedup` K runs the servos K times faster than real time; `wheel_speedup` W (default K) dilates
the robots' own time: the wheels W times faster, and the Create's stream and the lasers' scans W
times as often, so that each reading holds the motion of 1x (the behaviours' loops close on those
readings); the lab file it writes lets the drivers ramp a wheel command W times faster too. The
drivers and behaviours talking to them run unchanged. No process but this one reads the world.
"""

from __future__ import annotations

import copy
import json
import logging
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import yaml

from m3lab.errors import ConfigError
from m3lab.labconfig import LabConfig
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_robot import BodyOnCreate, FakeRobot
from m3lab.mocks.pty_device import PtyDevice
from m3lab.world import World
from m3lab.world.lab import world_from_lab

log = logging.getLogger(__name__)

SWITCH_INTERVAL_S = 0.0005
#: how often an idle device thread wakes (a byte wakes it at once): 3 ms keeps the Create's 15 ms
#: stream within 3 ms and an idle lab of seven devices at about a sixth of a core (1 ms: a third)
TICK_S = 0.003


#: the simulated lab's arm buses in its lab file: a status packet may wait 2 x 100 + 2 ms. On a host
#: at load 10-15 the lab's servos missed the real adapter's 34 ms four times running (docs/demo.md)
SIMULATED_ARM_LATENCY_TIMER_MS = 100.0


class FakeLab:
    """Use as `with FakeLab(lab, folder) as sim:`; `sim.world` is the truth, `sim.urls` what is served."""

    def __init__(self, lab: LabConfig, folder: str | Path, speedup: float = 1.0, seed: int = 0,
                 world: World | None = None, wheel_speedup: float | None = None, sensors: bool = True,
                 tag_dir: Path | None = None, sensors_in_process: bool = False) -> None:
        """`speedup`: the servos' (and, unless `wheel_speedup` says otherwise, the wheels') physics
        run this many times faster than real time; the wheels' with their stream and the lasers'
        scans (dilated time: m3lab.mocks.fake_create, fake_urg). `sensors`: serve the Kinect and the cameras
        too (`serve_sensors`), with the official tag images of `tag_dir`."""
        self.lab = lab
        self.folder = Path(folder)
        self.speedup = speedup
        self.wheel_speedup = speedup if wheel_speedup is None else wheel_speedup
        self.seed = seed
        self.world = world or world_from_lab(lab)
        self.robots: dict[str, FakeRobot] = {}
        self.devices: dict[str, PtyDevice] = {}        # "<robot>.<device>" -> its pty
        self.servers: dict[str, tuple[str, Callable[[], None]]] = {}   # "<robot>.kinect" / "camera.<name>"
        self.calibrations: dict[str, Path] = {}        # camera name -> the calibration its server renders by
        self.operator = None                           # m3lab.world.operator.TakeAwayOperator, once started
        self.sweeper = None                            # m3lab.world.operator.FloorSweeper, once started
        self.sensors = None                            # m3lab.mocks.lab_sensors.LabSensors, if served in this process
        self.sensor_process = None                     # m3lab.mocks.sensor_process.SensorProcess, if served apart
        self.with_sensors, self.tag_dir, self.sensors_in_process = sensors, tag_dir, sensors_in_process

    # -- serving -------------------------------------------------------------------------------
    def start(self) -> FakeLab:
        # seven device threads share one interpreter, and each must answer within its driver's
        # timeout (an AX servo's status within 34 ms): hand the interpreter over every 0.5 ms, not 5
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            for k, robot in enumerate(self.lab.robots):
                devices = robot.devices
                if robot.role == "assembly":
                    fake = FakeRobot.on_world(self.world, robot.id, robot.laser_mount or _default_mount(),
                                              _arm_config(robot.arm_config), _create_model(devices), seed=self.seed + k,
                                              link_dir=self._links(robot.id), speedup=self.speedup, tick_s=TICK_S,
                                              wheel_speedup=self.wheel_speedup)
                    self.robots[robot.id] = fake
                    for name, device in fake.devices.items():
                        self._serve(f"{robot.id}.{name}", device)
                elif devices.create is not None:
                    create = FakeCreate(_create_model(devices), speedup=self.wheel_speedup)
                    self._serve(f"{robot.id}.create", PtyDevice(BodyOnCreate(create, self.world, robot.id), None,
                                                                TICK_S, link=self._links(robot.id) / "create"))
            if self.with_sensors:
                self.serve_sensors()
        except BaseException:
            self.stop()
            raise
        return self

    def _links(self, robot_id: str) -> Path:
        """Each pty is served behind a stable link there (as udev names the real ones): a stopped
        simulator's link goes with it, so its name never reaches another process's pty."""
        folder = self.folder / "dev" / robot_id
        folder.mkdir(parents=True, exist_ok=True)
        return folder

    def _serve(self, name: str, device: PtyDevice) -> None:
        self.devices[name] = device.start()

    def serve_sensors(self) -> FakeLab:
        """Serve every robot's Kinect and every overhead camera, rendered from the world
        (m3lab.mocks.lab_sensors.serve_for_lab, which also makes a calibration for a camera the lab
        has none for). The renderers run in a child process fed the world's snapshots
        (m3lab.mocks.sensor_process), so that rendering never delays a serial device's reply;
        `sensors_in_process` keeps them here (for tests that read the renderers' own record)."""
        if self.sensors_in_process:
            from m3lab.mocks.lab_sensors import load_tag_images, serve_for_lab

            tags = load_tag_images(self.tag_dir) if self.tag_dir is not None else None
            self.sensors = serve_for_lab(self.world.snapshot, self.lab, self.folder, tags, seed=self.seed)
            urls, stop, self.calibrations = self.sensors.urls(), self.sensors.stop, dict(self.sensors.calibration_files)
        else:
            from m3lab.mocks.sensor_process import SensorProcess

            process = SensorProcess(self.world, self.lab.path, self.folder, self.tag_dir, self.seed).start()
            self.sensor_process = process  # its `truth`: what the cameras showed (m3lab.mocks.localization_error)
            urls, stop, self.calibrations = process.urls, process.stop, dict(process.calibration_files)
        for k, (name, url) in enumerate(urls.items()):
            self.add_server(name, url, stop if k == 0 else _nothing)   # one stop ends them all
        return self

    def take_away(self, spec, horizon_s: float = 300.0) -> FakeLab:  # type: ignore[no-untyped-def]
        """Take tiles away during the run as `spec` (m3lab.sim.takeaway.TakeAwaySpec) says, by the simulator's rule."""
        from m3lab.world.operator import TakeAwayOperator

        self.operator = TakeAwayOperator(self.world, spec, horizon_s, self.seed).start()
        return self

    def clear_floor(self, after_s: float) -> FakeLab:
        """The operator picks up tiles that fell to the floor, `after_s` after they fell (FloorSweeper)."""
        from m3lab.world.operator import FloorSweeper

        self.sweeper = FloorSweeper(self.world, after_s).start()
        return self

    def add_server(self, name: str, url: str, stop: Callable[[], None]) -> None:
        """A sensor served another way (`<robot>.kinect`, `camera.<name>`): its URL goes into the
        lab file, and `stop()` is called when the lab stops."""
        self.servers[name] = (url, stop)

    def stop(self) -> None:
        if self.sweeper is not None:
            self.sweeper.stop()
        if self.operator is not None:
            self.operator.stop()
        if getattr(self, "_switch_interval", None) is not None:
            sys.setswitchinterval(self._switch_interval)
        for device in self.devices.values():
            device.stop()
        for name, (_, stop) in self.servers.items():
            try:
                stop()
            except Exception as exc:  # the rest must still stop
                log.warning("stopping %s: %s", name, exc)

    def __enter__(self) -> FakeLab:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def urls(self) -> dict[str, str]:
        """Everything served: "<robot>.<device>" and "camera.<name>" -> the URL a driver opens."""
        return {**{n: d.path for n, d in self.devices.items()},
                **{n: url for n, (url, _) in self.servers.items()}}

    @property
    def ptys(self) -> dict[str, str]:
        """"<robot>.<device>" -> the pty itself (the lab file names the stable links to them)."""
        return {n: d.pty_path for n, d in self.devices.items()}

    # -- the simulated lab's lab file ------------------------------------------------------------
    def lab_file(self) -> dict[str, Any]:
        """The lab file's document with every device pointing here; paths made absolute. Its
        `motion_limits.wheel_accel_mps2` is W times the lab's: the driver ramps a wheel command in
        the host's time, and the simulated robot's time runs W times faster."""
        doc = copy.deepcopy(yaml.safe_load(self.lab.path.read_text()))
        urls = self.urls
        for entry, robot in zip(doc["robots"], self.lab.robots):
            devices = entry.setdefault("devices", {})
            for device in ("create", "urg", "arm", "kinect"):
                url = urls.get(f"{robot.id}.{device}")
                if url is not None:
                    devices.setdefault(device, {})["url"] = url
                elif device in devices:  # not simulated here: never point at the real one
                    del devices[device]
            arm = devices.get("arm")
            if arm and arm.get("config"):
                arm["config"] = str(Path(robot.arm_config).resolve())
            if arm:  # a simulated servo answers when this process gets the CPU, not in the AX's 0.5 ms
                arm["latency_timer_ms"] = max(float(arm.get("latency_timer_ms", 0.0)), SIMULATED_ARM_LATENCY_TIMER_MS)
            entry["start_pose"] = list(self.world.robot_pose(robot.id))
        for entry, camera in zip(doc.get("cameras", []), self.lab.cameras):
            entry["device"] = urls.get(f"camera.{camera.name}", entry["device"])
            entry["calibration"] = str(self.calibrations.get(camera.name, camera.calibration).resolve())
        if self.lab.structure is not None:
            name = self.lab.structure.file  # a built-in name, or a path already resolved against the lab file
            doc["structure"]["file"] = str(Path(name).resolve()) if "/" in name or name.endswith((".yaml", ".yml")) else name
        if self.lab.key_file is not None:
            doc["network"]["key_file"] = str(self.lab.key_file.resolve())
        limits = doc.get("motion_limits") or {}
        if limits.get("wheel_accel_mps2") is not None:  # the drivers ramp a command in the host's time
            limits["wheel_accel_mps2"] = float(limits["wheel_accel_mps2"]) * self.wheel_speedup
        doc["allow_motion"] = True
        doc["time_dilation"] = float(self.wheel_speedup)  # a robot's host-time checks (its camera poses) scale by it
        return doc

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        header = (f"# The simulated lab of {self.lab.path} (m3lab fake lab): every device is served by one\n"
                  f"# process from one simulated world; servos at {self.speedup:g}x real time, wheels at "
                  f"{self.wheel_speedup:g}x.\n")
        path.write_text(header + yaml.safe_dump(self.lab_file(), sort_keys=False, default_flow_style=None))
        return path

    def announce(self, path: Path) -> str:
        """The one JSON line `m3lab fake lab` prints: the lab file, the devices (their links) and the other servers."""
        return json.dumps({"lab": str(path), "devices": {n: d.path for n, d in self.devices.items()}, "ptys": self.ptys,
                           "servers": {n: url for n, (url, _) in self.servers.items()},
                           "speedup": self.speedup, "wheel_speedup": self.wheel_speedup})


def _nothing() -> None:
    pass


def event_record(event: object) -> dict[str, Any]:
    """A world event as one JSON object: its kind and its fields (`m3lab fake lab --log`)."""
    return {"event": type(event).__name__, **asdict(event)}  # type: ignore[call-overload]


def _default_mount() -> tuple[float, float, float]:
    from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT

    return DEFAULT_LASER_MOUNT


def _create_model(devices) -> str:  # type: ignore[no-untyped-def]
    return devices.create.model if devices.create is not None else "create1"


def _arm_config(path: Path | None):  # type: ignore[no-untyped-def]
    from m3lab.drivers.crustcrawler.config import default_config, load_config

    return load_config(path) if path is not None else default_config()


def serve(lab: LabConfig, out: Path, speedup: float = 1.0, seed: int = 0, events: Path | None = None,
          timeout_s: float | None = None, tags: Path | None = None, sensors: bool = True,
          wheel_speedup: float | None = None, take_away: str = "", take_away_horizon_s: float = 300.0,
          truth: Path | None = None, clear_floor_s: float | None = None) -> int:
    """`m3lab fake lab`: serve the lab until SIGTERM, SIGINT or SIGHUP (or `timeout_s`), writing
    its lab file to `out`, every world event to `events` as it happens, and to `truth` each robot's
    true pose in every picture the cameras were given (host clock: `m3lab.mocks.localization_error`)."""
    import signal
    import sys
    import threading

    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    folder = out.with_name(out.stem + "-devices")
    sim = FakeLab(lab, folder, speedup, seed, wheel_speedup=wheel_speedup, sensors=sensors, tag_dir=tags)
    spec = None
    if take_away:
        from m3lab.sim.takeaway import TakeAwaySpec

        if sim.world.structure is None:
            raise ConfigError(f"--take-away {take_away!r}: the lab file {lab.path} names no structure")
        spec = TakeAwaySpec.parse(take_away, sim.world.structure)  # refused before anything is served
    log_file = open(events, "a", buffering=1) if events is not None else None  # noqa: SIM115 (closed below)

    def record(event: object) -> None:
        line = event_record(event)
        if line["event"] in ("NearMiss", "Collision"):
            log.warning("%s at %.1f s: %s", line["event"], line["time_s"], ", ".join(line["robot_ids"]))
        if log_file is not None:
            log_file.write(json.dumps(line) + "\n")

    sim.world.listeners.append(record)
    truth_file = open(truth, "a", buffering=1) if truth is not None else None  # noqa: SIM115 (closed below)

    def shown(stamp: float, snapshot) -> None:  # type: ignore[no-untyped-def]
        robots = {r.id: [round(v, 6) for v in r.pose] for r in snapshot.robots.values()}
        truth_file.write(json.dumps({"stamp": stamp, "robots": robots}) + "\n")  # type: ignore[union-attr]

    try:
        with sim:
            if truth_file is not None and sim.sensor_process is not None:
                sim.sensor_process.listeners.append(shown)
            path = sim.write(out)
            if spec is not None:
                sim.take_away(spec, take_away_horizon_s)
            if clear_floor_s is not None:
                sim.clear_floor(clear_floor_s)
            print(sim.announce(path), flush=True)
            stop.wait(timeout_s)
    finally:
        for f in (log_file, truth_file):
            if f is not None:
                f.close()
    print("stopped", file=sys.stderr)
    return 0
