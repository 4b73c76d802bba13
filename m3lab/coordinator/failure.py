"""Robot failure: heartbeats, silence, and what a robot declared failed leaves behind, sans I/O.

Every assembly robot sends a heartbeat (outside the channels, never acknowledged) to every
other robot it has not declared failed and to the scanning robot every `heartbeat_s` (not only
to its N1 neighbours: after a re-link, a robot may watch one that does not know it is watched);
any message from a peer counts as news of it too. A robot watches its N1 neighbours (the
scanning robot watches every robot); a watched peer silent for `failure_after_s` is declared
failed:

- the assembly robots that watch it (its N1 neighbours) stop sending to it
  (`ReliableLink.forget`), count it as finished for the end broadcast (it needs nothing more,
  and the team must still end), and re-link the ring of N1 neighbours: its two neighbours
  become each other's, so trading and placement news still reach every robot;
- the scanning robot (which watches every robot) stops sending to it, counts it as not
  bidding, and auctions every tile the robot owned that is not seen standing (section 3.5's
  auction: the scanning robot knows each tile's owner from the plan and its own awards, which
  is exact without trading). The tile it had in hand is one of them: it was never reported, so
  no robot builds on it before a rebuild of it is scanned and seen, and whoever rebuilds looks
  first (`correction.Check`), so a placement the robot made but could not report is found
  standing, not placed twice.

With node trading the scanning robot does not know who owns what (a trade does not tell it), so
the survivors say (types 17 to 19): on declaring robot R failed it tells every live robot
(type 17, `ROBOT_FAILED` (R, round)); each adopts the declaration (forgets R, re-links), holds
its trades and splits (asks none, refuses those asked of it) and, once no request of its own is
out (so no tile is on its way to it), answers with its unbuilt tiles (type 18, `OWNED`). Every
placement report a robot sent before goes first on the same channel. With every live robot's
answer in, R's tiles are exactly the tiles not standing, not reported, not up for auction and
claimed by nobody: a tile R gave away whose hand-over was lost, or that R was given, is
claimed by whoever holds it and by nobody else. The scanning robot tells everyone that
trading may go on (type 19, `CLAIMS_CLOSED`) and auctions R's tiles as above. A robot's new N1
neighbours after a re-link are sent its unbuilt tiles and where they hang (type 4), so that
their models of its tree, the ones trades are chosen from, are exact again.

A robot declared failed places nothing. A live robot declared failed (a silence longer than
`failure_after_s`, a partition) is not re-admitted: the scanning robot answers anything it
hears from it with an unsequenced type 17 naming it, and a robot that gets one naming itself
stops at once (`AssemblyAgent.declared_failed_me`). Its tiles have gone to auction, so a
partition that outlasts the detection builds nothing twice but the tile it was placing at that
moment (whose rebuild's look finds it standing if it is already in place). Re-admission would
need a new boot epoch on both sides and no tiles to start with; it is not built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.coordinator.events import Output
from m3lab.coordinator.messages import BROADCAST_END, NO_PARENT, UNSEQUENCED, Message, MsgType


@dataclass(frozen=True)
class FailureSettings:
    heartbeat_s: float = 2.0        # each robot's heartbeat period
    failure_after_s: float = 30.0   # a watched peer silent this long is declared failed (15 heartbeats: see docs/failures.md)
    heartbeats: bool = True         # False: no heartbeats; the transport reports a peer gone (PeerLost, Zenoh liveliness)


@dataclass
class FailureDetector:
    """Who I watch, when I last heard of each, and whom I have declared failed (and when)."""

    me: int
    watched: set[int]
    settings: FailureSettings
    last_heard: dict[int, float] = field(default_factory=dict)
    declared: dict[int, float] = field(default_factory=dict)   # peer -> when I declared it failed
    heartbeats_sent: int = 0

    def heard(self, peer: int, now: float) -> None:
        if peer in self.watched:
            self.last_heard[peer] = now

    def watch(self, peers: set[int], now: float) -> None:
        """Start watching new peers (a re-linked ring), counting from now."""
        for p in peers - self.watched - set(self.declared):
            self.watched.add(p)
            self.last_heard[p] = now

    def beat(self, to: set[int], now: float) -> list[Message]:
        """This period's heartbeats, to `to`."""
        beats = [Message(self.me, dst, MsgType.HEARTBEAT, UNSEQUENCED, ()) for dst in sorted(to)]
        self.heartbeats_sent += len(beats)
        return beats

    def declare(self, peer: int, now: float) -> None:
        """Declare `peer` failed on another robot's word (the scanning robot's type 17)."""
        self.watched.discard(peer)
        self.declared.setdefault(peer, now)

    def silent(self, now: float) -> list[int]:
        """The watched peers silent for `failure_after_s`, now declared failed."""
        gone = [p for p in sorted(self.watched)
                if now - self.last_heard.get(p, 0.0) >= self.settings.failure_after_s]
        for p in gone:
            self.watched.discard(p)
            self.declared[p] = now
        return gone


def relinked_ring(n1: tuple[int, ...], failed: int, me: int, n1_of: dict[int, tuple[int, ...]],
                  dead: set[int]) -> tuple[int, ...]:
    """My N1 neighbours once `failed` is gone: its other live neighbours (walking past
    neighbours also gone) take its place, so the ring stays connected."""
    keep = [r for r in n1 if r != failed]
    seen, frontier = {failed}, [failed]
    while frontier:
        r = frontier.pop()
        for q in n1_of.get(r, ()):
            if q in seen:
                continue
            seen.add(q)
            if q in dead:
                frontier.append(q)
            elif q != me and q not in keep:
                keep.append(q)
    return tuple(keep)


