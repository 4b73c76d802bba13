"""The operator's end of the control channel (m3lab.runtime.control) on a Zenoh session.

It publishes sealed commands to each robot's `cmd` key and estops on the lab's `estop` key,
opens every Status and Event that arrives (signature, freshness, size, shape; the signer must be
the robot that the key names, and the record must speak for that robot), and follows the
robots' liveliness tokens: who is present. What passes goes into one queue, read by one thread.
"""

from __future__ import annotations

import logging
import queue
import threading

from m3lab.coordinator.auth import Rejected
from m3lab.ids import RobotIds
from m3lab.runtime.control import ControlKeys, ControlOpener, ControlSealer, Event, Record, Status

log = logging.getLogger(__name__)


class ControlLink:
    def __init__(self, session, keys: ControlKeys, key: bytes, ids: RobotIds, sender: int,  # type: ignore[no-untyped-def]
                 events: bool = True) -> None:
        self.session, self.keys, self.ids = session, keys, ids
        self.sealer = ControlSealer(key, sender)
        self.opener = ControlOpener(key)
        self.inbox: queue.Queue[Record] = queue.Queue()
        self._lock = threading.Lock()
        self._open_lock = threading.Lock()   # the opener's replay windows are not thread-safe
        self._present: set[str] = set()
        self._declared = [session.declare_subscriber(keys.all_status(), lambda s: self._arrived(s, Status))]
        if events:
            self._declared.append(session.declare_subscriber(keys.all_events(), lambda s: self._arrived(s, Event)))
        self._declared.append(session.liveliness().declare_subscriber(keys.all_alive(), self._liveliness, history=True))

    # -- in Zenoh's threads: never raise ---------------------------------------------------------

    def _arrived(self, sample, kind: type[Status] | type[Event]) -> None:  # type: ignore[no-untyped-def]
        robot = self.keys.robot_in(str(sample.key_expr))
        try:
            sender = self.ids.index(robot) if robot is not None else None
        except Exception:  # a robot the lab file does not have
            sender = None
        try:
            if sender is None:
                raise Rejected("forged", f"a control record on {sample.key_expr}, which names no robot of the lab")
            with self._open_lock:
                record = self.opener.open(bytes(sample.payload.to_bytes()), (kind,), (sender,))
            if record.robot != robot:  # type: ignore[attr-defined]
                raise Rejected("forged", f"robot {robot} sent a record of robot {record.robot}")  # type: ignore[attr-defined]
        except Rejected as exc:
            log.debug("control record rejected (%s): %s", exc.kind, exc)
            return
        except Exception as exc:  # noqa: BLE001  (nothing from the network may end the operator)
            log.warning("control record dropped: %s", exc)
            return
        self.inbox.put(record)

    def _liveliness(self, sample) -> None:  # type: ignore[no-untyped-def]
        import zenoh

        robot = self.keys.robot_in(str(sample.key_expr))
        if robot is None:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._present.add(robot)
            else:
                self._present.discard(robot)

    # -- the caller's side -------------------------------------------------------------------------

    def present(self) -> set[str]:
        """The robots whose processes hold their liveliness token now."""
        with self._lock:
            return set(self._present)

    def send(self, robot: str, record: Record) -> None:
        """A command to one robot, sealed anew each time (a resend is no replay)."""
        self.session.put(self.keys.cmd(robot), self.sealer.seal(record))

    def estop(self, record: Record) -> None:
        self.session.put(self.keys.estop(), self.sealer.seal(record))

    @property
    def rejected(self) -> dict[str, int]:
        return dict(self.opener.rejected)

    def close(self) -> None:
        for d in self._declared:
            try:
                d.undeclare()
            except Exception:  # noqa: BLE001  (the session may be closing)
                pass
