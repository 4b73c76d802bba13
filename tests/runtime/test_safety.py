"""Fail safe, tested as an adversary: a real `m3lab behave cycle` process is signalled mid-drive,
and the simulated Create (in this process, the simulator's side of the pty) says what it got last."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from m3lab.cli.main import main
from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.device import Create
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_robot import FakeRobot
from m3lab.mocks.pty_device import PtyDevice
from m3lab.runtime.motion import MotionNotAllowed, motion_settings
from m3lab.runtime.safety import Deadman, Safeguard

CLI = [sys.executable, "-m", "m3lab.cli.main"]
START = (0.3, 0.75, 0.15)
STOP = codec.drive_direct(0, 0)
PASSIVE = codec.start()
MOTION = (codec.Opcode.DRIVE, codec.Opcode.DRIVE_DIRECT)


def _env() -> dict[str, str]:
    return {**os.environ, "M3LAB_ALLOW_MOTION": "1"}


def _driving(sim: FakeCreate) -> bool:
    return any(abs(w) > 1.0 for w in sim.wheel_mm_s)


def _wait_for(condition, timeout_s: float, proc: subprocess.Popen | None = None) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended first: {proc.stderr.read() if proc.stderr else ''}")
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def assert_left_safe(sim: FakeCreate) -> None:
    """The last motion command was a stop, Start (passive) came after it, and the wheels are still."""
    commands = list(sim.received)
    motions = [i for i, c in enumerate(commands) if c[0] in MOTION]
    assert commands[motions[-1]] == STOP, commands[-6:]
    assert PASSIVE in commands[motions[-1]:], commands[-6:]
    assert commands[-1] in (PASSIVE, STOP, codec.pause_stream()), commands[-6:]
    assert sim.mode == 1 and sim.requested["right"] == sim.requested["left"] == 0


def _cycle(robot: FakeRobot) -> subprocess.Popen:
    paths = robot.paths
    return subprocess.Popen([*CLI, "behave", "cycle", "--create", paths["create"], "--urg", paths["urg"],
                             "--arm", paths["arm"], "--start", ",".join(map(str, START))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGHUP, marks=pytest.mark.slow)])
def test_a_signal_mid_drive_leaves_the_create_stopped_and_passive(sig: signal.Signals) -> None:
    with FakeRobot.build(start=START) as robot:
        proc = _cycle(robot)
        try:
            _wait_for(lambda: _driving(robot.create), 60, proc)
            time.sleep(0.3)
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.1)  # the last bytes reach the simulator
        assert_left_safe(robot.create)
        assert proc.returncode == (130 if sig == signal.SIGINT else 128 + sig)
        assert f"{sig.name}: devices made safe" in err and "Traceback" not in err
        time.sleep(0.3)
        assert not _driving(robot.create)


@pytest.mark.slow
def test_a_device_lost_mid_drive_leaves_the_create_stopped_and_passive() -> None:
    """The laser's port dies mid-cycle: one line, exit 2, and the Create is left safe."""
    with FakeRobot.build(start=START) as robot:
        proc = _cycle(robot)
        try:
            _wait_for(lambda: _driving(robot.create), 60, proc)
            time.sleep(0.3)
            robot.devices["urg"].stop()
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.1)
        assert_left_safe(robot.create)
        assert proc.returncode in (1, 2) and "Traceback" not in err


UNCAUGHT = textwrap.dedent("""
    import sys, threading, time
    from m3lab.drivers.create_oi.device import Create
    from m3lab.runtime.safety import Safeguard
    guard = Safeguard(); guard.install()
    create = guard.watch(Create(sys.argv[1], watchdog_s=None))
    create.safe(); create.drive_direct(0.1, 0.1)
    if sys.argv[2] == "thread":
        threading.Thread(target=lambda: 1 / 0, name="placer").start()
        time.sleep(5)
    raise ValueError("a bug nobody caught")
""")


@pytest.mark.parametrize("where", ["main", "thread"])
def test_an_uncaught_exception_leaves_the_create_stopped_and_passive(where: str) -> None:
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        proc = subprocess.run([sys.executable, "-c", UNCAUGHT, device.path, where], capture_output=True, text=True,
                              timeout=30)
        time.sleep(0.1)
    assert proc.returncode == 1 and ("ValueError" in proc.stderr or "ZeroDivisionError" in proc.stderr)
    assert_left_safe(sim)


def test_made_safe_the_create_refuses_motion_but_stops() -> None:
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device, Safeguard() as guard:
        create = guard.watch(Create(device.path, watchdog_s=None))
        create.safe()
        create.drive_direct(0.2, 0.2)
        assert guard.make_safe("test") == []
        with pytest.raises(Exception, match="motion refused"):
            create.twist(0.1, 0.0)
        create.stop()  # a stop is always allowed
        create.close()
        assert guard.make_safe("again") == []  # a closed device is already safe
        time.sleep(0.1)  # the last bytes reach the simulator
    assert_left_safe(sim)


def test_the_deadman_makes_safe_once_per_silence() -> None:
    guard = Safeguard()
    tripped = threading.Event()
    guard.add("probe", tripped.set)
    t = [0.0]
    deadman = Deadman(guard, 1.0, "peer", clock=lambda: t[0])
    try:
        t[0] = 0.9
        assert not deadman.check()
        t[0] = 1.2
        assert deadman.check() and tripped.is_set()
        assert not deadman.check()  # once per silence
        deadman.feed()
        t[0] = 2.5
        assert deadman.check() and deadman.trips == 2
    finally:
        deadman.close()


