"""The approach zones over Zenoh: m3lab.runtime.zones' table fed by the lab's liveliness tokens and
by sealed ZoneRequest/ZoneReply records on `<prefix>/control/robot/<id>/zone`.

A robot is present while its token `<prefix>/control/robot/<id>/alive` is (its process declares
it when it starts; Zenoh deletes it when the process ends, is killed or loses the network). Only
the lab file's robots count. Every record is opened by the control channel's checks (signature,
replay, size, shape), must come from one of the lab's robots and name its sender as `robot`;
anything else is counted in the opener's `rejected` and changes nothing.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from m3lab.coordinator.auth import Rejected
from m3lab.ids import RobotIds
from m3lab.runtime.control import ControlKeys, ControlOpener, ControlSealer, ZoneReply, ZoneRequest
from m3lab.runtime.zones import Outgoing, ZoneTable

log = logging.getLogger(__name__)


class ZoneService:
    def __init__(self, session, keys: ControlKeys, ids: RobotIds, me: int,  # type: ignore[no-untyped-def]
                 sealer: ControlSealer, opener: ControlOpener,
                 on_presence: Callable[[set[int]], None] | None = None) -> None:
        self.session, self.keys, self.ids, self.me = session, keys, ids, me
        self.sealer, self.opener, self.on_presence = sealer, opener, on_presence
        self.table = ZoneTable(me)
        self._cond = threading.Condition()
        self._robots = {ids.name(i): i for i in range(len(ids.assembly) + 1)}
        self._senders = tuple(i for i in self._robots.values() if i != me)
        self._sub = session.declare_subscriber(keys.zone(ids.name(me)), self._on_record)
        self._alive = session.liveliness().declare_subscriber(keys.all_alive(), self._on_alive, history=True)

    # -- what this robot does ------------------------------------------------------------------
    def acquire(self, zone: str, cancelled: Callable[[], bool] = lambda: False,
                waiting: Callable[[str, set[int]], None] | None = None) -> bool:
        """Wait until this robot holds `zone` (True), or `cancelled()` (False, the request withdrawn)."""
        with self._cond:
            out, held = self.table.request(zone)
            self._send(out)
            told = False
            while not self.table.holds(zone):
                if cancelled():
                    self._send(self.table.release(zone))
                    return False
                if waiting is not None and not told:
                    waiting(zone, self.table.waiting_for(zone))
                    told = True
                self._cond.wait(0.05)
        return True

    def release(self, zone: str) -> None:
        with self._cond:
            self._send(self.table.release(zone))

    def present(self) -> set[int]:
        with self._cond:
            return set(self.table.present)

    def close(self) -> None:
        for sub in (self._sub, self._alive):
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001 (a closed session has undeclared them already)
                pass

    # -- what arrives (Zenoh's threads: never raises) ------------------------------------------
    def _send(self, out: Outgoing) -> None:
        for dst, record in out:
            self.session.put(self.keys.zone(self.ids.name(dst)), self.sealer.seal(record))

    def _on_record(self, sample) -> None:  # type: ignore[no-untyped-def]
        try:
            sender, record = self.opener.open_from(bytes(sample.payload.to_bytes()), (ZoneRequest, ZoneReply),
                                                   self._senders)
        except Rejected as exc:
            log.debug("zone record rejected: %s", exc)
            return
        if record.robot != sender:  # type: ignore[attr-defined]
            self.opener.rejected["spoofed"] = self.opener.rejected.get("spoofed", 0) + 1
            return
        with self._cond:
            if isinstance(record, ZoneRequest):
                self._send(self.table.on_request(record))
            else:
                self.table.on_reply(record)  # type: ignore[arg-type]
            self._cond.notify_all()

    def _on_alive(self, sample) -> None:  # type: ignore[no-untyped-def]
        import zenoh

        robot = self._robots.get(self.keys.robot_in(str(sample.key_expr)) or "")
        if robot is None or robot == self.me:
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.DELETE:
                granted = self.table.peer_down(robot)
                log.info("robot %s is gone%s", self.ids.name(robot),
                         f": zones {granted} are this robot's now" if granted else "")
            else:
                self._send(self.table.peer_up(robot))
            present = set(self.table.present)
            self._cond.notify_all()
        if self.on_presence is not None:
            self.on_presence(present)
