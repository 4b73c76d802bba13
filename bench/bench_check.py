"""Benchmark of `m3lab check`: wall time for a whole simulated lab, as an operator runs it.

Run: python bench/bench_check.py [--runs N] [--lab LAB ...] [--json]

For each lab file (default examples/lab.yaml and examples/demo-lab.yaml) it starts `m3lab fake
lab --lab LAB` (its own process: every robot's Create, URG and arm on ptys, the scanning robot's
Kinect and the overhead cameras rendered, all from one World), waits for the simulated lab's
file, then runs `m3lab check --lab SIMLAB --json` N times, each as its own process, timed from
start to exit (Python start-up and imports included; `m3lab --version` is timed as the start-up
every command pays). Figures: median, min and max over the runs; each device kind's probe time
as check reports it (`elapsed_s`; the probes run side by side, so the slowest sets the wall
time); every run's exit code and devices answering; the load before and after (the machine is
shared). The fake lab is ended by its pid.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from m3lab.runtime.simlab import CLI  # noqa: E402

LABS = [ROOT / "examples" / "lab.yaml", ROOT / "examples" / "demo-lab.yaml"]


def spread(values: list[float]) -> dict[str, float]:
    return {"median_s": statistics.median(values), "min_s": min(values), "max_s": max(values)}


def start_fake_lab(lab: Path, folder: Path, timeout_s: float = 120.0) -> tuple[subprocess.Popen, Path]:
    out = folder / "sim-lab.yaml"
    proc = subprocess.Popen([*CLI, "fake", "lab", "--lab", str(lab), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=open(folder / "fake-lab.err", "w"), text=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        if line.strip():
            return proc, Path(json.loads(line)["lab"])
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    stop(proc)
    raise SystemExit(f"m3lab fake lab --lab {lab} wrote no lab file: {(folder / 'fake-lab.err').read_text()[-800:]}")


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


def bench_lab(lab: Path, runs: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        proc, sim_lab = start_fake_lab(lab, folder)
        try:
            walls, exits, answering, slowest, kinds = [], [], [], [], defaultdict(list)
            devices = 0
            for _ in range(runs):
                t0 = time.perf_counter()
                done = subprocess.run([*CLI, "check", "--lab", str(sim_lab), "--json"], capture_output=True, text=True)
                walls.append(time.perf_counter() - t0)
                exits.append(done.returncode)
                report = json.loads(done.stdout) if done.stdout.strip() else {"devices": []}
                devices = len(report["devices"])
                answering.append(sum(1 for d in report["devices"] if d["ok"]))
                for d in report["devices"]:
                    kinds[d["kind"]].append(d["elapsed_s"])
                slowest.append(max((d["elapsed_s"] for d in report["devices"]), default=0.0))
                if done.returncode != 0:
                    print(f"{lab.name}: exit {done.returncode}: {done.stderr.strip()[-400:]}", file=sys.stderr)
        finally:
            stop(proc)
    return {"lab": str(lab.relative_to(ROOT)), "devices": devices, "runs": runs, "command": spread(walls),
            "slowest_probe": spread(slowest),
            "exit_codes": exits, "answering": answering,
            "probe_by_kind": {k: {**spread(v), "count": len(v) // runs} for k, v in sorted(kinds.items())}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--lab", type=Path, action="append", help="a lab file to simulate (default: both examples)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    startup = []
    for _ in range(args.runs):  # what every m3lab command pays before it starts: the baseline
        t0 = time.perf_counter()
        subprocess.run([*CLI, "--version"], capture_output=True, check=True)
        startup.append(time.perf_counter() - t0)
    labs = [bench_lab(lab.resolve(), args.runs) for lab in (args.lab or LABS)]
    result = {"labs": labs, "startup": spread(startup), "load_before": load_before,
              "load_after": os.getloadavg()[0], "cores": os.cpu_count()}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"m3lab check on a whole simulated lab (m3lab fake lab), {args.runs} runs each, "
          f"load {load_before:.1f} -> {result['load_after']:.1f} on {os.cpu_count()} cores")
    b = result["startup"]
    print(f"  m3lab --version (start-up alone): median {b['median_s']:.2f} s (min {b['min_s']:.2f}, max {b['max_s']:.2f})")
    for r in labs:
        c = r["command"]
        print(f"{r['lab']}: {r['devices']} devices; exit codes {sorted(set(r['exit_codes']))}, answering "
              f"{min(r['answering'])}-{max(r['answering'])} of {r['devices']}")
        print(f"  the command (start to exit): median {c['median_s']:.2f} s (min {c['min_s']:.2f}, max {c['max_s']:.2f})")
        w = r["slowest_probe"]
        print(f"  its slowest probe (the probes run side by side): median {w['median_s']:.2f} s "
              f"(min {w['min_s']:.2f}, max {w['max_s']:.2f})")
        for kind, k in r["probe_by_kind"].items():
            print(f"  {kind:<7} x{k['count']}: probe median {k['median_s']:.3f} s (min {k['min_s']:.3f}, max {k['max_s']:.3f})")
    return 0 if all(set(r["exit_codes"]) == {0} for r in labs) else 1


if __name__ == "__main__":
    sys.exit(main())
