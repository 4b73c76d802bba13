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


class TakeAwayOperator:
    def __init__(self, world: World, spec: TakeAwaySpec, horizon_s: float = 300.0, seed: int = 0,
                 period_s: float = 0.1) -> None:
        if world.structure is None:
            raise WorldError("tiles can be taken away only from a lab with a structure")
        self.world = world
        self.takeaways = TakeAways(spec, world.structure, horizon_s, seed)
        self.period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="take-away", daemon=True)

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

    def start(self) -> TakeAwayOperator:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s) and self.takeaways.pending:
            self.step()


class FloorSweeper:
    """The same operator picks fallen tiles off the floor `after_s` after they fell (World.clear_floor):
    the scanning robot still finds their planned places empty, and the robots' lasers do not take
    the debris in front of the structure for its face."""

    def __init__(self, world: World, after_s: float, period_s: float = 0.5) -> None:
        if after_s <= 0:
            raise WorldError(f"fallen tiles cleared after {after_s} s: need a positive time")
        self.world, self.after_s, self.period_s = world, after_s, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="floor-sweeper", daemon=True)

    def start(self) -> FloorSweeper:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            for event in self.world.clear_floor(self.after_s):
                log.info("operator: a fallen tile picked up at (%.2f, %.2f) after %.0f s", *event.position[:2], event.after_s)
