"""What the operator knows of a run, from the robots' Status and Event records alone (sans I/O).

It turns Event records into run-log lines (m3lab.runtime.events), keeps each robot's last
Status, and says how far the run is: tiles built, trades, missing tiles found, each robot's
state, and whether the run is over (every robot done, parked, estopped or failed, or gone).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field

from m3lab.coordinator.messages import MsgType
from m3lab.ids import RobotIds
from m3lab.runtime.control import Event, Status
from m3lab.runtime.events import BadEvent, Rebase, RobotStats, TimingLines, log_line, robot_stats

log = logging.getLogger(__name__)

#: states after which a robot does nothing more in this run
FINAL = frozenset({"done", "parked", "estopped", "failed"})


@dataclass
class RunTracker:
    ids: RobotIds
    robots: tuple[str, ...]          # the robots taking part (the lab's; the scanner if it has one)
    run_id: str
    planned_owner: dict[int, str]    # tile -> the robot the plan gave it to
    rebase: Rebase = field(default_factory=Rebase)
    standing_before: frozenset[int] = frozenset()   # a resumed run: tiles that stood when it began
    status: dict[str, Status] = field(default_factory=dict)
    placements: list[dict] = field(default_factory=list)
    messages: list[dict] = field(default_factory=list)
    stats: dict[str, RobotStats] = field(default_factory=dict)
    bad_events: int = 0
    gone: set[str] = field(default_factory=set)
    views: object = None             # m3lab.viz.views.RunViews, fed each log line as it is written
    writer: object = None            # m3lab.sim.runlog.RunLogWriter: each log line as it comes
    live: object = None              # m3lab.runtime.live.LiveFeed: the robots' other records, for the views
    timing_lines: TimingLines = field(default_factory=TimingLines)   # zone and scan lines, paired from events
    timings: list[dict] = field(default_factory=list)        # those lines

    def on_status(self, status: Status) -> bool:
        """Take a robot's Status; True when its state changed (worth showing)."""
        before = self.status.get(status.robot)
        self.status[status.robot] = status
        return before is None or (before.state, before.tile, before.run_id) != (status.state, status.tile, status.run_id)

    def on_event(self, event: Event) -> dict | None:
        """A robot's Event: the run-log line to write (None for what the log does not keep)."""
        if event.run_id != self.run_id:
            return None  # a straggler of an earlier run: not this run's
        kind = event.record.get("kind")
        try:
            if kind == "stats":
                self.stats[event.robot] = robot_stats({k: v for k, v in event.record.items()})
                return None
            line = log_line(event.robot, event.record, self.rebase)
            timing = self.timing_lines.line(event.robot, event.record, self.rebase) if line is None else None
        except BadEvent as exc:
            self.bad_events += 1
            log.warning("robot %s: %s", event.robot, exc)
            return None
        if timing is not None:
            self.timings.append(timing)
            return timing
        if line is not None:
            (self.messages if line["kind"] == "message" else self.placements).append(line)
        return line

    def state(self, robot: str) -> str:
        s = self.status.get(robot)
        if robot in self.gone:
            return "gone"
        return "-" if s is None else s.state if s.run_id in ("", self.run_id) else "idle"

    def in_run(self, robot: str, states: frozenset[str] | set[str]) -> bool:
        s = self.status.get(robot)
        return s is not None and s.run_id == self.run_id and s.state in states

    def over(self) -> bool:
        """Every robot finished this run (in a final state) or is gone."""
        return all(r in self.gone or self.in_run(r, FINAL) for r in self.robots)

    def completed(self) -> bool:
        return all(self.in_run(r, {"done"}) for r in self.robots)

    def standing(self) -> set[int]:
        """Tiles standing by the robots' reports (standing_tiles)."""
        return standing_tiles(self.placements, self.messages, self.standing_before)

    def trades(self) -> int:
        """Tiles placed by another robot than the plan's, and tiles given away in trades."""
        moved = {int(p["tile"]) for p in self.placements if self.planned_owner.get(int(p["tile"])) not in (None, p["robot"])}
        return len(moved | {t for s in self.stats.values() for t in s.traded_to})

    def missing_found(self) -> int:
        return len({(int(m["data"][0]), int(m["data"][1])) for m in self.messages
                    if int(m["type"]) == MsgType.MISSING and len(m["data"]) >= 2})

    def progress(self, to_build: int) -> str:
        """One line: tiles built, trades, missing found, each robot's state (and tile)."""
        robots = ", ".join(f"{r} {self.state(r)}" + (f" {self.status[r].tile}" if r in self.status and
                                                     self.status[r].tile is not None else "") for r in self.robots)
        return (f"{len(self.standing())}/{to_build} tiles, {self.trades()} traded, {self.missing_found()} missing found"
                f" | {robots}")


def standing_tiles(placements: list[dict], messages: list[dict], before: Iterable[int] = ()) -> set[int]:
    """Tiles standing by a run's log lines: placed (and not seen to leave nothing), and not
    announced missing by the scanning robot after their last placement; `before`, the tiles that
    stood when the run (part) began, unless announced missing since."""
    last_end: dict[int, float] = {}
    for p in placements:
        if not p.get("left_no_tile"):
            last_end[int(p["tile"])] = max(last_end.get(int(p["tile"]), 0.0), p["end"])
    missing_at: dict[int, float] = {}
    for m in messages:
        if int(m["type"]) == MsgType.MISSING and m["data"]:
            missing_at[int(m["data"][0])] = max(missing_at.get(int(m["data"][0]), 0.0), m["t"])
    standing = {t for t in before if t not in missing_at}
    return standing | {t for t, end in last_end.items() if missing_at.get(t, -1.0) < end}
