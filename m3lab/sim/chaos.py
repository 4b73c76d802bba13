"""The chaos suite: many seeded simulator runs under a hostile network, each checked.

`chaos_specs(n, seed)` draws n run specs (structure, team size, method, loss, duplication,
jitter, missed placements); `check_run(spec)` runs one with every agent's invariants checked
after each event and says how it ended; `tally(outcomes)` counts hangs, invariant breaks,
support and order violations and runs where some tile does not stand exactly once.

A spec is a frozen dataclass: a new kind of fault (partitions, robot failures) is one more
field with a neutral default, drawn in `draw_spec` and applied in `config_of`, so old specs
and their seeds keep their meaning.
"""

from __future__ import annotations

import functools
import random
from dataclasses import asdict, dataclass, replace

from m3lab.coordinator.failure import FailureSettings, parse_failures
from m3lab.coordinator.methods import method_settings
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.sim.engine import PlacementFaults, SimulationError
from m3lab.ids import RobotIds
from m3lab.sim.network import NetworkSettings, parse_partitions
from m3lab.sim.pool import is_failure, map_runs
from m3lab.sim.run import SimConfig, no_trading, prepare, run
from m3lab.sim.sensing import SensingModel
from m3lab.sim.takeaway import TakeAwaySpec
from m3lab.structure.loader import load_structure

#: structures and the team sizes each can be planned for; small ones drawn more often (they are fast)
STRUCTURES: dict[str, tuple[range, float]] = {
    "testbed": (range(2, 4), 3.0),
    "example11": (range(2, 5), 3.0),
    "cube:3": (range(2, 8), 4.0),
    "cube:4": (range(2, 8), 3.0),
    "cube:5": (range(2, 8), 1.5),
    "cube:6": (range(2, 8), 0.7),
    "cube:7": (range(2, 8), 0.35),
    "cube:8": (range(2, 8), 0.2),
}
#: a sample for `make test`: small structures only
SMALL = ("testbed", "example11", "cube:3", "cube:4")


@dataclass(frozen=True)
class ChaosSpec:
    index: int
    structure: str
    robots: int
    seed: int
    method: str = "m3lab"          # "m3lab" or "paper"
    trading: bool = True
    loss: float = 0.0
    duplication: float = 0.0
    jitter_s: float = 0.005
    missed: float = 0.0            # missed placements (error correction)
    take_away: int = 0             # tiles the world takes away at random times (error correction)
    undetermined: float = 0.0      # the simulated inspection's rates (m3lab.sim.sensing)
    false_missing: float = 0.0
    partition: str = ""            # --partition's text: groups of robot ids cut apart for a while
    fail: str = ""                 # --fail's text: a robot that goes silent (m3lab.coordinator.failure)

    def label(self) -> str:
        mode = self.method if self.trading else f"{self.method}, no trading"
        return (f"#{self.index} {self.structure} x{self.robots} seed {self.seed} {mode} loss {self.loss:.2f} "
                f"dup {self.duplication:.2f} jitter {self.jitter_s:.1f} s missed {self.missed:.2f}"
                f" taken {self.take_away} undetermined {self.undetermined:.2f} false missing {self.false_missing:.2f}"
                f"{' partition ' + self.partition if self.partition else ''}"
                f"{' fail ' + self.fail if self.fail else ''}")


def draw_spec(index: int, rng: random.Random, structures: tuple[str, ...] | None = None) -> ChaosSpec:
    names = list(structures or STRUCTURES)
    name = rng.choices(names, weights=[STRUCTURES[n][1] for n in names])[0]
    robots = rng.choice(STRUCTURES[name][0])
    correcting = rng.random() < 0.3
    return ChaosSpec(
        index=index, structure=name, robots=robots, seed=rng.randrange(1_000_000),
        method=rng.choice(("m3lab", "paper")),
        trading=not correcting and rng.random() < 0.85,
        loss=round(rng.uniform(0.0, 0.5), 3),
        duplication=round(rng.uniform(0.0, 0.5), 3),
        jitter_s=round(rng.choice((0.005, rng.uniform(0.0, 1.0), rng.uniform(0.0, 10.0))), 3),
        missed=round(rng.uniform(0.02, 0.3), 3) if correcting else 0.0,
    )


def with_partition(spec: ChaosSpec) -> ChaosSpec:
    """A quarter of the specs cut the team in two for 10-200 s in the first 300 s (own stream)."""
    rng = random.Random(f"chaos-partition:{spec.index}:{spec.seed}")
    if spec.robots < 2 or rng.random() >= 0.25:
        return spec
    ids = [str(i + 1) for i in range(spec.robots)]
    rng.shuffle(ids)
    cut = rng.randrange(1, spec.robots)
    start = round(rng.uniform(0.0, 300.0), 1)
    end = round(start + rng.uniform(10.0, 200.0), 1)
    return replace(spec, partition=f"{','.join(sorted(ids[:cut]))}|{','.join(sorted(ids[cut:]))}@{start}-{end}")


def with_correction_faults(spec: ChaosSpec) -> ChaosSpec:
    """coordx's faults on a drawn spec, from their own stream (the first draws keep their meaning):
    error correction with trading, tiles taken away, and a sensing model that is not the truth."""
    if not spec.missed:
        return spec
    rng = random.Random(f"chaos-correction:{spec.index}:{spec.seed}")
    return replace(spec, trading=rng.random() < 0.7, take_away=rng.choice((0, 0, 1, 2, 4)),
                   undetermined=round(rng.choice((0.0, 0.015, 0.1)), 3),
                   false_missing=round(rng.choice((0.0, 0.016, 0.05)), 3))


