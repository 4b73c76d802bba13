"""`m3lab --help` stays fast: no command module imports a heavy library when the parser is built.

Each check runs in a fresh interpreter, since this test process has long imported numpy.
"""

from __future__ import annotations

import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

from m3lab.cli import commands

REPO = Path(__file__).resolve().parents[2]
#: libraries that take tens to hundreds of ms to import: only a command that runs may import them
HEAVY = ("numpy", "matplotlib", "cv2", "open3d", "zenoh", "networkx", "statemachine", "scipy", "freenect",
         "serial", "yaml", "ray")
COMMANDS = sorted(m.name for m in pkgutil.iter_modules(commands.__path__))
#: known offenders, with who fixes them
PENDING: dict[str, str] = {}


def heavy_after(code: str) -> list[str]:
    """The heavy libraries in sys.modules after running `code` in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(h for h in {HEAVY!r} if h in sys.modules))"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True)
    return out.stdout.split()


def registering(names: list[str]) -> str:
    """Code that registers the commands `names` on a fresh parser, as build_parser does."""
    return ("from m3lab.cli.parser import OneLineErrorParser\n"
            "sub = OneLineErrorParser(prog='m3lab').add_subparsers()\n"
            "import importlib\n"
            f"for name in {names!r}:\n"
            "    getattr(importlib.import_module('m3lab.cli.commands.' + name), 'register', lambda sub: None)(sub)")


def test_building_the_parser_imports_no_heavy_library() -> None:
    assert heavy_after(registering([n for n in COMMANDS if n not in PENDING])) == []


def test_a_commands_help_adds_its_deferred_arguments() -> None:
    from m3lab.cli.main import build_parser
    from m3lab.cli.parser import walk

    parser = build_parser()
    sim = next(p for p in walk(parser) if p.prog == "m3lab sim")
    assert "--seed" in sim.format_help()
    args = build_parser().parse_args(["sim", "--structure", "cube:3", "--robots", "2"])
    assert args.seed == 0 and args.func.__name__ == "run_sim"
