"""One assembly robot's coordinator: a sans-I/O state machine (sections 3.2 to 3.2.2).

`handle(event, now)` takes a Message, a TimerFired, a PlacementDone ("my placement of tile X
finished") or a StartSignal, and returns an Output: messages to send, timers to set and
actions ("build X"). The same agent runs in the discrete-event simulator in simulated time
and on a robot over the network in wall time; it never sees anything but these events.

What a robot keeps (section 3.2.1): a min-heap of its ready tiles with priority
P = d_ci - c_ki + w * t_si; for every other tile of its own, the counts of unbuilt children
and unbuilt supports; and a model (a Forest) of the trees of its N1 neighbours.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass, field

from m3lab.coordinator.correction import Check, Checked, CheckStats, detach
from m3lab.coordinator.failure import FailureDetector, FailureSettings, relinked_ring
from m3lab.coordinator.messages import (
    BROADCAST_END, BROADCAST_START, ERROR_CORRECTION, LOOK_AGAIN, NO_PARENT, POINT_TO_POINT, Message, MsgType,
)
from m3lab.coordinator.reliable import ReliableLink, RetrySettings
from m3lab.planning.context import PlanningContext
from m3lab.planning.forest import Forest
from m3lab.planning.plan import Plan
from m3lab.planning.sequence import heap_priority
from m3lab.planning.trades import Trade, TradeWeights, best_trade


# ---- events and outputs -------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class TimerFired:
    token: tuple


@dataclass(frozen=True, slots=True)
class PlacementDone:
    tile: int


@dataclass(frozen=True, slots=True)
class StartSignal:
    """The operator's go: the robot that receives it starts and broadcasts the start."""


@dataclass(frozen=True, slots=True)
class Build:
    tile: int


@dataclass
class Output:
    messages: list[Message] = field(default_factory=list)
    timers: list[tuple[float, tuple]] = field(default_factory=list)   # (delay s, token)
    actions: list[Build] = field(default_factory=list)
    stopped: bool = False


@dataclass(frozen=True)
class AgentSettings:
    trading: bool = True
    split: bool = False
    split_ask: str = "n1n2"         # whom a robot with nothing left asks for a split: "n1" or "n1n2"
    w: float = 0.001                # weight of t_si in equation (1), per second
    weights: TradeWeights = field(default_factory=TradeWeights)
    below_average_factor: float = 2.0   # trade when below the N1 average by this many mean build times
    compare_with: str = "average"       # "average" (the paper) or "max": the busiest N1 neighbour
    hold_root: bool = True          # a robot left with only its root looks for work before building it
    built_batch: int = 1            # tell each N1 neighbour of my placements this many at a time (1: the paper)
    retry: RetrySettings = field(default_factory=RetrySettings)
    stuck_after_s: float = 30.0     # idle this long on a missing support before asking (type 8)
    refused_cooldown_s: float = 10.0
    end_repeat_s: float = 1.0       # a finished robot repeats its end broadcast this often
    grace_s: float = 30.0           # after learning that everyone finished, keep answering this long
    end_give_up_s: float = 900.0    # a finished robot that hears no end broadcast for this long stops
    start_repeats: int = 2
    cut_columns: bool = False       # a split may cut off the column I am placing in, when nothing else fits
    steal_urgent: bool = False      # before placing a tile few others wait on, ask an N1 neighbour for one more waited on
    steal_below: int = 1            # ... "few": at most this many tiles on the chain above mine (c_ki)
    steal_backlog: int = 2          # ... from a neighbour with at least this many such ready tiles in my model
    steal_wait_s: float = 0.1       # ... and wait this long for the answer before placing my own tile
    error_correction: bool = False  # section 3.5: report placements to the VI robot, build only on tiles it has seen
    bid_a_blocks: float = 1.0       # A of equation (2), in mean build times per supported block
    bid_b_s_per_m: float = 2.0      # B of equation (2): seconds per metre to the cache (the Create at 0.5 m/s)
    check_before_placing: bool = False  # with error correction, look at every spot first (rebuilds always are)
    failure: FailureSettings | None = None  # heartbeats and failure detection (m3lab.coordinator.failure); None: off


@dataclass
class PendingTrade:
    seq: int
    trade: Trade


