"""While a device is gone the behaviour using it pauses and says so; it goes on when the device is
back. End to end on the simulated robot, the URG's or the Create's port unplugged mid-alignment."""

from __future__ import annotations

import logging
import threading
import time

import pytest

from m3lab.behaviours.align import AlignSettings
from m3lab.behaviours.runner import LinkMonitor, run_alignment
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import FakeRobot
from m3lab.serialio import LinkEvent


class Wheels:
    def __init__(self) -> None:
        self.stops = 0

    def stop(self) -> None:
        self.stops += 1


def test_the_monitor_pauses_the_clock_and_stops_the_wheels_while_the_laser_is_gone(caplog) -> None:
    wheels = Wheels()
    monitor = LinkMonitor(wheels, urg=object())
    t0 = time.monotonic()
    with caplog.at_level(logging.WARNING, logger="m3lab.behaviours.runner"):
        monitor.on_event("urg", LinkEvent("URG", "/dev/ttyACM0", "lost", "read failed"))
        assert monitor.state == "paused" and monitor.states["urg"] == "gone" and wheels.stops == 1
        time.sleep(0.2)
        monitor.on_event("urg", LinkEvent("URG", "/dev/ttyACM0", "back", "reopened", 0.2))
    assert monitor.state == "running" and monitor.pauses == 1
    assert monitor.clock(t0) < time.monotonic() - t0 - 0.19
    assert any("robot paused: its urg on /dev/ttyACM0 is gone" in r.message for r in caplog.records)
    assert any("robot resumes" in r.message for r in caplog.records)


def test_a_create_whose_port_is_gone_is_not_sent_a_stop_and_the_log_says_why(caplog) -> None:
    wheels = Wheels()
    monitor = LinkMonitor(wheels)
    with caplog.at_level(logging.WARNING, logger="m3lab.behaviours.runner"):
        monitor.on_event("create", LinkEvent("Create", "/dev/ttyUSB0", "lost", "write failed"))
    assert wheels.stops == 0
    assert any("cannot be told to stop" in r.message for r in caplog.records)


@pytest.mark.slow
@pytest.mark.parametrize("device", ["urg", "create"])
def test_alignment_pauses_while_a_port_is_gone_and_ends_aligned(tmp_path, device, caplog) -> None:
    with FakeRobot.build(start=(0.3, 0.75, 0.15), link_dir=tmp_path) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg:
            create.safe()
            pull = threading.Timer(1.5, robot.devices[device].unplug_for, (1.0,))
            pull.start()
            with caplog.at_level(logging.WARNING):
                outcome = run_alignment(create, urg, AlignSettings(target_m=0.30))
            pull.join()
        assert robot.devices[device].unplugs == 1
    assert outcome.aligned, outcome.reason
    assert any(f"robot paused: its {device}" in r.message for r in caplog.records)
    assert any("robot resumes" in r.message for r in caplog.records)
