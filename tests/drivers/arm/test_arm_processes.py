"""`m3lab fake arm` and `m3lab arm move` as real processes: the simulator's options, and Ctrl-C holding the arm."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.mocks.fake_arm import AxBus
from m3lab.mocks.pty_device import PtyDevice

M3LAB = [sys.executable, "-m", "m3lab.cli.main"]

def _sigint_default() -> None:
    """A child of a shell without job control inherits SIGINT ignored (POSIX, for `cmd &`), and
    Python then never raises KeyboardInterrupt; give the child the default so the test's SIGINT
    is the Ctrl-C it stands for, however the suite was started."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)



def _fake(*options: str) -> Iterator[str]:
    proc = subprocess.Popen([*M3LAB, "fake", "arm", *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()  # type: ignore[union-attr]
        assert path.startswith("/dev/"), proc.stderr.read() if proc.stderr else path  # type: ignore[union-attr]
        yield path
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)


def test_fake_arm_takes_ids_and_model() -> None:
    for path in _fake("--ids", "2,4,9", "--model", "18", "--voltage", "11.5"):
        with Arm(path) as arm:
            assert arm.scan(range(0, 12)) == [(2, 18), (4, 18), (9, 18)]
            assert arm.servo_state(9).voltage_v == 11.5


def test_ctrl_c_during_a_move_holds_the_arm(bus: AxBus, pty_bus: PtyDevice) -> None:
    """The simulator runs in this process, so the test watches the servo's state without using the bus."""
    target = ct.AX["goal_position"].from_si(math.radians(90.0))
    move = subprocess.Popen(
        [*M3LAB, "arm", "move", "--port", pty_bus.path, "--joints-deg", "90,0,0,0,0", "--speed-deg-s", "15"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default,
    )
    servo = bus.servo(1)
    deadline = time.monotonic() + 30
    while servo.position < 512 + 20:  # wait until it really moves
        assert time.monotonic() < deadline and move.poll() is None, move.stderr.read()  # type: ignore[union-attr]
        time.sleep(0.02)
    move.send_signal(signal.SIGINT)
    _, err = move.communicate(timeout=30)
    assert move.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert servo.get("torque_enable") == 1
    held = servo.get("goal_position")
    assert 512 + 20 <= held < target - 10  # held part-way, not left going to the target
    time.sleep(0.3)
    assert abs(servo.get("present_position") - held) <= 1


def test_fake_arm_refuses_bad_ids(capsys: pytest.CaptureFixture[str]) -> None:
    from m3lab.cli.main import main

    assert main(["fake", "arm", "--ids", "1,1"]) == 2 and "distinct" in capsys.readouterr().err


# these tests move simulated devices: motion is allowed for them (and their subprocesses)
pytestmark = pytest.mark.usefixtures("allow_motion")
