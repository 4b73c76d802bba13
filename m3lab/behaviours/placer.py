"""The coordinator's "build X" carried out on a robot: the fetch-and-place cycle as a placer.

`WallClockRunner(agent, placer)` hands every Build action to a placer `(tile, done) -> None`.
`BehaviourPlacer` is that placer on the robot's devices: it runs one fetch-and-place cycle per
tile in its own thread (the agent never asks for two at once) and calls `done()` when the tile
is down, so the agent goes on exactly as it does in the simulator. Where a tile goes comes
from the structure: its position in the structure's frame, whose origin is the middle of the
base's face the laser aligns to, x into the structure, y along the face, z up from the base's
top.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from m3lab.behaviours.cycle import FetchAndPlace, Frames, Layout
from m3lab.behaviours.pickup import FacePoint
from m3lab.behaviours.runner import CycleOutcome, run_fetch_and_place, run_goto, world_frames
from m3lab.errors import M3labError
from m3lab.structure.model import Structure


class BehaviourFailed(M3labError):
    """A fetch-and-place cycle ended without placing its tile."""


def structure_targets(structure: Structure, base_top_z_m: float, grasp_above_m: float = 0.0) -> dict[int, FacePoint]:
    """Each tile's place as a point behind the base's face: its structure position, with z
    measured up from the base's top (`grasp_above_m` more for where the fingers hold it)."""
    return {t: FacePoint(tile.position[0], tile.position[1], base_top_z_m + tile.position[2] + grasp_above_m)
            for t, tile in structure.tiles.items()}


class CycleHooks(Protocol):
    """What a robot among others does around each cycle (m3lab.runtime.robot): the world frame
    re-anchored on the cameras, the approach zones reserved, the run log's events."""

    def frames(self, tile: int, current: Frames | None) -> Frames | None: ...
    def begin(self, tile: int) -> None: ...
    def step(self, tile: int, machine: FetchAndPlace) -> None: ...
    def end(self, tile: int, outcome: CycleOutcome | None) -> None: ...


@dataclass
class BehaviourPlacer:
    create: object
    urg: object
    arm: object
    layout: Layout
    world_start: tuple[float, float, float]
    laser_mount: tuple[float, float, float]
    targets: dict[int, FacePoint]
    on_cycle: Callable[[int, CycleOutcome], None] | None = None
    layouts: dict[int, Layout] | None = None   # a tile's own approaches (its cache's, its face's); else `layout`
    hooks: CycleHooks | None = None
    place_align_m: float | None = None         # the laser's distance to the base's face when placing
    locate: Callable[[], tuple[float, float, float] | None] | None = None   # the cameras' world pose, if fresh
    # after a tile: back away to the first of these world poses, then drive on through the others
    leave_to: dict[int, tuple[tuple[float, float, float], ...]] | None = None
    placed: list[tuple[int, CycleOutcome]] = field(default_factory=list)
    error: BaseException | None = None
    _frames: Frames | None = None

    def __call__(self, tile: int, done: Callable[[], None]) -> None:
        threading.Thread(target=self._run, args=(tile, done), name=f"place-{tile}", daemon=True).start()

    def _run(self, tile: int, done: Callable[[], None]) -> None:
        hooks = self.hooks
        outcome: CycleOutcome | None = None
        try:
            if hooks is not None:
                self._frames = hooks.frames(tile, self._frames) or self._frames
                hooks.begin(tile)
            if self._frames is None:  # one world frame for every cycle: odometry goes on between them
                self._frames = world_frames(self.create, self.world_start)
            layout = (self.layouts or {}).get(tile, self.layout)
            outcome = run_fetch_and_place(self.create, self.urg, self.arm, layout, self._frames,
                                          self.laser_mount, target=self.targets[tile], place_align_m=self.place_align_m,
                                          locate=self.locate,
                                          on_step=None if hooks is None else (lambda m: hooks.step(tile, m)))
            if outcome.done and self.leave_to and tile in self.leave_to:  # still in the face's zone
                for k, pose in enumerate(self.leave_to[tile]):
                    left = run_goto(self.create, self._frames.to_odom(pose, reverse=k == 0))
                    if not left.arrived:
                        outcome = CycleOutcome("failed", f"leaving the structure: {left.reason}", outcome.steps,
                                               outcome.elapsed_s)
                        break
            if hooks is not None:
                hooks.end(tile, outcome)
            if self.on_cycle is not None:
                self.on_cycle(tile, outcome)
            if not outcome.done:
                raise BehaviourFailed(f"tile {tile} not placed: {outcome.reason}")
            self.placed.append((tile, outcome))
            done()
        except BaseException as exc:  # the host loop sees it and stops the robot
            if hooks is not None and outcome is None:
                try:
                    hooks.end(tile, None)
                except BaseException:  # noqa: BLE001 (the first error is the one to report)
                    pass
            self.error = exc
