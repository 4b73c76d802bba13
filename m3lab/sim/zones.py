"""The structure's faces as zones that one robot holds at a time, as `m3lab robot` reserves them.

On a lab (m3lab.runtime.robot) an assembly robot works alone at its cache, then holds the face it
places from (driving there, aligning, placing, backing away), and the scanning robot holds a face
while its patrol passes in front of it (m3lab.runtime.patrol_zones). Two robots that place from
one face take turns, and a scan waits for the faces when its patrol comes to them. `FaceZones`
says how long each tile's placement holds its face; `ZoneQueues` is who holds each face and who
waits, first come first served (the lab's Ricart-Agrawala serves requests in the order asked).
"""

from __future__ import annotations

import statistics
from collections import deque
from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field

from m3lab.errors import ConfigError

#: the face a tile is placed from when `face_of` does not say (the testbed's one face)
DEFAULT_FACE = "front"


@dataclass(frozen=True)
class FaceZones:
    """With it, the simulator makes the placements and scans share the faces.

    A placement of tile t taking `actual[t]` s works alone for `actual[t] - at_face_s[t]` s, then
    asks for its face (`face_of`, default DEFAULT_FACE) and, once it holds it, ends `at_face_s[t]`
    s later and frees it. Scan k works alone `scan_faces_from_s[k]` s (its patrol on the other
    sides; 0 when not given), asks for every face, holds them `scan_faces_s[k]` s once it has them
    all (to its end when not given), and ends the rest of its duration after it got them; scans
    past the lists are given their medians.
    A tile not in `at_face_s` takes `default_at_face_s`."""

    at_face_s: Mapping[int, float] = field(default_factory=dict)
    default_at_face_s: float = 0.0
    face_of: Mapping[int, str] = field(default_factory=dict)
    scan_faces_s: tuple[float, ...] = ()
    scan_faces_from_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for tile, s in [*self.at_face_s.items(), (None, self.default_at_face_s)]:
            if not s >= 0.0:
                raise ConfigError(f"face zones: tile {tile}'s time at the face is {s} s: it must be 0 or more")

    def face(self, tile: int) -> str:
        return self.face_of.get(tile, DEFAULT_FACE)

    def faces(self) -> tuple[str, ...]:
        """Every face, in the one order the scanning robot takes them."""
        return tuple(sorted({DEFAULT_FACE, *self.face_of.values()}))

    def scan_window(self, k: int, duration_s: float) -> tuple[float, float]:
        """(alone, holding the faces) of scan `k` (from 0), taking `duration_s` of its own; a scan
        past those measured is given their medians."""
        before = min(_kth_or_median(self.scan_faces_from_s, k, 0.0), duration_s)
        rest = duration_s - before
        return before, min(_kth_or_median(self.scan_faces_s, k, rest), rest)

    def split(self, tile: int, duration_s: float) -> tuple[float, float]:
        """(alone, at the face) of a placement of `tile` taking `duration_s` s of work."""
        at_face = min(self.at_face_s.get(tile, self.default_at_face_s), duration_s)
        return duration_s - at_face, at_face


def _kth_or_median(values: tuple[float, ...], k: int, default: float) -> float:
    if k < len(values):
        return values[k]
    return statistics.median(values) if values else default


class ZoneQueues:
    """Who holds each zone and who waits for it (sans I/O). A holder asks for its zones once, in
    order, and takes them one after another, keeping those it holds (the scanning robot's way); with
    one order for everyone this cannot deadlock."""

    def __init__(self, zones: tuple[str, ...]) -> None:
        self.holder: dict[str, Hashable | None] = {z: None for z in zones}
        self.waiting: dict[str, deque] = {z: deque() for z in zones}
        self.wanted: dict[Hashable, list[str]] = {}

    def ask(self, who: Hashable, zones: tuple[str, ...]) -> bool:
        """`who` asks for `zones` (in that order): True when it holds them all now."""
        if who in self.wanted or any(h == who for h in self.holder.values()):
            raise ValueError(f"{who} asked for zones while it holds or waits for some")
        self.wanted[who] = list(zones)
        return self._advance(who)

    def release(self, who: Hashable) -> list[Hashable]:
        """`who` frees every zone it holds; the holders that now hold all they asked for."""
        freed = [z for z, h in self.holder.items() if h == who]
        for z in freed:
            self.holder[z] = None
        ready = []
        for z in freed:
            if self.waiting[z]:
                head = self.waiting[z][0]
                if self._advance(head):
                    ready.append(head)
        return ready

    def _advance(self, who: Hashable) -> bool:
        """Take what `who` can of the zones it asked for, in order; True once it holds them all."""
        wanted = self.wanted[who]
        while wanted:
            zone = wanted[0]
            queue = self.waiting[zone]
            if self.holder[zone] is not None or (queue and queue[0] != who):
                if who not in queue:
                    queue.append(who)
                return False
            if queue:
                queue.popleft()
            self.holder[zone] = who
            wanted.pop(0)
        del self.wanted[who]
        return True
