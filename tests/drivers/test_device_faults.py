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
from m3lab.errors import DeviceError
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg
from m3lab.mocks.pty_device import PtyDevice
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
