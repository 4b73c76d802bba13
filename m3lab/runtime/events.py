"""What a robot process tells the operator in its `Event` records, and how the run log gets it.

A robot sends one Event (m3lab.runtime.control) per run-log line, as it happens, with times on
its own wall clock (`time.time()`, seconds since 1970: the lab's machines keep NTP time):

- `{"kind": "message", "t", "src", "dst", "type", "seq", "data"}`: a message its agent was
  handed (robots by their lab ids); the robot sending the Event is `dst`;
- `{"kind": "placement", "robot", "tile", "start", "end", "planned_owner", "left_no_tile"}`:
  a placement it made, sent when it ends; `left_no_tile` when the robot saw that it did not stand;
- `{"kind": "stats", ...}` (STATS_FIELDS), once, as it finishes: its link's counters, which
  deliveries alone cannot give (acks, retransmissions, what it sent), and the scanning robot's
  findings and awards;
- any other kind (a behaviour's transition, say) is for live views and recordings, not the log.

The operator (`m3lab run`) takes times onto the run's one clock (`Rebase`: seconds since it sent
Start, plus where an earlier part of a resumed run ended), checks each line against the run
log's schema (m3lab.schema.runlog) and that it speaks for the robot that sent it, and writes it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import msgspec

from m3lab.schema.runlog import MessageLine, PlacementLine
from m3lab.schema.types import NonNegativeInt, TileId

#: what the log records; anything else in an Event is for live views only
LOG_KINDS = ("message", "placement")


class RobotStats(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True, tag="stats", tag_field="kind"):
    """A robot's counters at its end (an assembly robot's link; the scanning robot's findings too)."""

    sent: dict[str, NonNegativeInt] = {}          # message type -> envelopes sent (first sends)
    acks: NonNegativeInt = 0
    retransmissions: NonNegativeInt = 0
    broadcasts: NonNegativeInt = 0
    unacked: NonNegativeInt = 0
    traded_to: list[TileId] = []                  # tiles this robot gave away in trades
    missing_found: list[tuple[float, TileId]] = []    # the scanning robot: (wall time, tile)
    awards: list[tuple[float, TileId, str]] = []      # the scanning robot: (wall time, tile, winner's id)
    patrols: NonNegativeInt = 0


STATS_FIELDS = tuple(RobotStats.__struct_fields__)


def message_record(t_wall: float, src: str, dst: str, type_: int, seq: int, data: list[int]) -> dict:
    """A robot's Event record of a delivery (robots by lab id, time by its wall clock)."""
    return {"kind": "message", "t": t_wall, "src": src, "dst": dst, "type": int(type_), "seq": int(seq),
            "data": [int(x) for x in data]}


def placement_record(robot: str, tile: int, start_wall: float, end_wall: float, planned_owner: str,
                     left_no_tile: bool = False) -> dict:
    return {"kind": "placement", "robot": robot, "tile": int(tile), "start": start_wall, "end": end_wall,
            "planned_owner": planned_owner, "left_no_tile": bool(left_no_tile)}


class BadEvent(ValueError):
    """An Event record that does not fit the log (wrong shape, or speaks for another robot)."""


@dataclass(frozen=True)
class Rebase:
    """Wall-clock times onto the run's clock: `t - start_wall + offset_s`, never below `offset_s`
    (a robot's clock a few ms behind the operator's must not make a negative time)."""

    start_wall: float
    offset_s: float = 0.0

    @classmethod
    def now(cls, offset_s: float = 0.0) -> "Rebase":
        return cls(time.time(), offset_s)

    def __call__(self, t_wall: float) -> float:
        return max(self.offset_s, float(t_wall) - self.start_wall + self.offset_s)


def log_line(robot: str, record: dict, rebase: Rebase) -> dict | None:
    """The run-log line of a robot's Event record, times on the run's clock; None for kinds the log
    does not keep; BadEvent when it does not fit or names another robot as its author."""
    kind = record.get("kind")
    if kind not in LOG_KINDS:
        return None
    try:
        if kind == "message":
            line = {**record, "t": rebase(record["t"])}
            msgspec.convert(line, MessageLine)
            author = line["dst"]
        else:
            line = {**record, "start": rebase(record["start"]), "end": rebase(record["end"])}
            msgspec.convert(line, PlacementLine)
            author = line["robot"]
    except (KeyError, TypeError, ValueError, msgspec.ValidationError) as exc:
        raise BadEvent(f"a {kind} record that is not a run-log line: {exc}") from None
    if author != robot:
        raise BadEvent(f"robot {robot} sent a {kind} record of robot {author}")
    return line


def robot_stats(record: dict) -> RobotStats:
    try:
        return msgspec.convert(record, RobotStats)
    except msgspec.ValidationError as exc:
        raise BadEvent(f"a stats record that does not fit: {exc}") from None
