"""The operator's channel to the robot processes, sans I/O: key expressions, records, sealing.

A robot process (`m3lab robot`) starts before any run exists, and `m3lab stop` / `m3lab estop`
must reach it whatever run it is in, so control keys carry the lab's prefix but no run id, and
their envelopes are sealed under the context `control` instead of a run id (the agents' own
messages stay under `<prefix>/<run id>/robot/...`, m3lab.coordinator.intake.KeySpace):

    <prefix>/control/robot/<id>/cmd      operator -> robot    Assign, Start, Stop, Resume
    <prefix>/control/robot/<id>/status   robot -> everyone    Status, on each change and every STATUS_PERIOD_S
    <prefix>/control/robot/<id>/event    robot -> operator    Event: what the run log records, as it happens
    <prefix>/control/robot/<id>/alive    robot's Zenoh liveliness token while its process runs
    <prefix>/control/robot/<id>/zone     robot -> robot       ZoneRequest, ZoneReply (m3lab.runtime.zones)
    <prefix>/control/estop               anyone with the key  Estop (every robot listens)

`<id>` is the robot's id in the lab file. A robot signs as its internal index (RobotIds: the
assembly robots as listed, then the scanning robot), the operator as OPERATOR_SENDER and an
`m3lab estop` process as ESTOP_SENDER; each process has its own boot epoch, so a later estop is
never taken for a replay of an earlier one. Nothing is acted on before `ControlOpener.open`
has checked its signature, freshness, size and shape.
"""

from __future__ import annotations

from typing import Literal

import msgspec

from m3lab.coordinator.auth import Rejected, Signer, Verifier, check_key_chunk
from m3lab.schema.types import Finite, NonNegativeInt, TileId

CONTROL_CONTEXT = "control"      # the envelopes' run id for control records: they outlive runs
OPERATOR_SENDER = 0xFFFE         # `m3lab run`, `m3lab stop`
ESTOP_SENDER = 0xFFFD            # `m3lab estop`, from any machine that holds the lab key
STATUS_PERIOD_S = 1.0            # a robot's status at least this often, changed or not
MAX_CONTROL_BYTES = 1 << 20      # an Assign carries a plan and a structure file: up to ~1 MiB

RobotState = Literal["idle", "assigned", "running", "stopping", "parked", "estopped", "done", "failed"]


class ControlKeys:
    """The key expressions of the control channel of one lab (its prefix)."""

    def __init__(self, prefix: str = "m3lab") -> None:
        self.prefix = check_key_chunk(prefix, "the lab's key prefix")

    def _robot(self, robot: str) -> str:
        return f"{self.prefix}/control/robot/{check_key_chunk(robot, 'a robot id')}"

    def cmd(self, robot: str) -> str:
        return self._robot(robot) + "/cmd"

    def status(self, robot: str) -> str:
        return self._robot(robot) + "/status"

    def event(self, robot: str) -> str:
        return self._robot(robot) + "/event"

    def alive(self, robot: str) -> str:
        return self._robot(robot) + "/alive"

    def zone(self, robot: str) -> str:
        return self._robot(robot) + "/zone"

    def all_status(self) -> str:
        return f"{self.prefix}/control/robot/*/status"

    def all_events(self) -> str:
        return f"{self.prefix}/control/robot/*/event"

    def all_alive(self) -> str:
        return f"{self.prefix}/control/robot/*/alive"

    def estop(self) -> str:
        return f"{self.prefix}/control/estop"

    def robot_in(self, key: str) -> str | None:
        """The robot id a control key names (`.../robot/<id>/...`), or None."""
        head = f"{self.prefix}/control/robot/"
        if not key.startswith(head):
            return None
        robot, _, _ = key[len(head):].partition("/")
        return robot or None


class Record(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True, tag_field="kind"):
    """A control record; `kind` tells which."""


class Assign(Record, tag="assign"):
    """The operator hands a robot its part of a run: the structure, the plan, the method.

    `plan` is m3lab.planning.plan.Plan as JSON (roots, owner, parent, order, with tile ids as
    strings); `structure` the structure file's text, so every robot builds the same one (empty
    for a generated structure, `cube:N`: then `structure_name` names it). With `resume`, the
    tiles in `built` stand already: the robots treat them as placed beforehand (the plan is
    made for what is left)."""

    run_id: str
    robots: list[str]                # the run's robot ids in the internal order
    structure_name: str
    structure: str
    plan: dict
    method: str = "m3lab"
    resume: bool = False             # tiles already standing are in `built`
    built: list[TileId] = []
    # the method's options of `m3lab run` (m3lab.cli.method_args): None keeps the method's own
    split: bool | None = None
    built_batch: NonNegativeInt | None = None
    no_trading: bool = False


class Start(Record, tag="start"):
    run_id: str


class Stop(Record, tag="stop"):
    """Finish the placement in hand, then drive to the park pose."""

    run_id: str


