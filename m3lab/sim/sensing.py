"""The simulated scanning robot's answers: a sensing model, not the truth.

The inspection of section 3.4 can leave a tile undetermined (no view sees enough of it) and can
call a standing tile missing. The simulator's scans answer from this model, drawn per (seed,
scan, tile), so the agents face the same kinds of answers as on the testbed:

- a standing tile: undetermined with `undetermined`, "missing" with `false_missing`, else present;
- a missing tile: undetermined with `undetermined`, else missing. A false "present" for a missing
  tile is held at 0: it would leave the tile missing for ever, and nothing in the protocol can
  find it afterwards (a lab must make its inspection's rate of it 0, see docs/failures.md).

Defaults come from `bench/bench_inspect.py` (README, "Inspection and error correction"): 0 of 188
standing tiles were called missing and 0 of 203 tiles were undetermined, on rendered frames. A
measured 0 is not a rate of 0, so the defaults are the 95 % upper bounds of those counts by the
rule of three: 3/188 = 1.6 % false "missing", 3/203 = 1.5 % undetermined. Update them when the
perception issue measures scenes with robots beside the structure.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from m3lab.errors import ConfigError

#: the inspection's measured counts (bench/bench_inspect.py, both pose levels): events, trials
FALSE_MISSING_MEASURED = (0, 188)
UNDETERMINED_MEASURED = (0, 203)


def rule_of_three(measured: tuple[int, int]) -> float:
    """A rate's 95 % upper bound from `measured` = (events, trials): 3/n when none was seen."""
    events, trials = measured
    return events / trials if events else 3.0 / trials


@dataclass(frozen=True)
class SensingModel:
    undetermined: float = round(rule_of_three(UNDETERMINED_MEASURED), 4)
    false_missing: float = round(rule_of_three(FALSE_MISSING_MEASURED), 4)
    false_present: float = 0.0

    def __post_init__(self) -> None:
        for name in ("undetermined", "false_missing"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ConfigError(f"sensing {name} {value}: must be in [0, 1)")
        if self.undetermined + self.false_missing >= 1.0:
            raise ConfigError("sensing: undetermined + false_missing must stay below 1")
        if self.false_present:
            raise ConfigError("sensing false_present: held at 0 (a missing tile called present stays missing for ever)")

    def answer(self, seed: int, scan: int, tile: int, standing: bool) -> int:
        """q^s for one tile in scan number `scan`: 1 present, -1 missing, 0 undetermined."""
        u = random.Random(f"sense:{seed}:{scan}:{tile}").random()
        if u < self.undetermined:
            return 0
        if not standing:
            return -1
        return -1 if u < self.undetermined + self.false_missing else 1


#: the truth itself: what the simulator answered before the sensing model
PERFECT = SensingModel(0.0, 0.0)
