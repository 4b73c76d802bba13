"""One assembly robot's coordinator: a sans-I/O state machine (sections 3.2 to 3.2.2).

`handle(event, now)` takes a Message, a TimerFired, a PlacementDone ("my placement of tile X
finished"), a StartSignal, a Checked (the look before placing) or a PeerLost (the transport's
word that a robot is gone), and returns an Output: messages to send, timers to set
and actions ("build X", "check X"). The same agent runs in the discrete-event simulator in
simulated time and on a robot over the network in wall time; it never sees anything but these
events.

This module is the one entry point, `handle`, and what it dispatches to; the agent's state is
one object, and its parts are mixins, each in its own module:

- `placements`: my tree's counters and the heap of ready tiles; placements told and heard
  (types 1, 6, 8, 10);
- `trading`: node trading (types 2 to 5);
- `splits`: splits and kind 3 asks (type 9);
- `correction`: section 3.5's error correction (types 11 to 16) and the look before placing;
- `ending`: finishing, the end broadcast and stopping (type 101);
- `failure`: heartbeats (type 102), declaring a peer failed, and with trading the hand-over of
  a failed robot's tiles (types 17 to 19).

What a robot keeps (section 3.2.1): a min-heap of its ready tiles with priority
P = d_ci - c_ki + w * t_si; for every other tile of its own, the counts of unbuilt children
and unbuilt supports; and a model (a Forest) of the trees of its N1 neighbours.
"""

from __future__ import annotations

import heapq

from m3lab.coordinator.correction import Checked, CheckStats, ErrorCorrection
from m3lab.coordinator.ending import Ending
from m3lab.coordinator.events import Build, Output, PeerLost, PlacementDone, StartSignal, TimerFired
from m3lab.coordinator.failure import FailureDetector, FailureHandling
from m3lab.coordinator.messages import (
    BROADCAST_START, ERROR_CORRECTION, POINT_TO_POINT, UNSEQUENCED, Message, MsgType,
)
from m3lab.coordinator.placements import PlacementNews
from m3lab.coordinator.reliable import ReliableLink
from m3lab.coordinator.settings import AgentSettings, PendingTrade
from m3lab.coordinator.splits import Splits
from m3lab.coordinator.trading import Trading
from m3lab.planning.context import PlanningContext
from m3lab.planning.forest import Forest
from m3lab.planning.plan import Plan

__all__ = ["AgentSettings", "AssemblyAgent", "Build", "Output", "PeerLost", "PendingTrade", "PlacementDone",
           "StartSignal", "TimerFired"]


class AssemblyAgent(PlacementNews, Trading, Splits, ErrorCorrection, Ending, FailureHandling):
    """One assembly robot's coordinator; its parts are the mixins above, its entry `handle`."""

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
        self.order_violations = 0  # placements begun before a tile under them in my tree was built
        self.in_auction: set[int] = set()  # found missing, award not heard yet: nobody's to place until then
        self.detector: FailureDetector | None = None   # with settings.failure, from my start
        self.awarded_work: list[int] = []   # without trading, with settings.failure: tiles awarded to me
        self.trades_held = 0                # with trading, a failure's round: no trade or split until type 19
        self.claim_due: int | None = None   # the round whose type 18 (my unbuilt tiles) I still owe
        self.declared_failed_me = False     # the scanning robot told me it declared me failed: I stopped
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
        elif isinstance(event, PeerLost):
            self._on_peer_lost(event.peer, now, out)
        else:
            raise TypeError(f"unknown event {event!r}")
        if self.started and not self.stopped:
            self._maybe_claim(out)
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

    # ---- events ---------------------------------------------------------------------------

    def _start(self, now: float, out: Output) -> None:
        if self.started:
            return
        self.started = True
        if self.settings.failure is not None:
            self.detector = FailureDetector(self.me, set(), self.settings.failure)
            self.detector.watch(set(self.n1), now)
            if self.settings.failure.heartbeats:
                out.timers.append((self.settings.failure.heartbeat_s, ("hb",)))
        self._broadcast(MsgType.START, BROADCAST_START, (), out)
        if self.settings.start_repeats:
            out.timers.append((self.settings.end_repeat_s, ("start",)))

    def _on_timer(self, token: tuple, now: float, out: Output) -> None:
        kind = token[0]
        if kind == "rtx":
            self.link.resend_into(out, token[1], token[2])
        elif kind == "stuck":
            self.stuck_timer_set = False
            self._ask_for_confirmations(now, out)
        elif kind == "end":
            self._on_end_timer(now, out)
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
            self._on_stop_timer(out)

    def _on_message(self, msg: Message, now: float, out: Output) -> None:
        if self.detector is not None:
            self.detector.heard(msg.src, now)
        if msg.seq == UNSEQUENCED and self._told_declared_failed(msg):
            return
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
        trade = not self.trades_held  # held while a failed robot's tiles are being found (failure.py)
        if trade and self.pending is None and unbuilt and (ready is None or self._below_average() or (s.hold_root and only_root)):
            self._propose_trade(now, out)
        if trade and s.split and self.pending is None and unbuilt and (ready is None or (s.hold_root and only_root)):
            self._ask_for_split(out, wait=False)  # idle, or about to close my tree: a split is work too
            if self.pending_split is not None:
                return
        if (trade and s.split and s.steal_urgent and ready is not None and self.pending is None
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
            if trade and s.split and self._ask_for_split(out):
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

    # ---- sending ----------------------------------------------------------------------------

    def _send(self, dst: int, mtype: MsgType, data: tuple[int, ...], out: Output) -> Message:
        return self.link.send_into(out, dst, mtype, data)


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
    MsgType.ROBOT_FAILED: AssemblyAgent._on_robot_failed,
    MsgType.CLAIMS_CLOSED: AssemblyAgent._on_claims_closed,
}
assert set(_HANDLERS) == POINT_TO_POINT | ERROR_CORRECTION - {MsgType.PLACED_REPORT, MsgType.BID, MsgType.OWNED}
