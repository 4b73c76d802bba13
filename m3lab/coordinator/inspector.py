"""The scanning (VI) robot's coordinator for section 3.5's error correction, sans I/O.

It keeps the state vector q of section 3.5: q_i = 1 once an assembly robot reports placing
tile i (type 11). It asks its inspection for the tiles reported and not yet seen (the `Scan`
action; on the testbed the patrol and `m3lab.perception.inspection`, in the simulator the
world's answer after the scan time) and receives the sensing vector q^s back (`ScanDone`).
- q^s_i = 1: tile i is in place; every assembly robot is told (type 12), and only then will
  they build on it.
- q_i q^s_i = -1: a tile a robot placed is missing. q_i goes back to 0 and the tile goes to
  auction: every assembly robot is told (type 13) and bids b = w - A c + B d (equation (2));
  the lowest bid wins (ties to the lower id), and everyone hears who (type 15). No robot has
  finished before type 16, so someone always bids.
- q^s_i = 0 (undetermined): the tile is scanned again.
- It patrols: every `patrol_s` one scan covers every tile seen before, so a tile taken away
  after it was seen is found and auctioned like a missed placement (after a second scan that
  also calls it missing: a false "missing" then needs two wrong answers in a row); a robot whose look before
  placing finds a support gone reports it (type 11 for a tile seen), and it is scanned again.
- Once every tile is seen and no auction is open it tells every robot (type 16): until then no
  assembly robot finishes, so every robot is there to bid for a tile found missing late.
It stops once every tile is seen in place, no auction is open and every message of its own is
acknowledged by, or addressed to, a robot that has finished: the robots' end broadcasts reach
it too, and a robot that has finished needs nothing more from it (its own tiles are all seen,
and it bids for nothing), so it stops resending to it and counts it as not bidding. With every
tile seen and nothing new heard for `give_up_s` it stops too (`gave_up`), so it always ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.coordinator.agent import Output, PeerLost, StartSignal, TimerFired
from m3lab.coordinator.failure import FailureDetector, FailureSettings
from m3lab.coordinator.messages import LOOK_AGAIN, Message, MsgType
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
    give_up_s: float = 900.0       # with every tile seen, stop after hearing nothing new for this long
    patrol_s: float = 30.0         # every this often, the next scan covers every tile seen before (0: never)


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
        self.finished_robots: set[int] = set()              # from the robots' end broadcasts
        self.last_news = 0.0
        self.give_up_timer = False
        self.gave_up = False
        self.recheck: set[int] = set()     # seen before, to scan again: a robot's check found it gone
        self.suspect: set[int] = set()     # seen before, called missing once since: scanned again first
        self.deferred: set[int] = set()    # found missing on a suspect support: auctioned once it is determined
        self.patrol_due = False            # the next scan covers every tile seen before
        self.patrol_timer = False
        self.patrols = 0                   # scans that covered every tile seen before
        self.complete_sent = False         # type 16: every tile seen, robots may finish
        self.stopped = False
        # robot failure (m3lab.coordinator.failure), with watch_failures: each tile's owner from the
        # plan and my awards (exact without trading), and the robots I watch
        self.owner: dict[int, int] = {}
        self.detector: FailureDetector | None = None
        self.failed_robots: set[int] = set()
        self.failed_tiles: list[int] = []   # a failed robot's tiles to auction, one auction at a time
        self.failed_open: int | None = None
        # with trading, the survivors say what they own (types 17 to 19, m3lab.coordinator.failure)
        self.ask_owners = False
        self.claim_round = 0
        self.claims: dict[int, tuple[int, ...]] = {}   # robot -> its unbuilt tiles, this round
        self.claims_waiting: set[int] = set()          # live robots whose type 18 has not come yet
        self.told_failed_at: dict[int, float] = {}     # a robot declared failed, heard again: when I last told it
        self.heard_from: set[int] = set()              # robots I have had any message from

    def watch_failures(self, owner: dict[int, int], settings: FailureSettings, ask_owners: bool = False) -> None:
        """Watch every assembly robot's heartbeats; auction the tiles of one that goes silent.
        `owner` is each tile's owner from the plan, exact without trading; with trading
        (`ask_owners`) the survivors are asked what they own instead."""
        self.owner = dict(owner)
        self.detector = FailureDetector(self.me, set(), settings)
        self.ask_owners = ask_owners

    def handle(self, event: object, now: float) -> Output:
        out = Output()
        if self.stopped:
            return out
        if (self.detector is not None and self.detector.settings.heartbeats and not self.detector.watched
                and not self.detector.declared):
            self.detector.watch(set(range(self.robots)), now)  # from my first event on
            out.timers.append((self.detector.settings.heartbeat_s, ("hb",)))
            if isinstance(event, StartSignal):
                return out  # the host's go to watch (m3lab.sim.engine): nothing else starts yet
        if isinstance(event, Message):
            self._on_message(event, now, out)
        elif isinstance(event, ScanDone):
            self._on_scan(event, now, out)
        elif isinstance(event, TimerFired):
            self._on_timer(event.token, now, out)
        elif isinstance(event, StartSignal):
            pass
        elif isinstance(event, PeerLost):
            if self.detector is not None and 0 <= event.peer < self.robots and event.peer not in self.failed_robots:
                self.detector.declare(event.peer, now)
                self._declare_failed(event.peer, now, out)
        else:
            raise TypeError(f"unknown event {event!r}")
        self._maybe_patrol(out)
        # completeness before the next scan: a scan longer than patrol_s (a minute on the lab)
        # always ends with a patrol due, and that patrol's scan would otherwise start first, every
        # time, so COMPLETE was never sent (the demo's first complete build never ended)
        if not self._all_seen():
            self._maybe_scan(out)
        if self._all_seen():
            if not self.complete_sent:
                self.complete_sent = True
                for r in range(self.robots):
                    self._send(r, MsgType.COMPLETE, (), out)
            if not self.link.unacked:
                self.stopped = True
            elif not self.give_up_timer:
                self.give_up_timer = True
                out.timers.append((self.settings.give_up_s, ("give_up",)))
        out.stopped = self.stopped
        return out

    def _all_seen(self) -> bool:
        """Every tile seen in place, none in doubt (a suspect's second look), no auction or claim open."""
        return (self.present >= set(self.ctx.to_build) and not self.recheck and not self.auctions and not self.scanning
                and not self.failed_tiles and not self.claims_waiting)

    def check_invariants(self) -> None:
        self.link.check_invariants()
        assert not (self.reported & self.present), "inspector: a tile both awaiting a scan and seen"
        assert all(a.tile not in self.present for a in self.auctions.values()), "inspector: auction of a tile seen in place"

    # ---- events -----------------------------------------------------------------------------

    def _on_message(self, msg: Message, now: float, out: Output) -> None:
        self.heard_from.add(msg.src)
        if self.detector is not None:
            self.detector.heard(msg.src, now)
        if msg.src in self.failed_robots:
            self._tell_declared_failed(msg.src, now, out)
            return  # a robot declared failed is heard no more: it is told so, and stops
        if msg.type == MsgType.HEARTBEAT:
            return
        if msg.type == MsgType.ACK:
            self.link.acknowledged(msg)
            return
        if msg.type == MsgType.START:
            return
        if msg.type == MsgType.END:
            self._on_end(msg, now, out)
            return
        out.messages.append(self.link.ack_for(msg))
        for m in self.link.accept(msg):
            self.last_news = now
            self._on_sequenced(m, now, out)

    def _on_end(self, msg: Message, now: float, out: Output) -> None:
        new = set(msg.data) - self.finished_robots
        if not new:
            return
        self.last_news = now
        self.finished_robots |= new
        for r in new:
            if 0 <= r < self.robots:
                self.link.forget(r)
        for auction in list(self.auctions.values()):
            for r in new:
                auction.bids.setdefault(r, None)
            if len(auction.bids) >= self.robots:
                self._award(auction, now, out)

    def _on_sequenced(self, msg: Message, now: float, out: Output) -> None:
        if msg.type == MsgType.PLACED_REPORT:
            tile, look_again = msg.data[0], len(msg.data) > 1 and msg.data[1] == LOOK_AGAIN
            if not look_again:
                if tile not in self.present:
                    self.reported.add(tile)
            elif tile in self.present and not self.complete_sent:
                self.recheck.add(tile)  # a robot's look found it gone: scan it again (else it is known gone)
        elif msg.type == MsgType.BID:
            auction = self.auctions.get(msg.data[0])
            if auction is not None and auction.round == msg.data[1]:
                auction.bids[msg.src] = msg.data[2] if len(msg.data) > 2 else None
                if len(auction.bids) >= self.robots:
                    self._award(auction, now, out)
        elif msg.type == MsgType.OWNED:
            self._on_owned(msg, now, out)

    def _on_scan(self, event: ScanDone, now: float, out: Output) -> None:
        self.scanning = False
        seen = []
        for tile, q in event.sensed:
            if self.complete_sent:
                break  # the structure is complete: the robots may have finished
            if tile in self.present:  # seen before: a patrol or a robot's check looks again
                asked = tile in self.recheck
                self.recheck.discard(tile)
                if q == -1 and tile not in self.suspect:
                    self.suspect.add(tile)  # seen before, missing now: one more scan before an auction
                    self.recheck.add(tile)
                elif q == -1:
                    self.suspect.discard(tile)
                    self.present.discard(tile)  # taken away (or a false "missing": whoever rebuilds looks first)
                    self._open_auction(tile, now, out)
                elif q == 1:
                    self.suspect.discard(tile)
                    if asked:
                        seen.append(tile)  # the robot that asked waits for this
                continue
            if tile not in self.reported:
                continue
            if q == 1:
                self.reported.discard(tile)
                self.present.add(tile)
                seen.append(tile)
            elif q == -1:
                self.reported.discard(tile)
                self.deferred.add(tile)
        self._auction_the_determined(now, out)
        if seen:
            for r in range(self.robots):
                self._send(r, MsgType.SENSED_PRESENT, tuple(sorted(seen)), out)
        if self.reported and not self.rescan_timer:  # undetermined, or reported during the scan
            self.rescan_timer = True
            out.timers.append((self.settings.rescan_s, ("rescan",)))

    def _on_timer(self, token: tuple, now: float, out: Output) -> None:
        kind = token[0]
        if kind == "rtx":
            self.link.resend_into(out, token[1], token[2])
        elif kind == "give_up":
            self.give_up_timer = False
            if now - self.last_news >= self.settings.give_up_s:
                self.stopped = self.gave_up = True  # every tile seen; whoever has not acknowledged has stopped
            elif self.link.unacked:
                self.give_up_timer = True
                out.timers.append((self.last_news + self.settings.give_up_s - now, ("give_up",)))
        elif kind == "hb" and self.detector is not None:
            for robot in self.detector.silent(now):
                self._declare_failed(robot, now, out)
            for robot in sorted(self.detector.watched - self.heard_from):
                # never heard: it may have missed the start (the robot given the go may have failed
                # before its start broadcast got through); a robot that has started ignores this
                out.messages.append(self.link.unsequenced(robot, MsgType.START, ()))
            if self.detector.watched:
                out.timers.append((self.detector.settings.heartbeat_s, ("hb",)))
        elif kind == "rescan":
            self.rescan_timer = False
        elif kind == "patrol":
            self.patrol_timer = False
            self.patrol_due = True
        elif kind == "auction":
            auction = self.auctions.get(token[1])
            if auction is not None:
                if any(b is not None for b in auction.bids.values()):
                    self._award(auction, now, out)
                else:  # no bid in yet: ask again
                    out.timers.append((self.settings.bid_timeout_s, ("auction", auction.tile)))

    # ---- scanning and the auction ----------------------------------------------------------------

    def _maybe_patrol(self, out: Output) -> None:
        """The patrol schedule: every `patrol_s`, one scan covers every tile seen before, so a
        tile taken away after it was seen is found within about patrol_s + one scan."""
        if self.settings.patrol_s > 0 and not self.patrol_timer and not self.complete_sent and self.present:
            self.patrol_timer = True
            out.timers.append((self.settings.patrol_s, ("patrol",)))

    def _maybe_scan(self, out: Output) -> None:
        if self.scanning or self.complete_sent:
            return
        tiles = set(self.recheck)
        if self.reported and not self.rescan_timer:
            tiles |= self.reported
        if self.patrol_due and self.present:
            tiles |= self.present - self.ctx.structure.prebuilt  # tiles placed beforehand are not robots' work
            self.patrol_due = False
            self.patrols += 1
        if tiles:
            # a scan that goes anyway looks at the reported tiles too: the rescan delay only keeps
            # them from a scan of their own. On the lab a scan (patrol and inspection) takes a
            # minute, longer than patrol_s, so every scan ended with a patrol due and its rescan
            # delay pending, and the next scan was the patrol's alone: tiles 7, 6 and 4 were never
            # looked at, and the robots waiting for their sighting stood still (docs/demo.md)
            tiles |= self.reported
            # and the supports seen before of each reported tile: a tile that fell because a support
            # was taken away is then found with it, and its auction waits for the support's (the
            # demo's tile 4, found missing alone, was rebuilt onto the taken tile 3 and fell again)
            tiles |= {s for t in self.reported for s in self.ctx.cons_pred[t] if s in self.present} - self.ctx.structure.prebuilt
            self.scanning = True
            out.actions.append(Scan(tuple(sorted(tiles))))  # type: ignore[arg-type]

    def _auction_the_determined(self, now: float, out: Output) -> None:
        """Auction each tile found missing whose supports are no longer suspect. A tile that fell
        may have fallen because a support was taken away; the robots still believe that support
        seen, and a rebuild on it would fall again (a demo: tile 14 rebuilt onto tile 8, taken
        away, one scan before 8 was called missing twice). Once a support's own miss is auctioned,
        every robot waits for it to be seen again before it rebuilds what stands on it. A support
        whose second look was undetermined no longer holds the auction up: the run must end."""
        for tile in sorted(self.deferred):
            if not self.suspect & self.recheck & set(self.ctx.cons_pred[tile]):
                self.deferred.discard(tile)
                self._open_auction(tile, now, out)

    def _open_auction(self, tile: int, now: float, out: Output) -> None:
        self.missing_found.append((now, tile))
        self.rounds[tile] = self.rounds.get(tile, 0) + 1
        self.auctions[tile] = Auction(tile, self.rounds[tile], {r: None for r in self.finished_robots})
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
        self.owner[auction.tile] = winner
        if auction.tile == self.failed_open:
            self._next_failed_auction(now, out)
        for r in range(self.robots):
            self._send(r, MsgType.AWARD, (auction.tile, auction.round, winner), out)

    def _declare_failed(self, robot: int, now: float, out: Output) -> None:
        """A robot silent too long: it bids for nothing, I send it nothing, and every tile it
        owned that is not seen standing goes to auction (the tile it had in hand among them; one
        it placed and reported is scanned first, as every report is)."""
        self.failed_robots.add(robot)
        self.finished_robots.add(robot)  # bids for nothing from now on
        self.link.forget(robot)
        self.last_news = now
        for auction in list(self.auctions.values()):
            auction.bids[robot] = None
            if len(auction.bids) >= self.robots:
                self._award(auction, now, out)
        self.claims_waiting.discard(robot)
        if self.complete_sent:
            return
        if self.ask_owners:
            self._ask_owners(robot, out)
            return
        self._queue_failed_tiles([t for t in self.ctx.to_build if self.owner.get(t) == robot])
        self._next_failed_auction(now, out)

    def _queue_failed_tiles(self, tiles: list[int]) -> None:
        """Queue for auction, lowest first, those of `tiles` not seen, reported or up for auction."""
        z = {t: tile.position[2] for t, tile in self.ctx.structure.tiles.items()}
        self.failed_tiles += sorted((t for t in tiles
                                     if t not in self.present and t not in self.reported
                                     and t not in self.auctions and t not in self.failed_tiles),
                                    key=lambda t: (z[t], t))

    def _ask_owners(self, robot: int, out: Output) -> None:
        """With trading: ask every live robot what it owns (type 17); a new failure starts a new round."""
        self.claim_round += 1
        self.claims = {}
        self.claims_waiting = set(range(self.robots)) - self.failed_robots
        for r in sorted(self.claims_waiting):
            self._send(r, MsgType.ROBOT_FAILED, (robot, self.claim_round), out)

    def _on_owned(self, msg: Message, now: float, out: Output) -> None:
        """Type 18. With every live robot's answer in, the failed robots' tiles are the tiles
        nobody claims (not seen, reported or up for auction): auction them, and let trading go on."""
        if msg.data[0] != self.claim_round or msg.src not in self.claims_waiting:
            return
        self.claims[msg.src] = tuple(msg.data[1:])
        self.claims_waiting.discard(msg.src)
        if self.claims_waiting:
            return
        claimed = {t for tiles in self.claims.values() for t in tiles}
        # an award may still be on its way to its winner, whose answer then left it out
        claimed |= {t for t, w in {t: w for _, t, w in self.awards}.items() if w not in self.failed_robots}
        self._queue_failed_tiles([t for t in self.ctx.to_build if t not in claimed])
        for r in sorted(set(range(self.robots)) - self.failed_robots):
            self._send(r, MsgType.CLAIMS_CLOSED, (self.claim_round,), out)
        self._next_failed_auction(now, out)

    def _tell_declared_failed(self, robot: int, now: float, out: Output) -> None:
        """A robot I declared failed is heard again (a silence, not a failure): tell it, at most
        once a heartbeat period, so that it stops placing (its tiles have gone to auction)."""
        period = self.detector.settings.heartbeat_s if self.detector is not None else 0.0
        last = self.told_failed_at.get(robot)
        if last is None or now - last >= period:
            self.told_failed_at[robot] = now
            out.messages.append(self.link.unsequenced(robot, MsgType.ROBOT_FAILED, (robot, 0)))

    def _next_failed_auction(self, now: float, out: Output) -> None:
        """A failed robot's tiles are auctioned one after another, lowest first: each bid then
        counts the tiles already awarded (a robot's remaining work), so they spread over the
        survivors instead of all going to the robot least busy at the moment of the failure."""
        if self.failed_open is not None and self.failed_open in self.auctions:
            return
        self.failed_open = None
        while self.failed_tiles and not self.complete_sent:
            tile = self.failed_tiles.pop(0)
            if tile not in self.present and tile not in self.reported and tile not in self.auctions:
                self.failed_open = tile
                self._open_auction(tile, now, out)
                return

    def _send(self, dst: int, mtype: MsgType, data: tuple[int, ...], out: Output) -> None:
        self.link.send_into(out, dst, mtype, data)
