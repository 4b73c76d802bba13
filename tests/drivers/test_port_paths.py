"""The drivers' two ways to a port: a plain tty/pty is read and written on its descriptor (the
fast path of the CPU figure), a pyserial URL handler through its own read() and write().

Both must give the same readings, and a URL handler must still see every byte (record:// here,
pyserial's spy:// the same way), so the fast path may only be taken on a plain serial.Serial.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial

from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg
from m3lab.mocks.pty_device import PtyDevice


@pytest.fixture
def arm_pty() -> Iterator[PtyDevice]:
    with PtyDevice(AxBus([AxServo(i) for i in range(1, 7)])) as dev:
        yield dev


def _directions(transcript: Path) -> set[str]:
    return {json.loads(line)["dir"] for line in transcript.read_text().splitlines() if line.strip()}


def test_arm_on_a_pty_reads_its_descriptor_with_one_read_per_status_packet(arm_pty: PtyDevice) -> None:
    with Arm(arm_pty.path) as arm:
        assert type(arm.port.ser) is serial.Serial and arm.port._direct
        reads = []
        real = arm.port._read_direct
        arm.port._read_direct = lambda n: reads.append(n) or real(n)  # type: ignore[method-assign]
        assert len(arm.poll()) == 6
        assert reads == [6, 2] * 6  # the SDK asks twice a packet; the second is served from what the first read
        assert arm.stats.transactions == 6 and not arm.stats.corrupt


def test_arm_drops_stale_bytes_before_each_instruction(arm_pty: PtyDevice) -> None:
    with Arm(arm_pty.path) as arm:
        stale = b"\xff\xff\x01\x04\x00\x64\x00\x96"  # servo 1 at position 100: a reply left over from before
        arm.port._rx += stale
        assert arm.port.getBytesAvailable() >= len(stale)
        assert arm.read_raw(1, "present_position") == 512  # the servo's own answer, not the stale 100
        assert not arm.port._rx


@pytest.mark.parametrize("scheme", ["record", "spy"])
def test_arm_on_a_url_handler_goes_through_the_handler(arm_pty: PtyDevice, tmp_path: Path, scheme: str) -> None:
    log = tmp_path / "arm.txt"
    url = f"record://{arm_pty.path}?file={log}" if scheme == "record" else f"spy://{arm_pty.path}?file={log}"
    with Arm(url) as arm:
        assert not arm.port._direct
        assert list(arm.poll()) == [0.0] * 6 and arm.ping(1) == 12  # every servo at its centre, 512
    if scheme == "record":
        assert _directions(log) == {"tx", "rx"}
    else:
        assert " TX " in log.read_text() and " RX " in log.read_text()


@pytest.mark.parametrize("scheme", ["", "record", "spy"])
def test_urg_streams_on_a_pty_and_on_url_handlers(tmp_path: Path, scheme: str) -> None:
    log = tmp_path / "urg.txt"
    with PtyDevice(FakeUrg()) as dev:
        url = dev.path if not scheme else f"{scheme}://{dev.path}?file={log}"
        with Urg(url) as urg:
            if not scheme:
                assert type(urg.port) is serial.Serial and urg._fd is not None
            scans = list(urg.stream(scans=3))
            assert len(scans) == 3 and all(s.ranges.size == 682 for s in scans)
            assert urg.stats.bad_frames == 0
    if scheme == "record":
        assert _directions(log) == {"tx", "rx"}
    elif scheme == "spy":
        assert " RX " in log.read_text()


@pytest.mark.parametrize("scheme", ["", "record", "spy"])
def test_create_streams_on_a_pty_and_on_url_handlers(tmp_path: Path, scheme: str) -> None:
    log = tmp_path / "create.txt"
    with PtyDevice(FakeCreate()) as dev:
        url = dev.path if not scheme else f"{scheme}://{dev.path}?file={log}"
        with Create(url) as create:
            create.stream()
            readings = [create.next_reading(1.0) for _ in range(5)]
            assert [r.seq for r in readings] == [1, 2, 3, 4, 5]
            assert create.stream_stats.checksum_errors == 0
    if scheme == "record":
        assert _directions(log) == {"tx", "rx"}
    elif scheme == "spy":
        assert " RX " in log.read_text()
