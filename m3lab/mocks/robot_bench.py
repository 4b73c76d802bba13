"""A simulated robot under a real `m3lab robot` process, and this side of the control channel:
what the robot-process tests and bench/bench_robot.py drive (the operator's stand-in).

`RobotBench.make(tmp_dir, structure)` serves a FakeRobot on ptys in a child process, writes a lab
file for it (robot `r1`, plus `r2` that only appears as a zone peer) with a fresh lab key and key
prefix, listens on a free loopback port that the robot connects to; the child records every
command the simulated Create gets with its time.monotonic() (one clock for all processes on Linux). The
simulator's truth stands in for the overhead cameras where a test needs poses (`publish_poses`,
marked "simulator truth"): the demo's rendered frames do not exist yet.
"""

from __future__ import annotations

import json
import secrets
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from m3lab.coordinator.team import free_tcp_ports
from m3lab.drivers.create_oi import codec
from m3lab.errors import ConfigError
from m3lab.mocks.fake_robot import FakeRobot
from m3lab.runtime.control import (
    ESTOP_SENDER,
    OPERATOR_SENDER,
    Assign,
    ControlKeys,
    ControlOpener,
    ControlSealer,
    Estop,
    Event,
    Start,
    Status,
    plan_to_json,
)
from m3lab.structure.model import TileType

CLI = [sys.executable, "-m", "m3lab.cli.main"]
START = (0.3, 0.6, 0.2)
STOP = codec.drive_direct(0, 0)
PASSIVE = codec.start()
MOTION = (codec.Opcode.DRIVE, codec.Opcode.DRIVE_DIRECT)
SWITCH_INTERVAL_S = 0.0005   # as m3lab.mocks.fake_lab's device process
CACHE_TILE_TYPE = "block"    # the lab file's cache holds the structure's tiles of this type

LAB = """\
cameras:
  - {{name: overhead, device: 0, calibration: overhead.yaml}}
robots:
  - id: r1
    role: assembly
    devices: {{create: {{url: "{create}"}}, urg: {{url: "{urg}"}}, arm: {{url: "{arm}"}}}}
    tag_id: 0
    tag_size: 0.1
    tag_height: 0.42
    T_base_tag: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]
    start_pose: [{start}]
  - id: r2
    role: assembly
    devices: {{create: {{url: /dev/null}}, urg: {{url: /dev/null}}, arm: {{url: /dev/null}}}}
    tag_id: 1
    tag_size: 0.1
    tag_height: 0.42
    T_base_tag: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]
caches:
  - {{id: a, pose: [1.45, 0.8, 0.0], tile_type: {tile_type}, approach: [0.8, 0.8, 0.0]}}
park_poses: {{r1: [0.5, 0.3, 0.0]}}
structure: {{file: "{structure}", pose: [1.9, 0.0, 0.0]}}
network: {{endpoints: ["{endpoint}"], prefix: {prefix}, key_file: "{key_file}"}}
allow_motion: true
"""


def _serve_fake(conn, start: tuple[float, float, float], tile_type: TileType) -> None:  # type: ignore[no-untyped-def]
    """The child process: the simulated robot, and answers to the bench's questions about it."""
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    fake = FakeRobot.build(start=start, restock=True, tile_type=tile_type).start()
    log: list[tuple[float, bytes]] = []
    execute = fake.create._execute

    def logged(command: bytes, now: float) -> bytes:
        log.append((time.monotonic(), command))
        return execute(command, now)

    fake.create._execute = logged  # type: ignore[method-assign]
    conn.send(fake.paths)
    try:
        while True:
            ask, arg = conn.recv()
            if ask == "stop":
                break
            if ask == "commands":
                conn.send(log[arg:])
            elif ask == "state":
                c = fake.create
                conn.send((fake.pose, tuple(c.wheel_mm_s), c.mode))
            elif ask == "tiles":
                conn.send([(t.position.tolist(), t.held) for t in fake.arm.tiles])
    finally:
        fake.stop()
        conn.send(None)


@dataclass
class Tile:
    position: object   # numpy array, world frame (truth)
    held: bool


