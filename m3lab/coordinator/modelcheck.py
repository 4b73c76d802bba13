"""An exhaustive model check of the coordination protocol's core, on the real sans-I/O agents.

A breadth-first search over every interleaving of a small team's events: deliver any message in
flight, lose it (at most `k` losses), deliver it and keep a copy (at most `k` duplicates), fire
a timer, end any placement in progress (or, with `misses`, have it leave nothing), answer the
scanning robot's scan. The agents are `AssemblyAgent` and `InspectorAgent` themselves; the search
copies them (pickle, copy on write: only the robot an event changes is copied) and feeds them
events, nothing is reimplemented. A state is canonical: each robot's state with sets and dicts
sorted (digested to 16 bytes), the messages in flight as a set, the timers as a set of (robot,
token, due), what is placing and standing. Partial-order reduction by sleep sets (`run`): two
deliveries or placement ends at different robots commute, and one order of them is enough; the
slow test checks on a complete search that the reduction finds every state the full search does.

After every event each agent's `check_invariants()` runs, and every placement is checked against
the truth (its supports stand, its tree children were placed, no tile is placed onto a standing
one). Every terminal state (nothing in flight, no timer, nothing placing) must have every tile
standing, placed once but for misses, and every robot stopped; and, when the search is complete,
from every state a good terminal state must be reachable (no livelock).

The abstraction, which is what it does not cover:
- Acknowledgements and start broadcasts arrive (or are lost, from the budget) right after the
  event that sent them, before anything else; a late ack is a retransmission the duplicate budget covers.
- Messages in flight are a set: two identical copies in flight are one; a second delivery is a
  duplicate from the budget. A retransmission timer fires only when its message is not in flight.
- Timers other than retransmission and the kind 3 ask's wait are slower than the network: they
  fire only when no point-to-point message is on the way. Of the timers that may fire, the
  earliest due fire first (the robots' clocks run at one rate); a timer that fires moves the
  clock to its due time. Deliveries take no time.
- Placements take no particular time: any one may end at any moment.
- The team and the structure are small (2 or 3 robots, 8 tiles at most), with hand-made plans that
  make the trade hand-over, the split, the type 6 forwarding and the award reachable; the search
  reports which message types it saw delivered, so a scenario that misses one says so.
- Robot failure, partitions and re-admission are not modelled.
"""

from __future__ import annotations

import hashlib
import io
import pickle
import time
from collections import deque
from dataclasses import dataclass, field, replace

from m3lab.coordinator.agent import AgentSettings, AssemblyAgent, Build, PlacementDone, StartSignal, TimerFired
from m3lab.coordinator.inspector import InspectorAgent, InspectorSettings, Scan, ScanDone
from m3lab.coordinator.messages import UNSEQUENCED, Message, MsgType
from m3lab.coordinator.reliable import RetrySettings
from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan
from m3lab.planning.sequence import sequence
from m3lab.structure.cube import CUBE
from m3lab.structure.model import Structure, Tile


# ---- scenarios ---------------------------------------------------------------------------------

def wall(columns: int, levels: int = 2, prebuilt: tuple[int, ...] = ()) -> Structure:
    """A one-tile-thick wall of unit cubes: tile 1 + x + columns * z; the top row are the roots."""
    tid = lambda x, z: 1 + x + columns * z  # noqa: E731
    tiles = [Tile(tid(x, z), "cube", (float(x), 0.0, float(z))) for z in range(levels) for x in range(columns)]
    adjacent = [(tid(x, z), tid(x + 1, z)) for z in range(levels) for x in range(columns - 1)]
    supports = [(tid(x, z), tid(x, z + 1)) for z in range(levels - 1) for x in range(columns)]
    exterior = [t.id for t in tiles]
    return Structure.from_relations(f"wall:{columns}x{levels}", {"cube": CUBE}, tiles, adjacent, supports, (), exterior,
                                    prebuilt)


#: settings scaled down so that every timer matters within a few events
FAST = dict(retry=RetrySettings(timeout_s=1.0, backoff=2.0, max_timeout_s=2.0), stuck_after_s=3.0,
            refused_cooldown_s=2.0, end_repeat_s=1.0, grace_s=2.0, end_give_up_s=8.0, start_repeats=1,
            steal_wait_s=0.5)


