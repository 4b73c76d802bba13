"""The World: the truth of one simulated lab, behind one lock (every device thread touches it).

It holds each robot's base_link on the floor, every tile (in a cache, in a gripper, standing,
on the floor), the parts caches and the structure's planned places. The simulated devices move
and sense it; `snapshot()` gives an immutable copy to renderers. Physics is deliberately small:
bodies are boxes on the floor, a released tile settles by `m3lab.world.support`'s rules, and a
robot that would drive into another is held where it is (a `Collision`), after `NearMiss`es.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

from m3lab.errors import M3labError
from m3lab.structure.model import Structure, TileType
from m3lab.world.bodies import GRASP_ABOVE_BOTTOM_M, CacheBody, RobotBody, WorldTile
from m3lab.world.events import Cleared, Collision, NearMiss, Release, TakenAway
from m3lab.world.poses import Polygon, Pose2, compose, inverse, polygons_overlap, wrap
from m3lab.world.snapshot import WorldSnapshot
from m3lab.world.support import SUPPORT_TOL_M, Planned, Settled, Solid, settle

#: robots whose bodies come closer than this are a near miss (m)
SAFETY_DISTANCE_M = 0.10
#: a near miss ends once they are this much farther apart again (so one approach is one event)
NEAR_MISS_HYSTERESIS_M = 0.02
#: a restocked cache puts its next tile out once the last one is this far from its spot
RESTOCK_CLEAR_M = 0.03


class WorldError(M3labError):
    """Something asked of the world that cannot happen (take away a tile that is not there, ...)."""


class World:
    def __init__(self, structure: Structure | None = None, structure_pose: Pose2 = (0.0, 0.0, 0.0),
                 tile_types: dict[str, TileType] | None = None, static_segments: np.ndarray | None = None,
                 safety_distance_m: float = SAFETY_DISTANCE_M, clock: Callable[[], float] = time.monotonic) -> None:
        """`static_segments` (N×4, x1 y1 x2 y2): walls and fixtures the lasers see that are not
        bodies of the world (the arena of a test scene)."""
        self._lock = threading.RLock()
        self._clock = clock
        self._t0 = clock()
        self.structure = structure
        self.structure_pose = tuple(structure_pose)
        self.tile_types: dict[str, TileType] = dict(tile_types or {})
        if structure is not None:
            self.tile_types.update(structure.tile_types)
        self.static_segments = np.zeros((0, 4)) if static_segments is None else np.asarray(static_segments, float)
        self.safety_distance_m = safety_distance_m
        self.robots: dict[str, RobotBody] = {}
        self.caches: dict[str, CacheBody] = {}
        self.pedestals: list[Solid] = []          # fixtures a tile may rest on (a test scene's base block)
        self.tiles: dict[int, WorldTile] = {}
        self.releases: list[Release] = []
        self.near_misses: list[NearMiss] = []
        self.collisions: list[Collision] = []
        self.taken_away: list[TakenAway] = []
        self.cleared: list[Cleared] = []
        self._on_floor_since: dict[int, float] = {}   # fallen (or dropped) tiles' keys: since when
        self.version = 0                          # bumped by every change of geometry
        #: called with each event (Release, NearMiss, Collision, TakenAway, Cleared) as it happens, under the lock
        self.listeners: list[Callable[[object], None]] = []
        self._next_key = 0
        self._close: set[tuple[str, str]] = set()
        self._touching: set[tuple[str, str]] = set()
        self._standing: tuple[int, frozenset[int]] = (-1, frozenset())
        if structure is not None:
            for tid in sorted(structure.prebuilt):
                planned = self.planned(tid)
                self._add(WorldTile(0, planned.type, "standing", planned.position, planned.yaw, tid))

    # -- building it ---------------------------------------------------------------------------
    def now(self) -> float:
        return self._clock() - self._t0

    def add_robot(self, body: RobotBody) -> RobotBody:
        with self._lock:
            if body.id in self.robots:
                raise WorldError(f"robot {body.id!r} is already in the world")
            self.robots[body.id] = body
            self.version += 1
            return body

    def add_cache(self, cache: CacheBody, stocked: bool = True) -> CacheBody:
        """A parts cache; with `stocked`, its first tile lies ready on it."""
        with self._lock:
            self.caches[cache.id] = cache
            if stocked:
                self._put_out(cache)
            self.version += 1
            return cache

    def add_tile(self, type_name: str, position: tuple[float, float, float], yaw: float = 0.0,
                 state: str = "floor", tile_id: int | None = None, cache: str | None = None) -> int:
        """A tile put into the world by hand (tests, a test scene's loose tiles); its key."""
        with self._lock:
            return self._add(WorldTile(0, self.tile_type(type_name), state, tuple(position), yaw, tile_id, cache=cache))

    def tile_type(self, name: str) -> TileType:
        if name not in self.tile_types:
            from m3lab.structure.tiletypes import BUILTIN_TILE_TYPES

            if name not in BUILTIN_TILE_TYPES:
                raise WorldError(f"unknown tile type {name!r} (known: {', '.join(sorted({*self.tile_types, *BUILTIN_TILE_TYPES}))})")
            self.tile_types[name] = BUILTIN_TILE_TYPES[name]
        return self.tile_types[name]

    def _add(self, tile: WorldTile) -> int:
        tile.key = self._next_key
        self._next_key += 1
        self.tiles[tile.key] = tile
        self.version += 1
        return tile.key

    def _emit(self, record: list, event: object) -> None:
        record.append(event)
        for listener in self.listeners:
            listener(event)

    # -- robots --------------------------------------------------------------------------------
    def robot_pose(self, robot_id: str) -> Pose2:
        with self._lock:
            return self.robots[robot_id].pose

    def move_robot(self, robot_id: str, pose: Pose2) -> bool:
        """Carry a robot's body to `pose`; False (and a Collision) if that drives it into another robot."""
        with self._lock:
            me = self.robots[robot_id]
            for other in self.robots.values():
                if other.id == robot_id:
                    continue
                pair = tuple(sorted((robot_id, other.id)))
                gap = me.gap(other, pose)
                if gap < 0.0 and gap < me.gap(other):  # closing in on a body it would overlap
                    if pair not in self._touching:
                        self._touching.add(pair)  # type: ignore[arg-type]
                        self._emit(self.collisions, Collision(self.now(), (robot_id, other.id)))
                    return False
                self._touching.discard(pair)  # type: ignore[arg-type]
                if gap < self.safety_distance_m and pair not in self._close:
                    self._close.add(pair)  # type: ignore[arg-type]
                    self._emit(self.near_misses, NearMiss(self.now(), pair, gap))  # type: ignore[arg-type]
                elif gap >= self.safety_distance_m + NEAR_MISS_HYSTERESIS_M:
                    self._close.discard(pair)  # type: ignore[arg-type]
            me.pose = pose
            for tile in self.tiles.values():
                if tile.held_by == robot_id:
                    self._follow(tile, me)
            self.version += 1
            return True

    # -- tiles in grippers -----------------------------------------------------------------------
    def to_world(self, robot_id: str, point: Iterable[float]) -> np.ndarray:
        """A point on a robot's base_link (x, y, z) on the floor frame."""
        x, y, z = point
        with self._lock:
            wx, wy, _ = compose(self.robots[robot_id].pose, (float(x), float(y), 0.0))
        return np.array([wx, wy, float(z)])

    def held_by(self, robot_id: str) -> WorldTile | None:
        with self._lock:
            return next((t for t in self.tiles.values() if t.held_by == robot_id), None)

    def tile_at(self, point: np.ndarray, reach_m: float) -> WorldTile | None:
        """The free tile whose grasp point is within `reach_m` of `point` (floor frame), nearest first."""
        with self._lock:
            best, best_d = None, reach_m
            for t in self.tiles.values():
                if t.state == "held":
                    continue
                d = float(np.linalg.norm(np.asarray(t.grasp_point()) - point))
                if d <= best_d:
                    best, best_d = t, d
            return best

    def grasp(self, robot_id: str, key: int) -> None:
        """The robot's gripper closes on a tile: it moves with the fingers from now on."""
        with self._lock:
            tile = self.tiles[key]
            if tile.state == "held":
                raise WorldError(f"tile {key} is already held by {tile.held_by}")
            robot = self.robots[robot_id]
            x, y, z = tile.position
            bx, by, byaw = compose(inverse(robot.pose), (x, y, tile.yaw))
            tile.state, tile.held_by, tile.cache = "held", robot_id, None
            tile.grip = (bx, by, byaw)
            tile.position = (x, y, z)
            self.version += 1

    def carry(self, robot_id: str, fingers_on_base: Iterable[float]) -> None:
        """The fingers that hold a tile are at this point of base_link: the tile goes with them."""
        with self._lock:
            tile = self.held_by(robot_id)
            if tile is None:
                return
            x, y, z = (float(v) for v in fingers_on_base)
            assert tile.grip is not None
            tile.grip = (x, y, tile.grip[2])
            tile.position = (*tile.position[:2], z - GRASP_ABOVE_BOTTOM_M)
            self._follow(tile, self.robots[robot_id])
            self._restock()
            self.version += 1

    def _follow(self, tile: WorldTile, robot: RobotBody) -> None:
        assert tile.grip is not None
        x, y, yaw = compose(robot.pose, tile.grip)
        tile.position, tile.yaw = (x, y, tile.position[2]), yaw

    def release(self, robot_id: str) -> Release | None:
        """The gripper opens: the tile it held settles (m3lab.world.support) and the outcome is recorded."""
        with self._lock:
            tile = self.held_by(robot_id)
            if tile is None:
                return None
            settled = self.settle(tile)
            tile.state, tile.held_by, tile.grip = settled.state, None, None
            tile.position, tile.yaw, tile.id = settled.position, settled.yaw, settled.id
            event = Release(self.now(), robot_id, settled.id, settled.state, settled.error_xy_m,
                            settled.error_yaw_rad, settled.reason)
            if settled.state == "floor":
                self._on_floor_since[tile.key] = event.time_s
            self._emit(self.releases, event)
            self._restock()
            self.version += 1
            return event

    def settle(self, tile: WorldTile) -> Settled:
        """Where `tile` would come to rest if let go now (it is not moved)."""
        with self._lock:
            others = [t for t in self.tiles.values() if t.key != tile.key]
            standing = [Solid(t.polygon(), t.position[2], t.top, t.id) for t in others if t.state == "standing"]
            standing += self.pedestals
            caches = [Solid(c.polygon(), 0.0, c.size[2]) for c in self.caches.values()]
            up = {t.id for t in others if t.state == "standing" and t.id is not None}
            planned = [self.planned(i) for i in self.structure.tiles if i not in up] if self.structure else []
            return settle(tile.type, tile.position, tile.yaw, planned, standing, caches, self.structure_pose[:2])

    def planned(self, tile_id: int) -> Planned:
        """A structure tile's planned place on the floor frame."""
        assert self.structure is not None
        t = self.structure.tiles[tile_id]
        x, y, yaw = compose(self.structure_pose, (t.position[0], t.position[1], t.yaw))  # type: ignore[arg-type]
        supports = tuple(sorted(self.structure.supports.predecessors(tile_id)))
        return Planned(tile_id, self.structure.tile_types[t.type], (x, y, t.position[2]), wrap(yaw), supports)

    def _put_out(self, cache: CacheBody) -> None:
        self._add(WorldTile(0, self.tile_type(cache.tile_type), "cache", cache.spot(), wrap(cache.pose[2] + cache.tile_yaw),
                            cache=cache.id))

    def _restock(self) -> None:
        """A cache whose spot is clear puts out its next tile (an operator keeps it stocked)."""
        for cache in self.caches.values():
            if cache.stock == 0:
                continue
            spot = np.asarray(cache.spot())
            if all(np.linalg.norm(np.asarray(t.position) - spot) > RESTOCK_CLEAR_M for t in self.tiles.values()):
                self._put_out(cache)
                if cache.stock is not None:
                    cache.stock -= 1

    def stand(self, tile_id: int) -> bool:
        """Structure tile `tile_id` stands at its planned place: a placement that is only timed (the
        team harness's placers). False if it stood already (nothing changes)."""
        with self._lock:
            if self.is_standing(tile_id):
                return False
            planned = self.planned(tile_id)
            self._add(WorldTile(0, planned.type, "standing", planned.position, planned.yaw, tile_id))
            return True

    def is_standing(self, tile_id: int) -> bool:
        return tile_id in self.standing_ids()

    # -- the operator --------------------------------------------------------------------------
    def take_away(self, tile_id: int) -> None:
        """The paper's trials: a standing structure tile is lifted out of the structure (nothing may stand on it)."""
        with self._lock:
            tile = next((t for t in self.tiles.values() if t.id == tile_id and t.state == "standing"), None)
            if tile is None:
                raise WorldError(f"take away tile {tile_id}: it is not standing in the structure")
            poly = tile.polygon()
            for other in self.tiles.values():
                if other.state == "standing" and other.key != tile.key and \
                        abs(other.position[2] - tile.top) <= SUPPORT_TOL_M and polygons_overlap(poly, other.polygon()):
                    what = f"tile {other.id}" if other.id is not None else "a tile"
                    raise WorldError(f"take away tile {tile_id}: {what} stands on it")
            del self.tiles[tile.key]
            self._emit(self.taken_away, TakenAway(self.now(), tile_id))
            self.version += 1

    def clear_floor(self, after_s: float) -> list[Cleared]:
        """The operator picks up every tile that has lain on the floor for `after_s` (a fallen tile
        in front of the structure is debris that the robots' lasers would take for a face)."""
        with self._lock:
            now, cleared = self.now(), []
            for key, since in list(self._on_floor_since.items()):
                tile = self.tiles.get(key)
                if tile is None or tile.state != "floor":
                    del self._on_floor_since[key]   # picked up by a robot meanwhile
                elif now - since >= after_s:
                    del self._on_floor_since[key]
                    del self.tiles[key]
                    event = Cleared(now, key, tile.position, after_s)
                    self._emit(self.cleared, event)
                    cleared.append(event)
                    self.version += 1
            return cleared

    # -- the truth, read -----------------------------------------------------------------------
    def standing_ids(self) -> frozenset[int]:
        """The structure tiles standing now (worked out once per change of the world)."""
        with self._lock:
            if self._standing[0] != self.version:
                self._standing = (self.version, frozenset(t.id for t in self.tiles.values()
                                                          if t.state == "standing" and t.id is not None))
            return self._standing[1]

    def laser_segments(self, exclude_robot: str | None = None) -> np.ndarray:
        """Everything a laser in the floor plane hits, as segments (N×4): the static scene, the
        caches, every standing and fallen tile, and the other robots' boxes (a 2D world: the
        scan plane meets every body whatever its height)."""
        with self._lock:
            polygons: list[Polygon] = [c.polygon() for c in self.caches.values() if c.drawn]
            polygons += [t.polygon() for t in self.tiles.values() if t.state in ("standing", "floor")]
            polygons += [r.polygon() for r in self.robots.values() if r.id != exclude_robot]
            segs = [(*p[i], *p[(i + 1) % len(p)]) for p in polygons for i in range(len(p))]
            if not segs:
                return self.static_segments
            return np.vstack([self.static_segments, np.array(segs, dtype=float)])

    def snapshot(self) -> WorldSnapshot:
        with self._lock:
            return WorldSnapshot(self.now(), {r.id: r.snapshot() for r in self.robots.values()},
                                 tuple(t.snapshot() for t in self.tiles.values()),
                                 tuple(c.snapshot() for c in self.caches.values()), self.structure_pose,  # type: ignore[arg-type]
                                 self.structure.name if self.structure else "", tuple(self.near_misses))

    def placement_errors(self) -> list[Release]:
        """The releases that stood at a planned place: their errors by the truth."""
        with self._lock:
            return [r for r in self.releases if r.tile_id is not None and r.state == "standing"]
