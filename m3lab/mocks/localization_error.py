"""How far the localizer's robot poses are from the truth of the simulated lab (p50, p95).

The localizer (`m3lab localize --live`) prints and publishes one record per robot and frame:
`{"robot", "stamp", "seen", "x", "y", "yaw", ...}`, its stamp the host clock when the frames were
grabbed. A robot moves between that moment and the moment the record arrives, so a record is
judged against the truth of the frames it came from when that is known: the camera servers keep
a `TruthHistory` of what they rendered (by host clock), and a record takes the entry nearest its
stamp. Without a history (or when none is near) the truth is `snapshot()` at the time of `add`.
Only the benchmark and the demo read the truth; the localizer never does.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from m3lab.world.snapshot import WorldSnapshot

#: a history entry further than this from a record's stamp is not its truth
NEAREST_S = 0.25


class TruthHistory:
    """The last `size` snapshots a renderer drew, by host clock (thread-safe)."""

    def __init__(self, size: int = 256) -> None:
        self._items: deque[tuple[float, WorldSnapshot]] = deque(maxlen=size)
        self._lock = threading.Lock()

    def record(self, snapshot: WorldSnapshot, stamp: float | None = None) -> None:
        with self._lock:
            self._items.append((time.time() if stamp is None else stamp, snapshot))

    def at(self, stamp: float, within_s: float = NEAREST_S) -> WorldSnapshot | None:
        """The snapshot drawn nearest `stamp`, if one is within `within_s`."""
        with self._lock:
            items = list(self._items)
        if not items:
            return None
        times = [t for t, _ in items]
        k = bisect.bisect_left(times, stamp)
        best = min((i for i in (k - 1, k) if 0 <= i < len(items)), key=lambda i: abs(times[i] - stamp))
        return items[best][1] if abs(times[best] - stamp) <= within_s else None


@dataclass(frozen=True)
class PoseError:
    robot: str
    stamp: float
    position_m: float
    yaw_rad: float


def pose_error(truth: WorldSnapshot, record: Mapping) -> PoseError | None:
    """The error of one localizer record against a snapshot; None if the tag was not seen or the robot is unknown."""
    robot = truth.robots.get(str(record.get("robot")))
    if robot is None or not record.get("seen"):
        return None
    x, y, yaw = robot.pose
    return PoseError(robot.id, float(record.get("stamp", math.nan)), math.hypot(record["x"] - x, record["y"] - y),
                     abs(math.remainder(record["yaw"] - yaw, math.tau)))


@dataclass
class LocalizationMeter:
    """Collects the localizer's records and says how far they were from the truth."""

    snapshot: Callable[[], WorldSnapshot]
    history: TruthHistory | None = None
    errors: list[PoseError] = field(default_factory=list)
    unseen: int = 0

    def add(self, record: Mapping) -> PoseError | None:
        truth = None
        if self.history is not None and isinstance(record.get("stamp"), (int, float)):
            truth = self.history.at(float(record["stamp"]))
        error = pose_error(truth if truth is not None else self.snapshot(), record)
        if error is None:
            self.unseen += 1
        else:
            self.errors.append(error)
        return error

    def summary(self) -> dict:
        """p50 / p95 / max of the position (m) and yaw (rad) errors, over all robots and per robot."""
        out = _percentiles(self.errors)
        out["unseen"] = self.unseen
        out["by_robot"] = {r: _percentiles([e for e in self.errors if e.robot == r])
                           for r in sorted({e.robot for e in self.errors})}
        return out


def _percentiles(errors: list[PoseError]) -> dict:
    pos = np.array([e.position_m for e in errors])
    yaw = np.array([e.yaw_rad for e in errors])
    pct = (lambda v, q: float(np.percentile(v, q)) if len(v) else math.nan)
    return {"samples": len(errors),
            "position_error_p50_m": pct(pos, 50), "position_error_p95_m": pct(pos, 95),
            "position_error_max_m": float(pos.max()) if len(pos) else math.nan,
            "yaw_error_p50_rad": pct(yaw, 50), "yaw_error_p95_rad": pct(yaw, 95),
            "yaw_error_max_rad": float(yaw.max()) if len(yaw) else math.nan}


def localization_error(truth_snapshot_fn: Callable[[], WorldSnapshot], poses: Iterable[Mapping],
                       history: TruthHistory | None = None) -> dict:
    """"Localization error of the robots by the truth (p50, p95)": the summary over `poses`."""
    meter = LocalizationMeter(truth_snapshot_fn, history)
    for record in poses:
        meter.add(record)
    return meter.summary()
