"""Node trading (section 3.2): a robot below its N1 average asks a neighbour for a subtree.

Type 2 asks for a subtree (head first) to hang under one of my tiles, type 3 answers it, type 4
tells N1 where received tiles hang and type 5 that given tiles have left. The choice of trade
is `m3lab.planning.trades.best_trade` over my model of my N1 neighbours' trees.
"""

from __future__ import annotations

from collections.abc import Iterator

from m3lab.coordinator.events import Output
from m3lab.coordinator.messages import NO_PARENT, Message, MsgType
from m3lab.coordinator.settings import PendingTrade
from m3lab.planning.sequence import heap_priority
from m3lab.planning.trades import best_trade


class Trading:
    """Mixin of AssemblyAgent: proposing, answering and carrying out trades (types 2 to 5)."""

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

    def _on_trade_request(self, msg: Message, now: float, out: Output) -> None:
        k = msg.data[0]
        tiles = msg.data[1:1 + k]
        head = tiles[0]
        f = self.forest
        ok = (
            self.settings.trading
            and not self.trades_held  # a failed robot's tiles are being found: nothing moves meanwhile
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
