"""Ending (section 3.2.2's end broadcast, type 101): a run always ends.

A robot with nothing left broadcasts the set of robots it knows have finished, and repeats it;
news merges (the set only grows), so the broadcast is idempotent under any order. Once every
robot is known to have finished, a robot forgets every peer (stops resending) and stops after
its grace time; a finished robot that hears nothing new for `end_give_up_s` stops anyway.
The bound this gives is in the README and docs/coordinator.md.
"""

from __future__ import annotations

from m3lab.coordinator.events import Output
from m3lab.coordinator.messages import BROADCAST_END, Message, MsgType


class Ending:
    """Mixin of AssemblyAgent: finishing, the end broadcast, stopping, and sending broadcasts."""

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

    def _on_end(self, msg: Message, now: float, out: Output) -> None:
        theirs = set(msg.data)
        if not theirs <= self.known_finished:
            self.last_end_news = now  # only news resets the give-up clock: repeats of what I know do not
            self.known_finished |= theirs
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out, exclude=msg.src)
        elif self.known_finished > theirs:  # the sender knows less: tell it what I know
            self._direct_broadcast(msg.src, out)
        self._maybe_stop(out)

    def _broadcast(self, mtype: MsgType, flag: int, data: tuple[int, ...], out: Output, exclude: int | None = None) -> None:
        to = self.neighbours()
        if mtype == MsgType.END and self.inspector is not None:
            to.add(self.inspector)  # the scanning robot stops resending to robots that have finished
        for r in sorted(to):
            if r != exclude and r not in self.link.forgotten:
                out.messages.append(self.link.unsequenced(r, mtype, data))

    def _direct_broadcast(self, dst: int, out: Output) -> None:
        out.messages.append(self.link.unsequenced(dst, MsgType.END, tuple(sorted(self.known_finished))))

    def _on_end_timer(self, now: float, out: Output) -> None:
        if self.finished:
            if len(self.known_finished) < self.robots and now - self.last_end_news > self.settings.end_give_up_s:
                self.stopped = True  # nobody has told me anything new for this long: they have all stopped
                self.gave_up = True
                return
            # repeated through the grace time too, for a neighbour (or the scanning robot) still waiting
            self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
            self.end_repeat = min(2 * self.end_repeat, 2 * self.settings.end_repeat_s)
            out.timers.append((self.end_repeat, ("end",)))

    def _on_stop_timer(self, out: Output) -> None:
        # a last word for any neighbour that missed the complete list under loss
        self._broadcast(MsgType.END, BROADCAST_END, tuple(sorted(self.known_finished)), out)
        self.stopped = True
