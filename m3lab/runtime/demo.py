"""`m3lab demo`: section 6's physical experiment on the simulated lab, as separate OS processes.

The simulated lab (`m3lab fake lab` on examples/lab.yaml: the testbed structure, two assembly
robots, the scanning robot, two overhead cameras), the localizer (`m3lab localize --live
--zenoh` on the rendered frames), one `m3lab robot` per robot, and `m3lab run` with its run log,
MCAP recording and HTML report (m3lab.viz). Tiles are taken away during the build by the
simulated lab (`--take-away`, the simulator's rule); the scanning robot's real inspection finds
them, the auction gives them out again. At the end, one JSON line: the run's summary (the keys
of `m3lab sim --json`) with what the truth says (the simulated lab's World log: tiles standing,
placement errors, near misses).

On a real lab (`DemoRequest.real_lab`, `m3lab demo --lab LAB`) the same experiment runs without
the simulated lab: the robot processes (here, unless they run on the robots' own machines) and
the localizer on the lab file, then `m3lab run`. Nothing knows the truth there: tiles are taken
away by hand, `placed` is the tiles the run log says were placed (once at least: a tile taken
away and not rebuilt still counts), and the truth's figures are None.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

import m3lab
from m3lab.errors import ConfigError
from m3lab.runtime.simlab import CLI, LabProcesses, SimLabError, SimulatedLab

#: the lab of the demo: section 6's testbed laid out so that the robots' drives never cross (examples/demo-lab.yaml)
EXAMPLE_LAB = Path(m3lab.__file__).resolve().parents[1] / "examples" / "demo-lab.yaml"


#: the simulated lab's wheels, with the sensors their loops close on (the Create's stream, the laser),
#: run this many times faster than real time (docs/simulated_lab.md, "Dilated time"). 4: with the
#: alignment on the newest scan and camera poses judged in the host's time, demos at 4 complete;
#: at 6 and 8 pickups missed three times in a row on 2 cores (docs/demo.md row 27; one run at
#: each completed after row 39, not benched over seeds)
DEMO_WHEEL_SPEEDUP = 4.0

#: a random take-away happens within this much of the robots' own time from the start (the host's
#: time is this over the wheel speedup): early enough in the build that its tiles are seen again
DEMO_TAKE_AWAY_HORIZON_S = 300.0


@dataclass
class DemoRequest:
    out: Path
    speedup: float = 8.0
    seed: int = 0
    robots: int | None = None          # assembly robots (default: the lab file's)
    take_away: str = ""
    live_view: int | None = None
    timeout_s: float = 3600.0
    localizer: bool = True
    lab: Path = EXAMPLE_LAB
    wheel_speedup: float = DEMO_WHEEL_SPEEDUP
    real_lab: bool = False             # `lab` is a real lab's file: no simulated lab, no truth
    start_robots: bool = True          # start the robot processes here (False: they run on the robots)
    detector: str = "opencv"           # the localizer's tag detector (m3lab localize --detector)


def lab_with_robots(source: Path, robots: int | None, folder: Path) -> Path:
    """The lab file with its first `robots` assembly robots (and the scanning robot)."""
    if robots is None:
        return source
    from m3lab.labconfig import with_absolute_paths

    doc = yaml.safe_load(source.read_text())
    assembly = [r for r in doc["robots"] if r.get("role", "assembly") == "assembly"]
    if not 1 <= robots <= len(assembly):
        raise ConfigError(f"--robots {robots}: {source} has {len(assembly)} assembly robots (1..{len(assembly)})")
    keep = {r["id"] for r in assembly[:robots]} | {r["id"] for r in doc["robots"] if r.get("role") == "scanning"}
    doc["robots"] = [r for r in doc["robots"] if r["id"] in keep]
    doc["park_poses"] = {k: v for k, v in (doc.get("park_poses") or {}).items() if k in keep}
    with_absolute_paths(doc, source.resolve().parent)
    path = folder / f"lab-{robots}-robots.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def truth(world_log: Path) -> dict:
    """What the simulated lab's World says: tiles standing at the end, placement errors, near misses."""
    standing: dict[int, float] = {}
    errors: dict[int, float] = {}
    near = collisions = 0
    for raw in world_log.read_text().splitlines():
        e = json.loads(raw)
        kind = e.get("event")
        if kind == "Release" and e.get("tile_id") is not None:
            if e["state"] == "standing":
                standing[int(e["tile_id"])] = e["time_s"]
                if e.get("error_xy_m") is not None:
                    errors[int(e["tile_id"])] = e["error_xy_m"]
            else:
                standing.pop(int(e["tile_id"]), None)
        elif kind == "TakenAway":
            standing.pop(int(e["tile_id"]), None)
        elif kind == "NearMiss":
            near += 1
        elif kind == "Collision":
            collisions += 1
    err = list(errors.values())
    return {"standing_ids": sorted(standing), "near_misses": near, "collisions": collisions,
            "placement_error_median_m": statistics.median(err) if err else None,
            "placement_error_max_m": max(err) if err else None}


