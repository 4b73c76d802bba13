"""The `m3lab` entry point.

Subcommands are discovered from `m3lab.cli.commands`: each module there has a
`register(subparsers)` that adds its parser and sets `func(args) -> int`. A user's mistake
raises an M3labError; it is printed as one line and the process exits with code 2.
Diagnostics go through the standard `logging`, configured here once: WARNING and above by
default, `-v` for INFO, `-vv` for DEBUG, `-q` for errors only, or M3LAB_LOG_LEVEL.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Sequence

import m3lab
from m3lab.cli import commands
from m3lab.cli.parser import EXIT_USAGE, OneLineErrorParser
from m3lab.errors import M3labError

__all__ = ["EXIT_USAGE", "OneLineErrorParser", "build_parser", "main"]


class VersionAction(argparse.Action):
    """`--version`, reading the installed version only when asked (see m3lab.__getattr__)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):  # type: ignore[no-untyped-def]
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[no-untyped-def]
        parser.exit(message=f"m3lab {m3lab.__version__}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="m3lab",
        description="Lab controller for the M3 multi-robot assembly testbed.",
    )
    parser.add_argument("--version", action=VersionAction, help="show m3lab's version and exit")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more diagnostics on stderr: -v for INFO, -vv for DEBUG (default: $M3LAB_LOG_LEVEL or WARNING)")
    parser.add_argument("-q", "--quiet", action="count", default=0,
                        help="fewer diagnostics: errors only")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")
LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


def log_level(verbose: int, quiet: int, environ: dict[str, str] | os._Environ = os.environ) -> int:
    """The level -v/-q ask for, counted from M3LAB_LOG_LEVEL (default WARNING); a bad name is one line."""
    name = environ.get("M3LAB_LOG_LEVEL", "WARNING").strip().upper() or "WARNING"
    if name not in LEVELS:
        raise M3labError(f"M3LAB_LOG_LEVEL={name!r}: expected one of {', '.join(LEVELS)}")
    index = LEVELS.index(name) - verbose + quiet
    return getattr(logging, LEVELS[min(max(index, 0), len(LEVELS) - 1)])


def configure_logging(level: int) -> None:
    """One handler on stderr, one line per diagnostic; called once, by main."""
    logging.basicConfig(level=level, format=LOG_FORMAT, stream=sys.stderr, force=True)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version, or a usage error already printed as one line
        return stop.code if isinstance(stop.code, int) else EXIT_USAGE
    try:
        configure_logging(log_level(args.verbose, args.quiet))
    except M3labError as exc:
        print(f"m3lab: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except M3labError as exc:
        print(f"m3lab {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"m3lab {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `m3lab ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
