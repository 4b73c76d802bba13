"""Run logs of `m3lab sim --log`: every delivered message and every placement, one JSON object a line.

A log opens with the run's settings, so `m3lab replay` can run the same simulation again and
check, line by line, that this version of m3lab does exactly what the log says it did (runs are
deterministic per seed). The lines, in order:

- `{"kind": "run", "log_version": 1, "m3lab": "<version>", "settings": {...}}`: the `m3lab sim`
  options that made the run;
- `{"kind": "message", "t": s, "src", "dst", "type", "seq", "data"}`: each delivery, in time order;
- `{"kind": "placement", "robot", "tile", "start", "end", "planned_owner"}`: each placement, by
  start time, with the robot the preplan gave the tile to;
- `{"kind": "summary", ...}`: the result dict of `m3lab sim --json`.

`m3lab team --log` writes the same lines for a run in wall time over Zenoh; its settings say
`"runner": "team"`, and its times are seconds of wall time on the team's one clock. Such a run
cannot be repeated exactly, so what `m3lab replay --verify` checks of it is `check_placements`.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import m3lab
from m3lab.errors import ConfigError
from m3lab.sim.engine import RunTrace
from m3lab.structure.model import Structure

LOG_VERSION = 1
#: summary keys that measure the machine, not the run: never compared
UNREPEATABLE = frozenset({"sim_wall_s", "version"})
MESSAGE_KEYS = ("t", "src", "dst", "type", "seq", "data")
PLACEMENT_KEYS = ("robot", "tile", "start", "end", "planned_owner")


@dataclass
class RunLog:
    settings: dict
    m3lab_version: str = ""
    messages: list[dict] = field(default_factory=list)
    placements: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)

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
        messages = [{"kind": "message", **entry} for entry in deliveries]
        misses = set(missed)
        lines = sorted(({"kind": "placement", "robot": robot, "tile": tile, "start": start, "end": end,
                         "planned_owner": planned_owner[tile], **({"left_no_tile": True} if (tile, start) in misses else {})}
                        for robot, tile, start, end in placements),
                       key=lambda p: (p["start"], p["robot"]))
        return cls(settings, m3lab.__version__, messages, lines, dict(result))

    def lines(self) -> list[dict]:
        head = {"kind": "run", "log_version": LOG_VERSION, "m3lab": self.m3lab_version, "settings": self.settings}
        return [head, *self.messages, *self.placements, {"kind": "summary", **self.summary}]

    def write(self, path: Path) -> None:
        """Write a new file; an existing log is never overwritten."""
        with open(path, "x") as fh:
            for line in self.lines():
                fh.write(json.dumps(line) + "\n")

    def messages_by_type(self) -> dict[int, int]:
        return dict(sorted(Counter(int(m["type"]) for m in self.messages).items()))


def read_run_log(path: Path) -> RunLog:
    """Parse a run log; a missing file, a line that is not JSON or a line of the wrong shape is a
    ConfigError naming the file and the line."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the log ({exc.strerror or exc})") from None
    log: RunLog | None = None
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        where = f"{path} line {number}"
        try:
            line = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{where}: not JSON ({exc.msg})") from None
        kind = line.get("kind") if isinstance(line, dict) else None
        if log is None:
            if kind != "run" or not isinstance(line.get("settings"), dict):
                raise ConfigError(f"{where}: a run log starts with its settings "
                                  "(written by `m3lab sim --log` since log version 1)")
            if line.get("log_version") != LOG_VERSION:
                raise ConfigError(f"{where}: log version {line.get('log_version')!r}, this m3lab reads {LOG_VERSION}")
            log = RunLog(line["settings"], str(line.get("m3lab", "")))
        elif kind == "message":
            _require(line, MESSAGE_KEYS, where)
            log.messages.append(line)
        elif kind == "placement":
            _require(line, PLACEMENT_KEYS, where)
            log.placements.append(line)
        elif kind == "summary":
            log.summary = {k: v for k, v in line.items() if k != "kind"}
        else:
            raise ConfigError(f"{where}: unknown line kind {kind!r}")
    if log is None:
        raise ConfigError(f"{path}: empty, not a run log")
    return log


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
    twice = sorted(t for t, ps in placed.items() if len(ps) > 1)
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
    for robot in sorted({int(p["robot"]) for p in log.placements}):
        mine = sorted((p for p in log.placements if p["robot"] == robot), key=lambda p: p["start"])
        overlaps = [f"{a['tile']} and {b['tile']}" for a, b in zip(mine, mine[1:]) if b["start"] < a["end"] - tolerance_s]
        if overlaps:
            problems.append(f"robot {robot} placed two tiles at once: {_some(overlaps)}")
    return problems


def _some(items: list, shown: int = 5) -> str:
    head = ", ".join(str(x) for x in items[:shown])
    return head + (f" and {len(items) - shown} more" if len(items) > shown else "")


def _require(line: dict, keys: tuple[str, ...], where: str) -> None:
    missing = [k for k in keys if k not in line]
    if missing:
        raise ConfigError(f"{where}: {line.get('kind')} line without {', '.join(missing)}")


def _short(line: dict) -> str:
    return json.dumps({k: v for k, v in line.items() if k != "kind"})