def localization(folder: Path) -> dict:
    """The localizer's poses (its records in `localizer.jsonl`) against the truth the cameras were
    shown (`truth.jsonl`, `m3lab fake lab --truth`), each record judged by the picture nearest its
    stamp (m3lab.mocks.localization_error)."""
    from types import SimpleNamespace

    from m3lab.mocks.localization_error import TruthHistory, localization_error

    records, history = [], TruthHistory(size=10**7)
    for name, into in (("localizer.jsonl", records), ("truth.jsonl", None)):
        path = folder / name
        for raw in (path.read_text().splitlines() if path.exists() else []):
            try:
                line = json.loads(raw)
            except ValueError:
                continue   # a line torn by the process's end
            if into is not None:
                if isinstance(line, dict) and "robot" in line:
                    into.append(line)
            else:
                robots = {r: SimpleNamespace(id=r, pose=tuple(p)) for r, p in line["robots"].items()}
                history.record(SimpleNamespace(robots=robots), float(line["stamp"]))  # type: ignore[arg-type]
    return localization_error(lambda: SimpleNamespace(robots={}), records, history)  # type: ignore[arg-type,return-value]


def run_demo(req: DemoRequest, show) -> dict:  # type: ignore[no-untyped-def]
    from m3lab.runtime.demo_sim import comparison_summary
    from m3lab.structure.loader import load_structure

    t0 = time.monotonic()
    req.out.mkdir(parents=True, exist_ok=True)
    lab_file = lab_with_robots(req.lab, req.robots, req.out)
    elsewhere = 0   # robot processes running on the robots' own machines
    if req.real_lab:
        from m3lab.labconfig import load_lab_config

        lab = load_lab_config(lab_file)
        elsewhere = 0 if req.start_robots else len(lab.robots)
        processes: LabProcesses = LabProcesses(lab_file, req.out, robots=None if req.start_robots else [],
                                               localizer=req.localizer and bool(lab.cameras), detector=req.detector)
    else:
        processes = SimulatedLab(lab_file, req.out, speedup=req.speedup, wheel_speedup=req.wheel_speedup,
                                 seed=req.seed, take_away=req.take_away,
                                 take_away_horizon_s=DEMO_TAKE_AWAY_HORIZON_S / req.wheel_speedup,
                                 localizer=req.localizer, detector=req.detector)
    with processes:
        show(f"{'lab' if req.real_lab else 'simulated lab up'}: {processes.run_lab} "
             f"({processes.robot_processes} robot processes started here)")
        args = [*CLI, "run", "--lab", str(processes.run_lab), "--log", str(req.out / "run.jsonl"),
                "--record", str(req.out / "run.mcap"), "--report", str(req.out / "report.html"),
                "--overwrite", "--json", "--timeout-s", "300"]
        if not req.real_lab:
            args += ["--truth", str(req.out / "truth.jsonl")]
        if req.live_view is not None:
            args += ["--live-view", str(req.live_view)]
        operator = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # the run's whole time is bounded: the terminal's lines are read until m3lab run ends
        timed_out = threading.Event()

        def stop_the_run() -> None:
            timed_out.set()
            operator.terminate()
        limit = threading.Timer(req.timeout_s, stop_the_run)
        limit.daemon = True
        limit.start()
        try:
            for line in operator.stderr:  # type: ignore[union-attr]
                show(line.rstrip())
            operator.wait(30)
            summary = json.loads(operator.stdout.read() or "{}")  # type: ignore[union-attr]
        finally:
            limit.cancel()
            if operator.poll() is None:
                operator.terminate()
                operator.wait(30)
    if not summary:
        raise SimLabError(f"m3lab run ended ({operator.returncode}) without a summary"
                          + (f": stopped after the demo's {req.timeout_s:g} s" if timed_out.is_set() else ""))
    structure = load_structure(summary["structure"]) if summary.get("structure") else None
    to_build = set(structure.to_build()) if structure else set()
    if req.real_lab:   # no truth: what the run log says
        world = {"standing_ids": None, "placement_error_median_m": None, "placement_error_max_m": None,
                 "near_misses": None, "collisions": None}
        placed, taken_away = summary.get("placed"), None
        located = {"localization_error_p50_m": None, "localization_error_p95_m": None, "localization_samples": None}
    else:
        world = truth(req.out / "world.jsonl")
        placed = len(to_build & set(world["standing_ids"]))
        taken_away = len([1 for raw in (req.out / "world.jsonl").read_text().splitlines()
                          if json.loads(raw).get("event") == "TakenAway"])
        located = _localization_figures(req.out)
    return {"structure_size": summary.get("structure_size"),
            "placed": placed,
            "violations": summary.get("violations"),
            "order_violations": summary.get("order_violations"),
            "taken_away": taken_away,
            "missing_detected": summary.get("missing_detected"),
            "tiles_reawarded": summary.get("tiles_reawarded"),
            "messages_sent": summary.get("messages_sent"),
            "robot_processes": processes.robot_processes + elsewhere,
            "wall_s": time.monotonic() - t0,
            "completed": summary.get("completed", False),
            "built_once": summary.get("built_once"),
            "placed_by": "run log" if req.real_lab else "truth",
            "placement_error_median_m": world["placement_error_median_m"],
            "placement_error_max_m": world["placement_error_max_m"],
            "near_misses": world["near_misses"], "collisions": world["collisions"],
            **located,
            "report": summary.get("report"), "recording": summary.get("recording"),
            "log": str(req.out / "run.jsonl"),
            # the discrete-event simulator given this run's measured times (m3lab.runtime.demo_sim)
            "simulator": comparison_summary(req.out / "run.jsonl", req.seed)}


def _localization_figures(folder: Path) -> dict:
    loc = localization(folder)
    some = loc["samples"] > 0   # no NaN in the JSON line: None when no pose was judged
    return {"localization_error_p50_m": loc["position_error_p50_m"] if some else None,
            "localization_error_p95_m": loc["position_error_p95_m"] if some else None,
            "localization_samples": loc["samples"]}