class Estop(Record, tag="estop"):
    """Stop the wheels now; the arm holds with the gripper closed. Any run, any state."""

    reason: str = ""


class Status(Record, tag="status"):
    robot: str
    state: RobotState
    run_id: str = ""
    tile: TileId | None = None
    tiles_placed: NonNegativeInt = 0
    battery_v: Finite | None = None
    battery_pct: Finite | None = None
    pose: tuple[Finite, Finite, Finite] | None = None   # x, y, yaw on the floor, from the cameras
    error: str = ""
    stamp: Finite = 0.0                                # sender's wall clock, time.time()
    waiting_for: str = ""                              # the approach zone it waits for, if any
    rejected: dict[str, NonNegativeInt] = {}           # control and zone records it refused, by kind


class Event(Record, tag="event"):
    """One run-log record (m3lab.sim.runlog's shape: a delivery, a placement, a transition...)."""

    robot: str
    run_id: str
    record: dict


class ZoneRequest(Record, tag="zone_request"):
    """A robot asks for an approach zone (m3lab.runtime.zones: Ricart-Agrawala)."""

    zone: str
    stamp: NonNegativeInt     # the requester's Lamport clock when it asked
    robot: NonNegativeInt     # the requester's index: it must be the envelope's sender


class ZoneReply(Record, tag="zone_reply"):
    zone: str
    stamp: NonNegativeInt     # the stamp of the request it answers
    robot: NonNegativeInt     # the replier's index: it must be the envelope's sender


Command = Assign | Start | Stop
Anything = Assign | Start | Stop | Estop | Status | Event | ZoneRequest | ZoneReply
_DECODER = msgspec.json.Decoder(Anything)
_ENCODER = msgspec.json.Encoder()


def plan_to_json(plan) -> dict:  # type: ignore[no-untyped-def]
    """A Plan as JSON (tile ids as strings, as JSON object keys must be)."""
    return {"roots": list(plan.roots), "owner": {str(t): r for t, r in plan.owner.items()},
            "parent": {str(t): p for t, p in plan.parent.items()},
            "order": {str(r): list(o) for r, o in plan.order.items()}}


def plan_from_json(data: dict):  # type: ignore[no-untyped-def]
    """The Plan of `plan_to_json`; a Rejected("garbage") for anything else."""
    from m3lab.planning.plan import Plan

    try:
        return Plan(roots=[int(t) for t in data["roots"]],
                    owner={int(t): int(r) for t, r in data["owner"].items()},
                    parent={int(t): (None if p is None else int(p)) for t, p in data["parent"].items()},
                    order={int(r): [int(t) for t in o] for r, o in data.get("order", {}).items()})
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise Rejected("garbage", f"not a plan: {exc}") from None


class ControlSealer:
    """One process's sealing of its control records."""

    def __init__(self, key: bytes, sender: int, epoch: int | None = None) -> None:
        self._signer = Signer(key, CONTROL_CONTEXT, sender, epoch)

    @property
    def sender(self) -> int:
        return self._signer.sender

    def seal(self, record: Record) -> bytes:
        return self._signer.seal(_ENCODER.encode(record))


class ControlOpener:
    """One receiver's checks of control records: envelope (signature, replay, size), then shape.

    `open(payload, allowed)` returns the record, or raises Rejected (kinds of
    m3lab.coordinator.auth plus "garbage" and "not_allowed"); counts both in `accepted`/`rejected`."""

    def __init__(self, key: bytes, max_bytes: int = MAX_CONTROL_BYTES) -> None:
        self._verifier = Verifier(key, CONTROL_CONTEXT, max_bytes=max_bytes)
        self.accepted = 0
        self.rejected: dict[str, int] = {}

    def open(self, payload: bytes, allowed: tuple[type[Record], ...], senders: tuple[int, ...] | None = None) -> Record:
        return self.open_from(payload, allowed, senders)[1]

    def open_from(self, payload: bytes, allowed: tuple[type[Record], ...],
                  senders: tuple[int, ...] | None = None) -> tuple[int, Record]:
        """`open`, with the envelope's sender: what a record naming its sender is checked against."""
        try:
            opened = self._verifier.open(payload)
            if senders is not None and opened.sender not in senders:
                raise Rejected("forged", f"a control record from sender {opened.sender}, expected one of {senders}")
            try:
                record = _DECODER.decode(opened.body)
            except msgspec.DecodeError as exc:
                raise Rejected("garbage", f"not a control record: {exc}") from None
            if not isinstance(record, allowed):
                raise Rejected("not_allowed", f"a {type(record).__name__} record where only "
                                              f"{', '.join(a.__name__ for a in allowed)} is expected")
        except Rejected as exc:
            self.rejected[exc.kind] = self.rejected.get(exc.kind, 0) + 1
            raise
        self.accepted += 1
        return opened.sender, record
