"""-v / -q and M3LAB_LOG_LEVEL set the one logging configuration; diagnostics are one line on stderr."""

from __future__ import annotations

import logging

import pytest

from m3lab.cli.main import log_level, main


@pytest.mark.parametrize(("env", "verbose", "quiet", "level"), [
    ({}, 0, 0, logging.WARNING),
    ({}, 1, 0, logging.INFO),
    ({}, 2, 0, logging.DEBUG),
    ({}, 5, 0, logging.DEBUG),
    ({}, 0, 1, logging.ERROR),
    ({"M3LAB_LOG_LEVEL": "debug"}, 0, 0, logging.DEBUG),
    ({"M3LAB_LOG_LEVEL": "INFO"}, 0, 1, logging.WARNING),
])
def test_level_from_flags_and_environment(env: dict, verbose: int, quiet: int, level: int) -> None:
    assert log_level(verbose, quiet, env) == level


def test_a_bad_level_name_is_one_line_and_exit_2(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    monkeypatch.setenv("M3LAB_LOG_LEVEL", "LOUD")
    assert main(["plan", "--structure", "cube:2", "--robots", "2", "--json"]) == 2
    err = capsys.readouterr().err
    assert "M3LAB_LOG_LEVEL" in err and err.count("\n") == 1


def test_verbose_flag_reaches_the_library_loggers(capsys: pytest.CaptureFixture) -> None:
    assert main(["-v", "plan", "--structure", "cube:2", "--robots", "2", "--json"]) == 0
    logging.getLogger("m3lab.test").info("seen at -v")
    assert "INFO m3lab.test: seen at -v" in capsys.readouterr().err
    assert main(["-q", "plan", "--structure", "cube:2", "--robots", "2", "--json"]) == 0
    logging.getLogger("m3lab.test").warning("hidden at -q")
    assert "hidden at -q" not in capsys.readouterr().err
