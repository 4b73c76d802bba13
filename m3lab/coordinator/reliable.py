"""Reliable, in-order point-to-point delivery, sans I/O: per-channel sequence numbers, acks,
retransmission, dedup and reordering (the invariant is in ORDERING.md beside this module).

Every ordered pair (sender, receiver) is a channel with its own sequence numbers 1, 2, 3, ...
A message is retransmitted until it is acknowledged, with a timeout that doubles on each try up
to a bound. The receiver acknowledges every copy it gets (so a lost ack is repaired by the next
copy), holds a message that arrives ahead of a gap, and hands the agent each channel's messages
exactly once and in the order they were sent, as TCP does per connection. Acknowledgements and
the start and end broadcasts are outside the channels (sequence number 0): they are repeated,
not retransmitted, and their handlers are idempotent.

A sender stops retransmitting to a peer it `forget`s (a peer that has ended, left or been
declared failed); what it sends to that peer afterwards is dropped. A sender's boot epoch, when
it stamps one, lets a receiver tell a restarted sender's channel (seq back at 1) from duplicates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from m3lab.coordinator.messages import UNSEQUENCED, Message, MsgType

if TYPE_CHECKING:
    from m3lab.coordinator.agent import Output


@dataclass(frozen=True)
class RetrySettings:
    timeout_s: float = 0.25   # first retransmission timeout (docs/coordinator.md: 0.5 s cost Ex. 3 0.016-0.031 of makespan / LB under loss)
    backoff: float = 2.0      # factor per try
    max_timeout_s: float = 8.0


@dataclass
class LinkStats:
    sent: dict[int, int] = field(default_factory=dict)  # first transmissions, by type
    acks: int = 0
    retransmissions: int = 0
    broadcasts: int = 0
    duplicates_dropped: int = 0
    held_out_of_order: int = 0   # arrivals ahead of a gap, held until the gap was filled
    dropped_to_forgotten: int = 0


class ReliableLink:
    def __init__(self, me: int, settings: RetrySettings, epoch: int | None = None) -> None:
        self.me = me
        self.settings = settings
        self.epoch = epoch
        self.next_out: dict[int, int] = {}                        # dst -> last seq sent on that channel
        self.unacked: dict[tuple[int, int], tuple[Message, int]] = {}   # (dst, seq) -> (message, tries)
        self.delivered_upto: dict[int, int] = {}                  # src -> every seq up to this was delivered
        self.held: dict[int, dict[int, Message]] = {}             # src -> seq -> message ahead of a gap
        self.peer_epoch: dict[int, int] = {}
        self.forgotten: set[int] = set()
        self.stats = LinkStats()

    # ---- sending ---------------------------------------------------------------------------

    def send(self, dst: int, mtype: MsgType, data: tuple[int, ...]) -> tuple[Message, float]:
        """A new message on the channel to `dst` and the delay after which to check for its ack."""
        seq = self.next_out.get(dst, 0) + 1
        self.next_out[dst] = seq
        msg = Message(self.me, dst, mtype, seq, data, self.epoch)
        self.stats.sent[int(mtype)] = self.stats.sent.get(int(mtype), 0) + 1
        if dst not in self.forgotten:
            self.unacked[(dst, seq)] = (msg, 0)
        return msg, self.settings.timeout_s

    def send_into(self, out: Output, dst: int, mtype: MsgType, data: tuple[int, ...]) -> Message:
        """Send through an agent's Output: the message, and the timer that checks for its ack."""
        msg, delay = self.send(dst, mtype, data)
        if dst in self.forgotten:
            self.stats.dropped_to_forgotten += 1
            return msg
        out.messages.append(msg)
        out.timers.append((delay, ("rtx", dst, msg.seq)))
        return msg

    def resend_into(self, out: Output, dst: int, seq: int) -> None:
        """On an ("rtx", dst, seq) timer: the copy to resend and the next check, unless it was acked."""
        due = self.due(dst, seq)
        if due is not None:
            msg, delay = due
            out.messages.append(msg)
            out.timers.append((delay, ("rtx", dst, seq)))

    def unsequenced(self, dst: int, mtype: MsgType, data: tuple[int, ...]) -> Message:
        """A message outside the channels: a broadcast's copy to `dst` (repeated, never retransmitted)."""
        self.stats.broadcasts += 1
        return Message(self.me, dst, mtype, UNSEQUENCED, data, self.epoch)

    def ack_for(self, msg: Message) -> Message:
        self.stats.acks += 1
        return Message(self.me, msg.src, MsgType.ACK, UNSEQUENCED, (msg.seq,), self.epoch)

    def acknowledged(self, ack: Message) -> None:
        self.unacked.pop((ack.src, ack.data[0]), None)

    def due(self, dst: int, seq: int) -> tuple[Message, float] | None:
        """On a retransmission timer: the copy to resend and the next delay, or None if acked."""
        entry = self.unacked.get((dst, seq))
        if entry is None:
            return None
        msg, tries = entry
        tries += 1
        self.unacked[(dst, seq)] = (msg, tries)
        self.stats.retransmissions += 1
        s = self.settings
        return msg, min(s.timeout_s * s.backoff ** tries, s.max_timeout_s)

    def forget(self, peer: int) -> None:
        """Stop retransmitting to `peer` and drop whatever is sent to it from now on: it has ended,
        left, or been declared failed."""
        self.forgotten.add(peer)
        for key in [k for k in self.unacked if k[0] == peer]:
            del self.unacked[key]

    def unacked_to(self) -> set[int]:
        """The peers that still owe me an acknowledgement."""
        return {dst for dst, _ in self.unacked}

    # ---- receiving -------------------------------------------------------------------------

    def accept(self, msg: Message) -> list[Message]:
        """A sequenced message as it arrived (acknowledge it regardless): the messages of its
        channel now deliverable, in order, each once; empty for a duplicate or one ahead of a gap."""
        src = msg.src
        if msg.epoch is not None and msg.epoch != self.peer_epoch.get(src, msg.epoch):
            if msg.epoch < self.peer_epoch[src]:
                self.stats.duplicates_dropped += 1
                return []  # from before the sender's restart
            self.delivered_upto.pop(src, None)  # the sender restarted: a new channel from seq 1
            self.held.pop(src, None)
        if msg.epoch is not None:
            self.peer_epoch[src] = msg.epoch
        upto = self.delivered_upto.get(src, 0)
        held = self.held.setdefault(src, {})
        if msg.seq <= upto or msg.seq in held:
            self.stats.duplicates_dropped += 1
            return []
        if msg.seq != upto + 1:
            held[msg.seq] = msg
            self.stats.held_out_of_order += 1
            return []
        ready = [msg]
        upto = msg.seq
        while upto + 1 in held:
            upto += 1
            ready.append(held.pop(upto))
        self.delivered_upto[src] = upto
        return ready

    def check_invariants(self) -> None:
        """Raise AssertionError when the link's own state is inconsistent."""
        for src, held in self.held.items():
            upto = self.delivered_upto.get(src, 0)
            assert all(s > upto + 1 for s in held), f"link {self.me}: held a deliverable message from {src}"
        for (dst, seq), (msg, tries) in self.unacked.items():
            assert msg.dst == dst and msg.seq == seq and tries >= 0 and dst not in self.forgotten
            assert seq <= self.next_out.get(dst, 0)
