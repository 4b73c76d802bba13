"""Error correction beside node trading: how a tile found missing leaves the trees.

The rule that lets section 3.5's auction and section 3.2's trading run together: **a tile
that has been found missing stands alone.** When the scanning robot's type 13 arrives, every
robot cuts the tile out of its model's trees: it gets no owner (it is up for auction), no
parent, and the tiles that hung under it hang under nothing (they are placed whenever their
supports stand; a tree edge orders placements, it is not a support). The award (type 15)
gives it to the winner as a tree of its own, and from then on it is *correction work*:

- it is never traded, split off or handed over by a kind 3 ask (a trade or split names
  subtrees by their tiles; a tile whose ownership an auction decides would otherwise be moved
  by two protocols at once, which is how a split once carried another robot's tile and it was
  built twice);
- nothing is hung under it (it is no trade's attach point), so it never waits on anyone;
- news from before the miss about where it hangs (a late type 4 or 5 naming it) is stale.

Every robot hears types 13 and 15 from the scanning robot, in its order (per-sender FIFO),
so every model agrees on this without one more message.
"""

from __future__ import annotations

from dataclasses import dataclass

from m3lab.coordinator.events import Build, Output
from m3lab.coordinator.messages import LOOK_AGAIN, Message, MsgType
from m3lab.planning.forest import Forest


def detach(forest: Forest, tile: int) -> int | None:
    """Cut `tile` out of every tree in `forest`: no owner, no parent, no children.
    Returns its old parent, whose count of waiting children changes."""
    parent = forest.parent.get(tile)
    forest.prune_children(tile, set())
    forest.assign(tile, None, None)
    return parent


# ---- the check before placing ---------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Check:
    """Action: look at the spot of `tile` before placing it (the robot's own short look, not
    the scanning robot's patrol), and answer with Checked.

    A robot makes it before every rebuild (a false "missing" must never put a second tile onto
    a standing one) and, with `AgentSettings.check_before_placing`, before every placement (a
    support taken away since the scanning robot last saw it). A robot whose sensors cannot see a
    spot above the floor (an M3 robot's laser scans one plane) sets
    `AgentSettings.look_before_rebuild` off and rebuilds on the scanning robot's word."""

    tile: int


@dataclass(frozen=True, slots=True)
class Checked:
    """The check's answer: whether `tile` already stands, and which of its supports do not."""

    tile: int
    standing: bool
    missing_supports: tuple[int, ...] = ()


@dataclass
class CheckStats:
    """How often the checks before placing fired: what they cost and what they caught."""

    made: int = 0
    found_standing: int = 0          # a rebuild found its tile standing (a false "missing")
    found_support_missing: int = 0   # a placement found a support gone



# ---- the agent's side of section 3.5 -------------------------------------------------------

class ErrorCorrection:
    """Mixin of AssemblyAgent: sightings, misses, bids, awards and the look before placing."""

    def _begin(self, tile: int, out: Output) -> None:
        self.building = tile
        rebuild = tile in self.auction_round and self.settings.look_before_rebuild
        if self.settings.error_correction and (rebuild or self.settings.check_before_placing):
            self.checking = tile  # a rebuild (or, with check_before_placing, any placement) looks first
            self.checks.made += 1
            out.actions.append(Check(tile))
        else:
            self._build(tile, out)

    def _build(self, tile: int, out: Output) -> None:
        """Action: place `tile`. A tile of my tree under it not yet built is counted (the order
        check the simulator makes against the truth, made here from what I know: never, by design)."""
        if any(c not in self.forest.built for c in self.forest.children.get(tile, ())):
            self.order_violations += 1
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
            self._build(tile, out)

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
