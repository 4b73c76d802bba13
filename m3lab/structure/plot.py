"""The allocation plot: each robot's tiles in its own colour, with the roots marked.

Small structures are drawn in 3D (footprints extruded); large ones as top views of a few
levels, so that `cube:40` (64,000 tiles) still renders in a couple of seconds. The figure is
drawn on a bare Agg canvas, without pyplot's global state.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.gridspec import SubplotSpec
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from m3lab.errors import ConfigError, StructureError
from m3lab.ids import RobotIds
from m3lab.structure.geometry import Prism, place
from m3lab.structure.model import Structure

MAX_3D_TILES = 600  # above this, per-level top views
MAX_LEVELS_SHOWN = 12  # top views drawn for a large structure, spread over its height
MAX_LABELLED_TILES = 60  # tile ids (and build steps) written on the tiles up to this size
UNOWNED = "#bbbbbb"  # prebuilt or unallocated tiles
Colour = tuple[float, float, float, float]


def plot_allocation(
    structure: Structure,
    owner: dict[int, int],
    path: str | Path,
    order: dict[int, list[int]] | None = None,
    title: str = "",
    overwrite: bool = False,
    robot_ids: RobotIds | None = None,
) -> Path:
    """Write a PNG of the allocation; roots are the last tile of each robot's `order`.

    `owner` and `order` name robots by index; the legend shows `robot_ids`' ids for them (without
    it, the indices themselves). Refuses to replace an existing file unless `overwrite` is set.
    """
    out = Path(path)
    if out.exists() and not overwrite:
        raise ConfigError(f"{out} already exists: choose another plot file or remove it first")
    unknown = sorted(set(owner) - set(structure.tiles))
    if order:
        unknown += sorted({t for tiles in order.values() for t in tiles} - set(structure.tiles))
    if unknown:
        raise StructureError(f"the allocation names tiles not in '{structure.name}': {unknown[:10]}")
    robots = sorted(set(owner.values()) | set(order or {}))
    colours = robot_colours(robots)
    roots = {tiles[-1] for tiles in (order or {}).values() if tiles}
    step = {t: k + 1 for tiles in (order or {}).values() for k, t in enumerate(tiles)}
    prisms = {t.id: place(t, structure.tile_types[t.type]) for t in structure.tiles.values()}
    face = {t: colours[owner[t]] if t in owner else to_rgba(UNOWNED) for t in structure.tiles}

    fig = Figure(figsize=(9, 8), dpi=110)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.04, right=0.98, bottom=0.1, top=0.92)
    if structure.size <= MAX_3D_TILES:
        fig.set_size_inches(12, 7)
        grid = fig.add_gridspec(1, 2, width_ratios=[3, 2])
        _draw_3d(fig, grid[0], prisms, face, roots)
        labels = None
        if structure.size <= MAX_LABELLED_TILES:
            labels = {t: f"{t}" + (f"\n#{step[t]}" if t in step else "") for t in structure.tiles}
        _draw_levels(fig, grid[1], prisms, face, roots, labels)
    else:
        _draw_levels(fig, fig.add_gridspec(1, 1)[0], prisms, face, roots, None)
    counts = {r: sum(1 for o in owner.values() if o == r) for r in robots}
    name = robot_ids.name if robot_ids is not None else str
    handles = [Patch(color=colours[r], label=f"robot {name(r)}: {counts[r]} tiles") for r in robots]
    if any(t not in owner for t in structure.tiles):
        handles.append(Patch(color=UNOWNED, label="prebuilt / unallocated"))
    if roots:
        handles.append(Line2D([], [], marker="*", color="black", linestyle="", markersize=12,
                              label="root (outlined in labelled top views)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    fig.suptitle(title or f"{structure.name}: {len(robots)} robots, {structure.size} tiles")
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, format="png")
        os.replace(tmp, out)
    except OSError as exc:
        raise ConfigError(f"cannot write plot {out}: {exc.strerror}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return out


def robot_colours(robots: list[int]) -> dict[int, Colour]:
    """A distinct colour per robot: tab10 or tab20, else hues spread by the golden ratio, so
    that robots with neighbouring numbers (and roots) never get near-identical colours."""
    from matplotlib import colormaps

    if len(robots) <= 20:
        cmap = colormaps["tab10" if len(robots) <= 10 else "tab20"]
        return {r: cmap(k) for k, r in enumerate(robots)}
    hsv = colormaps["hsv"]
    return {r: hsv((k * 0.6180339887) % 1.0) for k, r in enumerate(robots)}


def _draw_3d(fig: Figure, cell: SubplotSpec, prisms: dict[int, Prism], face: dict[int, Colour],
             roots: set[int]) -> None:
    # mplot3d sorts polygons by their mean depth only, which mangles touching prisms; so draw
    # one collection per tile, in painter's order: lower levels first, then far to near.
    elev, azim = 28.0, -60.0
    ax = fig.add_subplot(cell, projection="3d", computed_zorder=False)
    ax.view_init(elev=elev, azim=azim)
    towards_viewer = (math.cos(math.radians(azim)), math.sin(math.radians(azim)))
    def painter(t: int) -> tuple[float, float]:
        cx, cy = _centre(prisms[t])
        return (round(prisms[t].z0, 6), cx * towards_viewer[0] + cy * towards_viewer[1])
    for t in sorted(prisms, key=painter):
        p = prisms[t]
        bottom = [(x, y, p.z0) for x, y in p.polygon]
        top = [(x, y, p.z1) for x, y in p.polygon]
        n = len(p.polygon)
        sides = [[bottom[i], bottom[(i + 1) % n], top[(i + 1) % n], top[i]] for i in range(n)]
        ax.add_collection3d(Poly3DCollection([bottom, *sides, top], facecolors=face[t], edgecolors="k",
                                             linewidths=0.3))
    for t in roots:
        cx, cy = _centre(prisms[t])
        ax.scatter([cx], [cy], [prisms[t].z1], marker="*", s=160, c="black", depthshade=False)
    xs = [x for p in prisms.values() for x, _ in p.polygon]
    ys = [y for p in prisms.values() for _, y in p.polygon]
    zs = [z for p in prisms.values() for z in (p.z0, p.z1)]
    ax.set_xlim(min(xs), max(xs))
    ax.set_ylim(min(ys), max(ys))
    ax.set_zlim(min(zs), max(zs))
    ax.set_box_aspect((max(xs) - min(xs), max(ys) - min(ys), max(zs) - min(zs)))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def _draw_levels(fig: Figure, cell: SubplotSpec, prisms: dict[int, Prism], face: dict[int, Colour], roots: set[int],
                 labels: dict[int, str] | None) -> None:
    """Top views of the levels, the top first; `labels` are written on the tiles."""
    levels: dict[float, list[int]] = {}
    for t, p in prisms.items():
        levels.setdefault(round(p.z0, 6), []).append(t)
    zs = sorted(levels)
    if len(zs) > MAX_LEVELS_SHOWN:  # always the top and the bottom, evenly spread between
        picks = {round(k * (len(zs) - 1) / (MAX_LEVELS_SHOWN - 1)) for k in range(MAX_LEVELS_SHOWN)}
        zs = [zs[k] for k in sorted(picks)]
    cols = math.ceil(math.sqrt(len(zs)))
    rows = math.ceil(len(zs) / cols)
    xs = [x for p in prisms.values() for x, _ in p.polygon]
    ys = [y for p in prisms.values() for _, y in p.polygon]
    grid = cell.subgridspec(rows, cols, hspace=0.35)
    for k, z in enumerate(reversed(zs)):  # the top level first: that is where the roots are
        ax = fig.add_subplot(grid[k // cols, k % cols])
        tiles = levels[z]
        ax.add_collection(PolyCollection([prisms[t].polygon for t in tiles], facecolors=[face[t] for t in tiles],
                                         edgecolors="none" if len(tiles) > 400 else "k", linewidths=0.2))
        marks = [_centre(prisms[t]) for t in tiles if t in roots]
        if marks and labels:  # outline the roots, keeping their labels readable
            ax.add_collection(PolyCollection([prisms[t].polygon for t in tiles if t in roots],
                                             facecolors="none", edgecolors="black", linewidths=1.6))
        elif marks:
            ax.scatter([m[0] for m in marks], [m[1] for m in marks], marker="*", s=40, c="black", zorder=3)
        if labels:
            for t in tiles:
                cx, cy = _centre(prisms[t])
                ax.text(cx, cy, labels[t], fontsize=5, ha="center", va="center")
        ax.set_xlim(min(xs), max(xs))
        ax.set_ylim(min(ys), max(ys))
        ax.set_aspect("equal")
        ax.set_title(f"z = {z:g} m ({len(tiles)} tiles)", fontsize=7)
        ax.tick_params(labelsize=5)


def _centre(p: Prism) -> tuple[float, float]:
    n = len(p.polygon)
    return (sum(x for x, _ in p.polygon) / n, sum(y for _, y in p.polygon) / n)
