"""The report's pictures, drawn from a run's events: inline SVG for plots, PNG for camera frames.

Drawn on matplotlib `Figure`s without pyplot, so nothing depends on a display or a backend.
"""

from __future__ import annotations

import base64
import io
import math

import numpy as np

from m3lab.structure.model import Structure
from m3lab.viz.events import EventLog, Image, Pose2D, RobotPose, TileChange
from m3lab.viz.style import STATE_STYLE
from m3lab.viz.tables import GONE, phase_spans

#: the fetch-and-place phases' colours on the timeline (m3lab.viz.tables.PHASES)
PHASE_COLOURS = {"travel": "#bcbd22", "align": "#17becf", "pick": "#2ca02c", "place": "#9467bd"}


def _svg(fig) -> str:  # type: ignore[no-untyped-def]
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    text = buf.getvalue()
    return text[text.index("<svg"):]  # inline: no XML prolog or DOCTYPE inside HTML


def _figure(width_in: float, height_in: float):  # type: ignore[no-untyped-def]
    import matplotlib
    from matplotlib.figure import Figure

    matplotlib.rcParams["svg.fonttype"] = "none"  # text stays text: smaller, and the browser draws it
    return Figure(figsize=(width_in, height_in))


def timeline_svg(events: EventLog, robots: list[str]) -> str:
    """One row per robot: a bar per placement from its start to its end (blue if it left the tile
    standing, red if it left nothing), a cross where a standing tile it had placed went, and,
    when the run has behaviour transitions, a thin strip beneath with each fetch-and-place
    phase (travel, align, pick, place)."""
    fig = _figure(10, 0.55 * max(len(robots), 1) + 1.4)
    ax = fig.add_subplot()
    row = {r: i for i, r in enumerate(robots)}
    started: dict[int, tuple[str, float]] = {}
    placed_by: dict[int, str] = {}
    end = events.end_time()
    for e in events.of(TileChange):
        if e.state == "building" and e.robot in row:
            started[e.tile] = (e.robot, e.t)
        elif e.state in ("standing", "missing") and e.tile in started:
            robot, t0 = started.pop(e.tile)
            ax.broken_barh([(t0, max(e.t - t0, end * 1e-3))], (row[robot] - 0.35, 0.7),
                           facecolors=STATE_STYLE[e.state][0], edgecolors="white", linewidth=0.5)
            ax.text(t0 + (e.t - t0) / 2, row[robot], str(e.tile), ha="center", va="center", fontsize=7, color="white")
            if e.state == "standing":
                placed_by[e.tile] = robot
        elif e.state in GONE and e.tile in placed_by:
            ax.plot([e.t], [row[placed_by.pop(e.tile)]], marker="x", color=STATE_STYLE[e.state][0], markersize=8)
    spans = [s for s in phase_spans(events) if s[0] in row]
    for robot, phase, t0, t1 in spans:
        ax.broken_barh([(t0, t1 - t0)], (row[robot] + 0.38, 0.14), facecolors=PHASE_COLOURS[phase], linewidth=0)
    if spans:
        from matplotlib.patches import Patch

        ax.legend(handles=[Patch(color=c, label=p) for p, c in PHASE_COLOURS.items()], fontsize=7, ncol=4,
                  loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    ax.set_yticks(range(len(robots)), [f"robot {r}" for r in robots])
    ax.set_ylim(max(len(robots), 1) - 0.45 + (0.1 if spans else 0), -0.5)
    ax.set_xlim(0, end * 1.02 if end else 1.0)
    ax.set_xlabel("time on the run's clock (s)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _svg(fig)


def states_at(events: EventLog, t: float) -> dict[int, str]:
    """Each tile's state at time `t`."""
    return {e.tile: e.state for e in events.of(TileChange) if e.t <= t}


def floor_svg(events: EventLog, structure: Structure | None, structure_pose: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> str:
    """The floor from above in the world frame: the tiles' footprints coloured by their last
    state (where the structure, placed at `structure_pose`, puts them, or where a tile's last
    change says it lies), and each robot's path (true: solid, estimated: dashed) with an arrow
    at its last pose."""
    from matplotlib.patches import Polygon as PolygonPatch

    fig = _figure(7, 6)
    ax = fig.add_subplot()
    last = {e.tile: e for e in events.of(TileChange)}
    if structure is not None:
        sc, ss = math.cos(structure_pose.yaw_rad), math.sin(structure_pose.yaw_rad)
        for tid, tile in sorted(structure.tiles.items(), key=lambda kv: kv[1].position[2]):
            tt = structure.tile_types[tile.type]
            change = last.get(tid)
            if change is not None and change.pose is not None:
                x0, y0, yaw = change.pose.x_m, change.pose.y_m, change.pose.yaw_rad
            else:
                px, py = tile.position[:2]
                x0 = structure_pose.x_m + sc * px - ss * py
                y0 = structure_pose.y_m + ss * px + sc * py
                yaw = tile.yaw + structure_pose.yaw_rad
            c, s = math.cos(yaw), math.sin(yaw)
            poly = [(x0 + c * px - s * py, y0 + s * px + c * py) for px, py in tt.footprint]
            colour, alpha = STATE_STYLE[change.state if change is not None else "planned"]
            ax.add_patch(PolygonPatch(poly, closed=True, facecolor=colour, alpha=max(alpha, 0.3), edgecolor="black",
                                      linewidth=0.5))
    poses = events.of(RobotPose)
    for i, robot in enumerate(events.robots()):
        colour = f"C{i % 10}"
        for source, style in (("true", "-"), ("estimated", "--")):
            mine = [p.pose for p in poses if p.robot == robot and p.source == source]
            if not mine:
                continue
            ax.plot([p.x_m for p in mine], [p.y_m for p in mine], style, color=colour, linewidth=1.2,
                    label=f"robot {robot} ({source})")
            end = mine[-1]
            ax.annotate("", xy=(end.x_m + 0.08 * math.cos(end.yaw_rad), end.y_m + 0.08 * math.sin(end.yaw_rad)),
                        xytext=(end.x_m, end.y_m), arrowprops={"arrowstyle": "->", "color": colour})
    if poses:
        ax.legend(fontsize=7, loc="best")
    else:
        ax.set_title("no robot poses in this run (the discrete-event simulator and the team move no robot)",
                     fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _svg(fig)


def image_png_base64(image: Image) -> str:
    """A frame as base64 PNG: colour as it is, depth scaled to grey over its valid range."""
    import cv2

    p = image.pixels
    if p.ndim == 3:
        p = cv2.cvtColor(p, cv2.COLOR_RGB2BGR)
    elif p.dtype != np.uint8:
        valid = np.isfinite(p) & (p > 0)
        lo, hi = (float(p[valid].min()), float(p[valid].max())) if valid.any() else (0.0, 1.0)
        p = np.where(valid, (p.astype(np.float64) - lo) / max(hi - lo, 1e-9) * 255, 0).astype(np.uint8)
    ok, png = cv2.imencode(".png", p)
    if not ok:
        raise RuntimeError(f"image from {image.camera}: PNG encoding failed")
    return base64.b64encode(png.tobytes()).decode("ascii")
