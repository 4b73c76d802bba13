"""Issue 16's last figure for one run log: the discrete-event simulator against a lab run.

    python bench/bench_demo_sim.py RUN_LOG [--seed S] [--json]

RUN_LOG is `m3lab run`'s log (an `m3lab demo` writes it as OUT/run.jsonl). The simulator plans
as `m3lab run` did and is given the run's measured times, taken apart from the log alone
(m3lab.runtime.demo_sim.lab_times: each tile's work, the time at the structure's face, each
scan's duration), with the faces shared as on the lab (m3lab.sim.zones). Printed: the times it
was given, who built each tile in the lab and in the simulator, both completions and their
difference, and the simulator given the measured placement durations alone (waits inside them,
no face shared), the comparison before the faces were modelled.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from m3lab.runtime.demo_sim import simulator_comparison  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log", type=Path, help="the run log (m3lab run --log; m3lab demo: OUT/run.jsonl)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    r = simulator_comparison(args.log, args.seed)
    if args.json:
        print(json.dumps(r))
        return 0
    if not r["compared"]:
        print(f"not compared: {r['why']}")
        return 1
    if r["model"] == "faces and scans":
        scans = r["scans_s"]
        print(f"the lab's times ({r['times']}) from {args.log}: work alone median {r['alone_s']:.1f} s, at the face median {r['at_face_s']:.1f} s, "
              f"{len(scans)} scans{'' if r['times'] == 'measured' else ' that found something'}: median {statistics.median(scans):.1f} s "
              f"(min {min(scans):.1f}, max {max(scans):.1f})" if scans else "no scan found anything")
    demo, sim = r["demo_allocation"], r["sim_allocation"]
    builder = {t: rb for rb, ts in demo.items() for t in ts}
    sim_builder = {t: rb for rb, ts in sim.items() for t in ts}
    ends = r["tile_ends_s"]
    print("tile  lab     simulator  placed at (s): lab  simulator")
    for t in sorted(builder, key=lambda t: ends[str(t)][0]):
        lab_end, sim_end = ends[str(t)]
        print(f"{t:>4}  {builder[t]:<7} {sim_builder.get(t, '-'):<10} {lab_end:>15.1f} {sim_end:>10.1f}"
              f"{'' if builder[t] == sim_builder.get(t) else '  differs'}")
    print(f"allocation: {'the same' if r['allocation_same'] else 'differs in tiles ' + str(r['differing_tiles'])}")
    print(f"completion (the last placement's end): lab {r['demo_completion_s']:.1f} s, simulator "
          f"{r['sim_completion_s']:.1f} s ({100 * r['completion_difference']:+.1f} %)")
    if not r.get("sim_ended", True):
        print(f"the simulated run did not end after its last placement: {r['sim_ending_problem']}")
    if "durations_only" in r:
        d = r["durations_only"]
        print(f"given the placement durations alone (waits inside them, no face shared, 10 s scans): allocation "
              f"{'the same' if d['allocation_same'] else 'differs in tiles ' + str(d['differing_tiles'])}, "
              f"completion {d['sim_completion_s']:.1f} s ({100 * d['completion_difference']:+.1f} %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
