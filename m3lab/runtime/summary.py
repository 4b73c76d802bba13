"""Appendix A's quantities of a run on a lab, from what its robots reported (the run log's lines
and their counters), under the keys `m3lab sim --json` uses.

The simulator computes them from the truth it holds; here they come from the placements the
robots made and the messages their agents were handed, so:
- `violations` counts placements that started before one of their supports' placements ended
  (by the log's times, as `m3lab replay --verify` checks), not what stood at that moment;
- `lower_bound` and `central_list_makespan` take each tile's measured placement time;
- the message counts are the robots' own link counters (`stats` records) when every robot sent
  them, else the deliveries counted (`messages_counted_from` says which);
- `missing_detected` and `tiles_reawarded` are the scanning robot's findings and awards, or,
  without its counters, the distinct (tile, round) of its MISSING and AWARD messages delivered.
"""

from __future__ import annotations

import statistics
from collections import Counter

from m3lab.coordinator.messages import ERROR_CORRECTION, MsgType
from m3lab.ids import RobotIds
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.runtime.events import LAB_CLOCK_TOLERANCE_S, RobotStats
from m3lab.sim.baselines import central_list_completions, lower_bound


def appendix_a(ctx: PlanningContext, plan: Plan, ids: RobotIds, placements: list[dict], messages: list[dict],
               stats: dict[str, RobotStats], problems: list[str]) -> dict:
    """`placements` and `messages` are run-log lines (robots by id); `problems` what
    m3lab.sim.runlog.check_placements found in them."""
    m = len(ids.assembly)
    built, busy, completion = [0] * m, [0.0] * m, [0.0] * m
    builder: dict[int, int] = {}
    measured: dict[int, float] = {}
    for p in placements:
        if p["robot"] not in ids.assembly:
            continue
        r = ids.assembly.index(p["robot"])
        busy[r] += p["end"] - p["start"]
        completion[r] = max(completion[r], p["end"])
        measured[int(p["tile"])] = p["end"] - p["start"]
        if not p.get("left_no_tile"):
            built[r] += 1
            builder[int(p["tile"])] = r
    makespan = max(completion, default=0.0)
    starts = sorted(((p["start"], p["robot"]) for p in placements), reverse=True)
    stranded = [max(0.0, next((t for t, who in starts if who != ids.assembly[r]), 0.0) - completion[r]) for r in range(m)]
    traded = {t for s in stats.values() for t in s.traded_to} | {t for t, r in builder.items() if plan.owner.get(t) != r}
    times = {t: measured.get(t, 0.0) for t in ctx.to_build}
    lb = lower_bound(ctx, times, m) if measured else 0.0
    central = central_list_completions(ctx, times, m) if measured else [0.0]
    return {
        "structure": ctx.structure.name,
        "structure_size": len(ctx.to_build),
        "robot_count": m,
        "placed": len(builder),
        "nodes_per_robot_mean": statistics.fmean(built) if m else 0.0,
        "nodes_per_robot_std": statistics.stdev(built) if m > 1 else 0.0,
        "nodes_traded": len(traded),
        "wait_during_mean": statistics.fmean(c - b for c, b in zip(completion, busy)) if m else 0.0,
        "wait_after_mean": statistics.fmean(makespan - c for c in completion) if m else 0.0,
        "wait_after_stranded_mean": statistics.fmean(stranded) if m else 0.0,
        "completion_mean": statistics.fmean(completion) if m else 0.0,
        "makespan": makespan,
        "lower_bound": lb,
        "makespan_over_lb": makespan / lb if lb else 0.0,
        "central_list_makespan": max(central),
        **_message_counts(ids, messages, stats),
        "placements_failed": sum(1 for p in placements if p.get("left_no_tile")),
        **_correction_counts(ids, messages, stats),
        "violations": _early(ctx, placements),
        # each assembly robot's own order check, in its stats at its end (None: one sent none)
        "order_violations": sum(stats[r].order_violations for r in ids.assembly)
        if all(r in stats for r in ids.assembly) else None,
        "built_once": not problems,
        "problems": problems,
        "nodes_built": {ids.assembly[r]: n for r, n in enumerate(built)},
    }


def _early(ctx: PlanningContext, placements: list[dict], tolerance_s: float = LAB_CLOCK_TOLERANCE_S) -> int:
    """Placements that started before one of their supports' first standing placement ended."""
    ended: dict[int, float] = {}
    for p in placements:
        if not p.get("left_no_tile"):
            ended[int(p["tile"])] = min(ended.get(int(p["tile"]), p["end"]), p["end"])
    prebuilt = set(ctx.structure.prebuilt)
    return sum(1 for p in placements for s in ctx.cons_pred[int(p["tile"])]
               if s not in prebuilt and (s not in ended or p["start"] < ended[s] - tolerance_s))


def _message_counts(ids: RobotIds, messages: list[dict], stats: dict[str, RobotStats]) -> dict:
    correction = {int(t) for t in ERROR_CORRECTION}
    everyone = set(ids.assembly) | {ids.scanner} if stats.get(ids.scanner) else set(ids.assembly)
    if everyone <= set(stats):
        sent = Counter()
        for s in stats.values():
            sent.update({int(k): v for k, v in s.sent.items()})
        return {"messages_sent": sum(v for k, v in sent.items() if k != MsgType.ACK and k not in correction),
                "messages_by_type": {str(k): v for k, v in sorted(sent.items())},
                "acks_sent": sum(s.acks for s in stats.values()),
                "retransmissions": sum(s.retransmissions for s in stats.values()),
                "broadcasts": sum(s.broadcasts for s in stats.values()),
                "messages_unacked": sum(s.unacked for s in stats.values()),
                "error_correction_messages": sum(v for k, v in sent.items() if k in correction),
                "messages_counted_from": "robots"}
    delivered = Counter(int(m["type"]) for m in messages)
    return {"messages_sent": sum(v for k, v in delivered.items() if k != MsgType.ACK and k not in correction),
            "messages_by_type": {str(k): v for k, v in sorted(delivered.items())},
            "acks_sent": delivered.get(int(MsgType.ACK), 0),
            "error_correction_messages": sum(v for k, v in delivered.items() if k in correction),
            "messages_counted_from": "deliveries"}


def _correction_counts(ids: RobotIds, messages: list[dict], stats: dict[str, RobotStats]) -> dict:
    scanner = stats.get(ids.scanner)
    if scanner is not None:
        return {"missing_detected": len(scanner.missing_found), "tiles_reawarded": len(scanner.awards),
                "patrols": scanner.patrols}
    return {"missing_detected": len(_announced(messages, MsgType.MISSING)),
            "tiles_reawarded": len(_announced(messages, MsgType.AWARD))}


def _announced(messages: list[dict], kind: MsgType) -> set[tuple[int, int]]:
    """The distinct (tile, round) of the scanning robot's announcements of one kind."""
    return {(int(m["data"][0]), int(m["data"][1])) for m in messages if int(m["type"]) == kind and len(m["data"]) >= 2}
