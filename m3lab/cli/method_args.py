"""Command-line options that choose the trading method, shared by `m3lab sim` and `m3lab team`."""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import positive_int
from m3lab.errors import ConfigError

if TYPE_CHECKING:
    from m3lab.coordinator.agent import AgentSettings


def add_method_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.coordinator.methods import DEFAULT_METHOD, METHODS

    p.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD,
                   help="m3lab: the paper's trading with splits, asks for tiles that others wait on, and placements "
                        "told two at a time (default); "
                        "paper: the paper's method as written")
    p.add_argument("--split", action=argparse.BooleanOptionalAction, default=None,
                   help="idle robots may split off a subtree with its own root (type 9); default: as --method says")
    p.add_argument("--built-batch", type=positive_int, default=None, metavar="K",
                   help="tell N1 neighbours of placements K at a time, supports of their tiles at once "
                        "(the paper: 1; m3lab: 2)")


def agent_settings(args: argparse.Namespace, base: AgentSettings | None = None) -> AgentSettings:
    """The method's settings with --split / --built-batch applied on top, checked."""
    from m3lab.coordinator.methods import method_settings

    settings = method_settings(args.method, base)
    if args.split is not None:
        settings = replace(settings, split=args.split)
    if args.built_batch is not None:
        if args.built_batch < 1:
            raise ConfigError(f"--built-batch {args.built_batch}: need at least 1")
        settings = replace(settings, built_batch=args.built_batch)
    return settings


def describe_method(settings: AgentSettings) -> str:
    """A short label, e.g. 'trading + split + asks, notices by 2'."""
    label = "trading + split" if settings.split else "trading"
    if settings.split and settings.steal_urgent:
        label += " + asks"
    if settings.built_batch > 1:
        label += f", notices by {settings.built_batch}"
    return label
