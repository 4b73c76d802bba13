"""The signed envelope and the intake, sans I/O: every kind of bad input is rejected, counted and
never raised, and a restarted robot is told from a replay of its old messages."""

from __future__ import annotations

import json
import os
import secrets

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from m3lab.coordinator.auth import (
    MAX_ENVELOPE_BYTES,
    ReplayWindow,
    Signer,
    Verifier,
    load_lab_key,
)
from m3lab.coordinator.intake import (
    ASSEMBLY_ACCEPTS,
    INSPECTOR_ACCEPTS,
    Intake,
    IntakeStats,
    KeySpace,
    MessageCheck,
)
from m3lab.coordinator.messages import Message, MsgType
from m3lab.coordinator.runtime import encode
from m3lab.errors import ConfigError

KEY = bytes(range(32))
RUN = "run1"
KEYS = KeySpace(RUN)
TILES = frozenset(range(27))


def intake(me: int = 1, accepts=ASSEMBLY_ACCEPTS) -> Intake:  # type: ignore[no-untyped-def]
    return Intake(me, KEYS, Verifier(KEY, RUN), MessageCheck(TILES, 4, accepts), IntakeStats())


def sealed(msg: Message, signer: Signer | None = None) -> tuple[str, bytes]:
    signer = signer or Signer(KEY, RUN, msg.src, epoch=1)
    return KEYS.outbox(msg.dst, msg.src), signer.seal(encode(msg))


BUILT = Message(0, 1, MsgType.BUILT, 1, (5,))


def test_a_signed_message_is_accepted_once() -> None:
    door = intake()
    key, payload = sealed(BUILT)
    assert door.accept(key, payload) == BUILT
    assert door.accept(key, payload) is None  # the same envelope again: a replay
    assert door.stats.rejected["replayed"] == 1 and door.stats.accepted == 1


def test_a_retransmission_is_a_new_envelope_and_a_replay_is_not() -> None:
    signer = Signer(KEY, RUN, 0, epoch=1)
    door = intake()
    first = sealed(BUILT, signer)
    again = sealed(BUILT, signer)  # the agent's retransmission: same message, new counter
    assert door.accept(*first) == BUILT and door.accept(*again) == BUILT
    assert door.accept(*first) is None and door.accept(*again) is None


def test_a_restarted_robot_is_told_from_a_replay_of_its_old_messages() -> None:
    door = intake()
    old = sealed(BUILT, Signer(KEY, RUN, 0, epoch=100))
    assert door.accept(*old) == BUILT
    new = sealed(BUILT, Signer(KEY, RUN, 0, epoch=200))  # rebooted: counter from 1 again, later epoch
    assert door.accept(*new) == BUILT
    assert door.accept(*sealed(BUILT, Signer(KEY, RUN, 0, epoch=100))) is None  # old epoch: replay
    assert door.stats.rejected["replayed"] == 1


def test_the_window_accepts_late_arrivals_once_and_refuses_what_fell_out() -> None:
    w = ReplayWindow(size=8)
    for c in (1, 5, 3, 9):
        assert w.check(0, 1, c) is None
        w.accept(0, 1, c)
    assert w.check(0, 1, 3) and w.check(0, 1, 9) and w.check(0, 1, 1)  # seen / seen / out of the window
    assert w.check(0, 1, 4) is None and w.check(0, 1, 10) is None


@pytest.mark.parametrize("case, kind", [
    ("forged", "forged"), ("unsigned", "unsigned"), ("truncated", "truncated"), ("oversized", "oversized"),
    ("other run", "forged"), ("wrong key expression", "forged"), ("not for me", "misaddressed"),
    ("src lies", "spoofed"), ("garbage body", "garbage"), ("tile 999", "unknown_tile"),
    ("robot 7", "unknown_robot"), ("type 42", "wrong_type"), ("type the robot never handles", "wrong_type"),
    ("bad layout", "garbage"), ("bool in data", "garbage"), ("huge int", "garbage"),
])
def test_every_kind_of_bad_input_is_rejected_counted_and_never_raised(case: str, kind: str) -> None:
    door = intake()
    key, good = sealed(BUILT)
    signer = Signer(KEY, RUN, 0, epoch=1)

    def body(d: dict) -> bytes:
        return signer.seal(json.dumps(d).encode())

    base = BUILT.to_dict()
    payload = {
        "forged": Signer(secrets.token_bytes(32), RUN, 0).seal(encode(BUILT)),
        "unsigned": encode(BUILT),
        "truncated": good[:-5],
        "oversized": good + b"\0" * MAX_ENVELOPE_BYTES,
        "other run": Signer(KEY, "run2", 0).seal(encode(BUILT)),
        "wrong key expression": good,
        "not for me": signer.seal(encode(Message(0, 2, MsgType.BUILT, 1, (5,)))),
        "src lies": signer.seal(encode(Message(2, 1, MsgType.BUILT, 1, (5,)))),
        "garbage body": signer.seal(b"\xff{not json"),
        "tile 999": signer.seal(encode(Message(0, 1, MsgType.BUILT, 1, (999,)))),
        "robot 7": signer.seal(encode(Message(0, 1, MsgType.END, 0, (0, 7)))),
        "type 42": body({**base, "type": 42}),
        "type the robot never handles": signer.seal(encode(Message(0, 1, MsgType.BID, 1, (5, 1, 100)))),
        "bad layout": signer.seal(encode(Message(0, 1, MsgType.TRADE_REQUEST, 1, (3, 1, 2)))),
        "bool in data": body({**base, "data": [True]}),
        "huge int": body({**base, "data": [10 ** 30]}),
    }[case]
    if case == "wrong key expression":
        key = KEYS.outbox(1, 2)  # signed by robot 0, published as robot 2
    assert door.accept(key, payload) is None
    assert door.stats.rejected[kind] == 1 and door.stats.accepted == 0, door.stats.rejected


