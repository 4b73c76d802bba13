"""Robot failure over Zenoh (`m3lab team --fail`): 1 of 7 robots' sessions closes mid-run on cube:5.

For each seed, a run without a failure and one with robot R's session closed at time T (R and
T drawn from the seed, T uniform over the first 60 % of the run without the failure, at full
scale), both with the default method, at `--speedup 20`, each `m3lab team` in its own process.
Prints per run whether it completed with every tile once and 0 violations of either kind, the
detection time (wall seconds from the session's close to the last neighbour's declaration: the
liveliness token's end, not scaled) and the makespan (at full scale) with / without the failure.
Wall-clock timings depend on the machine's load: note `uptime` beside them.

    .venv/bin/python bench/bench_team_fail.py [SEEDS]
"""

from __future__ import annotations

import json
import random
import statistics
import subprocess
import sys

ROBOTS, STRUCTURE, SPEEDUP = 7, "cube:5", 20


def team(seed: int, *extra: str) -> dict:
    cmd = [sys.executable, "-m", "m3lab.cli.main", "team", "--structure", STRUCTURE, "--robots", str(ROBOTS),
           "--seed", str(seed), "--speedup", str(SPEEDUP), "--timeout-s", "600", "--json", *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"seed {seed}: m3lab team {' '.join(extra)} failed: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout)


def main(seeds: int = 5) -> None:
    ok, detected, ratios = 0, [], []
    for seed in range(seeds):
        base = team(seed, "--fail", f"{ROBOTS}@1000000")  # the same settings, the failure never comes
        draw = random.Random(f"team-fail:{seed}")
        robot, at = draw.randrange(ROBOTS) + 1, draw.uniform(0.0, 0.6 * base["makespan_scaled_s"])
        out = team(seed, "--fail", f"{robot}@{at:.1f}")
        good = out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0 \
            and out["placed_on_standing"] == 0
        ok += good
        detected += [d for d in out["failure_detected_s"] if d is not None]
        ratios.append(out["makespan_scaled_s"] / base["makespan_scaled_s"])
        print(f"seed {seed}: robot {robot} at {at:6.1f} s, detected after {out['failure_detected_s'][0]:.3f} s wall, "
              f"{out['tiles_reawarded']} tiles auctioned, makespan {out['makespan_scaled_s']:.1f} s against "
              f"{base['makespan_scaled_s']:.1f} s, rejected {out['messages_rejected'] or 0}, "
              f"{'ok' if good else 'FAILED'}", flush=True)
    print(f"over Zenoh, {STRUCTURE}, {ROBOTS} robots, 1 failing, speedup {SPEEDUP}, seeds 0-{seeds - 1}: "
          f"{ok} of {seeds} completed with every tile once, 0 violations of either kind")
    print(f"detection (liveliness token): median {statistics.median(detected):.3f} s, max {max(detected):.3f} s wall")
    print(f"makespan with / without the failure: {statistics.fmean(ratios):.3f} [{min(ratios):.3f}, {max(ratios):.3f}]")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
