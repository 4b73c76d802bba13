"""The one loader of config files: text decoded, YAML bounded, every problem naming file, line and key.

Every YAML or JSON file m3lab reads goes through `read_text` (UTF-8, an error naming the byte
offset) and `load_yaml` / `load_json`. YAML aliases are bounded: a document whose aliases would
expand it to many times its written size (an "alias bomb", which hangs anything that formats
the expanded value) is refused before it is built. `load_config(path, Schema)` checks the data
against its declaration in `m3lab.schema` and names the line of the offending key.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml

from m3lab.errors import ConfigError

T = TypeVar("T")

#: an expanded document may have at most this many nodes per node written, plus the allowance
ALIAS_EXPANSION_FACTOR = 10
ALIAS_EXPANSION_ALLOWANCE = 10_000
#: the longest excerpt of a value an error message shows
SHOWN_CHARS = 60


def read_text(path: str | Path, what: str = "config") -> str:
    """A text file's content as UTF-8; a missing, unreadable or non-UTF-8 file is a ConfigError."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{what} file not found: {p}") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} file {p}: is a directory") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} file {p}: {exc.strerror or exc}") from None
    return decode_text(raw, p, what)


def decode_text(raw: bytes, path: str | Path, what: str = "config") -> str:
    """`raw` as UTF-8; an error names the file and the byte offset of the first bad byte."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{path}: {what} is not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start} (line {line})") from None


@dataclass
class Document:
    """A parsed YAML file: its data and its node tree, which knows the line of every key."""

    path: Path
    data: Any
    root: yaml.Node | None

    def line_of(self, location: str) -> int | None:
        """The 1-based line of `$.a.b[2]` (msgspec's notation) in the file, where YAML gives it."""
        return line_of(self.root, location)


def load_document(path: str | Path, what: str = "config") -> Document:
    """Read, decode and parse a YAML file with its aliases bounded."""
    p = Path(path)
    text = read_text(p, what)
    try:
        loader = yaml.SafeLoader(text)
        try:
            root = loader.get_single_node()
            if root is not None:
                _check_expansion(root, p)
            data = loader.construct_document(root) if root is not None else None
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{p}: invalid YAML{where}: {getattr(exc, 'problem', None) or exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: the YAML nests too deep") from None
    return Document(p, data, root)


def load_yaml(path: str | Path, what: str = "config") -> Any:
    """Read a YAML file, turning every I/O, decoding and syntax problem into a ConfigError."""
    return load_document(path, what).data


def load_json(path: str | Path, what: str = "config") -> Any:
    """Read a JSON file; NaN and Infinity (not JSON) are refused like any syntax error."""
    p = Path(path)
    text = read_text(p, what)
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p} line {exc.lineno}: {what} is not JSON ({exc.msg})") from None
    except ValueError as exc:
        raise ConfigError(f"{p}: {what}: {exc}") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def load_config(path: str | Path, schema: type[T], what: str = "config") -> T:
    """A YAML file checked against its declaration (a `m3lab.schema` Struct)."""
    doc = load_document(path, what)
    return validate(doc.data, schema, str(doc.path), doc)


def validate(data: Any, schema: Any, where: str, doc: Document | None = None) -> Any:
    """`data` converted to `schema`; a ConfigError names `where`, the line (from `doc`) and the key."""
    import msgspec

    try:
        return msgspec.convert(data, schema)
    except msgspec.ValidationError as exc:
        message = str(exc)
        if "[...]" in message:
            message = _name_mapping_key(data, schema, message)
        raise ConfigError(describe_validation_error(message, where, doc)) from None


_AT = re.compile(r"^(?P<msg>.*?)(?: - at `(?P<at>[^`]*)`)?$", re.S)
_UNKNOWN = re.compile(r"unknown field `(?P<key>[^`]*)`")
_MISSING = re.compile(r"missing required field `(?P<key>[^`]*)`")
_WORDS = (("`float | null`", "a number or null"), ("`float`", "a number"), ("`int`", "a whole number"), ("`str`", "a string"), ("`array`", "a list"),
          ("`object`", "a mapping"), ("`bool`", "true or false"), ("`null`", "null"))


def describe_validation_error(message: str, where: str, doc: Document | None = None) -> str:
    """msgspec's `Expected int, got str - at $.a[0].b` as `FILE line N: a[0].b: expected a whole number, got a string`."""
    m = _AT.match(message)
    msg, at = (m.group("msg"), m.group("at") or "$") if m else (message, "$")
    unknown, missing = _UNKNOWN.search(msg), _MISSING.search(msg)
    if unknown:
        at = f"{at}.{unknown.group('key')}"
        msg = "unknown key (a typo? the keys are in docs/config/)"
    elif missing:
        at = f"{at}.{missing.group('key')}"
        msg = "missing key"
    line = doc.line_of(at) if doc is not None else None
    key = at[1:].lstrip(".") or "(top level)"
    for word, plain in _WORDS:
        msg = msg.replace(word, plain)
    if "e+308" in msg:  # the bounds of `Finite`: NaN or inf
        msg = "expected a finite number"
    msg = msg[:1].lower() + msg[1:]
    return f"{where}{f' line {line}' if line else ''}: {key}: {msg.replace('`', '')}"


def _name_mapping_key(data: Any, schema: Any, message: str) -> str:
    """msgspec writes a mapping's key as `[...]`: find it by checking the mapping one key at a time."""
    import copy

    import msgspec

    m = _AT.match(message)
    at = (m.group("at") if m else None) or ""
    head, _, _ = at.partition("[...]")
    parts = _PART.findall(head.removeprefix("$"))
    for key in _walk(data, parts) or {}:
        trial = copy.deepcopy(data)
        mapping = _walk(trial, parts)
        for other in [k for k in mapping if k != key]:
            del mapping[other]
        try:
            msgspec.convert(trial, schema)
        except msgspec.ValidationError as exc:
            if str(exc) == message:
                return message.replace("[...]", f".{key}", 1)
    return message


def _walk(data: Any, parts: list[tuple[str, str]]) -> Any:
    for key, index in parts:
        try:
            data = data[key] if key else data[int(index)]
        except (KeyError, IndexError, TypeError):
            return None
    return data if isinstance(data, dict) else None


_PART = re.compile(r"\.([^.\[]+)|\[(\d+)\]")


def line_of(root: yaml.Node | None, location: str) -> int | None:
    """Follow `$.a.b[2]` through a YAML node tree; the line of the deepest node reached."""
    node, line = root, None
    if node is None:
        return None
    line = node.start_mark.line + 1
    for key, index in _PART.findall(location.removeprefix("$")):
        if isinstance(node, yaml.MappingNode) and key:
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value == key:
                    line, node = k.start_mark.line + 1, v
                    break
            else:
                return line
        elif isinstance(node, yaml.SequenceNode) and index:
            i = int(index)
            if i >= len(node.value):
                return line
            node = node.value[i]
            line = node.start_mark.line + 1
        else:
            return line
    return line


def _check_expansion(root: yaml.Node, path: Path) -> None:
    """Refuse aliases that would expand the document far beyond what is written (or into a cycle)."""
    distinct: set[int] = set()
    sizes: dict[int, int] = {}
    in_progress: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in in_progress:
            raise ConfigError(f"{path} line {node.start_mark.line + 1}: a YAML alias refers to itself")
        in_progress.add(key)
        distinct.add(key)
        if isinstance(node, yaml.MappingNode):
            total = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            total = 1 + sum(size(v) for v in node.value)
        else:
            total = 1
        in_progress.discard(key)
        sizes[key] = total
        return total

    expanded = size(root)
    limit = ALIAS_EXPANSION_FACTOR * len(distinct) + ALIAS_EXPANSION_ALLOWANCE
    if expanded > limit:
        raise ConfigError(f"{path}: YAML aliases expand {len(distinct)} written nodes to {expanded:,} "
                          f"(more than {limit:,}): refused, as an alias bomb would be")


def shown(value: Any) -> str:
    """A value's repr cut to SHOWN_CHARS, for error messages (never a whole expanded value)."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = SHOWN_CHARS
    r.maxlist, r.maxdict, r.maxlevel = 6, 4, 2
    return r.repr(value)


def require(mapping: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    """Return mapping[key], checking that it exists and has the expected type."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        raise ConfigError(f"{where}: missing key '{key}'")
    value = mapping[key]
    if not isinstance(value, kind) or isinstance(value, bool) and bool not in _as_tuple(kind):
        names = "/".join(t.__name__ for t in _as_tuple(kind))
        raise ConfigError(f"{where}.{key}: expected {names}, got {type(value).__name__} {shown(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}.{key}: expected a finite number, got {value}")
    return value


def number_list(value: Any, length: int | None, where: str) -> list[float]:
    """Check a list of finite numbers (optionally of a fixed length) and return it as floats."""
    if not isinstance(value, (list, tuple)) or any(
        isinstance(v, bool) or not isinstance(v, (int, float)) for v in value
    ):
        raise ConfigError(f"{where}: expected a list of numbers, got {shown(value)}")
    if length is not None and len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    if not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{where}: expected finite numbers, got {shown(list(value))}")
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
