"""A big structure says how long it takes to build before it starts (cube:100 was silent for minutes)."""

from __future__ import annotations

import logging

import pytest

from m3lab.structure import loader


def test_a_big_cube_announces_its_build_time(monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(loader, "BIG_STRUCTURE", 27)
    with caplog.at_level(logging.WARNING, logger="m3lab.structure.loader"):
        structure = loader.load_structure("cube:3")
    assert structure.size == 27
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and lines[0].startswith("cube:3: 27 tiles: building its graphs and checking them takes about")


def test_a_small_cube_says_nothing(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="m3lab.structure.loader"):
        loader.load_structure("cube:3")
    assert not caplog.records
