"""A stand-in for `m3lab robot` on the control channel, for the operator's tests.

It speaks exactly the channel of m3lab.runtime.control (its own Zenoh session through the test's
router, a liveliness token, sealed Status and Event records, sealed commands opened and checked),
and keeps its rules (times on a run clock from its receipt of Start; Stop only in a run, naming
it; after an estop, only an Assign with resume), but its placements are timed, in the order its
plan gives, each waiting until its supports stand (the doubles of one test share what stands:
they have no agents to tell each other). The real robot process (m3lab.runtime.robot) runs the
agents; the end-to-end tests use it.
"""

from __future__ import annotations

import threading
import time

from m3lab.coordinator.auth import Rejected
from m3lab.ids import RobotIds
from m3lab.runtime.control import (ESTOP_SENDER, OPERATOR_SENDER, Assign, ControlKeys, ControlOpener, ControlSealer,
                                   Estop, Event, Start, Status, Stop, plan_from_json)
from m3lab.sim.runlog import placement_line
from m3lab.runtime.network import open_lab_session
from m3lab.schema.lab import NetworkSpec


class SharedFloor:
    """What stands, shared by the doubles of one test."""

    def __init__(self, prebuilt=()) -> None:  # type: ignore[no-untyped-def]
        self.standing = set(prebuilt)
        self.lock = threading.Lock()


class RobotDouble:
    def __init__(self, robot: str, ids: RobotIds, key: bytes, network: NetworkSpec, floor: SharedFloor,
                 place_s: float = 0.05, supports=None, fail_first: frozenset[int] = frozenset()) -> None:  # type: ignore[no-untyped-def]
        self.robot, self.ids, self.floor, self.place_s = robot, ids, floor, place_s
        self.supports = supports or {}
        self.me = ids.index(robot)
        self.keys = ControlKeys(network.prefix)
        self.sealer, self.opener = ControlSealer(key, self.me), ControlOpener(key)
        self.session = open_lab_session(network)
        self.state, self.run_id, self.tile, self.placed = "idle", "", None, 0
        self.todo: list[int] = []
        self.stop_asked = self.estopped = False
        self.lock = threading.Lock()
        self.commands: list[object] = []
        self.session.declare_subscriber(self.keys.cmd(robot), lambda s: self._command(s, (Assign, Start, Stop), (OPERATOR_SENDER,)))
        self.session.declare_subscriber(self.keys.estop(), lambda s: self._command(s, (Estop,), None))
        self.token = self.session.liveliness().declare_token(self.keys.alive(robot))
        self._alive = True
        threading.Thread(target=self._beat, daemon=True).start()

    def _command(self, sample, allowed, senders) -> None:  # type: ignore[no-untyped-def]
        try:
            with self.lock:
                record = self.opener.open(bytes(sample.payload.to_bytes()), allowed, senders)
        except Rejected:
            return
        self.commands.append(record)
        if isinstance(record, Estop):
            self.estopped = True
            self._set("estopped")
        elif isinstance(record, Stop) and record.run_id == self.run_id and self.state in ("running", "assigned"):
            self.stop_asked = True
            if self.state not in ("running", "stopping"):
                self._set("parked")
            else:
                self._set("stopping")
        elif isinstance(record, Assign) and self.state in ("idle", "assigned", "parked", "done") + (
                ("estopped",) if record.resume else ()):
            plan = plan_from_json(record.plan)
            self.run_id = record.run_id
            self.run_ids = RobotIds.from_names(record.robots[:plan.robots], self.ids.scanner)
            self.todo = list(plan.order.get(self.me, []))
            self.stop_asked = self.estopped = False   # a new assignment is the operator's go-ahead
            self._set("assigned")
        elif isinstance(record, Start) and record.run_id == self.run_id and self.state == "assigned":
            self.t0 = time.monotonic()
            self._set("running")
            threading.Thread(target=self._work, daemon=True).start()

    def _set(self, state: str, error: str = "") -> None:
        self.state, self.error = state, error
        self._status()

    def _status(self) -> None:
        self.session.put(self.keys.status(self.robot), self.sealer.seal(Status(
            robot=self.robot, state=self.state, run_id=self.run_id, tile=self.tile, tiles_placed=self.placed,
            error=getattr(self, "error", ""), stamp=time.time())))

    def _event(self, record: dict) -> None:
        self.session.put(self.keys.event(self.robot), self.sealer.seal(Event(robot=self.robot, run_id=self.run_id, record=record)))

    def _beat(self) -> None:
        while self._alive:
            try:
                self._status()
            except Exception:  # noqa: BLE001  (the session closed)
                return
            time.sleep(0.5)

    def _work(self) -> None:
        for tile in self.todo:
            while not all(s in self.floor.standing for s in self.supports.get(tile, ())):
                if self.estopped or self.stop_asked:
                    break
                time.sleep(0.01)
            if self.estopped or self.stop_asked:
                break
            self.tile = tile
            start = time.monotonic() - self.t0
            time.sleep(self.place_s)
            if self.estopped:
                break   # the placement in hand is not finished
            with self.floor.lock:
                self.floor.standing.add(tile)
            self.placed += 1
            self._event(placement_line(self.run_ids, self.me, tile, start, time.monotonic() - self.t0, self.me))
            self.tile = None
        if self.estopped:
            return
        self._event({"kind": "stats", "sent": {"1": self.placed}, "acks": self.placed})
        self._set("parked" if self.stop_asked else "done")

    def close(self) -> None:
        self._alive = False
        self.token.undeclare()
        self.session.close()
