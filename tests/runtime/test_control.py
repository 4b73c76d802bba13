"""The control channel's records: sealed, opened, and refused when forged, replayed or malformed."""

import pytest

from m3lab.coordinator.auth import Rejected
from m3lab.planning.plan import Plan
from m3lab.runtime.control import (ESTOP_SENDER, OPERATOR_SENDER, Assign, ControlKeys, ControlOpener, ControlSealer,
                                   Estop, Start, Status, Stop, plan_from_json, plan_to_json)

KEY = b"k" * 32
COMMANDS = (Assign, Start, Stop)


def test_a_sealed_command_opens_once_and_its_replay_is_refused():
    sealer, opener = ControlSealer(KEY, OPERATOR_SENDER), ControlOpener(KEY)
    payload = sealer.seal(Start(run_id="r1"))
    assert opener.open(payload, COMMANDS, (OPERATOR_SENDER,)) == Start(run_id="r1")
    with pytest.raises(Rejected) as err:
        opener.open(payload, COMMANDS, (OPERATOR_SENDER,))
    assert err.value.kind == "replayed"
    assert opener.accepted == 1 and opener.rejected == {"replayed": 1}


def test_forged_wrong_sender_wrong_kind_and_garbage_are_refused():
    opener = ControlOpener(KEY)
    cases = [
        (ControlSealer(b"x" * 32, OPERATOR_SENDER).seal(Stop(run_id="r")), "forged"),    # another key
        (ControlSealer(KEY, 3).seal(Stop(run_id="r")), "forged"),                       # a robot posing as operator
        (ControlSealer(KEY, OPERATOR_SENDER).seal(Estop()), "not_allowed"),              # estop on the cmd key
        (b'{"kind": "stop", "run_id": "r"}', "unsigned"),
    ]
    for payload, kind in cases:
        with pytest.raises(Rejected) as err:
            opener.open(payload, COMMANDS, (OPERATOR_SENDER,))
        assert err.value.kind == kind
    assert opener.accepted == 0


def test_a_record_with_an_unknown_field_or_nan_is_garbage():
    from m3lab.coordinator.auth import Signer
    from m3lab.runtime.control import CONTROL_CONTEXT

    signer = Signer(KEY, CONTROL_CONTEXT, 0)
    opener = ControlOpener(KEY)
    for body in (b'{"kind":"status","robot":"1","state":"idle","speed":3}',
                 b'{"kind":"status","robot":"1","state":"idle","battery_v":NaN}',
                 b'{"kind":"status","robot":"1","state":"flying"}'):
        with pytest.raises(Rejected) as err:
            opener.open(signer.seal(body), (Status,))
        assert err.value.kind == "garbage"


def test_two_estop_processes_are_not_replays_of_each_other():
    opener = ControlOpener(KEY)
    first = ControlSealer(KEY, ESTOP_SENDER, epoch=10).seal(Estop(reason="a"))
    second = ControlSealer(KEY, ESTOP_SENDER, epoch=11).seal(Estop(reason="b"))
    assert opener.open(first, (Estop,)).reason == "a"
    assert opener.open(second, (Estop,)).reason == "b"


def test_plan_round_trip_and_keys():
    plan = Plan(roots=[3, 7], owner={1: 0, 3: 0, 7: 1}, parent={1: 3, 3: None, 7: None}, order={0: [1, 3], 1: [7]})
    assert plan_from_json(plan_to_json(plan)) == plan
    with pytest.raises(Rejected):
        plan_from_json({"roots": "x"})
    keys = ControlKeys("lab1")
    assert keys.cmd("m3-1") == "lab1/control/robot/m3-1/cmd"
    assert keys.robot_in(keys.status("m3-1")) == "m3-1"
    with pytest.raises(Exception):
        keys.cmd("a/b")
