"""The structure's faces as zones that one robot holds at a time, as `m3lab robot` reserves them.

On a lab (m3lab.runtime.robot) an assembly robot works alone at its cache, then holds the face it
places from (driving there, aligning, placing, backing away), and the scanning robot holds every
face while it patrols (in one order, one face after another). Two robots that place from one face
take turns, and every scan waits for the faces and keeps them for as long as it takes. `FaceZones`
says how long each tile's placement holds its face; `ZoneQueues` is who holds each face and who
waits, first come first served (the lab's Ricart-Agrawala serves requests in the order asked).
"""

from __future__ import annotations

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
    s later and frees it. A scan asks for every face and takes its duration once it holds them all;
    scan k frees the faces `scan_faces_s[k]` s after it got them (its views taken, as `m3lab robot`
    frees them before the inspection), or at its end when that is not given.
    A tile not in `at_face_s` takes `default_at_face_s`."""

    at_face_s: Mapping[int, float] = field(default_factory=dict)
    default_at_face_s: float = 0.0
    face_of: Mapping[int, str] = field(default_factory=dict)
    scan_faces_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for tile, s in [*self.at_face_s.items(), (None, self.default_at_face_s)]:
            if not s >= 0.0:
                raise ConfigError(f"face zones: tile {tile}'s time at the face is {s} s: it must be 0 or more")

    def face(self, tile: int) -> str:
        return self.face_of.get(tile, DEFAULT_FACE)

    def faces(self) -> tuple[str, ...]:
        """Every face, in the one order the scanning robot takes them."""
        return tuple(sorted({DEFAULT_FACE, *self.face_of.values()}))

    def scan_hold_s(self, k: int, duration_s: float) -> float:
        """How long scan `k` (from 0), taking `duration_s`, holds the faces."""
        return min(self.scan_faces_s[k], duration_s) if k < len(self.scan_faces_s) else duration_s

    def split(self, tile: int, duration_s: float) -> tuple[float, float]:
        """(alone, at the face) of a placement of `tile` taking `duration_s` s of work."""
        at_face = min(self.at_face_s.get(tile, self.default_at_face_s), duration_s)
        return duration_s - at_face, at_face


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