class AssemblyAgent:
    def __init__(self, me: int, ctx: PlanningContext, plan: Plan, n1: tuple[int, ...],
                 settings: AgentSettings | None = None) -> None:
        self.me = me
        self.ctx = ctx
        self.n1 = tuple(n1)
        self.n1_of: dict[int, tuple[int, ...]] = {}   # every robot's N1 is static and known: set by the host
        self.settings = settings or AgentSettings()
        self.robots = plan.robots
        self.forest = Forest(ctx, plan)     # exact for me and N1; the preplan elsewhere
        self.link = ReliableLink(me, self.settings.retry)
        self.order = list(plan.order.get(me, []))
        self.started = False
        self.finished = False
        self.stopped = False
        self.building: int | None = None
        self.pending: PendingTrade | None = None
        self.heap: list[tuple[float, int]] = []
        self.unbuilt_children: dict[int, int] = {}
        self.unbuilt_supports: dict[int, int] = {}
        self.last_cross_support: dict[int, float] = {}
        self.traded_to: dict[int, int] = {}
        self.routing_hint: dict[int, int] = {}  # last owner known for tiles whose owner is unknown
        self.refused: dict[int, float] = {}
        self.known_finished: set[int] = set()
        self.asked_at: dict[int, float] = {}
        self.stop_scheduled = False
        self.start_relays = 0
        self.builder_of: dict[int, int] = {}
        self.last_notice_at: dict[int, float] = {}
        self.untold: dict[int, list[int]] = {r: [] for r in self.n1}  # my placements not yet told, per N1
        self.version = 0                  # bumps whenever my model changes; a failed search is not redone before
        self.searched_at_version = -1
        self.stuck_timer_set = False
        self.pending_split: tuple[int, int] | None = None   # (request seq, peer)
        self.urgent_ask: int | None = None  # the seq of a kind 3 ask whose answer I wait for before placing
        self.split_declined: set[int] = set()
        self.split_retry_at: dict[int, float] = {}
        self.split_timer_set = False
        self.now = 0.0
        self.root_candidates = frozenset(ctx.structure.root_candidates)
        self.end_repeat = self.settings.end_repeat_s
        self.last_end_news = 0.0
        self.gave_up = False
        # section 3.5: the scanning robot's id and my parts cache, set by the host when error correction is on
        self.inspector: int | None = None
        self.cache_xy: tuple[float, float] = (0.0, 0.0)
        self.seen_present: set[int] = set(ctx.structure.prebuilt)
        self.bids_out: set[int] = set()   # missing tiles I bid for, whose award I have not heard yet
        self.auction_round: dict[int, int] = {}  # per tile, the latest auction I have heard of
        self.structure_complete = False   # the scanning robot's type 16: every tile seen; I may finish
        self.checking: int | None = None  # the tile whose spot I am looking at before placing it
        self.checks = CheckStats()
        self.in_auction: set[int] = set()  # found missing, award not heard yet: nobody's to place until then
        self.detector: FailureDetector | None = None   # with settings.failure, from my start
        self.awarded_work: list[int] = []   # without trading, with settings.failure: tiles awarded to me
        for t in self.forest.members[me]:
            self._count(t)

    # ---- public interface ----------------------------------------------------------------

    def handle(self, event: object, now: float) -> Output:
        out = Output()
        if self.stopped:
            return out
        self.now = now
        if isinstance(event, Message):
            self._on_message(event, now, out)
        elif isinstance(event, PlacementDone):
            self._on_placed(event.tile, now, out)
        elif isinstance(event, TimerFired):
            self._on_timer(event.token, now, out)
        elif isinstance(event, StartSignal):
            self._start(now, out)
        elif isinstance(event, Checked):
            self._on_checked(event, now, out)
        else:
            raise TypeError(f"unknown event {event!r}")
        if self.started and not self.stopped:
            self._next(now, out)
        out.stopped = self.stopped
        return out

    @property
    def own_unbuilt(self) -> list[int]:
        return sorted(t for t in self.forest.members[self.me] if t not in self.forest.built)

    def neighbours(self) -> set[int]:
        """N1 and N2: the only robots this one talks to. N2 is recomputed from current owners."""
        f = self.forest
        n2: set[int] = set()
        route = self.ctx.structure.structure_graph.adj
        for t in f.members[self.me]:
            for n in route[t]:
                o = f.owner.get(n)
                if o is not None and o != self.me:
                    n2.add(o)
        return (set(self.n1) | n2) - {self.me}

    def check_invariants(self) -> None:
        """Raise AssertionError if my state is inconsistent: a counter below zero or off its
        definition, a tile of mine that my model gives another owner, a loop in my tree.
        The chaos runs call this after every event."""
        f, me = self.forest, self.me
        self.link.check_invariants()
        assert all(n >= 0 for n in self.unbuilt_children.values()), f"robot {me}: unbuilt_children below 0"
        assert all(n >= 0 for n in self.unbuilt_supports.values()), f"robot {me}: unbuilt_supports below 0"
        for t, r in f.owner.items():
            assert r is None or t in f.members[r], f"robot {me}: tile {t} owned by {r} but not among its members"
        for r, members in enumerate(f.members):
            assert all(f.owner.get(t) == r for t in members), f"robot {me}: members of {r} owned elsewhere"
        assert self.building is None or (f.owner.get(self.building) == me and self.building not in f.built), \
            f"robot {me}: placing {self.building}, which is not an unbuilt tile of mine"
        for t in f.members[me]:
            if t in f.built or t in self.in_auction:
                continue  # a tile up for auction is counted again when its award comes
            assert self.unbuilt_children.get(t) == self._waiting_children(t), \
                f"robot {me}: unbuilt_children[{t}] = {self.unbuilt_children.get(t)}, its tree says {self._waiting_children(t)}"
            waiting = sum(1 for s in self.ctx.cons_pred[t] if s not in f.built)
            assert self.unbuilt_supports.get(t) == waiting, \
                f"robot {me}: unbuilt_supports[{t}] = {self.unbuilt_supports.get(t)}, my model says {waiting}"
            for c in f.children[t]:
                assert c in f.built or f.owner.get(c) == me or c in self.in_auction, \
                    f"robot {me}: unbuilt {c} of robot {f.owner.get(c)} hangs under my {t}"
            node, steps = t, 0
            while node is not None:
                steps += 1
                assert steps <= len(f.owner) + 1, f"robot {me}: a loop in my tree through {t}"
                node = f.parent.get(node)

    # ---- bookkeeping of my own tree --------------------------------------------------------

    def _count(self, t: int) -> None:
        f = self.forest
        self.unbuilt_children[t] = self._waiting_children(t)
        self.unbuilt_supports[t] = sum(1 for s in self.ctx.cons_pred[t] if s not in f.built)
        self._push_if_ready(t)

    def _waiting_children(self, t: int) -> int:
        f = self.forest
        return sum(1 for c in f.children[t] if c not in f.built)

    def _supports_seen(self, t: int) -> bool:
        """With error correction, a tile waits until the VI robot has seen each of its supports in place."""
        return not self.settings.error_correction or all(s in self.seen_present for s in self.ctx.cons_pred[t])

    def _push_if_ready(self, t: int) -> None:
        if (self.unbuilt_children.get(t) == 0 and self.unbuilt_supports.get(t) == 0 and t not in self.forest.built
                and t not in self.in_auction and self._supports_seen(t)):
            p = heap_priority(self.ctx, t, self.last_cross_support.get(t, 0.0), self.settings.w)
            heapq.heappush(self.heap, (p, t))

    def _is_ready(self, t: int) -> bool:
        f = self.forest
        return (f.owner.get(t) == self.me and t not in f.built and t != self.building and t not in self.in_auction
                and self.unbuilt_children.get(t) == 0 and self.unbuilt_supports.get(t) == 0 and self._supports_seen(t))

    def _learn_built(self, tile: int, by: int, now: float, out: Output) -> None:
        """Someone built `tile`: update my model and the counters of my tiles it unblocks."""
        f = self.forest
        if tile in f.built or self._stale_claim(tile, by):
            return
        f.mark_built(tile)
        self.builder_of[tile] = by
        self.version += 1
        parent = f.parent.get(tile)
        # a tile believed missing that stood all along (a false "missing") may carry built tiles:
        # only unbuilt tiles of mine count it
        if (parent is not None and f.owner.get(parent) == self.me and parent in self.unbuilt_children
                and parent not in f.built):
            self.unbuilt_children[parent] -= 1
            self._push_if_ready(parent)
        for s in self.ctx.cons_succ[tile]:
            owner = f.owner.get(s)
            if owner == self.me and s in self.unbuilt_supports and s not in f.built:
                self.unbuilt_supports[s] -= 1
                if by != self.me:
                    self.last_cross_support[s] = now
                self._push_if_ready(s)
            elif s in self.traded_to and by != self.me:
                # I gave s away; its new owner may not hear of this build (it is not in by's N1)
                new = self.traded_to[s]
                if new != by and new not in self.n1_of.get(by, ()):
                    self._send(new, MsgType.SUPPORT_BUILT, (tile, s), out)

    def _stale_claim(self, tile: int, by: int) -> bool:
        """A claim from another assembly robot that it built `tile`, which the order of one sender's
        messages cannot settle: a tile I own and have not built is placed by me alone (the claim
        predates a miss that gave it to me), and once a tile has been found missing, only the
        scanning robot's sighting (type 12) or my own placement says that it stands again."""
        if by == self.me or by == self.inspector:
            return False
        return self.forest.owner.get(tile) == self.me or self.auction_round.get(tile, 0) > 0

    # ---- events ---------------------------------------------------------------------------

    def _start(self, now: float, out: Output) -> None:
        if self.started:
            return
        self.started = True
        if self.settings.failure is not None:
            self.detector = FailureDetector(self.me, set(), self.settings.failure)
            self.detector.watch(set(self.n1), now)
            out.timers.append((self.settings.failure.heartbeat_s, ("hb",)))
        self._broadcast(MsgType.START, BROADCAST_START, (), out)
        if self.settings.start_repeats:
            out.timers.append((self.settings.end_repeat_s, ("start",)))

    def _on_placed(self, tile: int, now: float, out: Output) -> None:
        assert tile == self.building, f"robot {self.me} placed {tile} but was building {self.building}"
        self.building = None
        self._learn_built(tile, self.me, now, out)
        if self.settings.error_correction and self.inspector is not None:
            self._send(self.inspector, MsgType.PLACED_REPORT, (tile,), out)
        f = self.forest
        for r in self.n1:
            self.untold[r].append(tile)
            supports_theirs = any(f.owner.get(s) == r and s not in f.built for s in self.ctx.cons_succ[tile])
            if supports_theirs or len(self.untold[r]) >= self.settings.built_batch:
                self._tell_built(r, out)
        told = set(self.n1)
        for s in self.ctx.cons_succ[tile]:
            owner = f.owner.get(s)
            if owner is None:
                owner = self.routing_hint.get(s)
            if owner is not None and owner != self.me and owner not in told and s not in f.built:
                self._send(owner, MsgType.SUPPORT_BUILT, (tile, s), out)

    def _on_timer(self, token: tuple, now: float, out: Output) -> None:
        kind = token[0]
        if kind == "rtx":
            self.link.resend_into(out, token[1], token[2])
        elif kind == "stuck":
            self.stuck_timer_set = False
            self._ask_for_confirmations(now, out)
        elif kind == "end":
            if self.finished:
                if len(self.known_finished) < self.robots and now - self.last_end_news > self.settings.end_give_up_s:
                    self.stopped = True  # nobody has told me anything new for this long: they have all stopped
                    self.gave_up = True
                    return
                # repeated through the grace time too, for a neighbour (or the scanning robot) still waiting
                self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
                self.end_repeat = min(2 * self.end_repeat, 2 * self.settings.end_repeat_s)
                out.timers.append((self.end_repeat, ("end",)))
        elif kind == "start":
            self.start_relays += 1
            self._broadcast(MsgType.START, BROADCAST_START, (), out)
            if self.start_relays < self.settings.start_repeats:
                out.timers.append((self.settings.end_repeat_s, ("start",)))
        elif kind == "split":
            self.split_timer_set = False
        elif kind == "steal" and self.urgent_ask == token[1]:
            self.urgent_ask = None  # no answer yet (lost, or a slow link): I place my own tile meanwhile
        elif kind == "hb":
            self._on_heartbeat_timer(now, out)
        elif kind == "stop":
            # a last word for any neighbour that missed the complete list under loss
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
            self.stopped = True

    def _on_message(self, msg: Message, now: float, out: Output) -> None:
        if self.detector is not None:
            self.detector.heard(msg.src, now)
        if msg.type == MsgType.HEARTBEAT or msg.src in self.declared_failed:
            return  # a robot declared failed places nothing and is heard no more until re-admitted
        if msg.type == MsgType.ACK:
            self.link.acknowledged(msg)
            return
        if msg.type == MsgType.START:
            if not self.started:
                self._start(now, out)
            return
        if msg.type == MsgType.END:
            self._on_end(msg, now, out)
            return
        out.messages.append(self.link.ack_for(msg))
        for m in self.link.accept(msg):  # each sender's messages once, in the order it sent them
            if not self.started:  # any trading message means the experiment has started
                self._start(now, out)
            _HANDLERS[m.type](self, m, now, out)

    # ---- robot failure (m3lab.coordinator.failure) -----------------------------------------

    @property
    def declared_failed(self) -> dict[int, float]:
        return self.detector.declared if self.detector is not None else {}

    def _on_heartbeat_timer(self, now: float, out: Output) -> None:
        d = self.detector
        assert d is not None and self.settings.failure is not None
        # to every robot, not only my N1: after a re-link a robot may watch me that I do not know
        # watches me (the N1 lists change robot by robot), and a silence I cause would declare me failed
        to = set(range(self.robots)) - {self.me} - set(d.declared)
        if self.inspector is not None:
            to.add(self.inspector)
        out.messages.extend(d.beat(to, now))
        for peer in d.silent(now):
            self._declare_failed(peer, now, out)
        out.timers.append((self.settings.failure.heartbeat_s, ("hb",)))

    def _declare_failed(self, peer: int, now: float, out: Output) -> None:
        """A neighbour silent too long: stop sending to it, count it as finished (it needs
        nothing more, and the team must end), and re-link the N1 ring around it. Its tiles are the
        scanning robot's to auction."""
        assert self.detector is not None
        self.link.forget(peer)
        self.known_finished.add(peer)
        ring = relinked_ring(self.n1, peer, self.me, self.n1_of, set(self.detector.declared))
        for r in ring:
            self.untold.setdefault(r, [])
        self.untold.pop(peer, None)
        self.n1 = ring
        self.n1_of[self.me] = ring
        self.detector.watch(set(ring), now)
        self.version += 1
        if self.finished:
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
        self._maybe_stop(out)

    def _tell_built(self, robot: int, out: Output) -> None:
        """Send `robot` (an N1 neighbour) the placements I have not told it of: type 1 for one,
        m3lab's type 10 for several.

        With `built_batch` above 1 a neighbour hears of my placements a few at a time, except a
        placement that supports one of its tiles, which is told at once; so are all untold ones
        before it gets tiles from me, when its tree changes, and when I finish. What it may
        miss for a while is only progress inside my own tree, which no tile of its waits on.
        """
        tiles = self.untold.get(robot)
        if tiles:
            self._send(robot, MsgType.BUILT if len(tiles) == 1 else MsgType.BUILT_LIST, tuple(tiles), out)
            tiles.clear()

    def _on_built_msg(self, msg: Message, now: float, out: Output) -> None:
        """Type 1 (one node) and m3lab's type 10 (several)."""
        self.last_notice_at[msg.src] = now
        for tile in msg.data:
            self._learn_built(tile, msg.src, now, out)

    def _on_support_built(self, msg: Message, now: float, out: Output) -> None:
        built, supported = msg.data
        f = self.forest
        if f.owner.get(supported) == self.me or supported not in self.traded_to:
            self._learn_built(built, msg.src, now, out)
            return
        # traded away: the sender, outside my N1, could not know; forward to the new owner (which
        # _learn_built does already when it is news to me and the new owner does not hear the sender)
        new = self.traded_to[supported]
        fresh = built not in f.built
        self._learn_built(built, msg.src, now, out)  # my own tiles it supports count it too
        if not (fresh and built in f.built and new != msg.src and new not in self.n1_of.get(msg.src, ())):
            self._send(new, MsgType.SUPPORT_BUILT, msg.data, out)

    def _on_confirm_request(self, msg: Message, now: float, out: Output) -> None:
        tile, asker = msg.data
        if tile in self.forest.built:
            self._send(asker, MsgType.BUILT, (tile,), out)
        elif tile in self.traded_to:
            self._send(self.traded_to[tile], MsgType.CONFIRM_REQUEST, msg.data, out)

    # ---- error correction (section 3.5) ------------------------------------------------------

    def _awaiting_inspection(self) -> bool:
        """With error correction I am not done until the VI robot has seen every tile I placed."""
        if not self.settings.error_correction:
            return False
        if self.inspector is not None and not self.structure_complete:
            return True  # a tile may yet be found missing (or taken away): I stay to bid and rebuild
        if self.bids_out:
            return True  # I may win: finishing now would leave the tile to a robot that has stopped
        return any(t not in self.seen_present for t in self.forest.members[self.me] if t in self.ctx.expected)

    def _on_sensed_present(self, msg: Message, now: float, out: Output) -> None:
        """Type 12: tiles seen in place. Every robot hears it, so it also tells me of placements
        outside my N1 (a tile awarded to me may hang on such tiles)."""
        self.seen_present.update(msg.data)
        f = self.forest
        for tile in msg.data:
            if tile not in f.built:
                self._learn_built(tile, msg.src, now, out)
            for s in self.ctx.cons_succ[tile]:
                if f.owner.get(s) == self.me:
                    self._push_if_ready(s)

    def _on_complete(self, msg: Message, now: float, out: Output) -> None:
        """Type 16: the scanning robot has seen every tile in place; I may finish."""
        self.structure_complete = True

    def _on_missing(self, msg: Message, now: float, out: Output) -> None:
        """A tile believed built is missing: it is work again, and I bid for it (equation (2))."""
        tile, rnd = msg.data
        if rnd <= self.auction_round.get(tile, 0):
            return  # a late copy: its award has come already
        self._learn_missing(tile, rnd)
        if self.finished:
            self._send(msg.src, MsgType.BID, (tile, rnd), out)  # no bid: I have stopped building
            return
        f, s = self.forest, self.settings
        waiting = sum(1 for x in self.ctx.cons_succ[tile] if f.owner.get(x) == self.me and x not in f.built)
        x, y = self.ctx.structure.tiles[tile].position[:2]
        distance = ((x - self.cache_xy[0]) ** 2 + (y - self.cache_xy[1]) ** 2) ** 0.5
        bid = f.remaining[self.me] - s.bid_a_blocks * self.ctx.mean_build_time * waiting + s.bid_b_s_per_m * distance
        self.bids_out.add(tile)
        self._send(msg.src, MsgType.BID, (tile, rnd, round(bid * 1000)), out)

    def _learn_missing(self, tile: int, rnd: int) -> None:
        f = self.forest
        self.auction_round[tile] = rnd
        for untold in self.untold.values():  # a placement that left nothing is not news to tell
            while tile in untold:
                untold.remove(tile)
        self.in_auction.add(tile)
        f.mark_unbuilt(tile)
        self.seen_present.discard(tile)
        self.version += 1
        self.unbuilt_children.pop(tile, None)
        self.unbuilt_supports.pop(tile, None)
        self.traded_to.pop(tile, None)
        self._recount_around(tile, detach(f, tile))  # it stands alone now (m3lab.coordinator.correction)

    def _on_award(self, msg: Message, now: float, out: Output) -> None:
        tile, rnd, winner = msg.data
        if rnd < self.auction_round.get(tile, 0):
            return  # an award of an earlier round, overtaken by a newer miss
        if rnd > self.auction_round.get(tile, 0):
            self._learn_missing(tile, rnd)  # the award overtook the news of the miss
        self.bids_out.discard(tile)
        self.in_auction.discard(tile)
        f = self.forest
        old_parent = f.parent.get(tile)
        if old_parent is not None or f.children.get(tile):
            detach(f, tile)  # the award overtook the miss (m3lab.coordinator.correction)
        f.assign(tile, winner, None)  # a tree of its own: it is placed again wherever it stands in the order
        self.version += 1
        if winner == self.me:
            self.traded_to.pop(tile, None)
            if not self.settings.trading and self.settings.failure is not None:
                self.awarded_work.append(tile)  # placed as soon as it is ready, out of my list's order
            elif not self.settings.trading and tile not in self.order:
                self.order.insert(self._award_position(tile), tile)
            self._count(tile)
        else:
            self.unbuilt_children.pop(tile, None)
            self.unbuilt_supports.pop(tile, None)
        self._recount_around(tile, old_parent)

    def _award_position(self, tile: int) -> int:
        """Where an awarded tile goes in my preplanned list: first (the others wait on it), but
        after any tile of my list that it stands on, directly or not (several tiles awarded at
        once, as a failed robot's are, come in no particular order)."""
        below, frontier = set(), [tile]
        while frontier:
            for s in self.ctx.cons_pred[frontier.pop()]:
                if s not in below and s not in self.forest.built:
                    below.add(s)
                    frontier.append(s)
        return max((i + 1 for i, t in enumerate(self.order) if t in below), default=0)

    def _recount_around(self, tile: int, parent: int | None) -> None:
        """Recount my tiles whose counts `tile` enters: its (old) tree parent and the tiles it supports."""
        f = self.forest
        around = [x for x in self.ctx.cons_succ[tile] if x not in f.built]
        if parent is not None:
            around.append(parent)
        for x in around:
            if f.owner.get(x) == self.me and x not in f.built and x in self.unbuilt_children:
                self._count(x)

    def _on_trade_request(self, msg: Message, now: float, out: Output) -> None:
        k = msg.data[0]
        tiles = msg.data[1:1 + k]
        head = tiles[0]
        f = self.forest
        ok = (
            self.settings.trading
            and all(f.owner.get(t) == self.me and t not in f.built and t != self.building for t in tiles)
            and sorted(f.unbuilt_subtree(head)) == sorted(tiles)
            and not (self.pending is not None and self.pending.trade.parent in tiles)
            and head != f.roots[self.me]
            and not any(t in self.auction_round for t in tiles)  # correction work is never traded
        )
        self._send(msg.src, MsgType.TRADE_ANSWER, (1 if ok else 0, msg.seq), out)
        if ok:
            self._give(list(tiles), msg.src, out, as_root=False)
            hear = set(self.n1_of.get(msg.src, ())) | {msg.src}
            for t in tiles:  # supports built by robots the receiver does not hear from
                for s in self.ctx.cons_pred[t]:
                    builder = self.builder_of.get(s)
                    if s in f.built and builder is not None and builder not in hear and builder != self.inspector:
                        self._send(msg.src, MsgType.SUPPORT_BUILT, (s, t), out)

    def _give(self, tiles: list[int], receiver: int, out: Output, as_root: bool) -> None:
        """Hand `tiles` (a head and its unbuilt subtree) to `receiver` and tell my N1 (type 5)."""
        f = self.forest
        head = tiles[0]
        self.version += 1
        self._tell_built(receiver, out)
        old_parent = f.parent.get(head)
        for t in tiles:
            self.unbuilt_children.pop(t, None)
            self.unbuilt_supports.pop(t, None)
            self.traded_to[t] = receiver
        # after a trade, where the head now hangs in the receiver's tree is not known yet (type 4
        # will tell, as section 3.2.2 has it); after a split it is the receiver's new root
        f.move(tiles, head, None, receiver, as_root=as_root)
        if old_parent is not None and old_parent in self.unbuilt_children:
            self.unbuilt_children[old_parent] = self._waiting_children(old_parent)
            self._push_if_ready(old_parent)
        for r in self.n1:
            if r != receiver:
                self._send(r, MsgType.NODES_LOST, (len(tiles), *tiles), out)

    def _on_split_message(self, msg: Message, now: float, out: Output) -> None:
        """Type 9, the split of the paper's future work, chosen by the robot that gives.

        (0,) asks for a subtree with its own valid root; (3, c) asks for a ready tile with more
        than c tiles on the chain above it (`_choose_urgent`); (1, request seq, k, head, then the
        k - 1 other tiles each with its parent, m, built supports...) offers one; (2, request
        seq, busy) declines, busy 0 meaning that the giver has too little left ever to split
        (under two mean build times; asking it again would only cost messages). The giver chooses
        because only it knows its tree exactly and which tile it is placing, and it sends the
        subtree's parents because the asker may be an N2 robot with an old model of its tree.
        """
        kind = msg.data[0]
        if kind in (0, 3):
            tiles = self._choose_split() if kind == 0 else self._choose_urgent(msg.data[1])
            if tiles is None:
                busy = 1 if self._may_split_later() else 0  # 0: never ask me again
                self._send(msg.src, MsgType.SPLIT_REQUEST, (2, msg.seq, busy), out)
                return
            f = self.forest
            built = sorted({s for t in tiles for s in self.ctx.cons_pred[t] if s in f.built and s not in tiles})
            parents = [f.parent.get(t) for t in tiles[1:]]
            pairs = [x for t, p in zip(tiles[1:], parents) for x in (t, NO_PARENT if p is None else p)]
            self._send(msg.src, MsgType.SPLIT_REQUEST,
                       (1, msg.seq, len(tiles), tiles[0], *pairs, len(built), *built), out)
            self._give(tiles, msg.src, out, as_root=True)
            return
        pending = self.pending_split
        if pending is None or pending != (msg.data[1], msg.src):  # seqs number each channel: match the peer too
            return
        self.pending_split = None
        self.urgent_ask = None
        self.version += 1
        if kind == 2:
            if msg.data[2]:
                self.split_retry_at[msg.src] = now + self.settings.refused_cooldown_s
            else:
                self.split_declined.add(msg.src)
            return
        k = msg.data[2]
        body = msg.data[4:2 + 2 * k]  # (tile, parent) pairs after the head
        tiles = [msg.data[3], *body[0::2]]
        parents = {t: (None if p == NO_PARENT else p) for t, p in zip(body[0::2], body[1::2])}
        m = msg.data[2 + 2 * k]
        for s_ in msg.data[3 + 2 * k:3 + 2 * k + m]:
            self._learn_built(s_, msg.src, now, out)  # counts of my other tiles it supports go down too
        self._receive(tiles, None, out, as_root=True, parents=parents, giver_knows=msg.src)

    def _may_split_later(self) -> bool:
        """Whether an asker should try me again: a split needs two mean build times of my work
        left, and my work only shrinks unless a trade or split brings me more."""
        return self.forest.remaining[self.me] >= 2 * self.ctx.mean_build_time - 1e-6

    def _choose_split(self) -> list[int] | None:
        """My subtree with a root candidate at its head and nearest half my remaining work.

        The tile I am placing cannot go. When it lies inside the chosen subtree, the branch that
        holds it is cut off at the nearest root candidate above it (it, or the top of its
        column) and stays with me as a tree of its own: both trees then end in a valid root, and
        the receiver need not wait for my placement. This is what lets a robot hand over the
        last stretch of its top layer, whose tiles otherwise wait on each other. Cutting above
        the placed tile (`cut_columns`) also lets its root go while it places a lower tile of
        another column; that is tried only when no subtree fits otherwise (seeds 0-39, wait
        after: Ex. 3 8.8 -> 8.3 s, Ex. 4 8.6 -> 8.8 s, Ex. 5 7.9 -> 7.8 s; always cutting
        made Ex. 5 worse, 8.4 s).
        """
        f = self.forest
        left = f.remaining[self.me]
        if not self.settings.trading or left < 2 * self.ctx.mean_build_time - 1e-6:
            return None
        roots_ok = self.root_candidates
        building = self.building
        blocked = {building}
        if self.pending is not None:  # the tile a trade I asked for hangs under stays, and so do the tiles above it
            node = self.pending.trade.parent
            while node is not None and node not in blocked:
                blocked.add(node)
                node = f.parent.get(node)
        best: tuple[bool, float, int] | None = None
        for t in f.members[self.me]:
            if t in f.built or t not in roots_ok or t in blocked or t in self.auction_round:
                continue
            work = f.work[t]
            inside, kept = self._branch_kept(t)
            if inside:
                if kept is None or (kept != building and not self.settings.cut_columns):
                    continue
                work -= f.work[kept]
            elif t == f.roots[self.me] and not (building is not None and f.parent.get(building) is None):
                continue  # my root may go only when the tile I am placing is, or becomes, a root
            if work > left / 2 + 1e-6:
                continue
            whole = not inside or kept == building  # no column of mine is cut: preferred
            key = (whole, work, -t)
            if best is None or key > best:
                best = key
        if best is None:
            return None
        head = -best[2]
        _, kept = self._branch_kept(head)
        if kept is not None:
            above = f.parent[kept]
            f.prune_children(above, set(f.children[above]) - {kept})
            self.unbuilt_children[above] = self._waiting_children(above)
        if head == f.roots[self.me]:
            f.roots[self.me] = kept if kept is not None else building
        return f.unbuilt_subtree(head)

    def _choose_urgent(self, above: int) -> list[int] | None:
        """For a kind 3 ask: a ready tile with more than `above` tiles on the chain above it, one
        that I will not place next, with the tiles from it up to the nearest root candidate
        (its column, in a cube); None when I have no such tile.

        Other branches hanging from that stretch must end in root candidates: they stay with me
        as trees of their own, as in `_choose_split`. If my root goes, the largest of them is my
        root. This is list scheduling's "longest chain first" spread over neighbours: without
        it, a robot that drew long placements sits on a backlog of tiles that others wait on
        while its neighbours place top tiles that nothing waits on.
        """
        if not self.settings.trading:
            return None
        f, ctx = self.forest, self.ctx
        ready = sorted((p, t) for p, t in set(self.heap) if self._is_ready(t))
        if len(ready) < 2:
            return None
        mine_next = ready[0][1]
        # the tile I am placing stays, and so does the tile a trade I asked for will hang under
        blocked = {self.building, self.pending.trade.parent if self.pending else None}
        for _, tile in ready[1:]:
            if ctx.supported_count[tile] <= above:
                continue
            path = [tile]
            while path[-1] not in self.root_candidates and f.parent.get(path[-1]) is not None:
                path.append(f.parent[path[-1]])
            head = path[-1]
            if head not in self.root_candidates or any(p in f.built or p in blocked or p in self.auction_round for p in path):
                continue
            on_path = set(path)
            if mine_next in on_path:
                continue
            cut = [c for p in path[1:] for c in f.children[p] if c not in on_path and c not in f.built]
            if any(c not in self.root_candidates for c in cut) or (head == f.roots[self.me] and not cut):
                continue
            for p in path[1:]:
                f.prune_children(p, on_path)
                self.unbuilt_children[p] = self._waiting_children(p)
            if head == f.roots[self.me]:  # my root goes: the largest branch cut off is my root now
                f.roots[self.me] = max(cut, key=lambda c: (f.work[c], -c))
            return [head, *reversed(path[:-1])]
        return None

    def _ask_for_urgent(self, ready: int, out: Output) -> bool:
        """About to place `ready`, which at most `steal_below` tiles wait on: ask the N1 neighbour
        with the most ready tiles that more tiles wait on (at least `steal_backlog` in my model,
        one of which it is likely placing) for one of them (type 9, kind 3). I wait for the
        answer (a round trip) up to `steal_wait_s`, then take the best of my heap; an answer that
        comes later is still taken."""
        mine = self.ctx.supported_count[ready]
        if mine > self.settings.steal_below:
            return False
        now = self.now
        best: tuple[int, int] | None = None
        for r in self.n1:
            if r in self.known_finished or r in self.split_declined or self.split_retry_at.get(r, 0.0) > now:
                continue
            urgent = sum(1 for t in self._ready_in_model(r) if self.ctx.supported_count[t] > mine)
            if urgent >= self.settings.steal_backlog and (best is None or urgent > best[0]):
                best = (urgent, r)
        if best is None:
            return False
        msg = self._send(best[1], MsgType.SPLIT_REQUEST, (3, mine), out)
        self.pending_split = (msg.seq, best[1])
        self.urgent_ask = msg.seq
        out.timers.append((self.settings.steal_wait_s, ("steal", msg.seq)))
        return True

    def _branch_kept(self, head: int) -> tuple[bool, int | None]:
        """Whether the tile I am placing lies in `head`'s subtree, and if so the branch I keep:
        the root candidate nearest above that tile (itself included) and below `head`, or None
        when there is none and the subtree cannot go."""
        node, kept = self.building, None
        while node is not None:
            if node == head:
                return True, kept
            if kept is None and node in self.root_candidates:
                kept = node
            node = self.forest.parent.get(node)
        return False, None

    def _on_trade_answer(self, msg: Message, now: float, out: Output) -> None:
        yes, seq = msg.data
        pending = self.pending
        if pending is None or pending.seq != seq or pending.trade.giver != msg.src:
            return
        self.pending = None
        self.version += 1
        trade = pending.trade
        if not yes:
            self.refused[trade.head] = now
            return
        self._receive(list(trade.tiles), trade.parent, out, as_root=False)

    def _receive(self, tiles: list[int], parent: int | None, out: Output, as_root: bool,
                 parents: dict[int, int | None] | None = None, giver_knows: int | None = None) -> None:
        """Take `tiles` (head first) into my tree under `parent`, or as a new root; tell my N1 (type 4).

        `parents` gives the tree inside the subtree when the giver sent it (a split may come from
        an N2 robot, whose tree my model knows only from the preplan). `giver_knows` is a giver
        that already knows where the tiles hang (it chose the split) and is not told; after a
        trade every N1 neighbour is told, the giver included, as section 3.2.2 has it.
        """
        f = self.forest
        head = tiles[0]
        f.move(tiles, head, parent, self.me, as_root=as_root)
        for t, p in (parents or {}).items():
            f.assign(t, self.me, p)
        moved = set(tiles)
        for t in tiles:
            f.prune_children(t, moved)
        for t in tiles:
            self.traded_to.pop(t, None)
            self.routing_hint.pop(t, None)
        for t in tiles:
            self._count(t)
        if parent is not None:
            self.unbuilt_children[parent] = self._waiting_children(parent)
        pairs: list[int] = []
        for t in tiles:
            p = f.parent.get(t)
            pairs += [t, NO_PARENT if p is None else p]
        for r in self.n1:
            if r != giver_knows:
                self._send(r, MsgType.NODES_RECEIVED, tuple(pairs), out)

    def _on_nodes_received(self, msg: Message, now: float, out: Output) -> None:
        f = self.forest
        d = msg.data
        self.version += 1
        self._tell_built(msg.src, out)  # it may now hold a tile that an untold placement supports
        for i in range(0, len(d), 2):
            t, p = d[i], d[i + 1]
            if f.owner.get(t) == self.me or t in self.auction_round:
                continue  # mine, or found missing since (stale: correction work stands alone)
            f.assign(t, msg.src, None if p == NO_PARENT else p)
            self._break_stale_loop(t)
            self.routing_hint.pop(t, None)
            if p == NO_PARENT and i == 0:
                f.roots[msg.src] = t

    def _break_stale_loop(self, tile: int) -> None:
        """The news that `tile` hangs under its parent is newer than my model of the tiles above:
        if they lead back to `tile` (a split cut a branch off as a root of its own, which the
        giver's N1 does not hear), the tile that hung from `tile` on that loop is now a root."""
        f = self.forest
        below, node = tile, f.parent.get(tile)
        for _ in range(len(f.owner)):
            if node is None:
                return
            if node == tile:
                f.assign(below, f.owner.get(below), None)
                return
            below, node = node, f.parent.get(node)

    def _on_nodes_lost(self, msg: Message, now: float, out: Output) -> None:
        f = self.forest
        self.version += 1
        for t in msg.data[1:1 + msg.data[0]]:
            if f.owner.get(t) == msg.src and t not in self.auction_round:
                f.assign(t, None, f.parent.get(t))
                self.routing_hint[t] = msg.src

    def _on_end(self, msg: Message, now: float, out: Output) -> None:
        theirs = set(msg.data)
        if not theirs <= self.known_finished:
            self.last_end_news = now  # only news resets the give-up clock: repeats of what I know do not
            self.known_finished |= theirs
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out, exclude=msg.src)
        elif self.known_finished > theirs:  # the sender knows less: tell it what I know
            self._direct_broadcast(msg.src, out)
        self._maybe_stop(out)

    # ---- deciding what to do next ---------------------------------------------------------

    def _next(self, now: float, out: Output) -> None:
        if self.building is not None or self.finished:
            return
        s = self.settings
        if not s.trading:
            self._next_in_order(out)
            return
        ready = self._peek_ready()
        unbuilt = self.own_unbuilt
        only_root = bool(unbuilt) and unbuilt == [self.forest.roots[self.me]]
        if self.pending is None and unbuilt and (ready is None or self._below_average() or (s.hold_root and only_root)):
            self._propose_trade(now, out)
        if s.split and self.pending is None and unbuilt and (ready is None or (s.hold_root and only_root)):
            self._ask_for_split(out, wait=False)  # idle, or about to close my tree: a split is work too
            if self.pending_split is not None:
                return
        if (s.split and s.steal_urgent and ready is not None and self.pending is None
                and (self.urgent_ask is not None or (self.pending_split is None and self._ask_for_urgent(ready, out)))):
            return  # a kind 3 ask is out: its answer may bring a tile to place before `ready`
        if ready is not None and not (self.pending is not None and self.pending.trade.parent == ready):
            if not (self.pending is not None and s.hold_root and only_root):
                heapq.heappop(self.heap)
                self._begin(ready, out)
                return
        if self.pending is not None:
            return
        if not unbuilt:
            if s.split and self._ask_for_split(out):
                return
            if self._awaiting_inspection():
                return
            self._finish(out)
        elif ready is None:
            self._arm_stuck_timer(out)

    def _next_in_order(self, out: Output) -> None:
        f = self.forest
        if self.awarded_work:
            # a failed robot's tiles come many at once: held to my list's order, they could wait
            # on a tile that waits behind them; each stands alone, so it goes once it is ready
            self.awarded_work = [t for t in self.awarded_work if f.owner.get(t) == self.me and t not in f.built]
            for t in self.awarded_work:
                if self._is_ready(t):
                    self.awarded_work.remove(t)
                    self._begin(t, out)
                    return
        while self.order and self.order[0] in f.built:
            self.order.pop(0)
        if not self.order:
            if self.awarded_work:
                self._arm_stuck_timer(out)
                return
            if not self._awaiting_inspection():
                self._finish(out)
            return
        t = self.order[0]
        if self._is_ready(t):
            self.order.pop(0)
            self._begin(t, out)
        else:
            self._arm_stuck_timer(out)

    def _ask_for_split(self, out: Output, wait: bool = True) -> bool:
        """Ask the busiest robot I talk to for a subtree (type 9): my tree is done, or I am idle.

        True while a request is out, or (with `wait`) while a busy robot that declined may be
        asked again after its cooldown. A robot with nothing left is never asked again. N1
        neighbours come first, busiest first, skipping those known to have under two tiles
        left; N2 robots after them.
        """
        if self.pending_split is not None:
            return True
        rem = self.forest.remaining
        now = self.now
        pool = self.n1 if self.settings.split_ask == "n1" else self.neighbours()
        candidates = [r for r in pool if r not in self.split_declined and r not in self.known_finished
                      and not (r in self.n1 and rem[r] < 2 * self.ctx.mean_build_time - 1e-6)]
        ask = [r for r in candidates if self.split_retry_at.get(r, 0.0) <= now]
        if not ask:
            if not candidates or not wait:
                return False
            # busy robots that could not split just now: ask again once their cooldown ends
            if not self.split_timer_set:
                self.split_timer_set = True
                wake = min(self.split_retry_at[r] for r in candidates)
                out.timers.append((max(wake - now, 1e-3), ("split",)))
            return True
        peer = min(ask, key=lambda r: (r not in self.n1, -rem[r], r))
        msg = self._send(peer, MsgType.SPLIT_REQUEST, (0,), out)
        self.pending_split = (msg.seq, peer)
        return True

    def _arm_stuck_timer(self, out: Output) -> None:
        if not self.stuck_timer_set:
            self.stuck_timer_set = True
            out.timers.append((self.settings.stuck_after_s, ("stuck",)))

    def _peek_ready(self) -> int | None:
        while self.heap:
            _, t = self.heap[0]
            if self._is_ready(t):
                return t
            heapq.heappop(self.heap)
        return None

    def _begin(self, tile: int, out: Output) -> None:
        self.building = tile
        if self.settings.error_correction and (tile in self.auction_round or self.settings.check_before_placing):
            self.checking = tile  # a rebuild (or, with check_before_placing, any placement) looks first
            self.checks.made += 1
            out.actions.append(Check(tile))
        else:
            out.actions.append(Build(tile))

    def _on_checked(self, event: Checked, now: float, out: Output) -> None:
        """The look before placing: place, or not put a second tile onto a standing one, or wait
        for a support that seems gone to be scanned again."""
        tile = event.tile
        assert tile == self.checking == self.building, f"robot {self.me}: check of {tile}, checking {self.checking}"
        self.checking = None
        if event.standing:
            self.checks.found_standing += 1
            self._on_placed(tile, now, out)  # it stands (the "missing" was false): report it as placed
        elif event.missing_supports:
            self.checks.found_support_missing += 1
            self.building = None
            if not self.settings.trading and tile not in self.order:
                self.order.insert(0, tile)  # still next in my list, once its supports are seen again
            for s_ in event.missing_supports:  # the scanning robot looks again; I wait for its word
                self.seen_present.discard(s_)
                if self.inspector is not None:
                    self._send(self.inspector, MsgType.PLACED_REPORT, (s_, LOOK_AGAIN), out)
        else:
            out.actions.append(Build(tile))

    def _below_average(self) -> bool:
        rem = self._estimated_remaining()
        group = [self.me, *self.n1]
        if self.settings.compare_with == "max":
            ref = max(rem[r] for r in group)
        else:
            ref = sum(rem[r] for r in group) / len(group)
        return rem[self.me] < ref - self.settings.below_average_factor * self.ctx.mean_build_time

    def _estimated_remaining(self) -> list[float]:
        """Each robot's remaining work in my model, my N1 neighbours' less what they have
        likely placed since their last notice.

        With `built_batch` K above 1 a neighbour tells of its placements K at a time, so my
        model of it runs up to K - 1 placements behind; without this discount it looks busier
        than it is, and I would propose trades it does not need (measured: about twice the
        type 2 requests, and a longer end game on the 343- and 512-tile cubes).
        """
        rem = list(self.forest.remaining)
        if self.settings.built_batch > 1:
            lag = (self.settings.built_batch - 1) * self.ctx.mean_build_time
            for r in self.n1:
                untold = min(max(self.now - self.last_notice_at.get(r, 0.0), 0.0), lag)
                rem[r] = max(rem[r] - untold, 0.0)
        return rem

    def _propose_trade(self, now: float, out: Output) -> None:
        if self.searched_at_version == self.version:
            return  # nothing changed since the last search found nothing
        self.searched_at_version = self.version
        f = self.forest
        cooldown = self.settings.refused_cooldown_s
        unavailable = {t for t, when in self.refused.items() if now - when < cooldown}
        unavailable |= {t for g in self.n1 if (t := self._likely_building(g)) is not None}
        unavailable |= set(self.auction_round)  # correction work is never traded, nor hung under
        attach = {t for t in f.members[self.me] if t not in f.built and t != self.building and t not in self.auction_round}
        trade = best_trade(f, self.n1, [self.me], self.settings.weights, attach_points=attach, unavailable=unavailable)
        if trade is None:
            return
        msg = self._send(trade.giver, MsgType.TRADE_REQUEST, (len(trade.tiles), *trade.tiles), out)
        self.pending = PendingTrade(msg.seq, trade)

    def _likely_building(self, robot: int) -> int | None:
        """The tile a neighbour is most likely placing now: its best ready tile in my model.

        A neighbour refuses to give a tile it is building, and the message format does not say
        which one that is; asking for this one would mostly be refused.
        """
        best: tuple[float, int] | None = None
        for t in self._ready_in_model(robot):
            key = (heap_priority(self.ctx, t, 0.0, self.settings.w), t)
            if best is None or key < best:
                best = key
        return None if best is None else best[1]

    def _ready_in_model(self, robot: int) -> Iterator[int]:
        """A neighbour's tiles that are ready in my model: unbuilt, with their tree children and
        supports built (the one it is placing among them, as I do not know which it is)."""
        f = self.forest
        for t in f.members[robot]:
            if t in f.built or any(c not in f.built for c in f.children[t]):
                continue
            if any(s not in f.built for s in self.ctx.cons_pred[t]):
                continue
            yield t

    def _finish(self, out: Output) -> None:
        if self.finished:
            return
        for r in self.n1:
            self._tell_built(r, out)
        self.finished = True
        self.last_end_news = self.now
        self.known_finished.add(self.me)
        self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
        out.timers.append((self.settings.end_repeat_s, ("end",)))
        self._maybe_stop(out)

    def _maybe_stop(self, out: Output) -> None:
        if len(self.known_finished) == self.robots and self.finished and not self.stop_scheduled:
            self.stop_scheduled = True
            # every robot has finished building: nothing point to point is needed any more, and a
            # peer may stop (after its grace time) before it acknowledges; I stop resending
            for r in range(self.robots):
                if r != self.me:
                    self.link.forget(r)
            if self.inspector is not None:
                self.link.forget(self.inspector)
            out.timers.append((self.settings.grace_s, ("stop",)))

    def _ask_for_confirmations(self, now: float, out: Output) -> None:
        """Type 8: idle, nothing to take, yet tiles wait on supports I may not have heard of."""
        if self.building is not None or self._peek_ready() is not None or self.pending is not None:
            return
        f = self.forest
        for t in self.own_unbuilt:
            if self.unbuilt_children.get(t) or not self.unbuilt_supports.get(t):
                continue
            for s in self.ctx.cons_pred[t]:
                if s in f.built:
                    continue
                last = self.asked_at.get(s)
                if last is not None and now - last < self.settings.stuck_after_s:
                    continue
                owner = f.owner.get(s)
                if owner is None:
                    owner = self.routing_hint.get(s)
                if owner is None or owner == self.me:
                    continue
                self.asked_at[s] = now
                self._send(owner, MsgType.CONFIRM_REQUEST, (s, self.me), out)

    # ---- sending ----------------------------------------------------------------------------

    def _send(self, dst: int, mtype: MsgType, data: tuple[int, ...], out: Output) -> Message:
        return self.link.send_into(out, dst, mtype, data)

    def _broadcast(self, mtype: MsgType, flag: int, data: tuple[int, ...], out: Output, exclude: int | None = None) -> None:
        to = self.neighbours()
        if mtype == MsgType.END and self.inspector is not None:
            to.add(self.inspector)  # the scanning robot stops resending to robots that have finished
        for r in sorted(to):
            if r != exclude and r not in self.link.forgotten:
                out.messages.append(self.link.unsequenced(r, mtype, data))

    def _direct_broadcast(self, dst: int, out: Output) -> None:
        out.messages.append(self.link.unsequenced(dst, MsgType.END, tuple(sorted(self.known_finished))))


_HANDLERS = {
    MsgType.BUILT: AssemblyAgent._on_built_msg,
    MsgType.BUILT_LIST: AssemblyAgent._on_built_msg,
    MsgType.TRADE_REQUEST: AssemblyAgent._on_trade_request,
    MsgType.SPLIT_REQUEST: AssemblyAgent._on_split_message,
    MsgType.TRADE_ANSWER: AssemblyAgent._on_trade_answer,
    MsgType.NODES_RECEIVED: AssemblyAgent._on_nodes_received,
    MsgType.NODES_LOST: AssemblyAgent._on_nodes_lost,
    MsgType.SUPPORT_BUILT: AssemblyAgent._on_support_built,
    MsgType.CONFIRM_REQUEST: AssemblyAgent._on_confirm_request,
    MsgType.SENSED_PRESENT: AssemblyAgent._on_sensed_present,
    MsgType.MISSING: AssemblyAgent._on_missing,
    MsgType.AWARD: AssemblyAgent._on_award,
    MsgType.COMPLETE: AssemblyAgent._on_complete,
}
assert set(_HANDLERS) == POINT_TO_POINT | ERROR_CORRECTION - {MsgType.PLACED_REPORT, MsgType.BID}