def test_the_forgery_of_issue_14_is_refused() -> None:
    """{"src": 0, "type": 10, "data": [1..27]} published by a process without the key."""
    forged = json.dumps({"src": 0, "dst": 1, "type": 10, "seq": 1, "data": list(range(1, 28))}).encode()
    door = intake()
    assert door.accept(KEYS.outbox(1, 0), forged) is None
    assert door.stats.rejected["unsigned"] == 1


def test_the_inspector_takes_only_its_types() -> None:
    door = intake(me=3, accepts=INSPECTOR_ACCEPTS)
    assert door.accept(*sealed(Message(0, 3, MsgType.PLACED_REPORT, 1, (5,)))) is not None
    assert door.accept(*sealed(Message(1, 3, MsgType.TRADE_REQUEST, 1, (1, 5)))) is None
    assert door.stats.rejected["wrong_type"] == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_raise_and_are_never_accepted(data: bytes) -> None:
    door = intake()
    assert door.accept(KEYS.outbox(1, 0), data) is None
    assert door.stats.rejected_total == 1


def test_flipping_any_bit_of_an_envelope_is_caught() -> None:
    key, good = sealed(Message(0, 1, MsgType.NODES_RECEIVED, 1, (5, -1, 6, 5)))
    for i in range(len(good) * 8):
        bad = bytearray(good)
        bad[i // 8] ^= 1 << (i % 8)
        assert intake().accept(key, bytes(bad)) is None


def test_keys_two_runs_never_mix() -> None:
    assert KeySpace("a").outbox(1, 0) != KeySpace("b").outbox(1, 0)
    assert KeySpace("a").sender_in(KeySpace("b").outbox(1, 0), 1) is None
    with pytest.raises(ConfigError):
        KeySpace("a/*")


def test_the_key_comes_from_a_private_file_or_the_environment(tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert load_lab_key({}) is None
    assert load_lab_key({"M3LAB_LAB_KEY": KEY.hex()}) == KEY
    with pytest.raises(ConfigError, match="at least 32"):
        load_lab_key({"M3LAB_LAB_KEY": "abcd"})
    path = tmp_path / "lab.key"
    path.write_text(KEY.hex() + "\n")
    os.chmod(path, 0o644)
    with pytest.raises(ConfigError, match="readable by others"):
        load_lab_key({"M3LAB_LAB_KEY_FILE": str(path)})
    os.chmod(path, 0o600)
    assert load_lab_key({"M3LAB_LAB_KEY_FILE": str(path)}) == KEY
    with pytest.raises(ConfigError, match="No such file"):
        load_lab_key({"M3LAB_LAB_KEY_FILE": str(tmp_path / "none")})


def test_every_type_a_robot_may_be_sent_has_a_layout_and_passes_the_intake() -> None:
    """Over Zenoh a message with no layout is dropped as a wrong type: the failure types (102
    heartbeats, 17 to 19) must pass, to the robots and to the scanning robot."""
    good = {MsgType.BUILT: (5,), MsgType.TRADE_REQUEST: (1, 5), MsgType.TRADE_ANSWER: (1, 3),
            MsgType.NODES_RECEIVED: (5, -1), MsgType.NODES_LOST: (1, 5), MsgType.SUPPORT_BUILT: (5, 6),
            MsgType.ACK: (1,), MsgType.CONFIRM_REQUEST: (5, 0), MsgType.SPLIT_REQUEST: (0,),
            MsgType.BUILT_LIST: (5, 6), MsgType.PLACED_REPORT: (5,), MsgType.SENSED_PRESENT: (5,),
            MsgType.MISSING: (5, 1), MsgType.BID: (5, 1, 900), MsgType.AWARD: (5, 1, 0), MsgType.COMPLETE: (),
            MsgType.ROBOT_FAILED: (2, 1), MsgType.OWNED: (1, 5, 6), MsgType.CLAIMS_CLOSED: (1,),
            MsgType.START: (), MsgType.END: (0, 2), MsgType.HEARTBEAT: ()}
    assert set(good) == set(MsgType)
    for mtype, data in good.items():
        for me, accepts in ((1, ASSEMBLY_ACCEPTS), (3, INSPECTOR_ACCEPTS)):
            door = intake(me=me, accepts=accepts)
            src = 3 if me == 1 else 0
            got = door.accept(*sealed(Message(src, me, mtype, 1, data)))
            assert (got is not None) == (mtype in accepts), (mtype, me, door.stats.rejected)
    assert MsgType.HEARTBEAT in INSPECTOR_ACCEPTS and MsgType.OWNED in INSPECTOR_ACCEPTS
    assert {MsgType.ROBOT_FAILED, MsgType.CLAIMS_CLOSED, MsgType.HEARTBEAT} <= ASSEMBLY_ACCEPTS
    door = intake()
    assert door.accept(*sealed(Message(3, 1, MsgType.ROBOT_FAILED, 1, (9, 1)))) is None  # robot 9 is not on the team
    assert door.stats.rejected["unknown_robot"] == 1
    door = intake(me=3, accepts=INSPECTOR_ACCEPTS)
    assert door.accept(*sealed(Message(0, 3, MsgType.OWNED, 2, (0, 5)))) is None         # round 0 is no round
    assert door.stats.rejected["garbage"] == 1
