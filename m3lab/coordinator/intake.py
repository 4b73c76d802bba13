"""Network input, checked before any agent acts on it: the keys, the envelope, the message.

A payload that arrives on a robot's key goes through `Intake.accept`: the envelope is opened
(`m3lab.coordinator.auth`: size, framing, signature, replays), the key's sender must be the
envelope's signer, and the body must parse as a message from that signer to this robot, of a
type this robot handles, whose data has its type's layout and names only tiles of the
structure and robots of the team. Anything else is counted by kind, logged once per kind, and
dropped: `accept` never raises, so garbage cannot end a run.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from m3lab.coordinator.auth import REJECTION_KINDS, Rejected, Verifier, check_key_chunk
from m3lab.coordinator.messages import LOOK_AGAIN, NO_PARENT, Message, MsgType

log = logging.getLogger(__name__)

CHECK_KINDS = ("spoofed", "garbage", "wrong_type", "misaddressed", "unknown_robot", "unknown_tile")
KINDS = REJECTION_KINDS + CHECK_KINDS
_INT_BOUND = 1 << 31
_FIELDS = {"src", "dst", "type", "seq", "data"}


@dataclass(frozen=True)
class KeySpace:
    """The key expressions of one run: the lab's prefix and the run's id, so two runs never mix.

    Robot `dst` listens on `<prefix>/<run>/robot/<dst>/from/*`; `src` publishes to it on
    `<prefix>/<run>/robot/<dst>/from/<src>`, and the receiver checks that `<src>` is the signer.
    """

    run_id: str
    prefix: str = "m3lab"

    def __post_init__(self) -> None:
        check_key_chunk(self.prefix, "the lab's key prefix")
        check_key_chunk(self.run_id, "the run id")

    def inbox(self, robot: int) -> str:
        return f"{self.prefix}/{self.run_id}/robot/{robot}/from/*"

    def outbox(self, dst: int, src: int) -> str:
        return f"{self.prefix}/{self.run_id}/robot/{dst}/from/{src}"

    def alive(self, robot: int) -> str:
        """The key of robot `robot`'s Zenoh liveliness token: it goes when the robot's session does."""
        return f"{self.prefix}/{self.run_id}/alive/{robot}"

    def alive_all(self) -> str:
        return f"{self.prefix}/{self.run_id}/alive/*"

    def robot_alive(self, key: str) -> int | None:
        """The robot a liveliness key names, if it is one of this run's."""
        head = f"{self.prefix}/{self.run_id}/alive/"
        tail = key[len(head):] if key.startswith(head) else ""
        return int(tail) if tail.isdigit() else None

    def sender_in(self, key: str, me: int) -> int | None:
        """The sender a key names, if it is one of this robot's inbox keys."""
        head = f"{self.prefix}/{self.run_id}/robot/{me}/from/"
        tail = key[len(head):] if key.startswith(head) else ""
        return int(tail) if tail.isdigit() else None


@dataclass
class IntakeStats:
    """What every receiver of a process accepted and rejected, by kind (shared, thread-safe)."""

    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(KINDS, 0))
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def accept(self) -> None:
        with self.lock:
            self.accepted += 1

    def reject(self, kind: str, detail: str, where: str) -> None:
        with self.lock:
            first = self.rejected[kind] == 0
            self.rejected[kind] += 1
        if first:  # once per kind: a flood is one line, not one per message
            log.warning("%s: rejected a %s message (%s); further ones are counted, not logged", where, kind, detail)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def to_json(self) -> dict:
        with self.lock:
            return {"accepted": self.accepted, **{k: v for k, v in self.rejected.items()}}


class _Bad(Exception):
    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(detail)
        self.kind = kind


