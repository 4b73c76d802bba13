"""An exhaustive model check of the coordination protocol's core, on the real sans-I/O agents.

A breadth-first search over every interleaving of a small team's events, with state hashing:
deliver any message in flight, lose it (at most `k` losses), deliver it and keep a copy (at most
`k` duplicates), fire any pending timer, end any placement in progress (or, with `misses`, have
it leave nothing), answer the scanning robot's scan. The agents are `AssemblyAgent` and
`InspectorAgent` themselves; the search copies them (pickle) and feeds them events, nothing is
reimplemented. After every event each agent's `check_invariants()` runs, and every placement is
checked against the truth (its supports stand, its tree children were placed, no tile is placed
twice but after a miss). Every terminal state (nothing in flight, no timer, nothing placing)
must have every tile standing, placed once but for misses, and every robot stopped; and from
every state explored a terminal state must be reachable (no livelock).

The abstraction, which is what it does not cover:
- Acknowledgements and start broadcasts arrive (or are lost) before anything else happens; a late ack is a
  retransmission the duplicate budget covers.
- Messages in flight are a set: two identical copies in flight are one; a second delivery is a
  duplicate from the budget. A retransmission timer fires only when neither its message nor the
  ack is in flight (no spurious early retransmission beyond the duplicate budget).
- Timers other than retransmission and the kind 3 ask's wait are slower than the network: they
  fire only when no point-to-point message is on the way (a stuck, end or start timer that
  races a delivery is not explored).
- Time: an event happens at the current time; a timer that fires moves the clock to its due
  time if that is later. Timers fire in any order, so a timer may be arbitrarily late, never
  early. Settings that compare times (cooldowns, give-up) therefore see a coarse clock.
- Placements take no particular time: any one may end at any moment.
- The team and the structure are small (3 robots, 8 tiles at most), with hand-made plans that
  make the trade hand-over, the split, the type 6 forwarding and the award reachable; the search
  reports which message types it saw delivered, so a scenario that misses one says so.
- Robot failure, partitions and re-admission are not modelled (issue 12's second half).
"""

from __future__ import annotations

import io
import pickle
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
SCENARIOS = {s.name: s for s in (END, TRADE, SPLIT, AWARD)}


# ---- the search --------------------------------------------------------------------------------

@dataclass
class World:
    nodes: list            # AssemblyAgent..., InspectorAgent (error correction)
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

    def covers(self, *types: MsgType) -> bool:
        return all(self.delivered_types.get(int(t), 0) > 0 for t in types)


_SKIP = {"ctx", "settings", "stats", "n1_of", "root_candidates", "n1", "robots", "me", "now", "version",
         "searched_at_version", "cache_xy", "missing_found", "awards", "builder_of"}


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
    def __init__(self, scenario: Scenario, k: int = 2, max_states: int = 2_000_000, progress=None) -> None:
        self.progress = progress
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
        self.start = World(nodes, frozenset(), frozenset(), frozenset(), frozenset(),
                           frozenset(self.ctx.structure.prebuilt), ())
        self.report = Report(scenario.name, k)

    # ---- copying and hashing -------------------------------------------------------------------

    def _copy(self, nodes: list) -> list:
        buf = io.BytesIO()
        _Pickler(buf, self.shared).dump(nodes)
        buf.seek(0)
        return _Unpickler(buf, self.shared).load()

    def _key(self, w: World) -> int:
        return hash((tuple(_canon(n) for n in w.nodes), w.flight, w.timers, w.placing, w.scans, w.standing,
                     w.placed, round(w.now, 6), w.losses, w.dups, w.misses))

    # ---- events --------------------------------------------------------------------------------

    def _events(self, w: World) -> list[tuple[str, object]]:
        ev: list[tuple[str, object]] = []
        acks_first = sorted((m for m in w.flight if m.type in (MsgType.ACK, MsgType.START)), key=repr)
        if acks_first:  # an ack or a start arrives before anything else happens, unless it is lost
            m = acks_first[0]
            return [("deliver", m)] + ([("lose", m)] if w.losses < self.k else [])
        in_flight_keys = {(m.src, m.dst, m.seq) for m in w.flight if m.seq != UNSEQUENCED}
        acks = {(m.dst, m.src, m.data[0]) for m in w.flight if m.type == MsgType.ACK}
        for m in sorted(w.flight, key=repr):
            ev.append(("deliver", m))
            if w.dups < self.k:
                ev.append(("duplicate", m))
            if w.losses < self.k:
                ev.append(("lose", m))
        quiet = not in_flight_keys
        for t in sorted(w.timers, key=repr):
            node, token, _ = t
            if token[0] == "rtx":
                if (node, token[1], token[2]) in in_flight_keys or (node, token[1], token[2]) in acks:
                    continue  # its message or the ack is still on the way
            elif token[0] != "steal" and not quiet:
                continue  # the other timers are slower than the network: they fire when nothing is on the way
            ev.append(("timer", t))
        for p in sorted(w.placing):
            ev.append(("placed", p))
            if w.misses < self.scenario.misses:
                ev.append(("missed", p))
        for s in sorted(w.scans):
            ev.append(("scan", s))
        return ev

    def _apply(self, w: World, kind: str, what) -> World:
        nodes = self._copy(w.nodes)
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
            return World(nodes, frozenset(flight), frozenset(timers), frozenset(placing), frozenset(scans),
                         frozenset(standing), tuple(sorted(placed.items())), now, losses, dups, misses)
        node = nodes[target]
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
        return World(nodes, frozenset(flight), frozenset(timers), frozenset(placing), frozenset(scans),
                     frozenset(standing), tuple(sorted(placed.items())), now, losses, dups, misses)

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
        """The whole search; raises Violation with the event path to the first bad state."""
        first = self._apply(self.start, "start", None)
        ids = {self._key(first): 0}
        parents: list[tuple[int, str]] = [(-1, "start")]
        succ: list[list[int]] = [[]]
        depth = [0]
        queue = deque([(0, first)])
        good_terminals: list[int] = []
        rep = self.report
        while queue:
            sid, w = queue.popleft()
            events = self._events(w)
            if not events:
                rep.terminal += 1
                bad = self._terminal_ok(w)
                if bad:
                    raise Violation(f"terminal state: {bad}", self._trace(parents, sid))
                good_terminals.append(sid)
                continue
            for kind, what in events:
                try:
                    nxt = self._apply(w, kind, what)
                except AssertionError as exc:
                    raise Violation(f"after {kind} {what}: {exc}", self._trace(parents, sid)) from exc
                rep.transitions += 1
                key = self._key(nxt)
                nid = ids.get(key)
                if nid is None:
                    if len(ids) >= self.max_states:
                        if not rep.truncated:
                            rep.truncated = True
                            rep.complete_depth = depth[sid]
                        continue
                    nid = ids[key] = len(parents)
                    parents.append((sid, f"{kind} {what}"))
                    succ.append([])
                    depth.append(depth[sid] + 1)
                    queue.append((nid, nxt))
                    if self.progress is not None and nid % 10_000 == 0:
                        self.progress(nid, len(queue))
                succ[sid].append(nid)
        rep.states = len(parents)
        rep.max_depth = max(depth)
        if not rep.truncated:
            stuck = self._cannot_end(succ, good_terminals)
            if stuck is not None:
                raise Violation("a state from which no run ends (a livelock)", self._trace(parents, stuck))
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


def check(name: str, k: int = 2, max_states: int = 2_000_000, progress=None) -> Report:
    """Model-check one of SCENARIOS with at most k losses and k duplicates."""
    return ModelCheck(SCENARIOS[name], k, max_states, progress).run()
