"""Fixtures of the behaviour tests: the `m3lab behave` CLI run against `m3lab fake robot`."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable

import pytest

CLI = [sys.executable, "-m", "m3lab.cli.main"]


@pytest.fixture
def behave_on_fake_robot() -> Callable[..., subprocess.CompletedProcess]:
    """`run(start, behaviour, *args)`: start `m3lab fake robot --start START`, run
    `m3lab behave BEHAVIOUR` on its ports (the arm's too when `arm=True`), stop the robot."""

    def run(start: str, behaviour: str, *args: str, arm: bool = False, with_urg: bool = True,
            fake_args: tuple[str, ...] = (), timeout_s: float = 120.0):
        fake = subprocess.Popen([*CLI, "fake", "robot", f"--start={start}", *fake_args],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            paths = json.loads(fake.stdout.readline())
            ports = ["--create", paths["create"], *(["--urg", paths["urg"]] if with_urg else []),
                     *(["--arm", paths["arm"]] if arm else [])]
            return subprocess.run([*CLI, "behave", behaviour, *ports, *args], capture_output=True, text=True,
                                  timeout=timeout_s)
        finally:
            fake.terminate()
            fake.wait(10)

    return run


@pytest.fixture(autouse=True)
def _motion_allowed_on_the_fake_robot(allow_motion: None) -> None:
    """Every behaviour test drives `m3lab fake robot`: motion is allowed for it."""