def with_failure(spec: ChaosSpec) -> ChaosSpec:
    """A third of the specs without a partition, with trading or not, lose one robot at a random
    time in the first 300 s (own stream). A partition longer than the detection time would
    declare live robots failed, which stop when told so but may place a tile meanwhile."""
    rng = random.Random(f"chaos-fail:{spec.index}:{spec.seed}")
    if spec.partition or spec.robots < 2 or rng.random() >= 1 / 3:
        return spec
    return replace(spec, fail=f"{rng.randrange(spec.robots) + 1}@{round(rng.uniform(0.0, 300.0), 1)}")


def chaos_specs(count: int, seed: int = 0, structures: tuple[str, ...] | None = None) -> list[ChaosSpec]:
    """`count` specs drawn from `seed`: the same arguments always give the same suite."""
    rng = random.Random(seed)
    return [with_failure(with_partition(with_correction_faults(draw_spec(i, rng, structures)))) for i in range(count)]


def config_of(spec: ChaosSpec) -> SimConfig:
    cfg = SimConfig(robots=spec.robots, seed=spec.seed, agent=method_settings(spec.method),
                    network=NetworkSettings(NetworkSettings.latency_s, spec.jitter_s, spec.loss, spec.duplication,
                                            parse_partitions(spec.partition, RobotIds.default(spec.robots))),
                    check_invariants=True)
    if not spec.trading:
        cfg = no_trading(cfg)
    if spec.missed:
        take_away = TakeAwaySpec(random_count=spec.take_away)
        faults = PlacementFaults(spec.missed, take_away=take_away,
                                 sensing=SensingModel(spec.undetermined, spec.false_missing))
        cfg = replace(cfg, agent=replace(cfg.agent, error_correction=True, check_before_placing=take_away.any),
                      faults=faults)
    if spec.fail:
        fail = parse_failures(spec.fail, RobotIds.default(spec.robots))
        cfg = replace(cfg, agent=replace(cfg.agent, error_correction=True, failure=FailureSettings()), fail=fail)
    return cfg


@functools.lru_cache(maxsize=64)
def _prepared(structure: str, robots: int) -> tuple[PlanningContext, Plan]:
    """Plans depend on the structure and the team size only: one per worker process."""
    return prepare(load_structure(structure), SimConfig(robots=robots))


def check_run(spec: ChaosSpec) -> dict:
    """One chaos run: how it ended ("ok", "hang" or "invariant") and what it measured."""
    structure = load_structure(spec.structure)
    outcome: dict = {"spec": asdict(spec)}
    try:
        result, trace = run(structure, config_of(spec), prepared=_prepared(spec.structure, spec.robots))
    except SimulationError as exc:
        kind = "invariant" if isinstance(exc.__cause__, AssertionError) else "hang"
        return {**outcome, "outcome": kind, "error": str(exc)}
    standing_to_end = trace.end_time - trace.all_standing_at if trace.all_standing_at is not None else None
    return {**outcome, "outcome": "ok",
            **{k: result[k] for k in ("violations", "order_violations", "built_once", "makespan", "makespan_over_lb",
                                      "messages_sent", "retransmissions", "structure_size", "robots_gave_up_ending",
                                      "placements_failed", "missing_detected", "taken_away", "checks_found_standing",
                                      "placed_on_standing")},
            "end_after_last_tile_s": standing_to_end}


def run_suite(specs: list[ChaosSpec], workers: int | None = None, ray_address: str | None = None) -> list[dict]:
    """Every spec on the worker pool; a run that raised something unexpected counts as a crash."""
    results = map_runs(check_run, specs, workers=workers, ray_address=ray_address, label="chaos")
    return [{"spec": asdict(s), "outcome": "crash", "error": r.error} if is_failure(r) else r
            for s, r in zip(specs, results)]


def tally(outcomes: list[dict]) -> dict:
    """The suite's counts: the bars are 0 hangs, 0 invariant breaks, 0 violations of either kind,
    and every tile standing once in every run."""
    ok = [o for o in outcomes if o["outcome"] == "ok"]
    ended = [o["end_after_last_tile_s"] for o in ok if o["end_after_last_tile_s"] is not None]
    return {
        "runs": len(outcomes),
        "completed": len(ok),
        "hangs": sum(o["outcome"] == "hang" for o in outcomes),
        "invariant_breaks": sum(o["outcome"] == "invariant" for o in outcomes),
        "crashes": sum(o["outcome"] == "crash" for o in outcomes),
        "violations": sum(o["violations"] for o in ok),
        "order_violations": sum(o["order_violations"] for o in ok),
        "not_built_once": sum(not o["built_once"] for o in ok),
        "placed_on_standing": sum(o.get("placed_on_standing", 0) for o in ok),
        "robots_gave_up_ending": sum(o["robots_gave_up_ending"] for o in ok),
        "end_after_last_tile_max_s": max(ended, default=0.0),
        "failed_runs": [(o["spec"]["index"], o["outcome"], o.get("error", "")[:300])
                        for o in outcomes if o["outcome"] != "ok" or o["violations"] or o["order_violations"]
                        or not o["built_once"]],
    }


def passed(counts: dict) -> bool:
    return (counts["completed"] == counts["runs"] and counts["violations"] == 0 and counts["order_violations"] == 0
            and counts["not_built_once"] == 0 and counts["placed_on_standing"] == 0)
