"""Tiles taken away during a run (the paper's trials, section 6.2), as the simulated world does it.

`--take-away ID@T[,ID@T...]` names tiles and times; `--take-away random:N` draws N times from
the seed and, at each, a tile that may be taken then. A tile is taken away at the first moment
from its time on at which it stands with nothing standing on it (no tile it supports stands or
is being placed). The world stops taking tiles once the scanning robot has declared the
structure complete: the run is over then, and a tile whose moment has not come is not taken.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from m3lab.errors import ConfigError
from m3lab.structure.model import Structure


@dataclass(frozen=True)
class TakeAwaySpec:
    """What to take away: named (tile, time) pairs, or `random_count` tiles at random times."""

    named: tuple[tuple[int, float], ...] = ()
    random_count: int = 0

    @property
    def any(self) -> bool:
        return bool(self.named) or self.random_count > 0

    @classmethod
    def parse(cls, text: str, structure: Structure, flag: str = "--take-away") -> "TakeAwaySpec":
        text = (text or "").strip()
        if not text:
            return cls()
        if text.startswith("random:"):
            try:
                n = int(text.removeprefix("random:"))
            except ValueError:
                raise ConfigError(f"{flag} {text!r}: expected random:N with N a whole number") from None
            if n < 0 or n > len(structure.to_build()):
                raise ConfigError(f"{flag} {text!r}: N must be between 0 and the {len(structure.to_build())} tiles")
            return cls(random_count=n)
        named = []
        for part in text.split(","):
            tile_text, at, time_text = part.strip().partition("@")
            try:
                tile, when = int(tile_text), float(time_text)
            except ValueError:
                raise ConfigError(f"{flag} {part.strip()!r}: expected ID@T, like 7@120") from None
            if not at or when < 0 or when != when or when == float("inf"):
                raise ConfigError(f"{flag} {part.strip()!r}: expected ID@T with T a time in seconds >= 0")
            if tile not in structure.tiles:
                raise ConfigError(f"{flag} {tile}: not a tile of {structure.name!r}")
            if tile in structure.prebuilt:
                raise ConfigError(f"{flag} {tile}: placed beforehand, never by a robot; it is not taken away")
            named.append((tile, when))
        return cls(named=tuple(named))


class TakeAways:
    """The world's pending take-aways during one run."""

    def __init__(self, spec: TakeAwaySpec, structure: Structure, horizon_s: float, seed: int) -> None:
        self.supports = structure.supports
        rng = random.Random(f"take-away:{seed}")
        self.to_build = set(structure.to_build())
        named = [(when, tile) for tile, when in spec.named]
        drawn = [(rng.uniform(0.0, horizon_s), None) for _ in range(spec.random_count)]
        self.pending: list[tuple[float, int | None]] = sorted(named + drawn, key=lambda p: p[0])  # None: a random pick
        self.rng = rng
        self.taken: list[tuple[float, int]] = []       # (time, tile)
        self.scheduled: list[int] = [tile for tile, _ in spec.named]

    def times(self) -> list[float]:
        return [t for t, _ in self.pending]

    def free(self, tile: int, standing: set[int], being_placed: set[int]) -> bool:
        """Stands, with nothing standing or being placed on it."""
        if tile not in standing or tile in being_placed:
            return False
        return not any(s in standing or s in being_placed for s in self.supports.successors(tile))

    def due(self, now: float, standing: set[int], being_placed: set[int]) -> list[int]:
        """The tiles to take away now; each leaves the pending list."""
        out: list[int] = []
        keep: list[tuple[float, int | None]] = []
        for when, tile in self.pending:
            if when > now:
                keep.append((when, tile))
                continue
            if tile is None:
                choices = sorted(t for t in standing & self.to_build if self.free(t, standing, being_placed) and t not in out)
                if not choices:
                    keep.append((when, tile))
                    continue
                tile = self.rng.choice(choices)
                self.scheduled.append(tile)
            elif not self.free(tile, standing, being_placed) or tile in out:
                keep.append((when, tile))
                continue
            out.append(tile)
            self.taken.append((now, tile))
        self.pending = keep
        return out

    def not_taken(self) -> list[int]:
        """Named tiles whose moment never came (random picks are only made when one can be taken)."""
        return sorted(tile for _, tile in self.pending if tile is not None)
