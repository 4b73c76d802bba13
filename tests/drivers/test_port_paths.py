"""The drivers' two ways to a port: a plain tty/pty is read and written on its descriptor (the
fast path of the CPU figure), a pyserial URL handler through its own read() and write().

Both must give the same readings, and a URL handler must still see every byte (record:// here,
pyserial's spy:// the same way), so the fast path may only be taken on a plain serial.Serial.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from unittest import mock

import pytest
import serial

from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler import sdk_port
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
        asked, reads = [], []
        real_port, real_read = arm.port.readPort, sdk_port.read_descriptor
        arm.port.readPort = lambda n: asked.append(n) or real_port(n)  # type: ignore[method-assign]
        with mock.patch.object(sdk_port, "read_descriptor", lambda fd, n: reads.append(n) or real_read(fd, n)):
            assert len(arm.poll()) == 6
        assert asked == [6, 2] * 6  # the SDK asks twice a packet; the second is served from what the first read
        assert len(reads) == 6
        assert arm.stats.transactions == 6 and not arm.stats.corrupt


def test_arm_drops_stale_bytes_before_each_instruction(arm_pty: PtyDevice) -> None:
    with Arm(arm_pty.path) as arm:
        stale = b"\xff\xff\x01\x04\x00\x64\x00\x96"  # servo 1 at position 100: a reply left over from before
        arm.port._rx += stale
        assert arm.port.getBytesAvailable() >= len(stale)
        assert arm.read_raw(1, "present_position") == 512  # the servo's own answer, not the stale 100
        assert not arm.port._rx


def test_arm_flushes_the_input_unless_a_read_just_emptied_it(arm_pty: PtyDevice) -> None:
    stale = b"\xff\xff\x01\x04\x00\x64\x00\x96"  # servo 1 at position 100, not from this instruction
    with Arm(arm_pty.path) as arm:
        flushes = []
        real_flush = sdk_port.termios.tcflush
        with mock.patch.object(sdk_port.termios, "tcflush", lambda fd, q: flushes.append(q) or real_flush(fd, q)):
            arm.poll()
            # a READ right after one whose reply emptied the input has nothing to flush
            assert len(flushes) == 1 and arm.port.flushes_skipped == 5
            time.sleep(2 * sdk_port.KNOWN_EMPTY_S)
            os.write(arm_pty._master, stale)  # bytes that came in after the last reply
            time.sleep(0.01)
            assert arm.read_raw(1, "present_position") == 512  # flushed: the servo's own answer
            assert len(flushes) == 2
            arm.port._rx += stale  # bytes a read brought and the SDK left: never known-empty
            assert arm.read_raw(1, "present_position") == 512
            assert len(flushes) == 3 and not arm.port._rx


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
