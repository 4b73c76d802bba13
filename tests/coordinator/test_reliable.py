"""The link's per-sender FIFO: any arrival order, duplicates, restarts and forgotten peers."""

from __future__ import annotations

import random

from hypothesis import given, settings, strategies as st

from m3lab.coordinator.agent import Output
from m3lab.coordinator.messages import Message, MsgType
from m3lab.coordinator.reliable import ReliableLink, RetrySettings


def sent(n: int, src: int = 1, dst: int = 0, epoch: int | None = None) -> list[Message]:
    link = ReliableLink(src, RetrySettings(), epoch)
    return [link.send(dst, MsgType.BUILT, (i,))[0] for i in range(n)]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1), st.floats(0, 1))
def test_any_arrival_order_with_duplicates_is_delivered_once_in_order(n, seed, dup):
    rng = random.Random(seed)
    msgs = sent(n)
    arrivals = msgs + [m for m in msgs if rng.random() < dup]
    rng.shuffle(arrivals)
    rx = ReliableLink(0, RetrySettings())
    got = [m for a in arrivals for m in rx.accept(a)]
    assert got == msgs
    rx.check_invariants()


def test_a_message_ahead_of_a_gap_is_held_until_the_gap_fills():
    m1, m2, m3 = sent(3)
    rx = ReliableLink(0, RetrySettings())
    assert rx.accept(m3) == [] and rx.accept(m2) == []
    assert rx.stats.held_out_of_order == 2
    assert rx.accept(m1) == [m1, m2, m3]
    assert rx.accept(m2) == [] and rx.stats.duplicates_dropped == 1


def test_channels_are_per_sender_and_per_receiver():
    link = ReliableLink(1, RetrySettings())
    a, _ = link.send(0, MsgType.BUILT, (5,))
    b, _ = link.send(2, MsgType.BUILT, (5,))
    c, _ = link.send(0, MsgType.BUILT, (6,))
    assert (a.seq, b.seq, c.seq) == (1, 1, 2)
    rx = ReliableLink(0, RetrySettings())
    assert rx.accept(sent(1, src=3)[0])  # another sender's seq 1 is its own channel
    assert rx.accept(a) == [a]


def test_a_newer_epoch_opens_a_new_channel_and_an_older_one_is_dropped():
    old = sent(3, epoch=1)
    rx = ReliableLink(0, RetrySettings())
    assert [m for x in old for m in rx.accept(x)] == old
    new = sent(2, epoch=2)
    assert rx.accept(new[0]) == [new[0]]          # seq 1 again, but a restart, not a duplicate
    assert rx.accept(old[2]) == []                 # a late copy from before the restart
    assert rx.accept(new[1]) == [new[1]]


def test_envelope_epoch_is_optional_in_the_dict_form():
    m = Message(1, 0, MsgType.BUILT, 3, (7,))
    assert "epoch" not in m.to_dict() and Message.from_dict(m.to_dict()) == m
    e = Message(1, 0, MsgType.BUILT, 3, (7,), epoch=42)
    assert Message.from_dict(e.to_dict()) == e


def test_a_forgotten_peer_gets_no_more_retransmissions_nor_new_messages():
    link = ReliableLink(1, RetrySettings())
    out = Output()
    msg = link.send_into(out, 0, MsgType.BUILT, (5,))
    link.forget(0)
    assert not link.unacked
    again = Output()
    link.resend_into(again, 0, msg.seq)
    link.send_into(again, 0, MsgType.BUILT, (6,))
    assert again.messages == [] and again.timers == [] and link.stats.dropped_to_forgotten == 1
