"""The paper's Fig. 5 and Fig. 6 (its printed figures beside m3lab's runs), and a per-robot Gantt chart.

Drawn with matplotlib's Agg backend, so no display is needed. Each function takes the case
summaries of `m3lab.sim.experiments.summarize_case` (or one run's placements) and writes a PNG;
the caller decides the path and whether an existing file may be replaced.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

from m3lab.ids import RobotIds  # noqa: E402

if TYPE_CHECKING:
    from m3lab.sim.engine import RunTrace

#: a colour and a legend label per series; the paper's printed figures are told apart from m3lab's runs
PAPER_PRINTED = ("tab:red", "paper (printed)")
SERIES = {"trading": ("tab:orange", "paper's method (m3lab run)"), "m3lab": ("tab:blue", "m3lab's method"),
          "no_trading": ("tab:gray", "no trading (m3lab run)")}
CENTRAL, BOUND = ("tab:purple", "ideal central list"), ("tab:green", "lower bound max(W/m, L)")
OURS = SERIES["m3lab"][0]


def _with_range(ax, xs: Sequence[float], stats: Sequence[dict], label: str, color: str, style: str = "-o") -> None:
    means = [s["mean"] for s in stats]
    low = [s["mean"] - s["min"] for s in stats]
    high = [s["max"] - s["mean"] for s in stats]
    ax.errorbar(xs, means, yerr=[low, high], fmt=style, color=color, capsize=3, label=label)


def _runs(ax, rows: Sequence[dict], xs: Sequence[float], key: str, methods: Sequence[str]) -> None:
    """m3lab's runs of each method that ran, mean with min-max bars."""
    for m in methods:
        if m in rows[0]["methods"]:
            color, label = SERIES[m]
            _with_range(ax, xs, [s["methods"][m][key] for s in rows], label, color, ":^" if m == "no_trading" else "-o")


def _scaling_figure(summaries: Sequence[dict], x_key: str, x_label: str, title: str, path: Path) -> Path:
    """Three panels: mean completion time and messages (the paper's figures beside m3lab's runs),
    and the makespan against its lower bound, the one bound that holds for it."""
    rows = [s for s in summaries if not s.get("error")]
    if not rows:
        raise ValueError(f"{title}: no case ran, nothing to plot")
    xs = [s[x_key] for s in rows]
    seeds = len(rows[0]["seeds"])
    fig, (left, middle, right) = plt.subplots(1, 3, figsize=(16, 4.6))
    left.plot(xs, [s["paper"]["completion_mean"] for s in rows], "s--", color=PAPER_PRINTED[0], label=PAPER_PRINTED[1])
    _runs(left, rows, xs, "completion_mean", ("trading", "m3lab", "no_trading"))
    left.set(xlabel=x_label, ylabel="mean completion time (s)", title="Mean completion time (the paper's figure)")
    _runs(middle, rows, xs, "makespan", ("trading", "m3lab"))
    _with_range(middle, xs, [s["central"]["makespan"] for s in rows], CENTRAL[1], CENTRAL[0], "-.d")
    middle.plot(xs, [s["methods"]["trading"]["lower_bound"]["mean"] for s in rows], "--", color=BOUND[0], lw=1.5,
                zorder=5, label=BOUND[1] + ", same draws")
    middle.set(xlabel=x_label, ylabel="makespan (s)", title="Makespan and its lower bound")
    right.plot(xs, [s["paper"]["messages_sent"] for s in rows], "s--", color=PAPER_PRINTED[0], label=PAPER_PRINTED[1])
    _runs(right, rows, xs, "messages_sent", ("trading", "m3lab", "no_trading"))
    right.set(xlabel=x_label, ylabel="messages sent (types 1-6, 8-10)", title="Messages sent")
    for ax in (left, middle, right):
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_xticks(xs)
    fig.suptitle(f"{title}: the paper's printed figures and m3lab's runs (mean over {seeds} seed{'s' if seeds != 1 else ''}, bars min-max)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig5(summaries: Sequence[dict], path: Path) -> Path:
    """Completion time and messages sent against structure size, 7 robots (Table 5)."""
    return _scaling_figure(summaries, "structure_size", "structure size (tiles)", "Fig. 5: cubes with 7 robots", path)


def fig6(summaries: Sequence[dict], path: Path) -> Path:
    """Completion time and messages sent against the number of robots, 512 tiles (Table 6)."""
    return _scaling_figure(summaries, "robot_count", "number of robots", "Fig. 6: 512 tiles", path)


def gantt_bars(trace: RunTrace) -> list[tuple[int, int, float, float, bool]]:
    """(robot, tile, start, end, traded) for every placement of a run, traded = not its planned owner."""
    return [(p.robot, p.tile, p.start, p.end, p.robot != trace.initial_owner.get(p.tile, p.robot))
            for p in trace.placements]


def gantt(placements: Sequence[tuple[int, int, float, float, bool]], robots: int, title: str, path: Path,
          robot_ids: RobotIds | None = None) -> Path:
    """One bar per placement on its robot's row (robots by index, labelled by id); traded tiles
    (built by a new owner) stand out."""
    ids = robot_ids or RobotIds.default(robots)
    fig, ax = plt.subplots(figsize=(11, 0.5 * robots + 1.6))
    for traded, color in ((False, OURS), (True, "tab:orange")):
        for robot in range(robots):
            bars = [(s, e - s) for r, _, s, e, t in placements if r == robot and t == traded]
            if bars:
                ax.broken_barh(bars, (robot - 0.4, 0.8), facecolors=color, edgecolors="white", linewidth=0.3)
    end = max((e for *_, e, _ in placements), default=0.0)
    counts = [sum(1 for p in placements if p[0] == r) for r in range(robots)]
    ax.set_yticks(range(robots), [f"robot {ids.name(r)} ({counts[r]})" for r in range(robots)])
    ax.set_ylim(robots - 0.5, -0.5)
    ax.set_xlim(0, end * 1.01 if end else 1)
    ax.axvline(end, color="black", lw=0.8, ls="--")
    ax.set_xlabel("simulated time (s)")
    fig.suptitle(title, fontsize=10)
    ax.legend(handles=[plt.Rectangle((0, 0), 1, 1, color=OURS), plt.Rectangle((0, 0), 1, 1, color="tab:orange")],
              labels=["own tile (planned owner)", "traded tile (built by a new owner)"],
              loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=8, frameon=False)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
