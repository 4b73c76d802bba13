"""The World: a lock around the lab's truth (being filled in; `snapshot()` is the stable interface)."""

from __future__ import annotations

import threading
import time

from m3lab.world.snapshot import RobotSnapshot, TileSnapshot, WorldSnapshot


class World:
    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._t0 = time.monotonic()
        self._robots: dict[str, RobotSnapshot] = {}
        self._tiles: list[TileSnapshot] = []

    def snapshot(self) -> WorldSnapshot:
        with self._lock:
            return WorldSnapshot(time.monotonic() - self._t0, dict(self._robots), tuple(self._tiles))
