"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """`../shared` beside the repository; skipped when absent, except under CI=true."""
    if not SHARED.is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{SHARED} is missing: CI must have shared/ beside the clone")
        pytest.skip(f"{SHARED} is absent")
    return SHARED


@pytest.fixture(scope="session")
def recordings_dir(shared_dir: Path) -> Path:
    path = shared_dir / "recordings"
    if not path.is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{path} is missing")
        pytest.skip(f"{path} is absent")
    return path


@pytest.fixture
def allow_motion(monkeypatch: pytest.MonkeyPatch) -> None:
    """M3LAB_ALLOW_MOTION=1 for a test that moves the simulated devices of `m3lab fake` (and the
    subprocesses it starts); never for the contract tests, which may run on real hardware."""
    monkeypatch.setenv("M3LAB_ALLOW_MOTION", "1")
