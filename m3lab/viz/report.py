"""The HTML report of a run: one self-contained file (plots inline as SVG, frames as PNG data),
from the run's events and its summary.

It shows a timeline per robot, the floor with the tiles by state and the robots' paths, the
inspection frames with the tile states at their time, the allocation as in the paper's Table 2
and its update as in Table 3, each robot's measured manipulation times (Table 4's figures) and
the run's Table 4 criteria.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError
from m3lab.structure.model import Structure
from m3lab.viz.events import EventLog, Image, Pose2D
from m3lab.viz.figures import floor_svg, image_png_base64, states_at, timeline_svg
from m3lab.viz.style import STATE_STYLE
from m3lab.viz.tables import PHASES, allocation_updates, initial_allocation, manipulation_times, run_criteria

#: at most this many camera frames in the report (evenly spread over the run), so it stays small
MAX_IMAGES = 12


def render_report(events: EventLog, *, title: str, structure: Structure | None = None,
                  summary: Mapping | None = None, robots: list[str] | None = None,
                  structure_pose: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> str:
    """The report as one HTML page. `robots` orders the rows (default: as the events name them,
    assembly robots first as the allocation gives them); `structure_pose` places the structure
    on the floor, in the robots' world frame."""
    from m3lab.extras import require

    jinja2 = require("jinja2", "viz")
    allocation = initial_allocation(events, structure)
    order = robots or list(dict.fromkeys([*allocation, *events.robots()]))
    kind, times = manipulation_times(events)
    updates = allocation_updates(events, structure)
    update_robots = [r for r in order if any(u.robot == r for u in updates)]
    env = jinja2.Environment(loader=jinja2.PackageLoader("m3lab.viz", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]), undefined=jinja2.StrictUndefined)
    template = env.get_template("report.html.j2")
    frames = _frames(events)
    return template.render(
        title=title, summary=dict(summary or {}), states=STATE_STYLE,
        timeline=timeline_svg(events, [r for r in order if r in _placing_robots(events)] or order),
        floor=floor_svg(events, structure, structure_pose),
        allocation=allocation, allocation_rows=_zip_longest(list(allocation.values())),
        updates=updates, update_robots=update_robots,
        manipulation_kind=kind, manipulation=times,
        phases=list(PHASES) if kind == "phases" else ["placement"],
        criteria=run_criteria(summary or {}),
        frames=[{"camera": f.camera, "t": f.t, "robot": f.robot, "png": image_png_base64(f),
                 "tiles": sorted(states_at(events, f.t).items())} for f in frames],
        frames_total=len(events.of(Image)),
        counts=_counts(events),
    )


def write_report(path: str | Path, events: EventLog, *, overwrite: bool = False, flag: str = "--report",
                 **kwargs) -> Path:
    """Render the report and write it to `path` (the overwrite policy of docs/conventions.md)."""
    out = prepare_output(path, overwrite=overwrite, flag=flag)
    text = render_report(events, **kwargs)
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot write it ({exc.strerror or exc})") from None
    return out


def _placing_robots(events: EventLog) -> set[str]:
    from m3lab.viz.events import TileChange

    return {e.robot for e in events.of(TileChange) if e.state == "building" and e.robot is not None}


def _frames(events: EventLog) -> list[Image]:
    """At most MAX_IMAGES frames: all when there are no more; else each fixed camera's last picture
    and, in the rest, the inspection's images (a camera riding on a robot: the Kinect's views)
    spread over the run, or every camera's when no robot carries one."""
    frames = events.of(Image)
    if len(frames) <= MAX_IMAGES:
        return frames
    fixed = {f.camera: f for f in frames if f.robot is None}
    riding = [f for f in frames if f.robot is not None]
    if not riding or len(fixed) >= MAX_IMAGES:
        return _spread(frames, MAX_IMAGES)
    chosen = _spread(riding, MAX_IMAGES - len(fixed)) + list(fixed.values())
    return sorted(chosen, key=lambda f: f.t)


def _spread(frames: list[Image], n: int) -> list[Image]:
    if len(frames) <= n:
        return frames
    step = (len(frames) - 1) / (n - 1) if n > 1 else 0.0
    return [frames[round(i * step)] for i in range(n)]


def _zip_longest(columns: list[list]) -> list[list]:
    depth = max((len(c) for c in columns), default=0)
    return [[c[i] if i < len(c) else None for c in columns] for i in range(depth)]


def _counts(events: EventLog) -> dict[str, int]:
    out: dict[str, int] = {}
    for e in events:
        out[type(e).__name__] = out.get(type(e).__name__, 0) + 1
    return dict(sorted(out.items()))


__all__ = ["render_report", "write_report"]
