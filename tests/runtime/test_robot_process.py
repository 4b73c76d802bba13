"""`m3lab robot` as its own OS process on the simulated robot (`FakeRobot`, served from this process
on ptys), driven by sealed control records from this test as the operator: estop, SIGTERM,
forged records, zones that a killed peer frees, and (slow) a whole build."""

from __future__ import annotations

import json
import math
import os
import secrets
import signal
import subprocess
import sys
import textwrap
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from m3lab.coordinator.team import free_tcp_ports
from m3lab.drivers.create_oi import codec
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
    Stop,
    plan_to_json,
)

CLI = [sys.executable, "-m", "m3lab.cli.main"]
TWO_BLOCKS = Path(__file__).parents[1] / "behaviours" / "data" / "two_blocks.yaml"
START = (0.3, 0.6, 0.2)
STOP = codec.drive_direct(0, 0)
PASSIVE = codec.start()
MOTION = (codec.Opcode.DRIVE, codec.Opcode.DRIVE_DIRECT)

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
  - {{id: a, pose: [1.45, 0.8, 0.0], tile_type: block, approach: [0.8, 0.8, 0.0]}}
park_poses: {{r1: [0.5, 0.3, 0.0]}}
structure: {{file: "{structure}", pose: [1.9, 0.0, 0.0]}}
network: {{endpoints: ["{endpoint}"], prefix: {prefix}, key_file: "{key_file}"}}
allow_motion: true
"""


@dataclass
class Bench:
    """The simulated robot, its lab file, and this test as the operator on the lab network."""

    fake: FakeRobot
    lab: Path
    key: bytes
    keys: ControlKeys
    endpoint: str
    session: object = None
    commands: list = field(default_factory=list)      # (time.monotonic(), command bytes) the fake Create got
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
        create = self.fake.create
        execute = create._execute

        def logged(command: bytes, now: float) -> bytes:
            self.commands.append((time.monotonic(), command))
            return execute(command, now)

        create._execute = logged  # type: ignore[method-assign]

    def start_robot(self, *extra: str) -> subprocess.Popen:
        self.proc = subprocess.Popen([*CLI, "robot", "--lab", str(self.lab), "--robot", "r1", *extra],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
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
            if self.proc is not None and self.proc.poll() is not None:
                raise AssertionError(f"the robot process ended ({self.proc.returncode}) before {what}: "
                                     f"{self.proc.stderr.read()[-3000:]}")
            assert time.monotonic() < deadline, f"timed out waiting for {what}; last status {self.statuses[-1:]}"
            time.sleep(0.02)

    def driving(self) -> bool:
        return any(abs(w) > 1.0 for w in self.fake.create.wheel_mm_s)

    def assign_and_start(self, run_id: str = "run1", resume: bool = False) -> None:
        self.send(assignment(run_id, resume))
        self.wait(lambda: self.state() == "assigned", 30, "assigned")
        self.send(Start(run_id=run_id))
        self.wait(lambda: self.state() == "running", 30, "running")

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


def assignment(run_id: str = "run1", resume: bool = False) -> Assign:
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times
    from m3lab.structure.loader import load_structure

    structure = load_structure(str(TWO_BLOCKS))
    ctx = PlanningContext.of(structure, expected_times(structure, BuildTimeDistribution.parse("fixed:40")))
    plan = make_plan(ctx, 1).plan
    return Assign(run_id=run_id, robots=["r1"], structure_name="two_blocks", structure=TWO_BLOCKS.read_text(),
                  plan=plan_to_json(plan), resume=resume)


@pytest.fixture
def bench(tmp_path: Path):  # type: ignore[no-untyped-def]
    fake = FakeRobot.build(start=START, restock=True).start()
    key = secrets.token_bytes(32)
    key_file = tmp_path / "lab.key"
    key_file.write_text(key.hex())
    key_file.chmod(0o600)
    prefix = f"t{secrets.token_hex(4)}"
    endpoint = f"tcp/127.0.0.1:{free_tcp_ports(1)[0]}"
    lab = tmp_path / "lab.yaml"
    lab.write_text(LAB.format(**fake.paths, start=", ".join(map(str, START)), structure=TWO_BLOCKS, endpoint=endpoint,
                              prefix=prefix, key_file=key_file))
    b = Bench(fake, lab, key, ControlKeys(prefix), endpoint)
    try:
        yield b
    finally:
        b.close()


def first_stop_after(commands: list, t0: float) -> float:
    return next(t for t, c in commands if t >= t0 and c == STOP)


def test_estop_stops_the_wheels_now_and_motion_stays_refused_until_a_resume(bench: Bench) -> None:
    bench.start_robot()
    bench.assign_and_start()
    bench.wait(bench.driving, 60, "the wheels to turn")
    t0 = bench.estop()
    bench.wait(lambda: bench.state() == "estopped", 10, "estopped")
    latency = first_stop_after(bench.commands, t0) - t0
    assert latency < 0.5, f"estop to the Create's stop: {latency * 1e3:.1f} ms"
    time.sleep(1.0)
    motions = [c for t, c in bench.commands if t >= t0 and c[0] in MOTION]
    assert all(c == STOP for c in motions), motions
    assert PASSIVE in [c for t, c in bench.commands if t >= t0] and not bench.driving()
    hook = next(e.record for e in bench.events if e.record.get("kind") == "estop")
    assert hook["received_monotonic_s"] >= t0 - 1e-3 and hook["stop_sent_monotonic_s"] >= hook["received_monotonic_s"]
    print(f"estop -> stop bytes at the Create: {latency * 1e3:.1f} ms "
          f"(robot: {1e3 * (hook['stop_sent_monotonic_s'] - hook['received_monotonic_s']):.2f} ms after receipt)")
    # a Start or a plain Assign does not move it again; an Assign with resume does
    bench.send(Start(run_id="run1"))
    bench.send(assignment("run2"))
    bench.wait(lambda: "refused" in bench.statuses[-1].error, 10, "the refusal")
    assert bench.state() == "estopped"
    bench.send(assignment("run3", resume=True))
    bench.wait(lambda: bench.state() == "assigned", 20, "assigned again")


def test_sigterm_leaves_it_safe_and_gone(bench: Bench) -> None:
    proc = bench.start_robot()
    bench.assign_and_start()
    bench.wait(bench.driving, 60, "the wheels to turn")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 128 + signal.SIGTERM
    stop_s = first_stop_after(bench.commands, t0) - t0
    commands = [c for _, c in bench.commands]
    motions = [i for i, c in enumerate(commands) if c[0] in MOTION]
    assert commands[motions[-1]] == STOP and PASSIVE in commands[motions[-1]:]
    assert not bench.driving() and bench.fake.create.mode == 1
    print(f"SIGTERM -> stop bytes at the Create: {stop_s * 1e3:.1f} ms")


def test_forged_records_are_rejected_counted_and_never_acted_on(bench: Bench) -> None:
    bench.start_robot()
    stranger = ControlSealer(secrets.token_bytes(32), OPERATOR_SENDER)
    bench.session.put(bench.keys.cmd("r1"), stranger.seal(assignment()))         # another key
    bench.estop(sender=ControlSealer(secrets.token_bytes(32), ESTOP_SENDER))     # another key
    bench.session.put(bench.keys.cmd("r1"), ControlSealer(bench.key, ESTOP_SENDER).seal(Start(run_id="run1")))  # wrong sender
    bench.session.put(bench.keys.cmd("r1"), b'{"kind": "assign"}')               # unsigned
    genuine = bench.sealer.seal(Stop(run_id="x"))
    bench.session.put(bench.keys.cmd("r1"), genuine)
    bench.session.put(bench.keys.cmd("r1"), genuine)                               # replayed
    bench.session.put(bench.keys.estop(), bench.sealer.seal(Estop())[:-5])         # truncated
    bench.session.put(bench.keys.cmd("r1"), bench.sealer.seal(Estop()))            # an estop on cmd: not allowed

    def counted() -> bool:
        r = bench.statuses[-1].rejected
        return (r.get("forged", 0) >= 3 and r.get("unsigned", 0) >= 1 and r.get("replayed", 0) >= 1
                and r.get("truncated", 0) >= 1 and r.get("not_allowed", 0) >= 1)

    bench.wait(counted, 15, "every bad record counted")
    assert bench.state() == "idle"
    assert not [c for _, c in bench.commands if c[0] in MOTION and c != STOP], "no motion"
    bench.estop()   # and the genuine estop still works
    bench.wait(lambda: bench.state() == "estopped", 10, "estopped")


def test_stop_before_the_first_placement_drives_to_the_park_pose(bench: Bench) -> None:
    bench.start_robot()
    bench.send(assignment())
    bench.wait(lambda: bench.state() == "assigned", 30, "assigned")
    bench.send(Stop(run_id="run1"))
    bench.wait(lambda: bench.state() == "parked", 90, "parked")
    x, y, _ = bench.fake.pose
    assert math.hypot(x - 0.5, y - 0.3) < 0.05, (x, y)
    assert not bench.driving()


def publish_poses(bench: Bench, stop: threading.Event, dx: float = 0.0) -> None:
    """The simulator's truth stands in for the overhead cameras (marked as such) until `stop`."""
    from m3lab.behaviours.where import pose_key, pose_signer

    signer = pose_signer(bench.key)
    while not stop.wait(0.2):
        x, y, yaw = bench.fake.pose
        record = {"robot": "r1", "stamp": time.time(), "seen": True, "x": x + dx, "y": y, "yaw": yaw,
                  "source": "simulator truth"}
        bench.session.put(pose_key("r1", bench.keys.prefix), signer.seal(json.dumps(record).encode()))