class FailureHandling:
    """Mixin of AssemblyAgent: heartbeats, and what a robot does when it declares a peer failed."""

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

    def _on_peer_lost(self, peer: int, now: float, out: Output) -> None:
        """The transport's word that an assembly robot is gone (`PeerLost`): declared failed now."""
        if self.detector is not None and peer != self.me and 0 <= peer < self.robots and peer not in self.detector.declared:
            self.detector.declare(peer, now)
            self._declare_failed(peer, now, out)

    def _declare_failed(self, peer: int, now: float, out: Output) -> None:
        """A neighbour silent too long: stop sending to it, count it as finished (it needs
        nothing more, and the team must end), and re-link the N1 ring around it. Its tiles are the
        scanning robot's to auction. A trade or split asked of it will never be answered."""
        assert self.detector is not None
        self.link.forget(peer)
        self.known_finished.add(peer)
        # only its neighbours re-link around it (the scanning robot's word reaches every robot)
        ring = relinked_ring(self.n1, peer, self.me, self.n1_of, set(self.detector.declared)) if peer in self.n1 \
            else self.n1
        new = [r for r in ring if r not in self.n1]
        for r in ring:
            self.untold.setdefault(r, [])
        self.untold.pop(peer, None)
        self.n1 = ring
        self.n1_of[self.me] = ring
        self.detector.watch(set(ring), now)
        self.version += 1
        if self.pending is not None and self.pending.trade.giver == peer:
            self.pending = None
        if self.pending_split is not None and self.pending_split[1] == peer:
            self.pending_split = None
            self.urgent_ask = None
        if self.settings.trading:
            for r in new:
                self._show_tree(r, out)
        if self.finished:
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
        self._maybe_stop(out)

    def _show_tree(self, robot: int, out: Output) -> None:
        """Type 4 to a new N1 neighbour: my unbuilt tiles and where they hang, root first (its
        model of my tree is the preplan's; trades are chosen from it)."""
        f = self.forest
        root = f.roots[self.me]
        tiles = sorted(self.own_unbuilt, key=lambda t: (t != root, t))
        if not tiles:
            return
        pairs: list[int] = []
        for t in tiles:
            p = f.parent.get(t)
            pairs += [t, NO_PARENT if p is None else p]
        self._tell_built(robot, out)
        self._send(robot, MsgType.NODES_RECEIVED, tuple(pairs), out)

    # ---- the hand-over of a failed robot's tiles, with trading (types 17 to 19) ----------------

    def _on_robot_failed(self, msg: Message, now: float, out: Output) -> None:
        """Type 17 from the scanning robot: adopt its declaration, hold my trades, and answer
        with my unbuilt tiles once nothing is on its way to me (`_maybe_claim`)."""
        peer, rnd = msg.data
        self._on_peer_lost(peer, now, out)
        self.trades_held = max(self.trades_held, rnd)
        self.claim_due = rnd

    def _on_claims_closed(self, msg: Message, now: float, out: Output) -> None:
        if msg.data[0] >= self.trades_held:
            self.trades_held = 0
            self.version += 1  # a trade search may find something again

    def _maybe_claim(self, out: Output) -> None:
        """Send type 18 once no trade or split of mine is out: a tile given to me is then mine."""
        if self.claim_due is None or self.pending is not None or self.pending_split is not None:
            return
        if self.inspector is not None:
            self._send(self.inspector, MsgType.OWNED, (self.claim_due, *self.own_unbuilt), out)
        self.claim_due = None

    def _told_declared_failed(self, msg: Message) -> bool:
        """An unsequenced type 17 naming me, from the scanning robot: I was declared failed (a
        silence it took for a failure); my tiles have gone to auction, so I stop placing."""
        if msg.type == MsgType.ROBOT_FAILED and msg.src == self.inspector and msg.data[:1] == (self.me,):
            self.declared_failed_me = True
            self.stopped = True
            return True
        return False


def parse_failures(text: str, ids, flag: str = "--fail") -> dict[int, float]:
    """`R@T[,R@T...]`: assembly robot R (its id) goes silent at simulated time T (s).
    Returns robot index -> T; a ConfigError names what is wrong and where."""
    import math

    from m3lab.errors import ConfigError

    failures: dict[int, float] = {}
    for part in (p.strip() for p in text.split(",")) if text.strip() else ():
        robot, at, when = part.partition("@")
        if not at or not robot.strip() or not when.strip():
            raise ConfigError(f"{flag} {part!r}: expected ROBOT@T, like 2@120")
        index = ids.index(robot.strip(), flag)
        if index >= len(ids.assembly):
            raise ConfigError(f"{flag} {part!r}: the scanning robot's failure is not handled (out of scope); "
                              "name an assembly robot")
        try:
            t = float(when)
        except ValueError:
            raise ConfigError(f"{flag} {part!r}: {when!r} is not a time in seconds") from None
        if not math.isfinite(t) or t < 0:
            raise ConfigError(f"{flag} {part!r}: the time must be a finite number of seconds >= 0")
        if index in failures:
            raise ConfigError(f"{flag} {part!r}: robot {robot.strip()} is named twice")
        failures[index] = t
    if failures and len(failures) >= len(ids.assembly):
        raise ConfigError(f"{flag} {text!r}: at least one assembly robot must survive to build")
    return failures