@dataclass(frozen=True)
class MessageCheck:
    """What a message to one robot may say: its types, the team's robots, the structure's tiles."""

    tiles: frozenset[int]
    nodes: int                      # robots on the network (indices 0..nodes-1), the scanning robot included
    accepts: frozenset[MsgType]

    def parse(self, body: bytes, sender: int, me: int) -> Message:
        """The message in `body`, or _Bad(kind, detail)."""
        try:
            d = json.loads(body)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            raise _Bad("garbage", f"not JSON: {exc}") from None
        if not isinstance(d, dict) or not _FIELDS <= set(d) or not set(d) <= _FIELDS | {"epoch"}:
            raise _Bad("garbage", f"not a message object with exactly {sorted(_FIELDS)}")
        data = d["data"]
        if not isinstance(data, list) or not all(_is_int(v) for v in (d["src"], d["dst"], d["type"], d["seq"], *data)):
            raise _Bad("garbage", "src, dst, type, seq and data must be integers")
        if d["src"] != sender:
            raise _Bad("spoofed", f"signed by robot {sender} but says src {d['src']}")
        if d["dst"] != me:
            raise _Bad("misaddressed", f"for robot {d['dst']}, not this robot {me}")
        try:
            mtype = MsgType(d["type"])
        except ValueError:
            raise _Bad("wrong_type", f"type {d['type']} is no message type") from None
        if mtype not in self.accepts:
            raise _Bad("wrong_type", f"type {mtype.name} is not one this robot handles")
        if d["seq"] < 0:
            raise _Bad("garbage", f"seq {d['seq']} < 0")
        tiles, robots = _layout(mtype, data)
        unknown = [t for t in tiles if t not in self.tiles]
        if unknown:
            raise _Bad("unknown_tile", f"{mtype.name} names tiles {unknown[:5]} not in the structure")
        strangers = [r for r in robots if not 0 <= r < self.nodes]
        if strangers:
            raise _Bad("unknown_robot", f"{mtype.name} names robots {strangers[:5]} not on the team")
        return Message(sender, me, mtype, d["seq"], tuple(data))


def _is_int(v: object) -> bool:
    return type(v) is int and -_INT_BOUND < v < _INT_BOUND


def _layout(mtype: MsgType, data: list[int]) -> tuple[list[int], list[int]]:
    """(tiles named, robots named) of a message's data, or _Bad("garbage") if the layout is wrong."""
    n = len(data)

    def need(ok: bool, shape: str) -> None:
        if not ok:
            raise _Bad("garbage", f"{mtype.name} data {data[:8]}{'...' if n > 8 else ''} is not {shape}")

    if mtype == MsgType.BUILT:
        need(n == 1, "(tile,)")
        return data, []
    if mtype == MsgType.PLACED_REPORT:
        need(n == 1 or (n == 2 and data[1] == LOOK_AGAIN), "(tile,) or (tile, LOOK_AGAIN)")
        return data[:1], []
    if mtype == MsgType.COMPLETE:
        need(n == 0, "()")
        return [], []
    if mtype in (MsgType.BUILT_LIST, MsgType.SENSED_PRESENT):
        need(n >= 1, "(tile, ...)")
        return data, []
    if mtype in (MsgType.TRADE_REQUEST, MsgType.NODES_LOST):
        need(n >= 2 and data[0] == n - 1, "(k, k tiles)")
        return data[1:], []
    if mtype == MsgType.TRADE_ANSWER:
        need(n == 2 and data[0] in (0, 1) and data[1] >= 0, "(yes 1 / no 0, request seq)")
        return [], []
    if mtype == MsgType.NODES_RECEIVED:
        need(n >= 2 and n % 2 == 0, "(tile, parent) pairs")
        return data[0::2] + [p for p in data[1::2] if p != NO_PARENT], []
    if mtype == MsgType.SUPPORT_BUILT:
        need(n == 2, "(built tile, supported tile)")
        return data, []
    if mtype == MsgType.ACK:
        need(n == 1 and data[0] >= 0, "(seq,)")
        return [], []
    if mtype == MsgType.CONFIRM_REQUEST:
        need(n == 2, "(tile, asking robot)")
        return data[:1], data[1:]
    if mtype == MsgType.SPLIT_REQUEST:
        return _split_layout(data, need)
    if mtype == MsgType.MISSING:
        need(n == 2 and data[1] >= 0, "(tile, round)")
        return data[:1], []
    if mtype == MsgType.BID:
        need(n in (2, 3) and data[1] >= 0 and (n == 2 or data[2] >= 0), "(tile, round[, bid ms])")
        return data[:1], []
    if mtype == MsgType.AWARD:
        need(n == 3 and data[1] >= 0, "(tile, round, robot)")
        return data[:1], data[2:]
    if mtype == MsgType.ROBOT_FAILED:
        need(n == 2 and data[1] >= 0, "(robot, round)")
        return [], data[:1]
    if mtype == MsgType.OWNED:
        need(n >= 1 and data[0] >= 1, "(round, tiles...)")
        return data[1:], []
    if mtype == MsgType.CLAIMS_CLOSED:
        need(n == 1 and data[0] >= 1, "(round,)")
        return [], []
    if mtype == MsgType.HEARTBEAT:
        need(n == 0, "()")
        return [], []
    if mtype == MsgType.START:
        return [], []
    if mtype == MsgType.END:
        return [], data
    raise _Bad("wrong_type", f"no layout for {mtype.name}")


