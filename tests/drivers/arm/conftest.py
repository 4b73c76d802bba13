"""Fixtures of the arm tests: a simulated AX bus on a pty, and an Arm driver on it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_lab import SIMULATED_ARM_LATENCY_TIMER_MS
from m3lab.mocks.pty_device import PtyDevice


@pytest.fixture
def bus() -> AxBus:
    """Six AX-12A servos, ids 1..6 (the default arm)."""
    return AxBus([AxServo(i) for i in range(1, 7)])


@pytest.fixture
def pty_bus(bus: AxBus) -> Iterator[PtyDevice]:
    with PtyDevice(bus) as device:
        yield device


@pytest.fixture
def arm(pty_bus: PtyDevice) -> Iterator[Arm]:
    """The driver with the simulated lab's latency timer: a simulated servo answers when the test's
    process gets the CPU, not in the AX's 0.5 ms, and the SDK's 34 ms window failed a grip test on a
    loaded CI machine (the timeouts themselves are tested with the real 16 ms: test_arm_sdk_sim)."""
    with Arm(pty_bus.path, latency_timer_ms=SIMULATED_ARM_LATENCY_TIMER_MS) as a:
        yield a
