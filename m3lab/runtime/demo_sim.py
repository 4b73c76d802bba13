"""The discrete-event simulator against a demo: the same plan, the demo's measured placement times.

Issue 16: "the discrete-event simulator, given the demo's measured placement durations, gives the
same allocation and a completion time within 10 % of the demo's". The run log of a lab run holds
each placement (robot, tile, start, end on one clock). This module plans the structure as
`m3lab run` did (m3lab.runtime.operator: the paper's expected times, the lab's assembly robots),
gives `m3lab.sim.engine.simulate` each tile's measured duration (a rebuilt tile's first one), and
compares who built each tile and when the last placement ended. A measured duration holds all the
robot did for that tile: driving, waiting for a zone another robot held, picking and placing.
"""

from __future__ import annotations

from pathlib import Path


def simulator_comparison(log_path: Path, seed: int = 0) -> dict:
    """`{"allocation_same", "differing_tiles", "demo_completion_s", "sim_completion_s",
    "completion_difference"}` for the lab run logged at `log_path`."""
    from m3lab.coordinator.methods import DEFAULT_METHOD, method_settings
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.sim.engine import simulate
    from m3lab.sim.network import NetworkSettings
    from m3lab.sim.runlog import read_run_log
    from m3lab.structure.loader import load_structure

    log = read_run_log(log_path)
    ids = log.ids
    structure = load_structure(log.settings["structure"])
    demo_builder: dict[int, str] = {}
    measured: dict[int, float] = {}
    for p in sorted(log.placements, key=lambda p: p["start"]):
        measured.setdefault(int(p["tile"]), float(p["end"]) - float(p["start"]))
        demo_builder[int(p["tile"])] = str(p["robot"])
    missing = sorted(set(structure.to_build()) - set(measured))
    if missing:
        return {"compared": False, "why": f"the demo placed no tile {missing}"}
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, len(ids.assembly)).plan
    agents = method_settings(str(log.settings.get("method") or DEFAULT_METHOD))
    trace = simulate(ctx, plan, measured, seed, agents, NetworkSettings())
    sim_builder = {p.tile: ids.name(p.robot) for p in trace.placements}
    differing = sorted(t for t in measured if sim_builder.get(t) != demo_builder.get(t))
    demo_end = max(float(p["end"]) for p in log.placements)
    sim_end = max(p.end for p in trace.placements)
    return {"compared": True, "allocation_same": not differing, "differing_tiles": differing,
            "demo_allocation": {r: sorted(t for t, b in demo_builder.items() if b == r) for r in ids.assembly},
            "sim_allocation": {r: sorted(t for t, b in sim_builder.items() if b == r) for r in ids.assembly},
            "demo_completion_s": demo_end, "sim_completion_s": sim_end,
            "completion_difference": (sim_end - demo_end) / demo_end if demo_end > 0 else None}
