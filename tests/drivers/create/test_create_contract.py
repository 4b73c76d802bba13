"""The Create driver's contract, run against the pty simulator or, with M3LAB_PORT_CREATE, a real Create.

With a real device, M3LAB_CREATE_MODEL (create1 or create2, default create1) names it, and the
tests that move it also need M3LAB_ALLOW_MOTION=1. Tests that look at the simulator's truth
(its pose, the commands it received) run on the simulator only.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from m3lab.drivers.create_oi.codec import CommandRangeError
from m3lab.drivers.create_oi.device import Create
from m3lab.errors import DeviceError
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.pty_device import PtyDevice

REAL_PORT = os.environ.get("M3LAB_PORT_CREATE")
REAL_MODEL = os.environ.get("M3LAB_CREATE_MODEL", "create1")


@dataclass
class Target:
    url: str
    model: str
    sim: FakeCreate | None

    def open(self, **kwargs: object) -> Create:
        return Create(self.url, self.model, **kwargs)  # type: ignore[arg-type]


@pytest.fixture(params=["create1", "create2"])
def target(request: pytest.FixtureRequest) -> Iterator[Target]:
    if REAL_PORT:
        if request.param != REAL_MODEL:
            pytest.skip(f"the real device on {REAL_PORT} is a {REAL_MODEL}")
        yield Target(REAL_PORT, REAL_MODEL, None)
        return
    sim = FakeCreate(request.param, encoder_start=32600)
    with PtyDevice(sim) as device:
        yield Target(device.path, request.param, sim)


@pytest.fixture
def moving(target: Target) -> Target:
    if target.sim is None and os.environ.get("M3LAB_ALLOW_MOTION") != "1":
        pytest.skip("moves the robot: set M3LAB_ALLOW_MOTION=1")
    return target


@pytest.fixture
def simulated(target: Target) -> Target:
    if target.sim is None:
        pytest.skip("reads the simulator's truth")
    return target


def _keep_driving(create: Create, command: object, seconds: float) -> None:
    """Re-send a motion command every 0.1 s (inside the 0.5 s watchdog) while reading the stream."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        command()  # type: ignore[operator]
        until = min(end, time.monotonic() + 0.1)
        while time.monotonic() < until:
            create.next_reading(1.0)


def _settle(create: Create, seconds: float = 0.3) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        create.next_reading(1.0)


def test_open_starts_the_oi_and_reads_every_sensor(target: Target) -> None:
    with target.open() as create:
        assert create.mode in ("passive", "safe", "full")
        values = create.read_all()
        assert set(values) == {p.name for p in create.spec.packets.values()}
        assert values["oi_mode"] in (1, 2, 3)
        assert 10_000 < values["voltage_mv"] < 20_000
        assert values["battery_charge_mah"] <= values["battery_capacity_mah"]
        assert create.stream_stats.frames_bad == 0


def test_modes_are_reported_back_by_the_oi_mode_packet(target: Target) -> None:
    with target.open() as create:
        for command, code in ((create.safe, 2), (create.full, 3), (create.passive, 1)):
            command()
            assert create.sensors(35)["oi_mode"] == code


def test_query_list_returns_the_table_layout(target: Target) -> None:
    with target.open() as create:
        values = create.query([22, 26, 35, 7])
        assert list(values) == ["voltage_mv", "battery_capacity_mah", "oi_mode", "bumps_wheel_drops"]
        assert create.sensors(3)["charging_state"] in range(6)


def test_stream_frames_come_every_15_ms(target: Target) -> None:
    with target.open() as create:
        create.stream([35, 22])
        readings = [create.next_reading(1.0) for _ in range(60)]
        period = (readings[-1].t - readings[10].t) / (len(readings) - 11)
        assert 0.010 < period < 0.025
        assert [r.seq for r in readings] == list(range(readings[0].seq, readings[0].seq + 60))
        create.pause_stream()
        assert create.query([35])["oi_mode"] == 1  # after the pause the line carries replies again