def test_a_lost_pose_trips_the_deadman_and_the_status_says_so(bench: Bench) -> None:
    bench.start_robot("--deadman-s", "1.5")
    stop = threading.Event()
    threading.Thread(target=publish_poses, args=(bench, stop), daemon=True).start()
    try:
        bench.wait(lambda: bench.statuses[-1].pose is not None, 20, "a pose in the status")
        bench.assign_and_start()
        bench.wait(bench.driving, 60, "the wheels to turn")
    finally:
        stop.set()
    lost = time.monotonic()
    bench.wait(lambda: bench.state() == "estopped", 20, "the deadman")
    assert "deadman: no pose" in bench.statuses[-1].error
    assert first_stop_after(bench.commands, lost) - lost < 3.0
    time.sleep(0.5)
    assert not bench.driving()


PEER = textwrap.dedent("""
    import sys, time, zenoh
    from m3lab.coordinator.runtime import zenoh_config
    from m3lab.ids import RobotIds
    from m3lab.runtime.control import ControlKeys, ControlOpener, ControlSealer
    from m3lab.runtime.zone_service import ZoneService
    key, prefix, endpoint = bytes.fromhex(sys.argv[1]), sys.argv[2], sys.argv[3]
    keys, ids = ControlKeys(prefix), RobotIds.from_names(["r1", "r2"])
    session = zenoh.open(zenoh_config([], [endpoint]))
    zones = ZoneService(session, keys, ids, 1, ControlSealer(key, 1), ControlOpener(key))
    token = session.liveliness().declare_token(keys.alive("r2"))
    zones.acquire("cache-a")
    print("held", flush=True)
    time.sleep(600)
""")


