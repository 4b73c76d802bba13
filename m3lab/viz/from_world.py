"""The simulated lab's truth (m3lab.world) as run events: what the live view shows of a world.

`WorldEvents.update(world.snapshot())`, called as often as the view should move, says each
robot's true pose (when it moved more than a few millimetres or a degree) and each structure
tile's state when it changes: `building` while a robot holds it, `standing`, `fallen` on the
floor (with where it lies); attach `on_world_event` to `World.listeners` for the take-aways.
Snapshots are the world's published interface (m3lab.world.snapshot); nothing else is read.
"""

from __future__ import annotations

import math

from m3lab.viz.events import EventSink, Pose2D, RobotPose, TileChange, TilePose

#: a world tile's state -> the event's (cache stock is not a structure tile yet: not shown)
STATE_OF = {"held": "building", "standing": "standing", "floor": "fallen"}


class WorldEvents:
    def __init__(self, sink: EventSink, offset_s: float = 0.0, min_move_m: float = 0.005,
                 min_turn_rad: float = math.radians(1.0)) -> None:
        """`offset_s` moves the world's clock onto the run's (run time = world time + offset)."""
        self.sink = sink
        self.offset_s = offset_s
        self.min_move_m = min_move_m
        self.min_turn_rad = min_turn_rad
        self._poses: dict[str, tuple[float, float, float]] = {}
        self._tiles: dict[int, str] = {}

    def update(self, snapshot) -> None:  # type: ignore[no-untyped-def]
        t = max(0.0, snapshot.time_s + self.offset_s)
        for rid, robot in sorted(snapshot.robots.items()):
            x, y, yaw = robot.pose
            last = self._poses.get(rid)
            if last is None or math.hypot(x - last[0], y - last[1]) >= self.min_move_m or abs(
                    math.remainder(yaw - last[2], math.tau)) >= self.min_turn_rad:
                self._poses[rid] = (x, y, yaw)
                self.sink.emit(RobotPose(t, rid, Pose2D(x, y, yaw), "true"))
        for tile in snapshot.tiles:
            state = STATE_OF.get(tile.state)
            if tile.id is None or state is None or self._tiles.get(tile.id) == state:
                continue
            self._tiles[tile.id] = state
            pose = None
            if state == "fallen":
                cx, cy, cz = tile.centre
                pose = TilePose(cx, cy, cz - tile.size[2] / 2, tile.yaw)
            self.sink.emit(TileChange(t, tile.id, state, tile.held_by, pose))  # type: ignore[arg-type]

    def on_world_event(self, event) -> None:  # type: ignore[no-untyped-def]
        """A `World.listeners` callback: a take-away turns its tile `taken-away` at once."""
        if type(event).__name__ == "TakenAway":
            self._tiles[event.tile_id] = "taken-away"
            self.sink.emit(TileChange(max(0.0, event.time_s + self.offset_s), event.tile_id, "taken-away"))
