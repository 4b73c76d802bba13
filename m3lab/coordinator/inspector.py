"""The scanning (VI) robot's coordinator for section 3.5's error correction, sans I/O.

It keeps the state vector q of section 3.5: q_i = 1 once an assembly robot reports placing
tile i (type 11). It asks its inspection for the tiles reported and not yet seen (the `Scan`
action; on the testbed the patrol and `m3lab.perception.inspection`, in the simulator the
world's answer after the scan time) and receives the sensing vector q^s back (`ScanDone`).
- q^s_i = 1: tile i is in place; every assembly robot is told (type 12), and only then will
  they build on it.
- q_i q^s_i = -1: a tile a robot placed is missing. q_i goes back to 0 and the tile goes to
  auction: every assembly robot is told (type 13) and bids b = w - A c + B d (equation (2));
  the lowest bid wins (ties to the lower id), and everyone hears who (type 15). A robot that
  has finished does not bid; the tile's owner has not finished (it waits for its tiles to be
  seen), so someone always bids.
- q^s_i = 0 (undetermined): the tile is scanned again.
It stops once every tile is seen in place and every message of its own is acknowledged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.coordinator.agent import Output, StartSignal, TimerFired
from m3lab.coordinator.messages import Message, MsgType
from m3lab.coordinator.reliable import ReliableLink, RetrySettings
from m3lab.planning.context import PlanningContext


@dataclass(frozen=True, slots=True)
class Scan:
    """Action: inspect these tiles and answer with ScanDone."""

    tiles: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class ScanDone:
    """The inspection's sensing vector q^s for the tiles scanned: 1 present, -1 missing, 0 undetermined."""

    sensed: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class InspectorSettings:
    bid_timeout_s: float = 5.0     # award among the bids in by then (a robot's bid may be lost for a while)
    rescan_s: float = 2.0          # undetermined tiles are scanned again after this
    retry: RetrySettings = field(default_factory=RetrySettings)


@dataclass
class Auction:
    tile: int
    round: int   # how many times this tile has been found missing: tells a late message from a new one
    bids: dict[int, int | None] = field(default_factory=dict)  # robot -> bid in ms, None: no bid


class InspectorAgent:
    def __init__(self, me: int, robots: int, ctx: PlanningContext, settings: InspectorSettings | None = None) -> None:
        self.me = me
        self.robots = robots
        self.ctx = ctx
        self.settings = settings or InspectorSettings()
        self.link = ReliableLink(me, self.settings.retry)
        self.reported: set[int] = set()      # q_i = 1, not yet seen
        self.present: set[int] = set(ctx.structure.prebuilt)
        self.scanning = False
        self.rescan_timer = False
        self.auctions: dict[int, Auction] = {}
        self.rounds: dict[int, int] = {}
        self.missing_found: list[tuple[float, int]] = []   # (time, tile)
        self.awards: list[tuple[float, int, int]] = []     # (time, tile, winner)
        self.stopped = False

    def handle(self, event: object, now: float) -> Output:
        out = Output()
        if self.stopped:
            return out
        if isinstance(event, Message):
            self._on_message(event, now, out)
        elif isinstance(event, ScanDone):
            self._on_scan(event, now, out)
        elif isinstance(event, TimerFired):
            self._on_timer(event.token, now, out)
        elif isinstance(event, StartSignal):
            pass
        else:
            raise TypeError(f"unknown event {event!r}")
        self._maybe_scan(out)
        if self.present >= set(self.ctx.to_build) and not self.auctions and not self.link.unacked:
            self.stopped = True
        out.stopped = self.stopped
        return out

    # ---- events -----------------------------------------------------------------------------

    def _on_message(self, msg: Message, now: float, out: Output) -> None:
        if msg.type == MsgType.ACK:
            self.link.acknowledged(msg)
            return
        if msg.type in (MsgType.START, MsgType.END):
            return  # the assembly robots' broadcasts: nothing for the inspector to do
        out.messages.append(self.link.ack_for(msg))
        if self.link.is_duplicate(msg):
            return
        if msg.type == MsgType.PLACED_REPORT:
            tile = msg.data[0]
            if tile not in self.present:
                self.reported.add(tile)
        elif msg.type == MsgType.BID:
            auction = self.auctions.get(msg.data[0])
            if auction is not None and auction.round == msg.data[1]:
                auction.bids[msg.src] = msg.data[2] if len(msg.data) > 2 else None
                if len(auction.bids) == self.robots:
                    self._award(auction, now, out)

    def _on_scan(self, event: ScanDone, now: float, out: Output) -> None:
        self.scanning = False
        seen = []
        for tile, q in event.sensed:
            if tile not in self.reported:
                continue
            if q == 1:
                self.reported.discard(tile)
                self.present.add(tile)
                seen.append(tile)
            elif q == -1:
                self.reported.discard(tile)
                self._open_auction(tile, now, out)
        if seen:
            for r in range(self.robots):
                self._send(r, MsgType.SENSED_PRESENT, tuple(sorted(seen)), out)
        if self.reported and not self.rescan_timer:  # undetermined, or reported during the scan
            self.rescan_timer = True
            out.timers.append((self.settings.rescan_s, ("rescan",)))

    def _on_timer(self, token: tuple, now: float, out: Output) -> None:
        kind = token[0]
        if kind == "rtx":
            self.link.resend_into(out, token[1])
        elif kind == "rescan":
            self.rescan_timer = False
        elif kind == "auction":
            auction = self.auctions.get(token[1])
            if auction is not None:
                if any(b is not None for b in auction.bids.values()):
                    self._award(auction, now, out)
                else:  # no bid in yet: ask again
                    out.timers.append((self.settings.bid_timeout_s, ("auction", auction.tile)))

    # ---- scanning and the auction ----------------------------------------------------------------

    def _maybe_scan(self, out: Output) -> None:
        if self.reported and not self.scanning and not self.rescan_timer:
            self.scanning = True
            out.actions.append(Scan(tuple(sorted(self.reported))))  # type: ignore[arg-type]

    def _open_auction(self, tile: int, now: float, out: Output) -> None:
        self.missing_found.append((now, tile))
        self.rounds[tile] = self.rounds.get(tile, 0) + 1
        self.auctions[tile] = Auction(tile, self.rounds[tile])
        for r in range(self.robots):
            self._send(r, MsgType.MISSING, (tile, self.rounds[tile]), out)
        out.timers.append((self.settings.bid_timeout_s, ("auction", tile)))

    def _award(self, auction: Auction, now: float, out: Output) -> None:
        bids = [(b, r) for r, b in auction.bids.items() if b is not None]
        if not bids:
            return
        _, winner = min(bids)
        del self.auctions[auction.tile]
        self.awards.append((now, auction.tile, winner))
        for r in range(self.robots):
            self._send(r, MsgType.AWARD, (auction.tile, auction.round, winner), out)

    def _send(self, dst: int, mtype: MsgType, data: tuple[int, ...], out: Output) -> None:
        self.link.send_into(out, dst, mtype, data)
