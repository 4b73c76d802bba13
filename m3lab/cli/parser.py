"""The argument parser every m3lab command uses: one-line errors, and arguments added on demand.

`m3lab --help` needs only each command's name and summary. A command whose arguments need a
heavy library (a default from the simulator, a simulator's own options) adds them in a function
given to `defer`; it runs once, just before that parser parses or prints its help, so building
the whole parser stays cheap.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator

EXIT_USAGE = 2


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line naming the fix, not the whole usage.

    argparse prints the usage block before its error; at the testbed the line that says what
    was wrong is what matters, and `--help` is one flag away. Subcommand parsers inherit this
    class, because `add_subparsers` makes them of the parent's type.
    """

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self._deferred: list[Callable[[argparse.ArgumentParser], None]] = []

    def defer(self, add_arguments: Callable[[argparse.ArgumentParser], None]) -> None:
        """Run `add_arguments(self)` only when this parser is used (parsed or its help shown)."""
        self._deferred.append(add_arguments)

    def complete(self) -> None:
        """Add every deferred argument now."""
        while self._deferred:
            self._deferred.pop(0)(self)

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def, override]
        self.complete()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self.complete()
        return super().format_help()

    def format_usage(self) -> str:
        self.complete()
        return super().format_usage()

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def walk(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """`parser` and every nested subcommand parser, with their deferred arguments added."""
    if isinstance(parser, OneLineErrorParser):
        parser.complete()
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):  # aliases map to the same parser
                yield from walk(sub)
