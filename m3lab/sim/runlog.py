"""Run logs of `m3lab sim --log`: every delivered message and every placement, one JSON object a line.

A log opens with the run's settings, so `m3lab replay` can run the same simulation again and
check, line by line, that this version of m3lab does exactly what the log says it did (runs are
deterministic per seed). The lines, in order:

- `{"kind": "run", "log_version": 1, "m3lab": "<version>", "settings": {...}}`: the `m3lab sim`
  options that made the run;
- `{"kind": "message", "t": s, "src", "dst", "type", "seq", "data"}`: each delivery, in time order;
- `{"kind": "placement", "robot", "tile", "start", "end", "planned_owner"}`: each placement, by
  start time, with the robot the preplan gave the tile to;
- on a lab (`m3lab run`), `{"kind": "zone", "robot", "zone", "asked", "held"}` as a robot gets a
  zone it reserves, and `{"kind": "scan", "robot", "tiles", "start", "end"}` as a scan ends;
- `{"kind": "summary", ...}`: the result dict of `m3lab sim --json`, the last line.

The lines are written as the run goes (`RunLogWriter`), each one flushed, so a run killed at any
moment leaves a log that is valid up to its last complete line; such a log has no summary, and
`m3lab replay` says the run was cut short. Placements are written when they end and read back
in order of start. Robots are named by their ids (strings, docs/conventions.md); a log of an
older m3lab, with robots as indices from 0, still reads. The lines are declared in
m3lab/schema/runlog.py (docs/config/runlog.md).

`m3lab team --log` writes the same lines for a run in wall time over Zenoh; its settings say
`"runner": "team"`, and its times are seconds of wall time on the team's one clock. Such a run
cannot be repeated exactly, so what `m3lab replay --verify` checks of it is `check_placements`.
`m3lab run --log` writes them for a lab's robot processes (`"runner": "lab"`, robots by the lab
file's ids, which its settings list); `m3lab run --resume` appends to the log of the run it
goes on with (`RunLogWriter.resume`).
"""

from __future__ import annotations

import io
import json
import math
import threading
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import m3lab
from m3lab.config import decode_text, validate
from m3lab.errors import ConfigError
from m3lab.ids import RobotIds
from m3lab.sim.engine import RunTrace
from m3lab.structure.model import Structure

LOG_VERSION = 1
#: RunLogWriter's `flag` that appends to an existing log (RunLogWriter.resume)
APPEND = "append"
#: summary keys that measure the machine, not the run: never compared
UNREPEATABLE = frozenset({"sim_wall_s", "version"})
#: how a log names the broadcast destinations (m3lab.coordinator.messages.BROADCAST_START / _END)
BROADCAST_NAMES = {-1: "broadcast_start", -2: "broadcast_end"}


def ids_of(settings: dict) -> RobotIds:
    """The robots' ids of a run: a lab run's own (`robot_ids`), else "1".."N" and "scanner"."""
    named = settings.get("robot_ids")
    if isinstance(named, dict):
        return RobotIds.from_names(named["assembly"], named["scanner"])
    return RobotIds.default(int(settings["robots"]))


def robot_ref(ids: RobotIds, index: int) -> str:
    """A robot index (or a broadcast destination) as a log names it."""
    return BROADCAST_NAMES.get(index) or ids.name(index)


def message_line(ids: RobotIds, entry: dict) -> dict:
    """A delivery `{"t", "src", "dst", "type", "seq", "data"}` (indices) as a log line."""
    return {"kind": "message", **entry, "src": robot_ref(ids, entry["src"]), "dst": robot_ref(ids, entry["dst"])}


def placement_line(ids: RobotIds, robot: int, tile: int, start: float, end: float, planned_owner: int,
                   left_no_tile: bool = False) -> dict:
    return {"kind": "placement", "robot": ids.name(robot), "tile": tile, "start": start, "end": end,
            "planned_owner": ids.name(planned_owner), **({"left_no_tile": True} if left_no_tile else {})}


def _by_start(placements: list[dict]) -> list[dict]:
    return sorted(placements, key=lambda p: (p["start"], str(p["robot"])))


