"""What a robot process tells the operator in its `Event` records, and how the run log gets it.

A robot (m3lab.runtime.robot) sends one Event per run-log line, as it happens, with times in
seconds on its run's clock, which starts when it accepts Start (`RobotRun.clock`):

- `{"kind": "message", "t", "src", "dst", "type", "seq", "data"}`: a message its agent was
  handed (m3lab.sim.runlog.message_line, robots by their lab ids); the sender of the Event is `dst`;
- `{"kind": "placement", "robot", "tile", "start", "end", "planned_owner"[, "left_no_tile"]}`:
  a placement it made, sent when it ends (m3lab.sim.runlog.placement_line);
- `{"kind": "stats", ...}` (RobotStats), optionally, once as it finishes: its link's counters,
  which deliveries alone cannot give (acks, retransmissions, what it sent), and the scanning
  robot's findings and awards; without them the summary counts deliveries and says so;
- `zone_wait` / `zone` (`{"robot", "zone", "t"}`: it waits for a zone, it holds it) and
  `scan_start` / `scan` (`{"robot", "t", "tiles"}`: a scan holds the faces, it ended): paired by
  `TimingLines` into the log's zone and scan lines (m3lab.schema.runlog), the lab's own times that
  the simulator is compared with (m3lab.runtime.demo_sim);
- any other kind (placement_start, transition, estop...) is for live views and recordings, not
  the log.

The operator (`m3lab run`) takes each robot's times onto the run's one clock (`Rebase`: plus when,
on the operator's clock, it sent that robot the Start it accepted, plus where an earlier part of
a resumed run ended), checks each line against the run log's schema (m3lab.schema.runlog) and
that it speaks for the robot that sent it, and writes it. The robots' clocks start within one
Start's delivery of each other (a few ms on a LAN): LAB_CLOCK_TOLERANCE_S.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from m3lab.schema.runlog import MessageLine, PlacementLine, ScanLine, ZoneLine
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
    missing_found: list[tuple[float, TileId]] = []    # the scanning robot: (run-clock s, tile)
    awards: list[tuple[float, TileId, str]] = []      # the scanning robot: (run-clock s, tile, winner's id)
    patrols: NonNegativeInt = 0
    order_violations: NonNegativeInt = 0          # an assembly robot's own order check (AssemblyAgent._build)


STATS_FIELDS = tuple(RobotStats.__struct_fields__)


class BadEvent(ValueError):
    """An Event record that does not fit the log (wrong shape, or speaks for another robot)."""


#: how far apart two robots' run clocks may start (each at its receipt of Start)
LAB_CLOCK_TOLERANCE_S = 0.05


@dataclass
class Rebase:
    """Each robot's run-clock times onto the run's clock: `t + offset_s[robot]`, the robot's
    offset being when the operator sent it the Start it accepted (s since the run's clock began)."""

    offset_s: dict[str, float] = field(default_factory=dict)

    def __call__(self, robot: str, t: float) -> float:
        return max(0.0, float(t) + self.offset_s.get(robot, 0.0))


def log_line(robot: str, record: dict, rebase: Rebase) -> dict | None:
    """The run-log line of a robot's Event record, times on the run's clock; None for kinds the log
    does not keep; BadEvent when it does not fit or names another robot as its author."""
    kind = record.get("kind")
    if kind not in LOG_KINDS:
        return None
    try:
        if kind == "message":
            line = {**record, "t": rebase(robot, record["t"])}
            msgspec.convert(line, MessageLine)
            author = line["dst"]
        else:
            line = {**record, "start": rebase(robot, record["start"]), "end": rebase(robot, record["end"])}
            msgspec.convert(line, PlacementLine)
            author = line["robot"]
    except (KeyError, TypeError, ValueError, msgspec.ValidationError) as exc:
        raise BadEvent(f"a {kind} record that is not a run-log line: {exc}") from None
    if author != robot:
        raise BadEvent(f"robot {robot} sent a {kind} record of robot {author}")
    return line


@dataclass
class TimingLines:
    """A robot's zone and scan events paired into run-log lines: a zone line when a robot holds a
    zone (asked when it began to wait, or then if it did not), a scan line when a scan ends."""

    asked: dict[tuple[str, str], float] = field(default_factory=dict)   # (robot, zone) -> when it began to wait
    scanning: dict[str, tuple[float, list]] = field(default_factory=dict)  # robot -> (start, tiles)

    def line(self, robot: str, record: dict, rebase: Rebase) -> dict | None:
        """The log line of a zone_wait / zone / scan_start / scan record (None until a pair is
        complete, and for other kinds); BadEvent when it does not fit or names another robot."""
        kind = record.get("kind")
        if kind not in ("zone_wait", "zone", "scan_start", "scan"):
            return None
        if record.get("robot") != robot:
            raise BadEvent(f"robot {robot} sent a {kind} record of robot {record.get('robot')}")
        try:
            t = rebase(robot, float(record["t"]))
            if kind == "zone_wait":
                self.asked[(robot, str(record["zone"]))] = t
                return None
            if kind == "zone":
                zone = str(record["zone"])
                line = {"kind": "zone", "robot": robot, "zone": zone,
                        "asked": min(t, self.asked.pop((robot, zone), t)), "held": t}
                msgspec.convert(line, ZoneLine)
                return line
            if kind == "scan_start":
                self.scanning[robot] = (t, [int(x) for x in record.get("tiles", [])])
                return None
            start, tiles = self.scanning.pop(robot, (None, []))
            if start is None:
                return None  # its start was before this operator heard it (a resumed run)
            line = {"kind": "scan", "robot": robot, "tiles": tiles, "start": start, "end": max(start, t)}
            for key in ("faces_asked", "faces_freed", "views_taken"):  # its first face asked for, last freed, last view
                if record.get(key) is not None:
                    line[key] = min(max(start, rebase(robot, float(record[key]))), line["end"])
            msgspec.convert(line, ScanLine)
            return line
        except (KeyError, TypeError, ValueError, msgspec.ValidationError) as exc:
            raise BadEvent(f"a {kind} record that is not a run-log line: {exc}") from None


def robot_stats(record: dict) -> RobotStats:
    try:
        return msgspec.convert(record, RobotStats)
    except msgspec.ValidationError as exc:
        raise BadEvent(f"a stats record that does not fit: {exc}") from None
