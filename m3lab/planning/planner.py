"""The preplanner: roots, Phase I, Phase II and sequencing, in one call."""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.progress import Progress
from m3lab.planning.context import PlanningContext
from m3lab.planning.phase1 import partition
from m3lab.planning.phase2 import balance
from m3lab.planning.plan import Plan
from m3lab.planning.roots import choose_roots
from m3lab.planning.sequence import sequence
from m3lab.planning.trades import Trade, TradeWeights

#: from this many tiles, planning shows its progress on a terminal (stderr)
BIG = 5_000

DEFAULT_W = 0.001  # weight of t_si in equation (1), per second; see bench/bench_planner.py


@dataclass
class PlannerSettings:
    weights: TradeWeights = field(default_factory=TradeWeights)
    w: float = DEFAULT_W
    balance: bool = True


@dataclass
class PlanResult:
    plan: Plan
    phase1: Plan
    trades: list[Trade]
    ctx: PlanningContext


def make_plan(ctx: PlanningContext, robots: int, settings: PlannerSettings | None = None) -> PlanResult:
    settings = settings or PlannerSettings()
    progress = Progress(4, f"planning {len(ctx.to_build)} tiles", enabled=None if len(ctx.to_build) >= BIG else False)
    roots = choose_roots(ctx.structure, robots)
    progress.step(note="roots chosen")
    first = partition(ctx.structure, roots)
    progress.step(note="Phase I done")
    plan, trades = balance(ctx, first, settings.weights) if settings.balance else (first.copy(), [])
    progress.step(note="Phase II done")
    plan.order = sequence(ctx, plan, settings.w)
    progress.step(note="sequenced")
    progress.close()
    return PlanResult(plan, first, trades, ctx)