@dataclass
class RunLog:
    settings: dict
    m3lab_version: str = ""
    messages: list[dict] = field(default_factory=list)
    placements: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    #: a lab run's zone and scan lines (ZoneLine, ScanLine), in the order written
    zones: list[dict] = field(default_factory=list)
    scans: list[dict] = field(default_factory=list)
    #: False for a log without its summary line: the run was cut short
    complete: bool = True

    @property
    def ids(self) -> RobotIds:
        return ids_of(self.settings)

    @classmethod
    def of(cls, settings: dict, result: dict, trace: RunTrace) -> "RunLog":
        return cls.recorded(settings, result, trace.log, ((p.robot, p.tile, p.start, p.end) for p in trace.placements),
                            trace.initial_owner)

    @classmethod
    def recorded(cls, settings: dict, result: dict, deliveries: Iterable[dict],
                 placements: Iterable[tuple[int, int, float, float]], planned_owner: dict[int, int],
                 missed: Iterable[tuple[int, float]] = ()) -> "RunLog":
        """A log from deliveries (`{"t", "src", "dst", "type", "seq", "data"}`) and placements
        (robot, tile, start, end) in any order: the simulator's or a Zenoh team's. `missed` names
        the placements, by (tile, start), that left no tile (error correction)."""
        ids = RobotIds.default(int(settings["robots"]))
        messages = [message_line(ids, entry) for entry in deliveries]
        misses = set(missed)
        lines = _by_start([placement_line(ids, robot, tile, start, end, planned_owner[tile], (tile, start) in misses)
                           for robot, tile, start, end in placements])
        return cls(settings, m3lab.__version__, messages, lines, finite_json(dict(result)))

    def head(self) -> dict:
        return {"kind": "run", "log_version": LOG_VERSION, "m3lab": self.m3lab_version, "settings": self.settings}

    def lines(self) -> list[dict]:
        return [self.head(), *self.messages, *self.placements, {"kind": "summary", **self.summary}]

    def last_time_s(self) -> float:
        """The last time the log names (a delivery, a placement's end)."""
        return max([m["t"] for m in self.messages] + [p["end"] for p in self.placements], default=0.0)

    def messages_by_type(self) -> dict[int, int]:
        return dict(sorted(Counter(int(m["type"]) for m in self.messages).items()))


