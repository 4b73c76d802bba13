"""argparse `type=` checks for numbers: finite and in range, or one line naming the flag.

argparse turns a ValueError or ArgumentTypeError from a type function into the parser's
one-line usage error (exit 2), so every numeric flag is checked before any work starts.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _number(text: str, kind: type) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole number' if kind is int else 'number'}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def bounded(kind: type = float, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False) -> Callable[[str], float | int]:
    """A type function for a finite number within [lo, hi] (open ends where asked)."""

    def check(text: str) -> float | int:
        value = _number(text, kind)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise argparse.ArgumentTypeError(f"{text} must be {'>' if lo_open else '>='} {lo}")
        if hi is not None and (value > hi or (hi_open and value == hi)):
            raise argparse.ArgumentTypeError(f"{text} must be {'<' if hi_open else '<='} {hi}")
        return value

    check.__name__ = kind.__name__  # argparse names the type in "invalid <name> value"
    return check


#: common checks, by what the flag means
finite_float = bounded(float)
positive_float = bounded(float, lo=0.0, lo_open=True)
nonnegative_float = bounded(float, lo=0.0)
probability = bounded(float, lo=0.0, hi=1.0)
#: a rate that must leave something through (a loss rate of 1 would never deliver): [0, 1)
rate_below_one = bounded(float, lo=0.0, hi=1.0, hi_open=True)
positive_int = bounded(int, lo=1)
nonnegative_int = bounded(int, lo=0)
seed = bounded(int, lo=0, hi=2**32 - 1)
tcp_port = bounded(int, lo=1, hi=65535)
servo_id = bounded(int, lo=0, hi=253)
wheel_velocity = bounded(int, lo=-500, hi=500)
