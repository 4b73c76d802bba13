"""The paper's simulation experiments (Tables 5, 6 and 1), run from the same draws per seed.

Each case is run, for every seed, with the paper's method (online trading), with no trading
(each robot follows its planned order), and with m3lab's method (the paper's trading with
splits and placement notices two at a time). The ideal central list
schedule and the lower bound come from the same run's draws (`run.summarize`). Planning uses
the expected build times only, so a case is planned once and its plan serves every seed.

Two cases need more than a structure and a robot count:
- Ex. 12 starts one robot with only its root: the rest of its Phase I tree goes to its N1
  neighbours (`lopsided_plan`). Phase II is not run on that plan, since it would balance the
  lopsided start away before the robots begin; recovering from it is the online trading's job.
- Ex. 13 adds "built before" constraints across a wall of the cube (`wall_constraints`).
"""

from __future__ import annotations

import heapq
import statistics
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial

import networkx as nx

from m3lab.errors import ConfigError, StructureError
from m3lab.ids import robot_id
from m3lab.planning.context import PlanningContext
from m3lab.planning.forest import Forest
from m3lab.planning.plan import Plan
from m3lab.planning.planner import make_plan
from m3lab.planning.roots import ring_neighbours
from m3lab.planning.sequence import sequence
from m3lab.sim.buildtimes import actual_times, expected_times
from m3lab.sim.engine import SimulationError
from m3lab.sim.paper import TABLES, PaperCase, paper_case
from m3lab.sim.pool import map_runs
from m3lab.sim.results import public_result
from m3lab.coordinator.methods import method_settings
from m3lab.sim.run import SimConfig, no_trading, run
from m3lab.structure.admissibility import check_admissible
from m3lab.structure.cube import cube, cube_id
from m3lab.structure.loader import load_structure
from m3lab.structure.model import Structure

METHODS = ("trading", "no_trading", "m3lab")
#: column and legend names: m3lab's runs of each method, never to be confused with the paper's
#: printed figures, which the reports call PAPER_PRINTED
METHOD_LABEL = {"central": "ideal central list", "no_trading": "no trading (m3lab run)",
                "trading": "paper's method (m3lab run)", "m3lab": "m3lab's method"}
PAPER_PRINTED = "paper (printed)"

# Ex. 13: the paper's rows y = 4 and y = 5, counted from 1; our cube coordinates count from 0.
EX13_BEFORE_ROW, EX13_AFTER_ROW = 3, 4
EX12_ROBOT = 0  # the robot that starts with only its root


# ---- case definitions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    """One experiment: what is built, by how many robots, and how its plan is made."""

    table: int
    example: str
    spec: str                              # how the structure is described to a user
    robots: int
    build: Callable[[], Structure]         # picklable (a top-level function or a partial), for worker processes
    lopsided_robot: int | None = None      # Ex. 12: this robot starts with only its root

    @property
    def paper(self) -> PaperCase:
        return paper_case(self.table, self.example)


def wall_constraints(n: int, before_row: int = EX13_BEFORE_ROW, after_row: int = EX13_AFTER_ROW) -> list[tuple[int, int]]:
    """Ex. 13: every tile in row y = before_row is built before its neighbour in row y = after_row."""
    return [(cube_id(n, x, before_row, z), cube_id(n, x, after_row, z)) for z in range(n) for x in range(n)]


def _cube_case(table: int, example: str, n: int, robots: int) -> Case:
    return Case(table, example, f"cube:{n}", robots, partial(cube, n))


def _ex13() -> Structure:
    structure = cube(8, constraints=wall_constraints(8), name="cube:8+wall")
    check_admissible(structure)
    return structure


def cases(table: int) -> list[Case]:
    """The cases of one of the paper's tables, in the paper's column order."""
    if table == 5:
        return [_cube_case(5, p.example, n, 7) for p, n in zip(TABLES[5], range(3, 9))]
    if table == 6:
        return [_cube_case(6, p.example, 8, p.robots) for p in TABLES[6]]
    if table == 1:
        return [
            Case(1, "Ex. 11", "example11", 4, partial(load_structure, "example11")),
            Case(1, "Ex. 12", "cube:8, robot 1 starts with its root only", 7, partial(cube, 8),
                 lopsided_robot=EX12_ROBOT),
            Case(1, "Ex. 13", f"cube:8 + rows y={EX13_BEFORE_ROW}->{EX13_AFTER_ROW} constraints", 7, _ex13),
        ]
    raise ConfigError(f"--table {table}: the paper's simulation tables are 5, 6 and 1")


# ---- Ex. 12: a lopsided start -------------------------------------------------------------------

