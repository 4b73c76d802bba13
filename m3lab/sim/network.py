"""An in-memory network with settable latency, jitter, loss, duplication and partitions (seeded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from m3lab.errors import ConfigError
from m3lab.ids import RobotIds


@dataclass(frozen=True)
class Partition:
    """From `start_s` to `end_s` the team is cut into `groups` (robot indices): a message sent
    between two groups in that time is lost. A robot in no group (the scanning robot, unless
    named) still reaches everyone. Copies already in flight when the cut begins arrive."""

    groups: tuple[frozenset[int], ...]
    start_s: float
    end_s: float

    def cuts(self, src: int, dst: int, now: float) -> bool:
        if not self.start_s <= now < self.end_s:
            return False
        a = next((i for i, g in enumerate(self.groups) if src in g), None)
        b = next((i for i, g in enumerate(self.groups) if dst in g), None)
        return a is not None and b is not None and a != b


def parse_partitions(text: str, ids: RobotIds, flag: str = "--partition") -> tuple[Partition, ...]:
    """`1,2,3|4,5,6,7@100-160`, several separated by `;`; robot ids as the conventions give them."""
    out = []
    for part in filter(None, (p.strip() for p in (text or "").split(";"))):
        groups_text, at, span = part.rpartition("@")
        start_text, dash, end_text = span.partition("-")
        try:
            start, end = float(start_text), float(end_text)
        except ValueError:
            raise ConfigError(f"{flag} {part!r}: expected GROUP|GROUP@T1-T2, like 1,2,3|4,5,6,7@100-160") from None
        if not at or not dash or not 0 <= start < end or end == float("inf"):
            raise ConfigError(f"{flag} {part!r}: expected GROUP|GROUP@T1-T2 with 0 <= T1 < T2, in seconds")
        groups = []
        for g in groups_text.split("|"):
            names = [n.strip() for n in g.split(",") if n.strip()]
            if not names:
                raise ConfigError(f"{flag} {part!r}: an empty group")
            groups.append(frozenset(ids.index(n, flag) for n in names))
        if len(groups) < 2:
            raise ConfigError(f"{flag} {part!r}: a partition needs at least two groups separated by |")
        if sum(len(g) for g in groups) != len(frozenset().union(*groups)):
            raise ConfigError(f"{flag} {part!r}: a robot is in two groups")
        out.append(Partition(tuple(groups), start, end))
    return tuple(out)


@dataclass(frozen=True)
class NetworkSettings:
    latency_s: float = 0.005
    jitter_s: float = 0.005
    loss: float = 0.0
    duplication: float = 0.0
    partitions: tuple[Partition, ...] = ()


class Network:
    def __init__(self, settings: NetworkSettings, seed: int) -> None:
        self.settings = settings
        self.rng = np.random.default_rng([seed, 0x6E6574])
        self._buf = np.empty(0)
        self._i = 0
        self.delivered = 0
        self.lost = 0
        self.cut = 0   # transmissions lost to a partition

    def _u(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self.rng.random(4096)
            self._i = 0
        self._i += 1
        return float(self._buf[self._i - 1])

    def delays(self, src: int = -1, dst: int = -1, now: float = 0.0) -> list[float]:
        """Arrival delays of one transmission: none if lost (or cut off), two if duplicated."""
        s = self.settings
        if s.partitions and any(p.cuts(src, dst, now) for p in s.partitions):
            self.cut += 1
            return []
        if s.loss and self._u() < s.loss:
            self.lost += 1
            return []
        copies = 2 if s.duplication and self._u() < s.duplication else 1
        self.delivered += copies
        return [s.latency_s + s.jitter_s * self._u() for _ in range(copies)]
