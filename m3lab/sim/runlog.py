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
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import m3lab
from m3lab.errors import ConfigError
from m3lab.sim.engine import RunTrace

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
        messages = [{"kind": "message", **entry} for entry in trace.log]
        placements = [{"kind": "placement", "robot": p.robot, "tile": p.tile, "start": p.start, "end": p.end,
                       "planned_owner": trace.initial_owner[p.tile]}
                      for p in sorted(trace.placements, key=lambda p: (p.start, p.robot))]
        return cls(settings, m3lab.__version__, messages, placements, dict(result))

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


def _require(line: dict, keys: tuple[str, ...], where: str) -> None:
    missing = [k for k in keys if k not in line]
    if missing:
        raise ConfigError(f"{where}: {line.get('kind')} line without {', '.join(missing)}")


def _short(line: dict) -> str:
    return json.dumps({k: v for k, v in line.items() if k != "kind"})