class RemoteFake:
    """A FakeRobot served by a child process (so its replies never wait for this process's threads:
    the arm's AX servos must answer within 34 ms), asked about over a pipe; the same attributes
    the bench reads of a FakeRobot: paths, pose, create.wheel_mm_s and mode, arm.tiles. Its cache
    holds tiles of `tile_type` (the structure's, so the world settles them as the structure's)."""

    def __init__(self, start: tuple[float, float, float], tile_type: TileType) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve_fake, args=(child, start, tile_type), daemon=True)
        self._proc.start()
        self._lock = threading.Lock()
        self.paths: dict[str, str] = self._conn.recv()
        self.create, self.arm = _RemoteCreate(self), _RemoteArm(self)

    def ask(self, what: str, arg: object = None):  # type: ignore[no-untyped-def]
        with self._lock:
            self._conn.send((what, arg))
            return self._conn.recv()

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.ask("state")[0]

    def stop(self) -> None:
        if self._proc.is_alive():
            with self._lock:
                self._conn.send(("stop", None))
                self._conn.recv()
            self._proc.join(10)


class _RemoteCreate:
    def __init__(self, fake: RemoteFake) -> None:
        self.fake = fake

    @property
    def wheel_mm_s(self) -> tuple[float, float]:
        return self.fake.ask("state")[1]

    @property
    def mode(self) -> int:
        return self.fake.ask("state")[2]


class _RemoteArm:
    def __init__(self, fake: RemoteFake) -> None:
        self.fake = fake

    @property
    def tiles(self) -> list[Tile]:
        import numpy as np

        return [Tile(np.array(p), held) for p, held in self.fake.ask("tiles")]