def check_invariant(ctx: PlanningContext, plan: Plan) -> None:
    """G_C together with every child -> parent edge must have no cycle (no robot waits on itself)."""
    graph = nx.DiGraph(ctx.structure.constraint_graph.subgraph(ctx.to_build))
    graph.add_edges_from(plan.tree_edges())
    if not nx.is_directed_acyclic_graph(graph):
        cycle = " -> ".join(str(u) for u, _ in nx.find_cycle(graph))
        raise StructureError(f"{ctx.structure.name}: plan breaks the invariant, cycle {cycle}")


def _tree_distance(ctx: PlanningContext, plan: Plan) -> dict[int, float]:
    """Planar path length from each tile up its tree to its robot's root."""
    dist: dict[int, float] = {}
    for tile in plan.owner:
        chain = []
        t: int | None = tile
        while t is not None and t not in dist:
            chain.append(t)
            t = plan.parent[t]
        base = 0.0 if t is None else dist[t]
        for c in reversed(chain):
            p = plan.parent[c]
            base = 0.0 if p is None else base + ctx.distance(c, p)
            dist[c] = base
    return dist


def lopsided_plan(ctx: PlanningContext, plan: Plan, robot: int, w: float) -> Plan:
    """Ex. 12: `robot` keeps only its root; its other tiles join its N1 neighbours' trees.

    The neighbours' trees grow into the freed tiles as Phase I grows trees: each freed tile joins
    the neighbour tree it is closest to along G_R (path length to that tree's root), its parent
    is the next tile on that path, and among equally short paths the highest next tile wins, so
    columns keep hanging under their top tile. Each attachment goes through `Forest.move` and is
    checked with `Forest.creates_cycle`; the finished plan is checked whole, then sequenced.
    """
    if not 0 <= robot < plan.robots:
        raise ConfigError(f"lopsided start: no robot {robot} among {plan.robots}")
    root = plan.roots[robot]
    neighbours = set(ring_neighbours(ctx.structure, plan.roots)[robot])
    freed = {t for t, r in plan.owner.items() if r == robot and t != root}
    if not neighbours:
        raise StructureError("lopsided start: a single robot has no N1 neighbours to take its tiles")
    dist = {t: d for t, d in _tree_distance(ctx, plan).items() if plan.owner[t] in neighbours}
    height = ctx.height
    # Dijkstra from the neighbours' trees into the freed tiles, along G_R edges freed -> known
    into: dict[int, list[int]] = {t: [] for t in plan.owner}
    for t in freed:
        for p in ctx.route_succ[t]:
            if p in freed or p in dist:
                into[p].append(t)
    queue = [(d, t) for t, d in dist.items()]
    heapq.heapify(queue)
    settled: set[int] = set()
    while queue:
        d, p = heapq.heappop(queue)
        if p in settled:
            continue
        settled.add(p)
        for t in into[p]:
            nd = d + ctx.distance(t, p)
            if t not in settled and nd < dist.get(t, float("inf")) - 1e-12:
                dist[t] = nd
                heapq.heappush(queue, (nd, t))
    stranded = sorted(freed - settled)
    if stranded:
        raise StructureError(
            f"lopsided start: tiles {stranded[:12]} of robot {robot} have no G_R path into the trees "
            f"of its N1 neighbours {sorted(neighbours)}")
    forest = Forest(ctx, plan)
    for t in sorted(freed, key=lambda t: (dist[t], -height[t], t)):
        options = [p for p in ctx.route_succ[t] if p in dist and forest.owner[p] in neighbours
                   and abs(dist[p] + ctx.distance(t, p) - dist[t]) <= 1e-9]
        options.sort(key=lambda p: (-height[p], p))
        parent = next((p for p in options if not forest.creates_cycle(t, p)), None)
        if parent is None:
            raise StructureError(f"lopsided start: tile {t} cannot join a neighbour's tree without a cycle")
        forest.move([t], t, parent, forest.owner[parent])
    out = forest.to_plan()
    check_invariant(ctx, out)
    out.order = sequence(ctx, out, w)
    return out


# ---- running ------------------------------------------------------------------------------------

@dataclass
class Prepared:
    case: Case
    structure: Structure
    ctx: PlanningContext
    plan: Plan


@dataclass
class CaseResult:
    """Every run of one case, by method, with one run's placements kept for the Gantt chart.

    `error` says why the case could not be planned at all; `failures` lists single runs that
    did not complete (a deadlock or the time limit), which are kept out of the means.
    """

    case: Case
    seeds: list[int]
    runs: dict[str, list[dict]] = field(default_factory=dict)
    gantt: list[tuple[int, int, float, float, bool]] = field(default_factory=list)  # robot, tile, start, end, traded
    error: str | None = None
    failures: list[dict] = field(default_factory=list)  # {seed, method, error}


