"""The simulators' link faults: unplugs and stalls on a schedule, and the `m3lab fake` flags."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import pytest

from m3lab.mocks.pty_device import LinkFaults, PtyDevice, add_link_arguments, link_from_args


class Echo:
    def feed(self, data: bytes, now: float) -> bytes:
        return data

    def tick(self, now: float) -> bytes:
        return b""


def test_unplugs_on_a_schedule_take_the_link_away_and_bring_it_back(tmp_path: Path) -> None:
    link = tmp_path / "dev"
    with PtyDevice(Echo(), link=link, link_faults=LinkFaults(unplug_every_s=0.3, replug_after_s=0.1)) as device:
        seen_gone = False
        deadline = time.monotonic() + 3.0
        while device.unplugs < 2 and time.monotonic() < deadline:
            seen_gone |= not link.exists()
            time.sleep(0.01)
        assert device.unplugs >= 2 and seen_gone
        device.link_faults = LinkFaults()  # no more unplugs: the next replug stays
        while not device.plugged:
            time.sleep(0.01)
        fd = os.open(link, os.O_RDWR | os.O_NOCTTY)  # the replugged pty answers under the same path
        try:
            os.write(fd, b"ping")
            time.sleep(0.05)
            assert os.read(fd, 16) == b"ping"
        finally:
            os.close(fd)


def test_a_stall_answers_nothing_then_the_device_answers_again() -> None:
    with PtyDevice(Echo()) as device:
        fd = os.open(device.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            device.stall(0.3)
            os.write(fd, b"lost")
            time.sleep(0.1)
            with pytest.raises(BlockingIOError):
                os.read(fd, 16)
            time.sleep(0.3)
            os.write(fd, b"back")
            time.sleep(0.05)
            assert os.read(fd, 16) == b"back"
        finally:
            os.close(fd)


def test_fake_flags_make_a_temporary_link_when_unplugs_are_asked_for() -> None:
    parser = argparse.ArgumentParser()
    add_link_arguments(parser)
    link, faults = link_from_args(parser.parse_args(["--unplug-every", "5", "--replug-after", "0.5"]), "urg")
    assert link is not None and link.name == "urg" and link.parent.is_dir()
    assert faults == LinkFaults(5.0, 0.5, 0.0, 1.0)
    assert link_from_args(parser.parse_args([]), "urg") == (None, LinkFaults(0.0, 1.0, 0.0, 1.0))
    with pytest.raises(SystemExit):
        parser.parse_args(["--stall-for", "nan"])