class RunLogWriter:
    """A run log written as the run goes: opened (and checked) before the run starts, each line
    flushed as it is written, so a kill at any moment loses at most the line being written.

    Thread-safe: a team's robots log from their own threads.
    """

    def __init__(self, path: str | Path | None, settings: dict, *, overwrite: bool = False, flag: str = "--log") -> None:
        """`path` None keeps the lines in memory (`text()`): what `m3lab replay --verify` compares."""
        from m3lab.cli.paths import prepare_output

        self.ids = ids_of(settings)
        self._lock = threading.Lock()
        self._lines = 0
        if path is not None and flag == APPEND:  # `resume`: the log exists and goes on
            self.path = Path(path)
            mode = "a"
        else:
            self.path = None if path is None else prepare_output(path, overwrite=overwrite, flag=flag)
            mode = "w" if overwrite else "x"
        try:
            self._out: IO[str] = io.StringIO() if self.path is None else open(self.path, mode, encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{flag} {self.path}: cannot write it ({exc.strerror or exc})") from None
        if mode != "a":
            self._write({"kind": "run", "log_version": LOG_VERSION, "m3lab": m3lab.__version__, "settings": settings})

    @classmethod
    def resume(cls, path: str | Path) -> tuple["RunLogWriter", "RunLog"]:
        """The writer that goes on with the log of a run cut short (stopped, estopped, killed), and
        what it holds. A log with its summary line is refused (that run ended); a last line torn by
        a kill is cut off first, so the appended lines start on a line of their own."""
        path = Path(path)
        log = read_run_log(path)
        if log.complete:
            raise ConfigError(f"--log {path}: that run ended (the log has its summary line); nothing to resume")
        raw = path.read_bytes()
        if raw and not raw.endswith(b"\n"):
            with open(path, "r+b") as f:
                f.truncate(raw.rfind(b"\n") + 1)
        return cls(path, log.settings, flag=APPEND), log

    def line(self, line: dict) -> None:
        """A message or placement line already in the log's terms (robots by id), checked by the caller."""
        self._write(line)

    def _write(self, line: dict) -> None:
        text = json.dumps(line, allow_nan=False) + "\n"
        with self._lock:
            if not self._out.closed:
                self._out.write(text)
                self._out.flush()
                self._lines += 1

    def message(self, entry: dict) -> None:
        """A delivery `{"t", "src", "dst", "type", "seq", "data"}`, robots as indices."""
        self._write(message_line(self.ids, entry))

    def placement(self, robot: int, tile: int, start: float, end: float, planned_owner: int,
                  left_no_tile: bool = False) -> None:
        self._write(placement_line(self.ids, robot, tile, start, end, planned_owner, left_no_tile))

    def summary(self, result: dict) -> None:
        """The result: the last line, which says the run ended."""
        self._write({"kind": "summary", **finite_json(result)})

    def discard_if_unused(self) -> None:
        """Remove a log that holds only its settings line: bad input stopped the run before it began,
        and the same command, corrected, should not find the file in its way."""
        with self._lock:
            if self.path is not None and self._lines == 1:
                self._out.close()
                self.path.unlink(missing_ok=True)

    def text(self) -> str:
        """The lines so far, for a log kept in memory."""
        assert isinstance(self._out, io.StringIO)
        return self._out.getvalue()

    def close(self) -> None:
        with self._lock:
            if self.path is not None:
                self._out.close()

    def __enter__(self) -> "RunLogWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def finite_json(value: Any) -> Any:
    """`value` with every non-finite float as None: JSON has no NaN, and a log stays JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def read_run_log(path: Path) -> RunLog:
    """Parse a run log. A missing file, a line that is not JSON (NaN included) or a line of the
    wrong shape is a ConfigError naming the file and the line; a last line cut in the middle (a
    kill while it was written) is left out. A log without a summary line has `complete` False."""
    try:
        raw_bytes = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the log ({exc.strerror or exc})") from None
    return parse_run_log(decode_text(raw_bytes, path, "run log"), str(path))


def parse_run_log(text: str, path: str) -> RunLog:
    """The lines of a run log (see read_run_log); `path` names it in errors."""
    from m3lab.schema.runlog import SETTINGS_BY_RUNNER, BodyLine, HeadLine, SimSettings

    raw_lines = text.split("\n")
    torn = raw_lines[-1] if raw_lines[-1].strip() else None  # no newline after it: written when killed
    log: RunLog | None = None
    ids: RobotIds | None = None
    summary = None
    for number, raw in enumerate(raw_lines[:-1], start=1):
        if not raw.strip():
            continue
        where = f"{path} line {number}"
        if summary is not None:
            raise ConfigError(f"{where}: a line after the summary line")
        try:
            line = json.loads(raw, parse_constant=_not_json)
        except (json.JSONDecodeError, ValueError) as exc:
            raise ConfigError(f"{where}: not JSON ({getattr(exc, 'msg', exc)})") from None
        kind = line.get("kind") if isinstance(line, dict) else None
        if log is None:
            if kind != "run":
                raise ConfigError(f"{where}: a run log starts with its settings "
                                  "(written by `m3lab sim --log` since log version 1)")
            head = validate(line, HeadLine, where)
            if head.log_version != LOG_VERSION:
                raise ConfigError(f"{where}: log version {head.log_version!r}, this m3lab reads {LOG_VERSION}")
            schema = SETTINGS_BY_RUNNER.get(head.settings.get("runner"), SimSettings)
            validate(head.settings, schema, f"{where}: settings")
            log = RunLog(head.settings, head.m3lab)
            ids = log.ids
        elif kind == "summary":
            summary = {k: v for k, v in line.items() if k != "kind"}
        else:
            validate(line, BodyLine, where)
            try:
                _named(line, ids)
            except ValueError as exc:
                raise ConfigError(f"{where}: {exc}") from None
            {"message": log.messages, "placement": log.placements, "zone": log.zones,
             "scan": log.scans}[kind].append(line)
    if log is None:
        raise ConfigError(f"{path}: empty, not a run log" if torn is None else f"{path} line 1: not a complete line")
    log.messages.sort(key=lambda m: m["t"])
    log.placements = _by_start(log.placements)
    log.complete = summary is not None
    log.summary = summary or {}
    return log


def _not_json(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _named(line: dict, ids: RobotIds) -> None:
    """Robots of a log before string ids (indices from 0) named by their ids, in place."""
    for key in ("src", "dst", "robot", "planned_owner"):
        if isinstance(line.get(key), int):
            line[key] = BROADCAST_NAMES.get(line[key]) or ids.name(line[key])


def first_difference(logged: RunLog, replayed: RunLog) -> str | None:
    """Where two logs of the same settings part, in words; None when they agree everywhere."""
    for name, a, b in (("message", logged.messages, replayed.messages),
                       ("placement", logged.placements, replayed.placements)):
        for i, (x, y) in enumerate(zip(a, b), start=1):
            if x != y:
                return f"{name} {i} differs: logged {_short(x)}, replayed {_short(y)}"
        if len(a) != len(b):
            return f"{len(a)} {name}s logged, {len(b)} replayed"
    keys = (set(logged.summary) | set(replayed.summary)) - UNREPEATABLE
    for key in sorted(keys):
        if logged.summary.get(key) != replayed.summary.get(key):
            return f"summary {key!r} differs: logged {logged.summary.get(key)!r}, replayed {replayed.summary.get(key)!r}"
    return None


def check_placements(log: RunLog, structure: Structure, tolerance_s: float = 1e-6) -> list[str]:
    """What a log's placements show wrong, in words: a tile never placed or placed twice, a tile
    started before one of its supports was in place, a robot placing two tiles at once. A
    placement that left no tile (`left_no_tile`, error correction) places nothing."""
    problems: list[str] = []
    placed: dict[int, list[dict]] = {}
    for p in log.placements:
        if not p.get("left_no_tile"):
            placed.setdefault(int(p["tile"]), []).append(p)
    to_build = set(structure.to_build())
    missing = sorted(to_build - set(placed))
    if missing:
        problems.append(f"{len(missing)} tiles never placed: {_some(missing)}")
    found = _found_missing(log)
    twice = sorted(t for t, ps in placed.items() if len(ps) > 1 and not _rebuilds(ps, found.get(t, [])))
    if twice:
        problems.append(f"{len(twice)} tiles placed more than once: {_some(twice)}")
    unknown = sorted(set(placed) - to_build)
    if unknown:
        problems.append(f"{len(unknown)} placements of tiles the structure does not build: {_some(unknown)}")
    early = []
    for tile, ps in sorted(placed.items()):
        if tile not in to_build:
            continue
        for s in structure.constraint_graph.predecessors(tile):
            if s in structure.prebuilt:
                continue
            support_end = min((q["end"] for q in placed.get(s, [])), default=None)
            if support_end is None or ps[0]["start"] < support_end - tolerance_s:
                early.append(f"{tile} before {s}")
    if early:
        problems.append(f"{len(early)} placements started before a support was in place: {_some(early)}")
    for robot in sorted({str(p["robot"]) for p in log.placements}):
        mine = sorted((p for p in log.placements if p["robot"] == robot), key=lambda p: p["start"])
        overlaps = [f"{a['tile']} and {b['tile']}" for a, b in zip(mine, mine[1:]) if b["start"] < a["end"] - tolerance_s]
        if overlaps:
            problems.append(f"robot {robot} placed two tiles at once: {_some(overlaps)}")
    return problems


def _found_missing(log: RunLog) -> dict[int, list[float]]:
    """When the scanning robot announced each tile missing (type 13 deliveries), by tile."""
    from m3lab.coordinator.messages import MsgType

    found: dict[int, list[float]] = {}
    for m in log.messages:
        if int(m["type"]) == MsgType.MISSING and m["data"]:
            found.setdefault(int(m["data"][0]), []).append(float(m["t"]))
    return found


def _rebuilds(placements: list[dict], found_at: list[float]) -> bool:
    """Whether each placement of a tile after its first follows an announcement that it was missing
    (a tile that fell, or was taken away, is rebuilt: on a real lab no robot knows at once that a
    placement left no tile, the scanning robot's inspection finds it)."""
    ordered = sorted(placements, key=lambda p: p["start"])
    return all(any(a["end"] <= t <= b["start"] for t in found_at) for a, b in zip(ordered, ordered[1:]))


def _some(items: list, shown: int = 5) -> str:
    head = ", ".join(str(x) for x in items[:shown])
    return head + (f" and {len(items) - shown} more" if len(items) > shown else "")


def _short(line: dict) -> str:
    return json.dumps({k: v for k, v in line.items() if k != "kind"})