def prepare_case(case: Case, base: SimConfig) -> Prepared:
    structure = case.build()
    cfg = replace(base, robots=case.robots)
    ctx = PlanningContext.of(structure, expected_times(structure, cfg.distribution))
    result = make_plan(ctx, case.robots, cfg.planner)
    plan = result.plan
    if case.lopsided_robot is not None:
        plan = lopsided_plan(ctx, result.phase1, case.lopsided_robot, cfg.planner.w)
    return Prepared(case, structure, ctx, plan)


def method_config(cfg: SimConfig, method: str) -> SimConfig:
    if method == "no_trading":
        return no_trading(cfg)
    if method == "trading":
        return replace(cfg, agent=replace(cfg.agent, trading=True, split=False))
    if method == "m3lab":
        return replace(cfg, agent=method_settings("m3lab", replace(cfg.agent, trading=True)))
    raise ConfigError(f"unknown method {method!r} (known: {', '.join(METHODS)})")


@dataclass(frozen=True)
class SeedRun:
    """One unit of a sweep: every method of one case on one seed's draws (what a worker runs)."""

    case: Case
    seed: int
    methods: tuple[str, ...]
    base: SimConfig
    keep_gantt: bool = False

    def __str__(self) -> str:
        return f"{self.case.example} seed {self.seed}"


_PREPARED: dict[tuple, Prepared | str] = {}  # per process: each case planned once (or refused once), not per seed


def _prepared(case: Case, base: SimConfig) -> Prepared | str:
    """The case's plan, or why the planner refuses it."""
    key = (case.table, case.example, case.spec, case.robots, case.lopsided_robot,
           repr(base.distribution), repr(base.planner))
    if key not in _PREPARED:
        try:
            _PREPARED[key] = prepare_case(case, base)
        except (StructureError, ConfigError) as exc:
            _PREPARED[key] = str(exc)
    return _PREPARED[key]


def run_seed(item: SeedRun) -> dict:
    """{"runs": {method: result}, "failures": [...], "gantt": [...]}, or {"error": why the case is refused}."""
    prepared = _prepared(item.case, item.base)
    if isinstance(prepared, str):
        return {"error": prepared}
    out: dict = {"runs": {}, "failures": [], "gantt": []}
    for method in item.methods:
        cfg = method_config(replace(item.base, robots=item.case.robots, seed=item.seed), method)
        try:
            result, trace = run(prepared.structure, cfg, (prepared.ctx, prepared.plan))
        except SimulationError as exc:
            out["failures"].append({"seed": item.seed, "method": method, "error": str(exc)})
            continue
        result["work_per_robot"] = work_per_robot(prepared.structure, cfg)
        out["runs"][method] = result
        if item.keep_gantt and method == "trading":
            owner = trace.initial_owner
            out["gantt"] = [(p.robot, p.tile, p.start, p.end, p.robot != owner[p.tile]) for p in trace.placements]
    return out


def run_cases(chosen: Sequence[Case], seeds: Sequence[int], methods: Iterable[str] = ("trading", "no_trading"),
              base: SimConfig | None = None, *, workers: int | None = 1, ray_address: str | None = None,
              label: str = "runs", progress: bool | None = None) -> list[CaseResult]:
    """Run every case for every seed and method through `m3lab.sim.pool.map_runs`.

    A refused case or a failed run records its error; the results are the same whatever the
    workers, since each run depends on its case, seed and method only.
    """
    base = base or SimConfig()
    methods = tuple(methods)
    seeds = list(seeds)
    items = [SeedRun(case, seed, methods, base, keep_gantt=(i == 0)) for case in chosen for i, seed in enumerate(seeds)]
    outcomes = map_runs(run_seed, items, workers=workers, ray_address=ray_address, label=label, progress=progress)
    results = []
    for n, case in enumerate(chosen):
        out = CaseResult(case, seeds, {m: [] for m in methods})
        for item, outcome in zip(items[n * len(seeds):(n + 1) * len(seeds)],
                                 outcomes[n * len(seeds):(n + 1) * len(seeds)]):
            if not isinstance(outcome, dict):  # the run raised something other than a simulation error
                out.failures.extend({"seed": item.seed, "method": m, "error": outcome.error} for m in methods)
            elif "error" in outcome:
                out.error = outcome["error"]
            else:
                for method, result in outcome["runs"].items():
                    out.runs[method].append(result)
                out.failures.extend(outcome["failures"])
                out.gantt = out.gantt or outcome["gantt"]
        if out.error:
            out.runs = {m: [] for m in methods}
            out.failures = []
        results.append(out)
    return results