def test_the_speed_and_acceleration_limits_are_enforced_by_the_driver() -> None:
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        with Create(device.path, watchdog_s=None, max_speed_m_s=0.2, max_accel_m_s2=0.5) as create:
            create.safe()
            create.drive_direct(0.1, 0.4)  # scaled to the limit, same curve
            time.sleep(0.05)
            assert max(abs(sim.requested["right"]), abs(sim.requested["left"])) <= 50  # 0.5 m/s² x 0.1 s
            for _ in range(30):
                time.sleep(0.1)
                create.drive_direct(0.1, 0.4)
            time.sleep(0.05)
            assert (sim.requested["right"], sim.requested["left"]) == (50, 200)
            assert create.limited_commands > 0
            create.stop()  # slowing down is never limited
            time.sleep(0.1)
            assert (sim.requested["right"], sim.requested["left"]) == (0, 0)


def test_motion_needs_permission(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("M3LAB_ALLOW_MOTION", raising=False)
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        for argv in (["create", "drive", "--port", device.path, "--velocity", "100", "--radius", "straight",
                      "--duration", "1"],
                     ["arm", "move", "--port", device.path, "--joints-deg", "0,0,0,0,0"],
                     ["arm", "torque", "--port", device.path, "on"],
                     ["behave", "align", "--create", device.path, "--urg", device.path]):
            monkeypatch.setenv("M3LAB_ALLOW_MOTION", "0")
            assert main(argv) == 2, argv
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and "motion is not allowed" in err[0], err
    assert sim.received == []  # the port was never even opened
    monkeypatch.delenv("M3LAB_ALLOW_MOTION")
    with pytest.raises(MotionNotAllowed):
        from m3lab.runtime.motion import require_motion
        require_motion("a test")
    assert motion_settings(environ={"M3LAB_ALLOW_MOTION": "1"}).allowed


def test_the_arm_is_held_to_its_speed_limit_and_refuses_motion_once_made_safe() -> None:
    import math

    from m3lab.drivers.crustcrawler import control_table as ct
    from m3lab.drivers.crustcrawler.arm import Arm
    from m3lab.mocks.fake_arm import AxBus, AxServo

    bus = AxBus([AxServo(i) for i in range(1, 7)])
    limit = 1.0
    with PtyDevice(bus) as device, Safeguard() as guard:
        arm = guard.watch(Arm(device.path, max_speed_rad_s=limit).open())
        arm.move([0.1, 0.0, 0.0, 0.0, 0.0], speed_rad_s=6.0, timeout_s=15.0)  # asks for 6 rad/s
        allowed = ct.AX["moving_speed"].from_si(limit)
        assert all(s.get("moving_speed") == allowed for s in bus.servos)
        assert guard.make_safe("test") == []
        assert all(s.get("torque_enable") == 1 for s in bus.servos)  # holding
        with pytest.raises(Exception, match="motion refused"):
            arm.move([0.0] * 5)
        with pytest.raises(Exception, match="motion refused"):
            arm.grip(math.radians(10))
        arm.close()


def test_allow_motion_and_the_limits_come_from_the_lab_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import yaml

    from m3lab.errors import ConfigError

    def lab(**extra) -> str:  # type: ignore[no-untyped-def]
        path = tmp_path / f"lab{len(list(tmp_path.iterdir()))}.yaml"
        path.write_text(yaml.safe_dump({
            "cameras": [{"name": "c", "device": 0, "calibration": "c.yaml"}],
            "robots": [{"id": "m3-1", "tag_id": 0, "tag_size": 0.1, "tag_height": 0.4,
                        "T_base_tag": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.4], [0, 0, 0, 1]]}],
            "floor": {}, **extra}))
        return str(path)

    assert not motion_settings(lab(), environ={}).allowed
    settings = motion_settings(lab(allow_motion=True, motion_limits={"wheel_speed_mps": 0.2, "wheel_accel_mps2": 0.5,
                                                                     "arm_speed_radps": 1.5}), environ={})
    assert settings.allowed and settings.limits.create_kwargs() == {"max_speed_m_s": 0.2, "max_accel_m_s2": 0.5}
    assert motion_settings(lab(allow_motion=False), environ={"M3LAB_ALLOW_MOTION": "1"}).allowed
    for bad in ({"allow_motion": "yes"}, {"motion_limits": {"wheel_speed_mps": 2.0}},
                {"motion_limits": {"wheel_speed_mps": float("nan")}}, {"motion_limits": {"top_speed": 1}}):
        with pytest.raises(ConfigError):
            motion_settings(lab(**bad), environ={})
    with pytest.raises(ConfigError, match="M3LAB_ALLOW_MOTION"):
        motion_settings(environ={"M3LAB_ALLOW_MOTION": "yes"})


def test_the_wheels_are_stopped_before_anything_else() -> None:
    guard = Safeguard()
    order: list[str] = []

    class Wheels:
        make_safe_first = True

        def make_safe(self) -> None:
            order.append("wheels")

    class Holder:
        def __init__(self, name: str) -> None:
            self.name = name

        def make_safe(self) -> None:
            order.append(self.name)
            raise RuntimeError("a servo did not answer")

    guard.watch(Holder("urg"))
    guard.watch(Wheels())
    guard.watch(Holder("arm"))
    failures = guard.make_safe("test")
    assert order == ["wheels", "arm", "urg"] and len(failures) == 2  # one failing does not stop the others
