"""Benchmark of the simulator against the issue's figures and the paper's Tables 5 and 6.

Prints, from the same draws per seed:
- makespan / lower bound per Table 5/6 case for the ideal central list schedule, no trading, the
  paper's method (trading) and m3lab's method (split, asks, notices by 2); bar <= 1.10 on cases with >= 125 tiles;
- mean wait after construction against one mean build time (8.07 s);
- messages sent against the paper's count for the same case, and violations / built-once;
- simulator speed on cube:8 with 7 robots (simulated makespan / sim_wall_s, median; bar >= 2000x);
- runs with 30 % message loss (every run completes, 0 violations, every tile built once);
- the wall time of whole `m3lab plan --structure cube:N --robots 64` processes as N grows to 40.

The runs go through m3lab.sim.pool.map_runs: on one worker process per CPU by default
(`--workers N`; 1 runs them here), or on a Ray cluster with `--ray ADDRESS` ('local' starts one).
The figures do not depend on the workers, except the wall times.

    .venv/bin/python bench/bench_sim.py [--quick] [--seeds K] [--workers N] [--ray ADDRESS] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from m3lab.cli.commands.experiments import left_aligned
from m3lab.cli.output import print_table
from m3lab.errors import M3labError
from m3lab.sim.baselines import wait_after_floor, window_pass_rate
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION
from m3lab.cli.sweep import add_sweep_flags, sweep_options
from m3lab.sim.experiments import METHODS, cases, run_cases, summarize_case
from m3lab.sim.network import NetworkSettings
from m3lab.sim.run import SimConfig

RATIO_BAR, RATIO_MIN_TILES = 1.10, 125
SPEED_BAR = 2000.0
PLAN_BAR_S, PLAN_ROBOTS = 60.0, 64
M3LAB = Path(sys.executable).with_name("m3lab")


def fmt(stat: dict, digits: int = 3) -> str:
    return f"{stat['mean']:.{digits}f} [{stat['min']:.{digits}f}, {stat['max']:.{digits}f}]"


def chosen(table: int, only: tuple[str, ...]) -> list:
    return [c for c in cases(table) if c.example in only]


TABLE5 = ("Ex. 1", "Ex. 2", "Ex. 3", "Ex. 4", "Ex. 5", "Ex. 6")
TABLE6 = ("Ex. 7", "Ex. 8", "Ex. 9", "Ex. 10")  # and Table 5's Ex. 6, run once


def tables(seeds: list[int], sweep: dict) -> list[dict]:
    """Table 5's cases, then Table 6's (its Ex. 6 is Table 5's, run once)."""
    results = run_cases(chosen(5, TABLE5) + chosen(6, TABLE6), seeds, METHODS, label="Tables 5 and 6", **sweep)
    summaries = [summarize_case(r) for r in results]
    for s in summaries:
        s["tables"] = "5, 6" if s["example"] == "Ex. 6" else "5" if s["example"] in TABLE5 else "6"
    return summaries


JUDGED = ("trading", "m3lab")  # the methods held to the bars: the paper's, and m3lab's own


def bar_cell(ok: dict[str, bool], barred: bool = True) -> str:
    if not barred:
        return "no bar"
    return ", ".join(f"{'paper' if m == 'trading' else m} {'ok' if ok[m] else 'FAIL'}" for m in JUDGED)


def ratio_rows(summaries: list[dict]) -> tuple[list[list], dict[str, bool]]:
    rows, ok_all = [], dict.fromkeys(JUDGED, True)
    for s in summaries:
        r = s["makespan_over_lb"]
        barred = s["structure_size"] >= RATIO_MIN_TILES
        ok = {m: r[m]["mean"] <= RATIO_BAR for m in JUDGED}
        for m in JUDGED:
            ok_all[m] &= ok[m] or not barred
        rows.append([s["example"], s["tables"], s["structure_size"], s["robot_count"], fmt(r["central"]),
                     fmt(r["no_trading"]), fmt(r["trading"]), fmt(r["m3lab"]), bar_cell(ok, barred)])
    return rows, ok_all


def wait_rows(summaries: list[dict], bar: float) -> tuple[list[list], dict[str, bool]]:
    rows, ok_all = [], dict.fromkeys(JUDGED, True)
    for s in summaries:
        m = s["methods"]
        barred = s["structure_size"] >= RATIO_MIN_TILES
        ok = {k: m[k]["wait_after_mean"]["mean"] <= bar for k in JUDGED}
        for k in JUDGED:
            ok_all[k] &= ok[k] or not barred
        rows.append([s["example"], s["structure_size"], s["robot_count"], fmt(s["central"]["wait_after_mean"], 1),
                     fmt(m["trading"]["wait_after_mean"], 1),
                     fmt(m["m3lab"]["wait_after_mean"], 1), fmt(m["m3lab"]["wait_after_stranded_mean"], 1),
                     fmt(m["no_trading"]["wait_after_mean"], 1),
                     s["paper"]["wait_after_mean"], bar_cell(ok, barred)])
    return rows, ok_all


def message_rows(summaries: list[dict]) -> tuple[list[list], dict[str, bool]]:
    """Messages against the paper's count: the mean over the seeds, as every outcome here; the max is shown."""
    rows, ok_all = [], dict.fromkeys(JUDGED, True)
    for s in summaries:
        m = s["methods"]
        paper = s["paper"]["messages_sent"]
        safe = not s["failures"] and all(m[k]["violations_total"] == 0 and m[k]["built_once_all"] for k in m)
        ok = {k: m[k]["messages_sent"]["mean"] <= paper and safe for k in JUDGED}
        barred = s["structure_size"] >= RATIO_MIN_TILES  # the "same cases"; safety is checked everywhere
        for k in JUDGED:
            ok_all[k] &= (ok[k] or not barred) and safe
        rows.append([s["example"], s["structure_size"], s["robot_count"], fmt(m["trading"]["messages_sent"], 0),
                     fmt(m["m3lab"]["messages_sent"], 0), paper,
                     f"{m['trading']['messages_sent']['mean'] / paper:.2f} / {m['m3lab']['messages_sent']['mean'] / paper:.2f}",
                     f"{m['trading']['acks_sent']['mean']:.0f}",
                     sum(m[k]["violations_total"] for k in m),
                     "yes" if all(m[k]["built_once_all"] for k in m) else "NO", len(s["failures"]),
                     bar_cell(ok) if barred or not safe else "no bar (" + bar_cell(ok) + ")"])
    return rows, ok_all


def speed(summaries: list[dict]) -> dict:
    """cube:8 with 7 robots: simulated makespan over the simulation's own wall time, per run.

    Over the runs of both judged methods, so the slower of the two cannot hide behind the other.
    """
    ex6 = next(s for s in summaries if s["example"] == "Ex. 6")
    runs = [r for m in JUDGED for r in ex6["runs"][m]]
    factors = [r["makespan"] / r["sim_wall_s"] for r in runs]
    return {"case": "cube:8, 7 robots, paper's and m3lab's methods", "runs": len(runs),
            "median_speedup": statistics.median(factors), "min_speedup": min(factors),
            "median_sim_wall_s": statistics.median(r["sim_wall_s"] for r in runs),
            "ok": statistics.median(factors) >= SPEED_BAR}


def lossy(seeds: list[int], sweep: dict, loss: float = 0.3) -> list[dict]:
    """Runs over a network that drops `loss` of all transmissions (messages and acks alike)."""
    base = SimConfig(network=NetworkSettings(loss=loss))
    out = []
    lossy_cases = chosen(5, ("Ex. 3", "Ex. 6")) + chosen(6, ("Ex. 7",))
    for case, result in zip(lossy_cases, run_cases(lossy_cases, seeds, METHODS, base, label=f"{loss:.0%} loss", **sweep)):
        s = summarize_case(result)
        row = {"example": case.example, "structure": case.spec, "robot_count": case.robots, "loss": loss,
               "error": s["error"], "failures": result.failures}
        if not s["error"]:
            row.update({
                "runs": sum(len(v) for v in result.runs.values()),
                "violations": sum(r["violations"] for v in result.runs.values() for r in v),
                "built_once": all(r["built_once"] for v in result.runs.values() for r in v),
                "makespan_over_lb": {m: v["makespan_over_lb"] for m, v in s["methods"].items()},
                "retransmissions": s["methods"]["trading"]["retransmissions"],
                "messages_unacked": s["methods"]["trading"]["messages_unacked"],
            })
        out.append(row)
    return out


def plan_times(sizes: list[int], timeout_s: float, repeats: int = 3) -> list[dict]:
    """Median wall time of `repeats` whole `m3lab plan` processes per size; stops growing once
    one passes the timeout."""
    out = []
    for n in sizes:
        cmd = [str(M3LAB), "plan", "--structure", f"cube:{n}", "--robots", str(PLAN_ROBOTS), "--json"]
        walls, status = [], "ok"
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
            except subprocess.TimeoutExpired:
                status = f"timeout > {timeout_s:.0f} s"
                break
            walls.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                status = f"exit {proc.returncode}: {proc.stderr.strip()[-200:]}"
                break
        wall = statistics.median(walls) if walls and status == "ok" else None
        out.append({"n": n, "tiles": n ** 3, "wall_s": wall, "runs": walls, "status": status})
        print(f"plan cube:{n}: " + (f"median {wall:.1f} s of {len(walls)}" if wall is not None else status),
              file=sys.stderr)
        if status != "ok":
            break
    return out


WINDOW = 10  # the bar is judged on means over 10 seeds


WIDE_CASES = ((5, ("Ex. 3", "Ex. 4", "Ex. 5", "Ex. 6")), (6, TABLE6))


def wide_runs(seeds: int, sweep: dict) -> list:
    """The wide sweep's runs: m3lab's method on every barred case, seeds 0..seeds-1, one map_runs call."""
    wide_cases = [c for table, only in WIDE_CASES for c in chosen(table, only)]
    return run_cases(wide_cases, range(seeds), ("m3lab",), label=f"wait after, {seeds} seeds", **sweep)


def wait_after_wide(seeds: int, bar: float, sweep: dict) -> list[dict]:
    """m3lab's mean wait after on seeds 0..seeds-1 of every barred case, beside the ideal central
    list schedule's from the same draws, how many of the 10-seed windows meet the bar, and the
    floor of any scheduler that knows only expected times (`wait_after_floor`) with how often
    a 10-run mean at that floor meets the bar."""
    out = []
    floors: dict[int, np.ndarray] = {}
    for result in wide_runs(seeds, sweep):
        case = result.case
        ours = [r["wait_after_mean"] for r in result.runs["m3lab"]]
        central = [r["central_list_wait_after_mean"] for r in result.runs["m3lab"]]
        windows = [(ours[i:i + WINDOW], central[i:i + WINDOW]) for i in range(0, len(ours) - WINDOW + 1, WINDOW)]
        floor = floors.setdefault(case.robots, wait_after_floor(PAPER_DISTRIBUTION, case.robots))
        out.append({"example": case.example, "robot_count": case.robots, "seeds": len(ours),
                    "m3lab": statistics.fmean(ours), "central": statistics.fmean(central),
                    "windows": len(windows),
                    "m3lab_windows_ok": sum(statistics.fmean(o) <= bar for o, _ in windows),
                    "central_windows_ok": sum(statistics.fmean(c) <= bar for _, c in windows),
                    "floor": float(floor.mean()), "floor_window_pass_rate": window_pass_rate(floor, WINDOW, bar)})
    return out


def plan_verdict(plans: list[dict]) -> bool | None:
    """cube:40 within the bar; False when it, or a smaller cube, already took longer; None if not tried."""
    if any(p["wall_s"] is None or p["wall_s"] > PLAN_BAR_S for p in plans):
        return False
    last = next((p for p in plans if p["n"] == 40), None)
    return None if last is None else last["status"] == "ok"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 seeds, fewer loss runs, plan sizes up to 16")
    ap.add_argument("--seeds", type=int, help="seeds per case (default 10, --quick 3)")
    ap.add_argument("--first-seed", type=int, default=0, help="seeds run from this one (default 0): a check on other draws")
    ap.add_argument("--plan-sizes", type=str, help="comma-separated N for the plan timing (default 8,12,16,20,25,30,35,40)")
    ap.add_argument("--plan-repeats", type=int, default=3, help="whole plan processes per size, median (default 3)")
    ap.add_argument("--plan-timeout", type=float, default=240.0, help="give up on one plan process after this many s")
    ap.add_argument("--wide-seeds", type=int, default=300,
                    help="m3lab's wait after on this many seeds beside the ideal central list's and the floor (default 300; 0: skip)")
    ap.add_argument("--json", action="store_true", help="print every figure as JSON on stdout")
    add_sweep_flags(ap)
    args = ap.parse_args()
    sweep = sweep_options(args)
    count = args.seeds or (3 if args.quick else 10)
    seeds = list(range(args.first_seed, args.first_seed + count))
    sizes = ([int(x) for x in args.plan_sizes.split(",")] if args.plan_sizes
             else [8, 12, 16] if args.quick else [8, 12, 16, 20, 25, 30, 35, 40])
    mean_build = PAPER_DISTRIBUTION.mean

    t0 = time.perf_counter()
    summaries = tables(seeds, sweep)
    sim_speed = speed(summaries)
    loss_rows = lossy(seeds[:2] if args.quick else seeds[:5], sweep)
    plans = plan_times(sizes, args.plan_timeout, args.plan_repeats)
    wide = wait_after_wide(args.wide_seeds, mean_build, sweep) if args.wide_seeds >= WINDOW else []
    elapsed = time.perf_counter() - t0

    ratios, ratio_ok = ratio_rows(summaries)
    waits, wait_ok = wait_rows(summaries, mean_build)
    messages, msg_ok = message_rows(summaries)
    loss_ok = all(not r["error"] and not r["failures"] and r["violations"] == 0 and r["built_once"]
                  for r in loss_rows)
    verdict = {
        **{f"{'paper' if m == 'trading' else m}: makespan_over_lb_le_1.10": ratio_ok[m] for m in JUDGED},
        **{f"{'paper' if m == 'trading' else m}: wait_after_le_mean_build_time": wait_ok[m] for m in JUDGED},
        **{f"{'paper' if m == 'trading' else m}: messages_le_paper_and_safe": msg_ok[m] for m in JUDGED},
        "speed_ge_2000x": sim_speed["ok"], "loss_0.3_complete_and_safe": loss_ok,
        "plan_cube40_le_60s": plan_verdict(plans),
    }
    if args.json:
        json.dump({"seeds": seeds, "mean_build_time_s": mean_build, "cases": [
            {k: v for k, v in s.items() if k != "runs"} for s in summaries],
            "speed": sim_speed, "loss": loss_rows, "plan": plans, "wait_after_wide": wide, "verdict": verdict,
            "bench_wall_s": elapsed},
            sys.stdout, indent=2)
        print()
        return 0

    n = len(seeds)
    print(f"makespan / lower bound, mean [min, max] over {n} seeds, same draws for every column "
          f"(bar: mean <= {RATIO_BAR} with >= {RATIO_MIN_TILES} tiles)")
    print_table(["case", "table", "tiles", "robots", "central list", "no trading", "paper (trading)",
                 "m3lab", "bar"], left_aligned(ratios))
    print()
    print(f"mean wait after construction (s), mean [min, max] over {n} seeds "
          f"(bar: <= one mean build time, {mean_build:.2f} s, with >= {RATIO_MIN_TILES} tiles)")
    print_table(["case", "tiles", "robots", "central list", "trading", "m3lab", "m3lab: while others start",
                 "no trading", "paper", "bar"], left_aligned(waits))
    print("  (m3lab: while others start = the part of the wait after during which other robots were still "
          "starting tiles; the rest is waiting for placements already begun)")
    print()
    if wide:
        print(f"mean wait after construction (s) over seeds 0-{args.wide_seeds - 1}, m3lab beside the ideal central list "
              f"schedule from the same draws, and how many {WINDOW}-seed windows have a mean within the bar ({mean_build:.2f} s)")
        print_table(["case", "robots", "seeds", "m3lab", "central list", "windows ok: m3lab", "windows ok: central list",
                     "floor", "P(window ok) at the floor"],
                    left_aligned([[w["example"], w["robot_count"], w["seeds"], f"{w['m3lab']:.2f}", f"{w['central']:.2f}",
                                   f"{w['m3lab_windows_ok']} of {w['windows']}", f"{w['central_windows_ok']} of {w['windows']}",
                                   f"{w['floor']:.2f}", f"{w['floor_window_pass_rate']:.2f}"]
                                  for w in wide]))
        all_pass = math.prod(w["floor_window_pass_rate"] for w in wide)
        print(f"  (floor = the mean wait after when no robot is short of ready work until the work runs out for all at once, "
              f"20,000 end games of {PAPER_DISTRIBUTION} draws, the level of a list schedule never short of ready work, "
              f"which knowing only expected times cannot tell the long last placements from the short; "
              f"a scheduler exactly at the floor meets the bar on every case of one {WINDOW}-seed set with probability "
              f"{all_pass:.2f})")
        print()
    print("messages sent (types 1-6, 8, 9, 10; first sends only), mean [min, max]; bar: mean <= the paper's count with >= 125 tiles, "
          "0 violations and every tile built once in every run of every method")
    print_table(["case", "tiles", "robots", "trading", "m3lab", "paper", "ours/paper (paper / m3lab)", "acks",
                 "violations", "built once", "failed runs", "bar"], left_aligned(messages))
    print()
    print(f"simulator speed, {sim_speed['case']}: median {sim_speed['median_speedup']:.0f}x real time "
          f"(min {sim_speed['min_speedup']:.0f}x, median sim_wall_s {sim_speed['median_sim_wall_s']:.3f} s, "
          f"{sim_speed['runs']} runs; bar >= {SPEED_BAR:.0f}x): {'ok' if sim_speed['ok'] else 'FAIL'}")
    print()
    print("30 % message loss (all transmissions, acks included); makespan / lower bound mean [min, max]")
    print_table(["case", "robots", "runs ok", "failed", "violations", "built once", "trading", "no trading",
                 "m3lab", "retransmissions", "unacked", "bar"],
                [[r["example"], r["robot_count"], r.get("runs", 0), len(r["failures"]), r.get("violations", "-"),
                  "yes" if r.get("built_once") else "NO",
                  *([fmt(r["makespan_over_lb"][m]) for m in ("trading", "no_trading", "m3lab")]
                    if not r["error"] else [r["error"], "", ""]),
                  fmt(r["retransmissions"], 0) if not r["error"] else "-",
                  fmt(r["messages_unacked"], 0) if not r["error"] else "-",
                  "ok" if not r["error"] and not r["failures"] and r["violations"] == 0 and r["built_once"] else "FAIL"]
                 for r in loss_rows])
    for r in loss_rows:
        for f in r["failures"]:
            print(f"  {r['example']} FAILED: seed {f['seed']}, {f['method']}: {f['error']}")
    print()
    print(f"planning time: whole `m3lab plan --structure cube:N --robots {PLAN_ROBOTS} --json` processes "
          f"(wall time, median of {args.plan_repeats} runs each; bar: cube:40 <= {PLAN_BAR_S:.0f} s)")
    print_table(["N", "tiles", "median wall s", "status"],
                [[p["n"], p["tiles"], f"{p['wall_s']:.1f}" if p["wall_s"] is not None else "-", p["status"]]
                 for p in plans])
    print()
    print("verdict: " + ", ".join(f"{k} {'-' if v is None else 'ok' if v else 'FAIL'}" for k, v in verdict.items()))
    print(f"(bench wall time {elapsed:.0f} s)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except M3labError as exc:  # a missing extra, a bad --workers or --ray: one line, as the CLI says it
        print(f"bench_sim: error: {exc}", file=sys.stderr)
        sys.exit(2)