def run_case(case: Case, seeds: Sequence[int], methods: Iterable[str] = ("trading", "no_trading"),
             base: SimConfig | None = None, progress: bool | None = False, *, workers: int | None = 1,
             ray_address: str | None = None) -> CaseResult:
    """Run `case` for every seed and method; a refused case or a failed run records its error."""
    return run_cases([case], seeds, methods, base, workers=workers, ray_address=ray_address,
                     label=case.example, progress=progress)[0]


def run_table(table: int, seeds: Sequence[int], m3lab: bool = False, base: SimConfig | None = None,
              progress_enabled: bool | None = None, only: Sequence[str] | None = None, *,
              workers: int | None = 1, ray_address: str | None = None) -> list[CaseResult]:
    chosen = cases(table)
    if only:
        known = {c.example for c in chosen}
        unknown = [e for e in only if e not in known]
        if unknown:
            raise ConfigError(f"--case {', '.join(unknown)}: Table {table} has {', '.join(sorted(known))}")
        chosen = [c for c in chosen if c.example in only]
    methods = ["trading", "no_trading"] + (["m3lab"] if m3lab else [])
    return run_cases(chosen, seeds, methods, base, workers=workers, ray_address=ray_address,
                     label=f"Table {table}", progress=progress_enabled)


# ---- summaries ----------------------------------------------------------------------------------

def spread(values: Iterable[float]) -> dict[str, float]:
    vals = [float(v) for v in values]
    return {"mean": statistics.fmean(vals), "min": min(vals), "max": max(vals)}


SUMMARY_KEYS = ("nodes_per_robot_mean", "nodes_per_robot_std", "nodes_traded", "wait_during_mean",
                "wait_after_mean", "wait_after_stranded_mean", "completion_mean", "makespan", "lower_bound", "messages_sent",
                "acks_sent", "retransmissions", "broadcasts", "messages_unacked", "violations", "sim_wall_s")


def summarize_method(runs: list[dict]) -> dict:
    """Means with min and max over the seeds, the makespan/LB ratio, and the safety checks."""
    out: dict = {k: spread(r[k] for r in runs) for k in SUMMARY_KEYS}
    out["makespan_over_lb"] = spread(r["makespan"] / r["lower_bound"] for r in runs)
    out["completion_over_work"] = spread(r["completion_mean"] / r["work_per_robot"] for r in runs)
    out["built_once_all"] = all(r["built_once"] for r in runs)
    out["violations_total"] = sum(r["violations"] for r in runs)
    return out


def summarize_case(result: CaseResult) -> dict:
    case = result.case
    out: dict = {
        "table": case.table, "example": case.example, "structure": case.spec, "robot_count": case.robots,
        "seeds": result.seeds, "paper": public_result(case.paper.as_dict()),
        "paper_completion_over_work": case.paper.completion_over_work(), "error": result.error,
        "failures": result.failures,
    }
    empty = [m for m, runs in result.runs.items() if not runs]
    if empty and not out["error"]:
        out["error"] = f"no run of {', '.join(empty)} completed: {result.failures[0]['error']}"
    if out["error"]:
        return out
    by_seed = {r["seed"]: r for runs in result.runs.values() for r in runs}  # the draws, whatever the method
    reference = [by_seed[seed] for seed in sorted(by_seed)]
    out["structure_size"] = reference[0]["structure_size"]
    methods = {m: summarize_method(runs) for m, runs in result.runs.items()}
    out["methods"] = methods
    out["central"] = {"makespan": spread(r["central_list_makespan"] for r in reference),
                      "makespan_over_lb": spread(r["central_list_makespan"] / r["lower_bound"] for r in reference),
                      "wait_after_mean": spread(r["central_list_wait_after_mean"] for r in reference)}
    out["makespan_over_lb"] = {"central": out["central"]["makespan_over_lb"],
                               **{m: s["makespan_over_lb"] for m, s in methods.items()}}
    out["nodes_built_sorted"] = {m: [sorted(r["nodes_built"], reverse=True) for r in runs]
                                 for m, runs in result.runs.items()}
    if case.lopsided_robot is not None:
        out["lopsided_robot"] = robot_id(case.lopsided_robot)
        out["lopsided_robot_built"] = {m: spread(r["nodes_built"][case.lopsided_robot] for r in runs)
                                       for m, runs in result.runs.items()}
    out["runs"] = {m: [_slim(r) for r in runs] for m, runs in result.runs.items()}
    return out


def work_per_robot(structure: Structure, cfg: SimConfig) -> float:
    """W/m with this seed's drawn build times: the lower bound's first term."""
    return sum(actual_times(structure, cfg.distribution, cfg.seed).values()) / cfg.robots


def _slim(result: dict) -> dict:
    """A run as --json shows it: robot ids and counts named as counts, without the event count."""
    return {k: v for k, v in public_result(result).items() if k not in ("events",)}
