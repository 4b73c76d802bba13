"""The operator of the paper's trials: tiles taken away from the World during a run.

The rule is the discrete-event simulator's own (m3lab.sim.takeaway.TakeAways, one
implementation): `ID@T` takes tile ID at the first moment from T on at which it stands with
nothing standing on it; `random:N` draws N times within `horizon_s` from the seed and takes a
tile that may be taken then. Times are the World's clock (seconds since it was built).
"""

from __future__ import annotations

import logging
import threading

from m3lab.sim.takeaway import TakeAways, TakeAwaySpec
from m3lab.world.world import World, WorldError

log = logging.getLogger(__name__)


class _Periodic:
    """A daemon thread that calls `_tick()` every `period_s` until stopped (or `_tick` says it is done)."""

    def __init__(self, name: str, period_s: float) -> None:
        self.period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):  # type: ignore[no-untyped-def]
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s) and self._tick():
            pass

    def _tick(self) -> bool:
        """One round; False when there is nothing left to do."""
        raise NotImplementedError


class TakeAwayOperator(_Periodic):
    def __init__(self, world: World, spec: TakeAwaySpec, horizon_s: float = 300.0, seed: int = 0,
                 period_s: float = 0.1) -> None:
        if world.structure is None:
            raise WorldError("tiles can be taken away only from a lab with a structure")
        super().__init__("take-away", period_s)
        self.world = world
        self.takeaways = TakeAways(spec, world.structure, horizon_s, seed)

    def step(self) -> list[int]:
        """Take away what is due now; the tiles taken."""
        with self.world._lock:
            due = self.takeaways.due(self.world.now(), self.world.standing_ids(), set())
            taken = []
            for tile in due:
                try:
                    self.world.take_away(tile)
                    taken.append(tile)
                except WorldError as exc:  # a tile placed nowhere planned rests on it: try again later
                    log.info("%s", exc)
                    self.takeaways.taken.pop()
                    self.takeaways.pending.append((self.world.now(), tile))
            return taken

    def _tick(self) -> bool:
        if self.takeaways.pending:
            self.step()
        return bool(self.takeaways.pending)


class FloorSweeper(_Periodic):
    """The same operator picks fallen tiles off the floor `after_s` after they fell (World.clear_floor):
    the scanning robot still finds their planned places empty, and the robots' lasers do not take
    the debris in front of the structure for its face."""

    def __init__(self, world: World, after_s: float, period_s: float = 0.5) -> None:
        if after_s <= 0:
            raise WorldError(f"fallen tiles cleared after {after_s} s: need a positive time")
        super().__init__("floor-sweeper", period_s)
        self.world, self.after_s = world, after_s

    def _tick(self) -> bool:
        for event in self.world.clear_floor(self.after_s):
            log.info("operator: a fallen tile picked up at (%.2f, %.2f) after %.0f s", *event.position[:2], event.after_s)
        return True