def test_a_robot_waits_for_a_zone_that_a_peer_holds_and_gets_it_when_the_peer_is_killed(bench: Bench) -> None:
    env = {**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", str(Path(__file__).parents[2]))}
    peer = subprocess.Popen([sys.executable, "-c", PEER, bench.key.hex(), bench.keys.prefix, bench.endpoint],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert peer.stdout.readline().strip() == "held", peer.stderr.read()
        bench.start_robot()
        bench.assign_and_start()
        bench.wait(lambda: bench.statuses[-1].waiting_for == "cache-a", 60, "the robot to wait for cache-a")
        time.sleep(1.5)
        assert not bench.driving() and bench.statuses[-1].waiting_for == "cache-a"
        killed = time.monotonic()
        peer.kill()   # SIGKILL: only its liveliness token's end tells the robot
        bench.wait(bench.driving, 30, "the wheels to turn once the zone is free")
        print(f"zone freed by the peer's death: wheels turn {time.monotonic() - killed:.2f} s after the kill")
        assert any(e.record.get("kind") == "zone" and e.record["zone"] == "cache-a" for e in bench.events)
    finally:
        peer.kill()
        peer.wait(10)


@pytest.mark.slow
def test_assign_and_start_build_the_two_block_structure_with_poses_from_the_cameras(bench: Bench) -> None:
    bench.start_robot()
    stop = threading.Event()
    threading.Thread(target=publish_poses, args=(bench, stop, 0.01), daemon=True).start()
    try:
        bench.assign_and_start()
        bench.wait(lambda: bench.state() == "done", 400, "the build to end")
    finally:
        stop.set()
    placements = [e.record for e in bench.events if e.record.get("kind") == "placement"]
    assert sorted(p["tile"] for p in placements) == [1, 2] and bench.statuses[-1].tiles_placed == 2
    assert any(e.record.get("kind") == "transition" for e in bench.events)
    tiles = [t for t in bench.fake.arm.tiles if not t.held]
    for ty in (-0.02, 0.02):
        want = np.array([1.9 + 0.04, ty, 0.05])
        assert min(np.linalg.norm(t.position - want) for t in tiles) <= 0.015, want
    assert not math.isnan(bench.statuses[-1].battery_v or math.nan)