def test_query_while_streaming_is_refused(target: Target) -> None:
    with target.open() as create:
        create.stream([35])
        with pytest.raises(DeviceError, match="pause_stream"):
            create.query([35])


def test_drive_straight_integrates_into_x(moving: Target) -> None:
    with moving.open() as create:
        create.safe()
        create.stream()
        _keep_driving(create, lambda: create.drive_straight(0.2), 1.0)
        create.stop()
        _settle(create)
        pose = create.pose
        assert 0.15 < pose.x < 0.22
        assert abs(pose.y) < 0.005 and abs(pose.yaw) < math.radians(1.0)
        if moving.sim is not None:
            assert pose.x == pytest.approx(moving.sim.x, abs=0.003)


def test_spin_in_place_turns_counter_clockwise(moving: Target) -> None:
    with moving.open() as create:
        create.safe()
        create.stream()
        _keep_driving(create, lambda: create.spin(0.5), 1.5)
        create.stop()
        _settle(create)
        assert create.pose.yaw == pytest.approx(0.75, abs=0.1)
        assert math.hypot(create.pose.x, create.pose.y) < 0.01
        if moving.sim is not None:
            assert create.pose.yaw == pytest.approx(moving.sim.yaw, abs=math.radians(1.5))


def test_watchdog_stops_the_wheels_when_commands_stop(moving: Target) -> None:
    with moving.open(watchdog_s=0.3) as create:
        create.safe()
        create.drive_direct(0.1, 0.1)  # Drive Direct sets packets 41 and 42 on every model
        time.sleep(0.15)
        moving_now = create.query([41, 42])
        assert dict(moving_now) == {"requested_right_velocity_mm_s": 100, "requested_left_velocity_mm_s": 100}
        time.sleep(0.6)
        assert create.watchdog_trips == 1
        stopped = create.query([41, 42])
        assert dict(stopped) == {"requested_right_velocity_mm_s": 0, "requested_left_velocity_mm_s": 0}


def test_close_and_errors_stop_the_wheels(simulated: Target) -> None:
    sim = simulated.sim
    assert sim is not None
    with pytest.raises(RuntimeError):
        with simulated.open() as create:
            create.safe()
            create.drive_direct(0.3, 0.1)
            time.sleep(0.05)
            assert (sim.requested["right"], sim.requested["left"]) == (300, 100)
            raise RuntimeError("a failure in the caller")
    time.sleep(0.05)
    assert (sim.requested["right"], sim.requested["left"]) == (0, 0)
    assert sim.received[-1] == bytes([128]) and sim.mode == 1  # left passive: Start last
    assert bytes([145, 0, 0, 0, 0]) in sim.received[-3:]


def test_leds_and_songs_reach_the_device(simulated: Target) -> None:
    sim = simulated.sim
    assert sim is not None
    with simulated.open() as create:
        create.safe()
        first_led = next(iter(create.spec.led_bits))
        create.leds([first_led], power_color=255, power_intensity=128)
        create.song(0, [(62, 12 / 64), (66, 12 / 64), (69, 0.5)])
        create.play(0)
        time.sleep(0.05)
    assert sim.leds == (create.spec.led_bits[first_led], 255, 128)
    assert sim.songs[0] == bytes([62, 12, 66, 12, 69, 32])
    assert sim.song_number == 0


def test_a_new_stream_never_returns_readings_of_the_old_one(target: Target) -> None:
    with target.open() as create:
        create.stream([35])
        time.sleep(0.1)  # readings of the first stream pile up unread
        create.pause_stream()
        create.stream([22, 26])
        assert list(create.next_reading(1.0).values) == ["voltage_mv", "battery_capacity_mah"]
        create.pause_stream()
        assert list(create.read_all()) == [p.name for p in create.spec.packets.values()]


def test_a_stream_that_cannot_fit_in_15_ms_at_the_baud_rate_is_refused(target: Target) -> None:
    with target.open() as create:
        with pytest.raises(CommandRangeError, match="15 ms"):
            create.stream([create.spec.full_group] * 3)
