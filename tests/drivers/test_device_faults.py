"""Every driver rides out an unplug and replug of its port, and a stall within its patience;
beyond it, a clear DeviceError. The simulators keep a stable path: a symlink the new pty takes over."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf import Urg
from m3lab.drivers.urg_lrf.device import REJECTED_CODE
from m3lab.errors import DeviceError
from m3lab.mocks.fake_arm import AxBus, AxServo, PacketFaults
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg
from m3lab.mocks.pty_device import Faults, PtyDevice
from m3lab.serialio import LinkEvent


def test_the_link_follows_the_replugged_pty(tmp_path: Path) -> None:
    link = tmp_path / "ttyUSB0"
    with PtyDevice(FakeUrg(), link=link) as device:
        first = device.pty_path
        assert link.resolve() == Path(first).resolve()
        device.unplug()
        assert not link.exists() and not device.plugged
        device.replug()
        assert link.exists() and device.plugged and link.resolve() == Path(device.pty_path).resolve()


def test_urg_stream_goes_on_after_an_unplug_and_replug(tmp_path: Path) -> None:
    model = FakeUrg()
    with PtyDevice(model, link=tmp_path / "urg") as device, Urg(device.path, sync_clock=False) as urg:
        events: list[LinkEvent] = []
        urg.link.listeners.append(events.append)
        truth = model.readings(model._scan_params("MD", "0044072501000"))  # type: ignore[arg-type]
        stream = urg.stream()
        next(stream)
        device.unplug_for(0.4)
        after = None
        for scan in stream:
            assert np.array_equal(scan.ranges_mm, truth)
            if device.replugged_at is not None and scan.received_at > device.replugged_at:
                after = scan
                break
        stream.close()
        assert after is not None and urg.link.reopens == 1
        assert [e.state for e in events] == ["lost", "back"] and events[1].gone_s >= 0.3


def test_urg_scan_is_asked_again_after_an_unplug(tmp_path: Path) -> None:
    with PtyDevice(FakeUrg(), link=tmp_path / "urg") as device, Urg(device.path, sync_clock=False) as urg:
        urg.scan()
        device.unplug_for(0.3)
        time.sleep(0.05)
        assert urg.scan().steps.size == 682
        assert urg.link.reopens == 1


def test_urg_stall_within_its_patience_is_ridden_out(tmp_path: Path) -> None:
    with PtyDevice(FakeUrg()) as device, Urg(device.path, sync_clock=False, timeout=0.3) as urg:
        urg.scan()
        device.stall(1.0)
        assert urg.scan().steps.size == 682


def test_urg_gone_longer_than_its_patience_is_a_clear_error(tmp_path: Path) -> None:
    with PtyDevice(FakeUrg(), link=tmp_path / "urg") as device, \
            Urg(device.path, sync_clock=False, timeout=0.2, reconnect_s=0.5) as urg:
        stream = urg.stream()
        next(stream)
        device.unplug()
        start = time.monotonic()
        with pytest.raises(DeviceError, match=r"URG on .* gone for .* longer than its 0.5 s of patience"):
            for _ in stream:
                pass
        assert time.monotonic() - start < 5.0


# --- the Create --------------------------------------------------------------------------------
def test_create_stream_goes_on_after_an_unplug_and_the_first_write_is_a_stop(tmp_path: Path) -> None:
    model = FakeCreate()
    with PtyDevice(model, link=tmp_path / "create") as device, Create(device.path, watchdog_s=None) as create:
        create.safe()
        create.stream()
        create.next_reading(1.0)
        create.drive_direct(0.1, 0.1)
        time.sleep(0.1)
        device.unplug_for(0.5)
        time.sleep(0.2)
        assert model.requested["right"] == 100  # unplugged: nothing can stop it, it drives on
        deadline = time.monotonic() + 5.0
        while True:  # the caller waits through the outage, then the readings go on
            reading = create.next_reading(1.0)
            if device.replugged_at is not None and reading.t > device.replugged_at:
                break
            assert time.monotonic() < deadline
        assert model.requested["right"] == 0  # stopped as soon as the port was back
        assert create.link.reopens == 1 and create.link.last_gone_s > 0.1  # from when the loss was noticed


def test_create_stall_within_the_timeout_is_ridden_out_beyond_it_a_clear_error() -> None:
    with PtyDevice(FakeCreate()) as device, Create(device.path, watchdog_s=None) as create:
        create.stream()
        create.next_reading(1.0)
        device.stall(0.4)
        time.sleep(0.05)
        while create.next_reading(1.0).t < time.monotonic() - 0.02:
            pass  # readings from before the stall
        device.stall(1.5)
        time.sleep(0.05)
        with pytest.raises(DeviceError, match="no answer from .* no stream frame in 0.5 s"):
            while True:
                create.next_reading(0.5)


# --- the arm -----------------------------------------------------------------------------------
def _bus() -> AxBus:
    return AxBus([AxServo(i, 12) for i in range(1, 7)])


def test_arm_unplugged_mid_move_holds_and_goes_on(tmp_path: Path) -> None:
    bus = _bus()
    with PtyDevice(bus, link=tmp_path / "arm") as device, Arm(device.path) as arm:
        arm.check_servos()
        target = [0.3, 0.2, -0.2, 0.1, 0.0]
        pull = threading.Timer(0.2, device.unplug_for, (0.4,))  # pulled out while the arm moves
        pull.start()
        arm.move(target, speed_rad_s=0.4)  # about 0.75 s of motion
        pull.join()
        assert np.allclose(arm.joint_positions(), target, atol=0.02)
        assert arm.link.reopens == 1
        assert all(bus.servo(i).get("torque_enable") == 1 for i in range(1, 7))  # torque stayed on: it held


def test_arm_gone_longer_than_its_patience_is_a_clear_error(tmp_path: Path) -> None:
    with PtyDevice(_bus(), link=tmp_path / "arm") as device, Arm(device.path, reconnect_s=0.4) as arm:
        arm.check_servos()
        device.unplug()
        with pytest.raises(DeviceError, match=r"arm bus on .* gone for .* of patience"):
            arm.joint_positions()


def test_arm_stall_is_ridden_out_by_retrying(tmp_path: Path) -> None:
    with PtyDevice(_bus()) as device, Arm(device.path, retries=20) as arm:
        arm.check_servos()
        device.stall(0.3)
        assert arm.joint_positions().shape == (5,)
        assert arm.stats.timeouts >= 1


class StallsOnStream(FakeCreate):
    """A Create that answers its wake-up, then says nothing for `stall_s` once asked to stream."""

    def __init__(self, stall_s: float) -> None:
        super().__init__()
        self.stall_s = stall_s
        self.silent_until: float | None = None

    def feed(self, data: bytes, now: float) -> bytes:
        if 148 in data and self.silent_until is None:
            self.silent_until = now + self.stall_s
        out = super().feed(data, now)
        return b"" if self.silent_until is not None and now < self.silent_until else out

    def tick(self, now: float) -> bytes:
        out = super().tick(now)
        return b"" if self.silent_until is not None and now < self.silent_until else out


@pytest.mark.parametrize("stall_s, code", [(0.4, 0), (30.0, 2)])
def test_a_stall_at_the_cli_is_ridden_out_within_the_timeout_and_one_line_exit_2_beyond(
        capsys: pytest.CaptureFixture[str], stall_s: float, code: int) -> None:
    from m3lab.cli.main import main

    with PtyDevice(StallsOnStream(stall_s)) as device:
        assert main(["create", "sensors", "--port", device.path, "--timeout", "1.0", "--json"]) == code
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if code:
        errors = [line for line in captured.err.splitlines() if line.startswith("m3lab create: error: ")]
        assert len(errors) == 1 and "no answer from" in errors[0] and captured.out == ""


# --- 1 % of bytes corrupted --------------------------------------------------------------------
def test_urg_rides_out_1pct_corruption_refusing_the_damaged_lines() -> None:
    model, faults = FakeUrg(unthrottled=True), Faults(seed=7)
    with PtyDevice(model, faults) as device, Urg(device.path, sync_clock=False) as urg:
        truth = model.readings(model._scan_params("MD", "0044072501000"))  # type: ignore[arg-type]
        faults.corrupt_byte_rate = 0.01
        used = rejected = wrong = 0
        stream = urg.stream()
        for n, scan in enumerate(stream):
            ok = scan.codes != REJECTED_CODE
            used, rejected = used + ok.sum(), rejected + (~ok).sum()
            wrong += (scan.ranges_mm[ok] != truth[ok]).sum()
            if n == 40:
                break
        stream.close()
    assert 0.3 < rejected / (used + rejected) < 0.7  # about half the 64-character lines have a bad byte
    # two errors that cancel in a line's 6-bit sum and keep their characters in range get through:
    # about 1e-3 of the readings (bench_faults.py), against the 6-bit sum's 1e-1 of lines
    assert wrong / used < 5e-3


def test_create_rides_out_1pct_corruption() -> None:
    faults = Faults(seed=11)
    with PtyDevice(FakeCreate(), faults) as device, Create(device.path, watchdog_s=None) as create:
        create.stream([6])
        truth = dict(create.next_reading(1.0).values)
        faults.corrupt_byte_rate = 0.01
        frames = [dict(create.next_reading(5.0).values) for _ in range(150)]  # 5 s: a loaded host
        assert create.stream_stats.checksum_errors > 0
    wrong = sum(f != truth for f in frames)
    assert wrong <= 3  # the 8-bit sum lets about 4e-3 of frames through at this rate (bench_create.py)


def test_arm_one_bad_byte_in_a_packet_gives_no_wrong_reading_and_random_1pct_is_ridden_out() -> None:
    faults = PacketFaults(0.0, seed=4)
    with PtyDevice(_bus(), faults) as device, Arm(device.path, retries=6) as arm:  # a loaded host times out too
        arm.check_servos()
        truth = arm.poll()
        faults.packet_rate = 0.05
        assert all(np.array_equal(arm.poll(), truth) for _ in range(100))
        faults.packet_rate, faults.corrupt_byte_rate = 0.0, 0.01
        polls = [arm.poll() for _ in range(100)]
        assert arm.stats.corrupt + arm.stats.timeouts > 0
    assert sum(not np.array_equal(p, truth) for p in polls) == 0  # 2.5e-5 per packet get past the checksum


def test_create_query_is_asked_again_after_an_unplug(tmp_path: Path) -> None:
    with PtyDevice(FakeCreate(), link=tmp_path / "create") as device, Create(device.path, watchdog_s=None) as create:
        assert create.query([35])["oi_mode"] == 1
        device.unplug_for(0.3)
        time.sleep(0.05)
        assert create.query([35])["oi_mode"] == 1
        assert create.link.reopens == 1
