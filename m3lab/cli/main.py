"""The `m3lab` entry point.

Subcommands are discovered from `m3lab.cli.commands`: each module there has a
`register(subparsers)` that adds its parser and sets `func(args) -> int`. A user's mistake
raises an M3labError; it is printed as one line and the process exits with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

import m3lab
from m3lab.cli import commands
from m3lab.errors import M3labError

EXIT_USAGE = 2


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line naming the fix, not the whole usage.

    argparse prints the usage block before its error; at the testbed the line that says what
    was wrong is what matters, and `--help` is one flag away. Subcommand parsers inherit this
    class, because `add_subparsers` makes them of the parent's type.
    """

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="m3lab",
        description="Lab controller for the M3 multi-robot assembly testbed.",
    )
    parser.add_argument("--version", action="version", version=f"m3lab {m3lab.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version, or a usage error already printed as one line
        return stop.code if isinstance(stop.code, int) else EXIT_USAGE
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
