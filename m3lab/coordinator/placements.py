"""The agent's own tree and the placements it hears of (sections 3.2.1 and 3.2.2, types 1, 6, 8, 10).

A robot keeps, for every unbuilt tile of its own, the counts of its unbuilt tree children and
unbuilt supports, and a min-heap of its ready tiles (both counts zero) by priority
P = d_ci - c_ki + w * t_si. A placement, its own or a neighbour's, brings those counts down;
type 1 and m3lab's type 10 tell N1 of placements, type 6 tells the owner of a tile it supports
outside N1, and type 8 asks whether a support long awaited has been built.
"""

from __future__ import annotations

import heapq

from m3lab.coordinator.events import Output
from m3lab.coordinator.messages import Message, MsgType
from m3lab.planning.sequence import heap_priority


class PlacementNews:
    """Mixin of AssemblyAgent: counters of my tiles, and placements told and heard."""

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

    def _peek_ready(self) -> int | None:
        while self.heap:
            _, t = self.heap[0]
            if self._is_ready(t):
                return t
            heapq.heappop(self.heap)
        return None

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

    def _arm_stuck_timer(self, out: Output) -> None:
        if not self.stuck_timer_set:
            self.stuck_timer_set = True
            out.timers.append((self.settings.stuck_after_s, ("stuck",)))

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