@dataclass(frozen=True)
class Scenario:
    name: str
    columns: int
    roots: tuple[int, ...]
    parent: tuple[tuple[int, int | None], ...]   # (tile, tree parent); the owner is the root's robot
    n1: tuple[tuple[int, ...], ...]              # each robot's N1 (a path 0-1-2 makes type 6 reachable)
    settings: AgentSettings
    expected: tuple[tuple[int, float], ...] = ()  # expected build times that differ from 4 s
    misses: int = 0                               # placements that may leave nothing (error correction)
    prebuilt: tuple[int, ...] = ()

    def plan(self) -> Plan:
        parent = {t: p for t, p in self.parent}
        owner: dict[int, int] = {}
        for t in parent:
            top = t
            while parent[top] is not None:
                top = parent[top]
            owner[t] = self.roots.index(top)
        return Plan(list(self.roots), owner, parent)


# a wall of 4 columns (bottom 1-4, top 5-8), 1, 2 and 4 placed beforehand: robot 0 owns 5 <- 3,
# robot 1 owns 6 <- 7, robot 2 only its root 8; 3 (robot 0's) supports 7 (robot 1's); N1 is the
# path 0-1-2, so when robot 1 hands 7 to robot 2 (a trade: robot 2 is idle, 7 lies beside its
# root), robot 0's placement of 3 reaches robot 2 only by robot 1's forwarding (type 6)
TRADE = Scenario(
    "trade", 4, (5, 6, 8), ((5, None), (3, 5), (6, None), (7, 6), (8, None)),
    ((1,), (0, 2), (1,)),
    AgentSettings(**FAST), expected=((6, 12.0), (7, 10.0)), prebuilt=(1, 2, 4),
)
SPLIT = replace(TRADE, name="split", settings=AgentSettings(**FAST, split=True, cut_columns=True, built_batch=2))
# the paper's preplanned method with error correction: one placement may leave nothing, and the
# scanning robot (node 3) finds it, auctions it and awards it
AWARD = Scenario(
    "award", 3, (4, 5, 6), ((4, None), (1, 4), (5, None), (6, None)),
    ((1, 2), (0, 2), (0, 1)),
    AgentSettings(**FAST, trading=False, error_correction=True), misses=1, prebuilt=(2, 3),
)
# three robots with one tile each: the start, the placements and the end broadcast alone
END = Scenario("end", 3, (4, 5, 6), ((4, None), (5, None), (6, None)), ((1, 2), (0, 2), (0, 1)),
               AgentSettings(**FAST), prebuilt=(1, 2, 3))
# two robots with one tile each and the end timers short: small enough to search completely in
# seconds (the exhaustive case of `make test`)
PAIR = Scenario("pair", 2, (3, 4), ((3, None), (4, None)), ((1,), (0,)),
                AgentSettings(**(FAST | dict(grace_s=1.0, end_give_up_s=3.0))), prebuilt=(1, 2))
SCENARIOS = {s.name: s for s in (PAIR, END, TRADE, SPLIT, AWARD)}


# ---- the search --------------------------------------------------------------------------------

@dataclass
class World:
    nodes: tuple           # AssemblyAgent..., InspectorAgent (error correction); shared between worlds until changed
    flight: frozenset      # messages in flight
    timers: frozenset      # (node, token, due)
    placing: frozenset     # (robot, tile) placements in progress
    scans: frozenset       # (node, tiles) scans in progress
    standing: frozenset
    placed: tuple          # (tile, placements) sorted
    now: float = 0.0
    losses: int = 0
    dups: int = 0
    misses: int = 0
    digests: tuple = ()    # each node's canonical state, digested (m3lab.coordinator.modelcheck._digest)
    sent: frozenset = frozenset()   # what the transition into this world sent (not part of the state)


class Violation(AssertionError):
    """A state that breaks a property: the message names it; `trace` is the path to it."""

    def __init__(self, what: str, trace: list[str]) -> None:
        super().__init__(what)
        self.what = what
        self.trace = trace


