"""Reliable point-to-point delivery, sans I/O: sequence numbers, acks, retransmission, dedup.

Every point-to-point message is retransmitted until it is acknowledged, with a timeout that
doubles on each try up to a bound. Receivers acknowledge every copy they get (so a lost ack is
repaired by the next copy) but act on each (src, seq) once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from m3lab.coordinator.messages import Message, MsgType

if TYPE_CHECKING:
    from m3lab.coordinator.agent import Output


@dataclass(frozen=True)
class RetrySettings:
    timeout_s: float = 0.5    # first retransmission timeout
    backoff: float = 2.0      # factor per try
    max_timeout_s: float = 8.0


@dataclass
class LinkStats:
    sent: dict[int, int] = field(default_factory=dict)  # first transmissions, by type
    acks: int = 0
    retransmissions: int = 0
    broadcasts: int = 0
    duplicates_dropped: int = 0


class ReliableLink:
    def __init__(self, me: int, settings: RetrySettings) -> None:
        self.me = me
        self.settings = settings
        self.seq = 0
        self.unacked: dict[int, tuple[Message, int]] = {}   # seq -> (message, tries)
        self.seen: set[tuple[int, int]] = set()
        self.stats = LinkStats()

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def send(self, dst: int, mtype: MsgType, data: tuple[int, ...]) -> tuple[Message, float]:
        """A new message and the delay after which to check for its ack."""
        msg = Message(self.me, dst, mtype, self.next_seq(), data)
        self.unacked[msg.seq] = (msg, 0)
        self.stats.sent[int(mtype)] = self.stats.sent.get(int(mtype), 0) + 1
        return msg, self.settings.timeout_s

    def send_into(self, out: Output, dst: int, mtype: MsgType, data: tuple[int, ...]) -> Message:
        """Send through an agent's Output: the message, and the timer that checks for its ack."""
        msg, delay = self.send(dst, mtype, data)
        out.messages.append(msg)
        out.timers.append((delay, ("rtx", msg.seq)))
        return msg

    def resend_into(self, out: Output, seq: int) -> None:
        """On an ("rtx", seq) timer: the copy to resend and the next check, unless it was acked."""
        due = self.due(seq)
        if due is not None:
            msg, delay = due
            out.messages.append(msg)
            out.timers.append((delay, ("rtx", seq)))

    def ack_for(self, msg: Message) -> Message:
        self.stats.acks += 1
        return Message(self.me, msg.src, MsgType.ACK, self.next_seq(), (msg.seq,))

    def is_duplicate(self, msg: Message) -> bool:
        key = (msg.src, msg.seq)
        if key in self.seen:
            self.stats.duplicates_dropped += 1
            return True
        self.seen.add(key)
        return False

    def acknowledged(self, ack: Message) -> None:
        self.unacked.pop(ack.data[0], None)

    def due(self, seq: int) -> tuple[Message, float] | None:
        """On a retransmission timer: the copy to resend and the next delay, or None if acked."""
        entry = self.unacked.get(seq)
        if entry is None:
            return None
        msg, tries = entry
        tries += 1
        self.unacked[seq] = (msg, tries)
        self.stats.retransmissions += 1
        s = self.settings
        return msg, min(s.timeout_s * s.backoff ** tries, s.max_timeout_s)
