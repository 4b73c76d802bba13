"""Benchmark of `m3lab robot`'s stops: Estop published -> the Create's stop bytes, and SIGTERM -> the same.

Run: .venv/bin/python bench/bench_robot.py [--estops N] [--sigterms N] [--json]

One simulated robot (`m3lab.mocks.robot_bench.RobotBench`: a FakeRobot on ptys in this process,
a real `m3lab robot` process on them, this process as the operator on Zenoh over loopback). For
each estop: Assign (with resume after the first), Start, wait until the wheels turn, publish a
sealed Estop on `<prefix>/control/estop`, and take from the simulator's side when Drive Direct
(0, 0) arrived (time.monotonic(), one clock for both processes). The robot's own Event gives the
part inside it (receipt -> the Create stopped and passive: Drive Direct (0, 0) and Start written). For each SIGTERM a new robot process is started, run
until the wheels turn, and signalled. Medians with min and max; the load is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import tempfile
import time
from pathlib import Path

from m3lab.mocks.robot_bench import RobotBench, first_stop_after

STRUCTURE = Path(__file__).parents[1] / "tests" / "behaviours" / "data" / "two_blocks.yaml"


def summary(values: list[float]) -> dict:
    return {"median_ms": 1e3 * statistics.median(values), "min_ms": 1e3 * min(values), "max_ms": 1e3 * max(values),
            "runs": len(values)}


def estops(n: int) -> tuple[list[float], list[float]]:
    at_create, in_robot = [], []
    with tempfile.TemporaryDirectory() as tmp:
        bench = RobotBench.make(Path(tmp), STRUCTURE)
        try:
            bench.start_robot()
            for k in range(n):
                bench.assign_and_start(f"run{k}", resume=k > 0)
                bench.wait(bench.driving, 60, "the wheels to turn")
                time.sleep(0.3)
                seen = len(bench.events)
                t0 = bench.estop()
                bench.wait(lambda: bench.state() == "estopped", 10, "estopped")
                at_create.append(first_stop_after(bench.commands, t0) - t0)
                bench.wait(lambda: any(e.record.get("kind") == "estop" for e in bench.events[seen:]), 5, "the hook")
                hook = next(e.record for e in bench.events[seen:] if e.record.get("kind") == "estop")
                in_robot.append(hook["create_safe_monotonic_s"] - hook["received_monotonic_s"])
        finally:
            bench.close()
    return at_create, in_robot


def sigterms(n: int) -> list[float]:
    out = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp:
            bench = RobotBench.make(Path(tmp), STRUCTURE)
            try:
                proc = bench.start_robot()
                bench.assign_and_start()
                bench.wait(bench.driving, 60, "the wheels to turn")
                time.sleep(0.3)
                t0 = time.monotonic()
                proc.send_signal(signal.SIGTERM)
                proc.wait(30)
                out.append(first_stop_after(bench.commands, t0) - t0)
            finally:
                bench.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estops", type=int, default=10)
    parser.add_argument("--sigterms", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ["M3LAB_ALLOW_MOTION"] = "1"
    load = os.getloadavg()[0]
    at_create, in_robot = estops(args.estops)
    terms = sigterms(args.sigterms) if args.sigterms else []
    result = {"load_1min": load, "estop_to_stop_bytes": summary(at_create),
              "estop_receipt_to_create_safe": summary(in_robot),
              **({"sigterm_to_stop_bytes": summary(terms)} if terms else {})}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"load average (1 min) at the start: {load:.1f}")
    for name, s in result.items():
        if isinstance(s, dict):
            print(f"{name}: median {s['median_ms']:.2f} ms, min {s['min_ms']:.2f}, max {s['max_ms']:.2f} "
                  f"({s['runs']} runs)")


if __name__ == "__main__":
    main()