@dataclass
class Report:
    scenario: str
    k: int
    states: int = 0
    transitions: int = 0
    terminal: int = 0
    max_depth: int = 0
    delivered_types: dict[int, int] = field(default_factory=dict)
    truncated: bool = False
    complete_depth: int | None = None   # with truncated: every execution up to this many events was explored
    slept: int = 0                      # transitions the sleep sets left out (their states are reached otherwise)
    reexpanded: int = 0                 # states reached again with a smaller sleep set, expanded once more
    wall_s: float = 0.0
    by_depth: list[int] = field(default_factory=list)   # states first reached at each depth (the growth)

    def covers(self, *types: MsgType) -> bool:
        return all(self.delivered_types.get(int(t), 0) > 0 for t in types)


_SKIP = {"ctx", "settings", "stats", "n1_of", "root_candidates", "n1", "robots", "me", "now", "version",
         "searched_at_version", "cache_xy", "missing_found", "awards", "builder_of", "order_violations"}


def _sorted(items: list) -> tuple:
    try:
        return tuple(sorted(items))
    except TypeError:  # mixed kinds (None beside ints): any fixed order will do
        return tuple(sorted(items, key=repr))


def _canon(x):
    """A hashable form of an agent's state, equal for equal states (sets and dicts sorted)."""
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, float):
        return round(x, 6)
    if isinstance(x, (list, tuple)):
        return tuple(_canon(v) for v in x)
    if isinstance(x, (set, frozenset)):
        return ("s", _sorted([_canon(v) for v in x]))
    if isinstance(x, dict):
        return ("d", _sorted([(_canon(k), _canon(v)) for k, v in x.items()]))
    d = getattr(x, "__dict__", None)
    if d is None and hasattr(x, "__slots__"):
        d = {s: getattr(x, s) for s in x.__slots__}
    if d is None:
        return repr(x)
    out = [(k, _canon(v)) for k, v in sorted(d.items()) if k not in _SKIP]
    if "version" in d:
        out.append(("searched_now", d["version"] == d.get("searched_at_version")))
    return (type(x).__name__, tuple(out))


def _digest(node) -> bytes:
    """A node's canonical state in 16 bytes (BLAKE2b of its canonical form; a collision, which would
    merge two states, has odds of about n^2 / 2^129 for n states)."""
    return hashlib.blake2b(repr(_canon(node)).encode(), digest_size=16).digest()


#: event kinds whose effect is local to one node (a delivery, a placement ending) and that touch no
#: budget and not the clock: two of them at different nodes commute (the sleep sets' independence)
_LOCAL = ("deliver", "placed")
#: an ack to an assembly robot does not count as touching it (`_settle`); False is stricter
QUIET_ACKS = True


def _target(kind: str, what) -> int:
    return what.dst if kind == "deliver" else what[0]


class _Pickler(pickle.Pickler):
    def __init__(self, f, shared: dict[int, object]) -> None:
        super().__init__(f, protocol=pickle.HIGHEST_PROTOCOL)
        self.shared = shared

    def persistent_id(self, obj):
        return id(obj) if id(obj) in self.shared else None


class _Unpickler(pickle.Unpickler):
    def __init__(self, f, shared: dict[int, object]) -> None:
        super().__init__(f)
        self.shared = shared

    def persistent_load(self, pid):
        return self.shared[pid]