def _split_layout(data: list[int], need: Callable[[bool, str], None]) -> tuple[list[int], list[int]]:
    n = len(data)
    need(n >= 1 and data[0] in (0, 1, 2, 3), "a split: kind 0, 1, 2 or 3 first")
    kind = data[0]
    if kind == 0:
        need(n == 1, "(0,)")
        return [], []
    if kind == 3:
        need(n == 2 and data[1] >= 0, "(3, count)")
        return [], []
    if kind == 2:
        need(n == 3 and data[1] >= 0 and data[2] in (0, 1), "(2, seq, busy)")
        return [], []
    need(n >= 4 and data[1] >= 0 and data[2] >= 1, "(1, seq, k, head, ...)")
    k = data[2]
    need(n >= 3 + 2 * k, "(1, seq, k, head, k-1 (tile, parent) pairs, m, m tiles)")
    body = data[4:2 + 2 * k]
    m = data[2 + 2 * k]
    need(m >= 0 and n == 3 + 2 * k + m, "(1, seq, k, head, k-1 (tile, parent) pairs, m, m tiles)")
    return [data[3], *body[0::2], *(p for p in body[1::2] if p != NO_PARENT), *data[3 + 2 * k:]], []


#: the types each kind of receiver handles (anything else there is a wrong type)
ASSEMBLY_ACCEPTS = frozenset(MsgType) - {MsgType.PLACED_REPORT, MsgType.BID, MsgType.OWNED}
INSPECTOR_ACCEPTS = frozenset({MsgType.ACK, MsgType.START, MsgType.END, MsgType.PLACED_REPORT, MsgType.BID,
                               MsgType.HEARTBEAT, MsgType.OWNED})


class Intake:
    """One robot's door: payloads in, checked messages out (or None, counted)."""

    def __init__(self, me: int, keys: KeySpace, verifier: Verifier, check: MessageCheck, stats: IntakeStats) -> None:
        self.me, self.keys, self.verifier, self.check, self.stats = me, keys, verifier, check, stats
        self.where = f"robot {me}"

    def accept(self, key: str, payload: bytes) -> Message | None:
        try:
            named = self.keys.sender_in(key, self.me)
            if named is None:
                raise _Bad("misaddressed", f"arrived on {key}, not one of this robot's keys")
            opened = self.verifier.open(payload, sender=named)
            if not 0 <= opened.sender < self.check.nodes:
                raise _Bad("unknown_robot", f"signed by robot {opened.sender}, not on the team")
            msg = self.check.parse(opened.body, opened.sender, self.me)
        except Rejected as exc:
            self.stats.reject(exc.kind, exc.detail, self.where)
            return None
        except _Bad as exc:
            self.stats.reject(exc.kind, str(exc), self.where)
            return None
        except Exception as exc:  # noqa: BLE001 (whatever else a payload does, it is garbage, never a crash)
            self.stats.reject("garbage", f"{type(exc).__name__}: {exc}", self.where)
            return None
        self.stats.accept()
        return msg

