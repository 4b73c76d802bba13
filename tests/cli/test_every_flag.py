"""Every numeric flag of every command refuses NaN, inf and a word with one line and exit 2.

The flags are found by walking the parser, so a new numeric flag is covered the day it is added;
one whose type is a bare int or float (NaN and inf would pass) fails here.
"""

from __future__ import annotations

import argparse

import pytest

from m3lab.cli import argtypes
from m3lab.cli.main import build_parser
import contextlib
import io

NUMERIC = (int, float)


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    parser.complete()  # the arguments a command adds only when it is used (m3lab.cli.parser.defer)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, (*path, name))
    yield path, parser


def numeric_flags() -> list[tuple[tuple[str, ...], str, object]]:
    out = []
    for path, parser in _commands(build_parser()):
        for action in parser._actions:
            if action.option_strings and action.type is not None and not action.choices and (
                    action.type in NUMERIC or getattr(action.type, "__module__", "") == argtypes.__name__
                    or getattr(action.type, "__name__", "") in ("probability", "positive_int")):
                out.append((path, action.option_strings[-1], action.type))
    return out


FLAGS = numeric_flags()
PARSER = build_parser()


def parse(argv: list[str]) -> tuple[object, str]:
    """(exit code, stderr) of parsing argv with the one parser (what main does first)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            PARSER.parse_args(argv)
            code = 0
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


def test_the_walk_finds_the_flags_the_issue_names():
    names = {(" ".join(p), f) for p, f, _ in FLAGS}
    for want in [("sim", "--latency"), ("sim", "--jitter"), ("sim", "--rto"), ("sim", "--trigger-factor"),
                 ("sim", "--seed"), ("team", "--speedup"), ("team", "--port"), ("team", "--seed")]:
        assert want in names


@pytest.mark.parametrize("path, flag, kind", FLAGS, ids=[f"{' '.join(p)} {f}" for p, f, _ in FLAGS])
def test_every_numeric_flag_is_checked(path, flag, kind):
    assert kind not in NUMERIC, f"m3lab {' '.join(path)} {flag}: type={kind.__name__} lets NaN and inf through; " \
                                "use m3lab.cli.argtypes"
    for bad in ("nan", "inf", "-inf", "many", "1e400"):
        code, err = parse([*path, f"{flag}={bad}"])
        assert code == 2 and "Traceback" not in err, (bad, err)
        assert len(err.strip().splitlines()) == 1 and flag in err, (bad, err)