class ModelCheck:
    def __init__(self, scenario: Scenario, k: int = 2, max_states: int = 2_000_000, progress=None,
                 reduce: bool = True) -> None:
        self.progress = progress
        self.reduce = reduce   # sleep sets (False: every transition, for checking the reduction itself)
        self.scenario = scenario
        self.k = k
        self.max_states = max_states
        s = wall(scenario.columns, 2, scenario.prebuilt)
        expected = {t: 4.0 for t in s.tiles} | dict(scenario.expected)
        self.ctx = PlanningContext.of(s, expected)
        plan = scenario.plan()
        plan.order = sequence(self.ctx, plan, scenario.settings.w)
        self.robots = plan.robots
        agents = [AssemblyAgent(r, self.ctx, plan, scenario.n1[r], scenario.settings) for r in range(self.robots)]
        nodes: list = list(agents)
        for a in agents:
            a.n1_of = {r: scenario.n1[r] for r in range(self.robots)}
        if scenario.settings.error_correction:
            vi = InspectorAgent(self.robots, self.robots, self.ctx,
                                InspectorSettings(bid_timeout_s=2.0, rescan_s=1.0, retry=scenario.settings.retry,
                                                  give_up_s=8.0))
            nodes.append(vi)
            for a in agents:
                a.inspector = vi.me
        self.shared = {id(self.ctx): self.ctx, id(self.ctx.structure): self.ctx.structure,
                       id(scenario.settings): scenario.settings}
        if scenario.settings.error_correction:
            self.shared[id(nodes[-1].settings)] = nodes[-1].settings
        nodes = [self._copy(n) for n in nodes]   # one object graph per robot, as on separate robots
        self.start = World(tuple(nodes), frozenset(), frozenset(), frozenset(), frozenset(),
                           frozenset(self.ctx.structure.prebuilt), (), digests=tuple(_digest(n) for n in nodes))
        self.report = Report(scenario.name, k)

    # ---- copying and hashing -------------------------------------------------------------------

    def _copy(self, node):
        buf = io.BytesIO()
        _Pickler(buf, self.shared).dump(node)
        buf.seek(0)
        return _Unpickler(buf, self.shared).load()

    @staticmethod
    def _key(w: World) -> tuple:
        """The state's canonical identity (exact but for the nodes' 16-byte digests): the network is
        a set of messages, the timers a set of (node, token, due)."""
        return (w.digests, w.flight, w.timers, w.placing, w.scans, w.standing, w.placed, round(w.now, 6),
                w.losses, w.dups, w.misses)

    # ---- events --------------------------------------------------------------------------------

    def _events(self, w: World) -> list[tuple[str, object]]:
        """The events that may happen next (acks and starts are never in flight here: `_settle`)."""
        ev: list[tuple[str, object]] = []
        in_flight_keys = {(m.src, m.dst, m.seq) for m in w.flight if m.seq != UNSEQUENCED}
        for m in sorted(w.flight, key=repr):
            ev.append(("deliver", m))
            if w.dups < self.k:
                ev.append(("duplicate", m))
            if w.losses < self.k:
                ev.append(("lose", m))
        quiet = not in_flight_keys
        due = []
        for t in sorted(w.timers, key=repr):
            node, token, _ = t
            if token[0] == "rtx":
                if (node, token[1], token[2]) in in_flight_keys:
                    continue  # its message is still on the way
            elif token[0] != "steal" and not quiet:
                continue  # the other timers are slower than the network: they fire when nothing is on the way
            due.append(t)
        if due:  # the robots' clocks run at one rate: of the timers that may fire, the earliest due fire first
            first = min(t[2] for t in due)
            ev.extend(("timer", t) for t in due if t[2] == first)
        for p in sorted(w.placing):
            ev.append(("placed", p))
            if w.misses < self.scenario.misses:
                ev.append(("missed", p))
        for s in sorted(w.scans):
            ev.append(("scan", s))
        return ev

    def _successors(self, w: World, kind: str, what) -> list[tuple[tuple, World, frozenset]]:
        """Event (kind, what) at w, then every way its acks and starts arrive or are lost:
        (choices, the world after, the nodes it changed), one per way."""
        return list(self._settle(self._apply(w, kind, what), (), frozenset({self._node_of(w, kind, what)})))

    def _settle(self, w: World, choices: tuple, touched: frozenset):
        """Acknowledgements and starts arrive (or are lost, within the budget) before anything else,
        in a fixed order: each way is one successor."""
        pending = sorted((m for m in w.flight if m.type in (MsgType.ACK, MsgType.START)), key=repr)
        if not pending:
            yield choices, w, touched
            return
        m = pending[0]
        # an ack changes an assembly robot's link only (which unacked message its retransmission
        # timer will find gone); the robot decides nothing on it, so it commutes with the robot's
        # other events and does not count as touching it (the slow test checks this: the same
        # states with and without the reduction); a start, or an ack to the scanning robot (which
        # waits for its acks before stopping), does
        quiet = QUIET_ACKS and m.type == MsgType.ACK and isinstance(w.nodes[m.dst], AssemblyAgent)
        yield from self._settle(self._apply(w, "deliver", m), choices + ("d",), touched if quiet else touched | {m.dst})
        if w.losses < self.k:
            yield from self._settle(self._apply(w, "lose", m), choices + ("l",), touched)

    @staticmethod
    def _node_of(w: World, kind: str, what) -> int:
        if kind in ("deliver", "duplicate", "lose"):
            return what.dst
        return what[0] if what is not None else 0

    def _apply(self, w: World, kind: str, what) -> World:
        nodes = list(w.nodes)
        flight, timers, placing, scans = set(w.flight), set(w.timers), set(w.placing), set(w.scans)
        standing, placed = set(w.standing), dict(w.placed)
        now, losses, dups, misses = w.now, w.losses, w.dups, w.misses
        target, event = None, None
        if kind in ("deliver", "duplicate", "lose"):
            if kind != "duplicate":
                flight.discard(what)
            losses += kind == "lose"
            dups += kind == "duplicate"
            if kind != "lose":
                target, event = what.dst, what
                self.report.delivered_types[int(what.type)] = self.report.delivered_types.get(int(what.type), 0) + 1
        elif kind == "timer":
            timers.discard(what)
            now = max(now, what[2])
            target, event = what[0], TimerFired(what[1])
        elif kind in ("placed", "missed"):
            placing.discard(what)
            robot, tile = what
            if kind == "missed":
                misses += 1
            else:
                standing.add(tile)
            target, event = robot, PlacementDone(tile)
        elif kind == "scan":
            scans.discard(what)
            node, tiles = what
            target, event = node, ScanDone(tuple((t, 1 if t in standing else -1) for t in tiles))
        elif kind == "start":
            target, event = 0, StartSignal()
        if target is None:  # a loss: nothing is delivered
            return World(tuple(nodes), frozenset(flight), frozenset(timers), frozenset(placing), frozenset(scans),
                         frozenset(standing), tuple(sorted(placed.items())), now, losses, dups, misses, w.digests,
                         w.sent if what.type in (MsgType.ACK, MsgType.START) else frozenset())
        node = nodes[target] = self._copy(nodes[target])   # copy on write: the others stay shared
        out = node.handle(event, now)
        node.check_invariants()
        for m in out.messages:
            flight.add(m)
        for delay, token in out.timers:
            timers.add((target, token, round(now + delay, 6)))
        for action in out.actions:
            if isinstance(action, Build):
                tile = action.tile
                if any(s not in standing for s in self.ctx.cons_pred[tile]):
                    raise AssertionError(f"robot {target} placed {tile} before its supports stood")
                if any(c not in placed for c in node.forest.children.get(tile, ())
                       if c not in self.ctx.structure.prebuilt):
                    raise AssertionError(f"robot {target} placed {tile} before a tile under it in its tree")
                if tile in standing:
                    raise AssertionError(f"robot {target} placed {tile}, which stands already")
                placed[tile] = placed.get(tile, 0) + 1
                placing.add((target, tile))
            elif isinstance(action, Scan):
                scans.add((target, action.tiles))
        # drop what can no longer matter: timers of stopped nodes, retransmissions already acked
        timers = {t for t in timers if not nodes[t[0]].stopped
                  and not (t[1][0] == "rtx" and (t[1][1], t[1][2]) not in nodes[t[0]].link.unacked)}
        flight = {m for m in flight if not nodes[m.dst].stopped}
        digests = list(w.digests) if w.digests else [_digest(n) for n in nodes]
        digests[target] = _digest(node)
        return World(tuple(nodes), frozenset(flight), frozenset(timers), frozenset(placing), frozenset(scans),
                     frozenset(standing), tuple(sorted(placed.items())), now, losses, dups, misses, tuple(digests),
                     w.sent | frozenset(out.messages) if kind in ("deliver", "lose") and what.type in (
                         MsgType.ACK, MsgType.START) else frozenset(out.messages))

    def _terminal_ok(self, w: World) -> str | None:
        if not all(n.stopped for n in w.nodes):
            return "not every robot stopped: " + ", ".join(str(n.me) for n in w.nodes if not n.stopped)
        missing = set(self.ctx.to_build) - w.standing
        if missing:
            return f"tiles never standing: {sorted(missing)}"
        twice = [t for t, c in w.placed if c > 1 + w.misses]
        if twice:
            return f"tiles placed more than once: {twice}"
        return None

    # ---- the search --------------------------------------------------------------------------

    def run(self) -> Report:
        """The whole search; raises Violation with the event path to the first bad state.

        Breadth first over canonical states, with sleep sets (Godefroid's partial-order
        reduction, with the rule that keeps them sound beside state caching). A transition is an
        event and one way its acks settle (`_successors`): a label (event, choices). After label
        e at state s, a sibling label x already explored at s goes into the sleep set of s.e when
        the two are independent: both local (a delivery or a placement ending), the nodes they
        change disjoint, and each still enabled after the other (the loss budget included); then
        s.e.x = s.x.e, which is reached from s.x. An event whose labels are all asleep is not
        executed; its edges are kept (to s.x's successor by e), so the no-livelock check sees
        every edge. A state reached again with a smaller sleep set is expanded again. Sleep sets
        leave out transitions, never states: the states explored are all the reachable ones.
        """
        t0 = time.perf_counter()
        rep = self.report
        ((_, first, _),) = [x for x in self._successors(self.start, "start", None) if "l" not in x[0]][:1]
        ids = {self._key(first): 0}
        worlds: list[World] = [first]
        parents: list[tuple[int, str]] = [(-1, "start")]
        depth = [0]
        events: list[list | None] = [None]
        child: list[dict] = [{}]      # state -> label -> the state it leads to
        touched: list[dict] = [{}]    # state -> label -> (the nodes it changed, the messages it sent)
        sleep: list[dict] = [{}]      # state -> event -> (labels it must have asleep, {label: (s.x, e)})
        skipped: list[set] = [set()]  # state -> labels left out because they were asleep
        expanded = [False]
        queue = deque([0])
        good_terminals: list[int] = []

        def events_of(sid: int) -> list:
            if events[sid] is None:
                events[sid] = self._events(worlds[sid])
            return events[sid]

        def losses(label: tuple) -> int:
            return label[2].count("l")

        while queue:
            sid = queue.popleft()
            w = worlds[sid]
            evs = events_of(sid)
            if not evs:
                if not expanded[sid]:
                    expanded[sid] = True
                    rep.terminal += 1
                    bad = self._terminal_ok(w)
                    if bad:
                        raise Violation(f"terminal state: {bad}", self._trace(parents, sid))
                    good_terminals.append(sid)
                continue
            expanded[sid] = True
            done = list(child[sid])   # labels explored in an earlier round
            for kind, what in evs:
                e = (kind, what)
                labels_asleep = sleep[sid].get(e)
                asleep_now = labels_asleep[1] if labels_asleep is not None else {}
                if labels_asleep is not None and labels_asleep[0] <= asleep_now.keys():
                    continue   # every way of it is asleep
                if any(lab[:2] == e for lab in child[sid]) and not any(
                        lab[:2] == e and lab not in asleep_now for lab in skipped[sid]):
                    continue   # explored in an earlier round, and nothing of it has woken since
                try:
                    succs = self._successors(w, kind, what)
                except AssertionError as exc:
                    raise Violation(f"after {kind} {what}: {exc}", self._trace(parents, sid)) from exc
                for choices, nxt, nodes_changed in succs:
                    label = (kind, what, choices)
                    if label in child[sid]:
                        continue
                    if label in asleep_now:
                        skipped[sid].add(label)
                        continue
                    skipped[sid].discard(label)
                    rep.transitions += 1
                    key = self._key(nxt)
                    nid = ids.get(key)
                    new = nid is None
                    if new:
                        if len(worlds) >= self.max_states:
                            if not rep.truncated:
                                rep.truncated, rep.complete_depth = True, depth[sid]
                            continue
                        nid = ids[key] = len(worlds)
                        worlds.append(nxt)
                        parents.append((sid, f"{kind} {what} {''.join(choices)}".rstrip()))
                        depth.append(depth[sid] + 1)
                        events.append(None)
                        child.append({})
                        touched.append({})
                        skipped.append(set())
                        expanded.append(False)
                        if self.progress is not None and nid % 10_000 == 0:
                            self.progress(nid, len(queue))
                    child[sid][label] = nid
                    touched[sid][label] = (nodes_changed, nxt.sent)
                    asleep: dict = {}
                    if self.reduce and kind in _LOCAL:
                        nevs = None
                        for x in done:
                            if x[0] not in _LOCAL or touched[sid][x][0] & nodes_changed:
                                continue
                            xs = child[sid][x]
                            if (x[0] == "deliver" and x[1] in nxt.sent) or (kind == "deliver" and what in touched[sid][x][1]):
                                continue   # one sends again the very message the other takes: in a set they do not commute
                            if nevs is None:
                                nevs = set(events_of(nid))
                            if (x[:2] in nevs and worlds[nid].losses + losses(x) <= self.k
                                    and e in set(events_of(xs)) and worlds[xs].losses + losses(label) <= self.k):
                                asleep.setdefault(x[:2], {})[x] = (xs, label)
                        # an event is asleep when every way of it that the budget allows there is
                        asleep = {x: (frozenset(lab for lab in (*child[sid], *skipped[sid]) if lab[:2] == x
                                                and worlds[nid].losses + losses(lab) <= self.k), why)
                                  for x, why in asleep.items()}
                    if new:
                        sleep.append(asleep)
                        queue.append(nid)
                    else:
                        kept = {}
                        for x, (need, why) in sleep[nid].items():
                            if x in asleep:
                                both = {lab: j for lab, j in why.items() if lab in asleep[x][1]}
                                kept[x] = (need, both)
                        if any(len(kept.get(x, (0, {}))[1]) < len(why) for x, (_, why) in sleep[nid].items()):
                            sleep[nid] = kept
                            if expanded[nid]:
                                rep.reexpanded += 1
                                queue.append(nid)   # what is no longer asleep is explored now
                    done.append(label)
        rep.states = len(worlds)
        rep.max_depth = max(depth)
        rep.by_depth = [0] * (rep.max_depth + 1)
        for d in depth:
            rep.by_depth[d] += 1
        if not rep.truncated:
            succ: list[list[int]] = [list(c.values()) for c in child]
            for sid, slept in enumerate(sleep):
                for _, why in slept.values():
                    for label, (xs, e) in why.items():
                        if label not in child[sid]:
                            rep.slept += 1
                            target = child[xs].get(e)   # s.x = (s.x').e, explored from the sibling
                            assert target is not None, f"sleep set: {e} was never explored from state {xs}"
                            succ[sid].append(target)
            stuck = self._cannot_end(succ, good_terminals)
            if stuck is not None:
                raise Violation("a state from which no run ends (a livelock)", self._trace(parents, stuck))
        rep.wall_s = time.perf_counter() - t0
        return rep

    @staticmethod
    def _cannot_end(succ: list[list[int]], good: list[int]) -> int | None:
        """A state from which no good terminal state is reachable, if any."""
        pred: list[list[int]] = [[] for _ in succ]
        for s, ns in enumerate(succ):
            for n in ns:
                pred[n].append(s)
        can = [False] * len(succ)
        todo = list(good)
        for g in good:
            can[g] = True
        while todo:
            n = todo.pop()
            for p in pred[n]:
                if not can[p]:
                    can[p] = True
                    todo.append(p)
        return next((s for s, ok in enumerate(can) if not ok), None)

    @staticmethod
    def _trace(parents: list[tuple[int, str]], sid: int) -> list[str]:
        path = []
        while sid >= 0:
            sid, label = parents[sid]
            path.append(label)
        return path[::-1]


def check(name: str, k: int = 2, max_states: int = 2_000_000, progress=None, reduce: bool = True) -> Report:
    """Model-check one of SCENARIOS with at most k losses and k duplicates."""
    return ModelCheck(SCENARIOS[name], k, max_states, progress, reduce).run()
