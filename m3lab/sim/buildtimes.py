"""Build-time distributions and the per-(seed, tile) draws.

The paper's N(4, 8) "truncated at 0" is read as mean 4 s and standard deviation 8 s, drawn
again when it falls below 0 (its mean is then about 8.07 s). A tile's expected time is its
`build_time` from the structure file, or the distribution's mean; its actual time is that
expected time times a draw divided by the distribution's mean. The draws are made once per
(seed, tile) before a run, so runs with and without trading or loss face the same draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from m3lab.errors import ConfigError
from m3lab.structure.model import Structure


@dataclass(frozen=True)
class BuildTimeDistribution:
    kind: str          # "tnormal" or "fixed"
    a: float           # tnormal: mean of the untruncated normal; fixed: the time
    b: float = 0.0     # tnormal: its standard deviation

    @classmethod
    def parse(cls, spec: str) -> "BuildTimeDistribution":
        """`tnormal:MEAN,SD` or `fixed:S`, every time within MAX_BUILD_TIME_S.

        A mean far below 0 is refused too: the draws below 0 are drawn again, and with a mean
        more than MAX_SDS_BELOW_ZERO standard deviations below 0 that would hardly ever end.
        """
        kind, _, args = spec.partition(":")
        try:
            values = [float(x) for x in args.split(",")] if args else []
        except ValueError:
            raise ConfigError(f"--build-time {spec!r}: parameters must be numbers") from None
        if not all(math.isfinite(v) and abs(v) <= MAX_BUILD_TIME_S for v in values):
            raise ConfigError(f"--build-time {spec!r}: every parameter must be a finite number of seconds, "
                              f"at most {MAX_BUILD_TIME_S:g}")
        if kind == "tnormal" and len(values) == 2 and values[1] > 0:
            if values[0] < -MAX_SDS_BELOW_ZERO * values[1]:
                raise ConfigError(f"--build-time {spec!r}: the mean is more than {MAX_SDS_BELOW_ZERO} standard "
                                  "deviations below 0: almost every draw would be below 0")
            return cls("tnormal", values[0], values[1])
        if kind == "fixed" and len(values) == 1 and values[0] > 0:
            return cls("fixed", values[0])
        raise ConfigError(f"--build-time {spec!r}: expected tnormal:MEAN,SD (SD > 0) or fixed:S (S > 0)")

    @property
    def mean(self) -> float:
        if self.kind == "fixed":
            return self.a
        alpha = -self.a / self.b
        phi = math.exp(-alpha * alpha / 2) / math.sqrt(2 * math.pi)
        tail = 0.5 * math.erfc(alpha / math.sqrt(2))
        return self.a + self.b * phi / tail

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.kind == "fixed":
            return np.full(n, self.a)
        out = rng.normal(self.a, self.b, n)
        bad = out < 0
        while bad.any():  # drawn again when below 0
            out[bad] = rng.normal(self.a, self.b, int(bad.sum()))
            bad = out < 0
        return out

    def __str__(self) -> str:
        return f"fixed:{self.a:g}" if self.kind == "fixed" else f"tnormal:{self.a:g},{self.b:g}"


PAPER_DISTRIBUTION = BuildTimeDistribution("tnormal", 4.0, 8.0)
#: the longest build time a distribution may give, s (a day): beyond it a run's clock means nothing
MAX_BUILD_TIME_S = 86_400.0
MAX_SDS_BELOW_ZERO = 3.0


def expected_times(structure: Structure, dist: BuildTimeDistribution) -> dict[int, float]:
    return {t: (structure.tiles[t].build_time or dist.mean) for t in structure.to_build()}


def actual_times(structure: Structure, dist: BuildTimeDistribution, seed: int, slowdown: dict[int, float] | None = None) -> dict[int, float]:
    """Actual build time of each tile for this seed: one draw per tile, in tile-id order."""
    tiles = structure.to_build()
    rng = np.random.default_rng([seed, 0x6D336C6162])
    draws = dist.sample(rng, len(tiles)) / dist.mean
    expected = expected_times(structure, dist)
    return {t: float(expected[t] * d) for t, d in zip(tiles, draws)}