@dataclass
class RobotBench:
    """The simulated robot, its lab file, and this test as the operator on the lab network."""

    fake: RemoteFake
    lab: Path
    key: bytes
    keys: ControlKeys
    endpoint: str
    structure: Path
    session: object = None
    _commands: list = field(default_factory=list)
    statuses: list = field(default_factory=list)
    events: list = field(default_factory=list)
    proc: subprocess.Popen | None = None

    def __post_init__(self) -> None:
        import zenoh

        from m3lab.coordinator.runtime import zenoh_config

        self.session = zenoh.open(zenoh_config([self.endpoint], []))
        self.sealer = ControlSealer(self.key, OPERATOR_SENDER)
        self.opener = ControlOpener(self.key)
        lock = threading.Lock()

        def on_status(sample) -> None:  # type: ignore[no-untyped-def]
            with lock:
                record = self.opener.open(bytes(sample.payload.to_bytes()), (Status, Event))
            (self.statuses if isinstance(record, Status) else self.events).append(record)

        self._subs = [self.session.declare_subscriber(self.keys.all_status(), on_status),
                      self.session.declare_subscriber(self.keys.all_events(), on_status)]

    @property
    def commands(self) -> list[tuple[float, bytes]]:
        """(time.monotonic(), command bytes) of everything the simulated Create has got so far."""
        self._commands.extend(self.fake.ask("commands", len(self._commands)))
        return list(self._commands)

    def start_robot(self, *extra: str) -> subprocess.Popen:
        self.stderr = self.lab.with_name("robot.stderr")
        with open(self.stderr, "w") as err:  # a file, not a pipe: a chatty robot never blocks on it
            self.proc = subprocess.Popen([*CLI, "-v", "robot", "--lab", str(self.lab), "--robot", "r1", *extra],
                                         stdout=subprocess.DEVNULL, stderr=err, text=True)
        self.wait(lambda: self.state() == "idle", 60, "the robot's first status")
        return self.proc

    def state(self) -> str | None:
        return self.statuses[-1].state if self.statuses else None

    def send(self, record) -> None:  # type: ignore[no-untyped-def]
        self.session.put(self.keys.cmd("r1"), self.sealer.seal(record))

    def estop(self, sender: ControlSealer | None = None) -> float:
        payload = (sender or ControlSealer(self.key, ESTOP_SENDER)).seal(Estop(reason="test"))
        t = time.monotonic()
        self.session.put(self.keys.estop(), payload)
        return t

    def wait(self, condition, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout_s
        while not condition():
            if self.statuses and self.statuses[-1].state == "failed":
                raise AssertionError(f"the robot failed before {what}: {self.statuses[-1].error}")
            if self.proc is not None and self.proc.poll() is not None:
                raise AssertionError(f"the robot process ended ({self.proc.returncode}) before {what}: "
                                     f"{self.stderr.read_text()[-3000:]}")
            assert time.monotonic() < deadline, (f"timed out waiting for {what}; last status {self.statuses[-1:]}; "
                                                 f"the robot said: {self.stderr.read_text()[-3000:]}")
            time.sleep(0.02)

    def driving(self) -> bool:
        return any(abs(w) > 1.0 for w in self.fake.create.wheel_mm_s)

    def assignment(self, run_id: str = "run1", resume: bool = False) -> Assign:
        return assignment(self.structure, run_id, resume)

    def assign_and_start(self, run_id: str = "run1", resume: bool = False) -> None:
        self.send(self.assignment(run_id, resume))
        self.wait(lambda: self.state() == "assigned", 30, "assigned")
        self.send(Start(run_id=run_id))
        self.wait(lambda: self.state() == "running", 30, "running")

    @classmethod
    def make(cls, tmp_dir: Path, structure: Path) -> "RobotBench":
        fake = RemoteFake(START, cache_tile_type(structure))
        key = secrets.token_bytes(32)
        key_file = tmp_dir / "lab.key"
        key_file.write_text(key.hex())
        key_file.chmod(0o600)
        prefix = f"t{secrets.token_hex(4)}"
        endpoint = f"tcp/127.0.0.1:{free_tcp_ports(1)[0]}"
        lab = tmp_dir / "lab.yaml"
        lab.write_text(LAB.format(**fake.paths, start=", ".join(map(str, START)), structure=structure.resolve(),
                                  endpoint=endpoint, prefix=prefix, key_file=key_file, tile_type=CACHE_TILE_TYPE))
        return cls(fake, lab, key, ControlKeys(prefix), endpoint, structure)

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        for s in self._subs:
            s.undeclare()
        self.session.close()
        self.fake.stop()


def cache_tile_type(path: Path) -> TileType:
    """The structure file's tile type that the bench's cache holds (`CACHE_TILE_TYPE`)."""
    from m3lab.structure.loader import load_structure

    types = load_structure(str(path)).tile_types
    if CACHE_TILE_TYPE not in types:
        raise ConfigError(f"{path}: no tile type {CACHE_TILE_TYPE!r} for the robot bench's cache "
                          f"(it has {', '.join(sorted(types)) or 'none'})")
    return types[CACHE_TILE_TYPE]


def assignment(path: Path, run_id: str = "run1", resume: bool = False) -> Assign:
    """A one-robot run of r1 building the structure file at `path`."""
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.structure.loader import load_structure

    structure = load_structure(str(path))
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, 1).plan
    return Assign(run_id=run_id, robots=["r1"], structure_name=structure.name, structure=path.read_text(),
                  plan=plan_to_json(plan), resume=resume)


def first_stop_after(commands: list, t0: float) -> float:
    """When the first Drive Direct (0, 0) at or after `t0` reached the simulated Create."""
    return next(t for t, c in commands if t >= t0 and c == STOP)


def publish_poses(bench: RobotBench, stop: threading.Event, dx: float = 0.0) -> None:
    """The simulator's truth stands in for the overhead cameras (marked as such) until `stop`."""
    from m3lab.behaviours.where import pose_key, pose_signer

    signer = pose_signer(bench.key)
    while not stop.wait(0.2):
        x, y, yaw = bench.fake.pose
        record = {"robot": "r1", "stamp": time.time(), "seen": True, "x": x + dx, "y": y, "yaw": yaw,
                  "source": "simulator truth"}
        bench.session.put(pose_key("r1", bench.keys.prefix), signer.seal(json.dumps(record).encode()))
