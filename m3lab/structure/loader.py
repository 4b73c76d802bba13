"""`load_structure(spec)`: a structure from `cube:N`, a built-in name, or a YAML file.

A structure file (declared in m3lab/schema/structure.py, docs/config/structure.md; every error
names the file, the line, the tile and the key):

    name: example
    notes: free text              # optional: how the structure was derived
    tile_types:                   # optional: the built-in types are always known
      plank: {footprint: [[-0.085, -0.02], [0.085, -0.02], [0.085, 0.02], [-0.085, 0.02]], height: 0.02}
    tiles:
      - {id: 1, type: square, position: [0.0, 0.0, 0.0], yaw: 0.0}
      - {id: 2, type: plank,  position: [0.1, 0.0, 0.0], yaw: 1.5708, build_time: 6.0}
    constraints: [[1, 2]]         # optional: extra "u before v" pairs beyond the supports
    prebuilt: [1]                 # optional: tiles placed beforehand (the testbed's base)
    exterior: [1, 2]              # optional: override which tiles are reachable from outside
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

from m3lab.config import load_document, shown, validate
from m3lab.errors import ConfigError, StructureError
from m3lab.structure.admissibility import check_admissible
from m3lab.structure.budget import check_fits
from m3lab.structure.cube import cube
from m3lab.structure.geometry import derive_relations
from m3lab.structure.model import Structure, Tile, TileType
from m3lab.schema.structure import StructureFile, TileSpec, TileTypeSpec
from m3lab.structure.tiletypes import BUILTIN_TILE_TYPES, polygon_area

BUILTIN_DIR = Path(__file__).resolve().parent / "builtin"
BUILTIN_NAMES = ("testbed", "example11")
CUBE_SPEC = re.compile(r"cube:(.*)")
MAX_CUBE = 100  # cube:100 is a million tiles; beyond that the graphs no longer fit in memory
#: from this many tiles, building a cube says how long it will take and shows its stages
BIG_STRUCTURE = 50_000
#: building a cube's graphs and checking it, measured on cube:30 (27,000 tiles in 6.5 s on 2 cores)
SECONDS_PER_TILE = 0.25e-3

log = logging.getLogger(__name__)


def load_structure(spec: str | Path, check: bool = True) -> Structure:
    """Load `cube:N`, `testbed`, `example11` or a YAML file; refuse an inadmissible structure.

    `check=False` skips the admissibility check (for tools that show why a structure fails).
    """
    spec = str(spec)
    match = CUBE_SPEC.fullmatch(spec)
    source = None
    if match:
        n = _cube_size(spec, match.group(1))
        check_fits(n ** 3, f"structure '{spec}'")
        return _big_cube(spec, n, check) if n ** 3 >= BIG_STRUCTURE else _checked(cube(n), None, check)
    elif spec in BUILTIN_NAMES:
        structure = load_structure_file(BUILTIN_DIR / f"{spec}.yaml")
    elif Path(spec).is_file():
        source = spec
        structure = load_structure_file(spec)
    else:
        raise ConfigError(
            f"unknown structure '{spec}': expected cube:N, {', '.join(BUILTIN_NAMES)} or the path of "
            "a YAML structure file (no such file)")
    return _checked(structure, source, check)


def _checked(structure: Structure, source: str | None, check: bool) -> Structure:
    if check:
        try:
            check_admissible(structure)
        except StructureError as exc:
            raise StructureError(f"{source}: {exc}" if source else str(exc)) from None
    return structure


def _big_cube(spec: str, n: int, check: bool) -> Structure:
    """A big cube, built with a line saying how long it takes and its stages on a terminal."""
    from m3lab.progress import Progress

    tiles = n ** 3
    log.warning("%s: %s tiles: building its graphs%s takes about %.0f s (%.2f ms a tile, measured)", spec,
                f"{tiles:,}", " and checking them" if check else "", tiles * SECONDS_PER_TILE, SECONDS_PER_TILE * 1e3)
    progress = Progress(2 if check else 1, f"building {spec}")
    structure = cube(n)
    progress.step(note="graphs built")
    structure = _checked(structure, None, check)
    if check:
        progress.step(note="admissible")
    progress.close()
    return structure


def _cube_size(spec: str, text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(f"structure '{spec}': N in cube:N must be a positive integer, got '{text}'")
    if n > MAX_CUBE:
        raise ConfigError(f"structure '{spec}': N in cube:N is at most {MAX_CUBE} ({MAX_CUBE ** 3:,} tiles)")
    return n


def load_structure_file(path: str | Path) -> Structure:
    """Parse and check a structure file, derive its relations from geometry (no admissibility check).

    The keys, types and ranges are `m3lab.schema.structure.StructureFile`'s; what a schema cannot
    say (known tile types, unique ids, tiles that exist, convex footprints) is checked here.
    """
    doc = load_document(path, what="structure")
    where = str(path)
    spec = validate(doc.data, StructureFile, where, doc)
    check_fits(len(spec.tiles), where)
    types = dict(BUILTIN_TILE_TYPES)
    types.update(parse_tile_types(spec.tile_types, f"{where}.tile_types"))
    tiles = parse_tiles(spec.tiles, types, f"{where}.tiles")
    ids = {t.id for t in tiles}
    constraints = parse_pairs(spec.constraints, ids, f"{where}.constraints")
    prebuilt = parse_ids(spec.prebuilt, ids, f"{where}.prebuilt")
    exterior = parse_ids(spec.exterior, ids, f"{where}.exterior") if spec.exterior is not None else None
    try:
        relations = derive_relations(tiles, types)
    except StructureError as exc:
        raise StructureError(f"{where}: {exc}") from None
    return Structure.from_relations(
        spec.name if spec.name is not None else Path(path).stem,
        {t: types[t] for t in sorted({tile.type for tile in tiles})}, tiles,
        relations.adjacent, relations.supports, constraints,
        relations.exterior if exterior is None else exterior, prebuilt, spec.notes,
    )


def parse_tile_types(raw: dict[str, TileTypeSpec], where: str) -> dict[str, TileType]:
    out = {}
    for name, spec in raw.items():
        here = f"{where}.{name}"
        if name in BUILTIN_TILE_TYPES:
            raise ConfigError(f"{here}: '{name}' is a built-in tile type; give yours another name")
        out[name] = TileType(name, convex_ccw(list(spec.footprint), f"{here}.footprint"), spec.height)
    return out


def convex_ccw(points: list[tuple[float, ...]], where: str) -> tuple[tuple[float, float], ...]:
    """Check a footprint is a convex polygon; return it counter-clockwise."""
    pts = [(float(p[0]), float(p[1])) for p in points]
    if len(pts) < 3:
        raise ConfigError(f"{where}: a footprint needs at least 3 points, got {len(pts)}")
    if polygon_area(pts) < 0:
        pts.reverse()
    if polygon_area(pts) < 1e-8:
        raise ConfigError(f"{where}: the footprint has no area")
    n = len(pts)
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = pts[i], pts[(i + 1) % n], pts[(i + 2) % n]
        if (bx - ax) * (cy - by) - (by - ay) * (cx - bx) < -1e-12:
            raise ConfigError(f"{where}: the footprint is not convex at point {(i + 1) % n} {pts[(i + 1) % n]}")
    return tuple(pts)


def parse_tiles(raw: list[TileSpec], types: dict[str, TileType], where: str) -> list[Tile]:
    tiles: list[Tile] = []
    seen: dict[int, int] = {}
    for k, entry in enumerate(raw):
        here = f"{where}[{k}] (tile {entry.id})"
        if entry.id in seen:
            raise ConfigError(f"{here}.id: duplicate tile id {entry.id} (also tiles[{seen[entry.id]}])")
        seen[entry.id] = k
        if entry.type not in types:
            raise ConfigError(f"{here}.type: unknown tile type {shown(entry.type)} (known: {', '.join(sorted(types))})")
        tiles.append(Tile(entry.id, entry.type, entry.position, entry.yaw, entry.build_time))
    return tiles


def parse_pairs(raw: list[tuple[int, int]], ids: set[int], where: str) -> list[tuple[int, int]]:
    pairs = []
    for k, (before, after) in enumerate(raw):
        here = f"{where}[{k}]"
        for v in (before, after):
            if v not in ids:
                raise ConfigError(f"{here}: unknown tile {v}")
        if before == after:
            raise ConfigError(f"{here}: tile {before} cannot be built before itself")
        pairs.append((before, after))
    return pairs


def parse_ids(raw: list[int], ids: set[int], where: str) -> list[int]:
    for v in raw:
        if v not in ids:
            raise ConfigError(f"{where}: unknown tile {v}")
    return list(raw)
