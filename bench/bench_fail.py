"""Robot failure: 1 of 7 robots goes silent at a random time on cube:8 (`m3lab sim --fail`).

For each seed, a robot and a time drawn from the seed (uniform over the robots, and over the
first 90 % of the same draws' makespan without a failure), run with and without the failure
(both with error correction and heartbeats on), with m3lab's trading method (the default) or
the preplanned order (`--no-trading`). Prints how many runs completed with every tile once and
0 violations, the detection time (median, max) and the makespan with the failure against
without, mean [min, max].

    .venv/bin/python bench/bench_fail.py [SEEDS] [--no-trading]
"""

from __future__ import annotations

import random
import statistics
import sys
from dataclasses import replace

from m3lab.coordinator.failure import FailureSettings
from m3lab.coordinator.methods import DEFAULT_METHOD, method_settings
from m3lab.sim.run import SimConfig, no_trading, prepare, run
from m3lab.structure.loader import load_structure

ROBOTS = 7


def config(seed: int, fail: dict[int, float], trading: bool = True) -> SimConfig:
    cfg = SimConfig(robots=ROBOTS, seed=seed, agent=method_settings(DEFAULT_METHOD))
    if not trading:
        cfg = no_trading(cfg)
    return replace(cfg, agent=replace(cfg.agent, error_correction=True, failure=FailureSettings()), fail=fail)


def main(seeds: int = 20, trading: bool = True) -> None:
    structure = load_structure("cube:8")
    prepared = prepare(structure, config(0, {}, trading))
    ok, detected, ratios, makespans = 0, [], [], []
    for seed in range(seeds):
        base, _ = run(structure, config(seed, {}, trading), prepared)
        draw = random.Random(f"fail:{seed}")
        robot, at = draw.randrange(ROBOTS), draw.uniform(0.0, 0.9 * base["makespan"])
        out, _ = run(structure, config(seed, {robot: at}, trading), prepared)
        good = out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0 \
            and out["placed_on_standing"] == 0
        ok += good
        detected += [d for d in out["failure_detected_s"] if d is not None]
        ratios.append(out["makespan"] / base["makespan"])
        makespans.append((base["makespan"], out["makespan"]))
        print(f"seed {seed:2d}: robot {robot + 1} at {at:6.1f} s, detected after {out['failure_detected_s'][0]:.1f} s, "
              f"{out['tiles_reawarded']} tiles auctioned, makespan {out['makespan']:.1f} s against "
              f"{base['makespan']:.1f} s, {'ok' if good else 'FAILED'}", flush=True)
    print(f"{DEFAULT_METHOD + ' trading' if trading else 'no trading'}: "
          f"cube:8, {ROBOTS} robots, 1 failing, seeds 0-{seeds - 1}: {ok} of {seeds} completed with every tile once, "
          f"0 violations of either kind")
    print(f"detection: median {statistics.median(detected):.2f} s, max {max(detected):.2f} s "
          f"(heartbeat {FailureSettings.heartbeat_s:g} s, declared after {FailureSettings.failure_after_s:g} s)")
    print(f"makespan with / without the failure: {statistics.fmean(ratios):.3f} [{min(ratios):.3f}, {max(ratios):.3f}]; "
          f"means {statistics.fmean(b for _, b in makespans):.1f} / {statistics.fmean(a for a, _ in makespans):.1f} s")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--no-trading"]
    main(int(args[0]) if args else 20, trading="--no-trading" not in sys.argv[1:])
