"""Checked YAML loading: every problem names the file and the key path."""

from __future__ import annotations

import math

from pathlib import Path
from typing import Any

import yaml

from m3lab.errors import ConfigError


def load_yaml(path: str | Path, what: str = "config") -> Any:
    """Read a YAML file, turning every I/O and syntax problem into a ConfigError."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{what} file not found: {p}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} file {p}: {exc.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{p}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def require(mapping: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    """Return mapping[key], checking that it exists and has the expected type."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        raise ConfigError(f"{where}: missing key '{key}'")
    value = mapping[key]
    if not isinstance(value, kind) or isinstance(value, bool) and bool not in _as_tuple(kind):
        names = "/".join(t.__name__ for t in _as_tuple(kind))
        raise ConfigError(f"{where}.{key}: expected {names}, got {type(value).__name__} {value!r}")
    return value


def number_list(value: Any, length: int | None, where: str) -> list[float]:
    """Check a list of numbers (optionally of a fixed length) and return it as floats."""
    if not isinstance(value, (list, tuple)) or any(
        isinstance(v, bool) or not isinstance(v, (int, float)) for v in value
    ):
        raise ConfigError(f"{where}: expected a list of numbers, got {value!r}")
    if length is not None and len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    return [float(v) for v in value]


def _as_tuple(kind: type | tuple[type, ...]) -> tuple[type, ...]:
    return kind if isinstance(kind, tuple) else (kind,)


def parse_pose2d(text: str, what: str) -> tuple[float, float, float]:
    """`X,Y,YAW` (metres, radians) from a command line; a ConfigError naming `what` otherwise."""
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected X,Y,YAW in metres and radians, e.g. 0.12,0,0") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise ConfigError(f"{what} {text!r}: every value must be finite")
    return x, y, yaw
