"""Running an agent in wall time over a real transport.

The agent is the same sans-I/O state machine that the simulator drives in simulated time:
this runner feeds it messages from a transport, fires its timers from the host clock, and
hands its "build X" actions to a placer (on a robot, the placement behaviour; in a network
test, a timed stand-in). Eclipse Zenoh carries the messages between robots: each robot listens
on `<lab prefix>/<run id>/robot/<id>/from/*` and publishes to `.../robot/<dst>/from/<its id>`.
Every payload is a signed envelope (`m3lab.coordinator.auth`) around the encoded message, and
every arriving one goes through the robot's `Intake` (`m3lab.coordinator.intake`) before the
agent sees it: the agents stay sans-I/O and never see a forged, replayed or malformed message.
"""

from __future__ import annotations

import heapq
import itertools
import json
import queue
import threading
import time
from collections.abc import Callable
from typing import Protocol, TypeVar

from m3lab.coordinator.agent import AssemblyAgent, Build, PlacementDone, StartSignal, TimerFired
from m3lab.coordinator.auth import Signer
from m3lab.coordinator.correction import Check, Checked
from m3lab.coordinator.inspector import InspectorAgent, Scan, ScanDone
from m3lab.coordinator.intake import Intake, KeySpace
from m3lab.coordinator.messages import Message

T = TypeVar("T")


class Transport(Protocol):
    def send(self, msg: Message) -> None: ...
    def close(self) -> None: ...


class NoNetwork:
    """The transport of a team of one robot: it has no neighbour to send to."""

    def send(self, msg: Message) -> None:
        pass

    def close(self) -> None:
        pass


def encode(msg: Message) -> bytes:
    return json.dumps(msg.to_dict(), separators=(",", ":")).encode()


def zenoh_config(listen: list[str], connect: list[str]):
    """A peer-mode Zenoh config with explicit endpoints and multicast scouting off.

    Multicast discovery is unreliable on Wi-Fi (zenoh #113), so the lab names its peers.
    """
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    return cfg


class ZenohTransport:
    """One robot's link: a subscriber on its inbox, a publisher per destination, every payload
    signed on the way out and checked by the intake on the way in."""

    def __init__(self, robot: int, session, deliver: Callable[[Message], None], keys: KeySpace, signer: Signer,
                 intake: Intake, on_accepted: Callable[[Message], None] | None = None) -> None:
        """`on_accepted(msg)` (optional) sees each accepted message: what feeds a deadman on peers."""
        self.robot = robot
        self.session = session
        self.keys, self.signer, self.intake = keys, signer, intake
        self._publishers: dict[int, object] = {}

        def arrived(sample) -> None:  # type: ignore[no-untyped-def]  # in Zenoh's thread: never raises
            msg = intake.accept(str(sample.key_expr), bytes(sample.payload.to_bytes()))
            if msg is not None:
                if on_accepted is not None:
                    on_accepted(msg)
                deliver(msg)

        self._sub = session.declare_subscriber(keys.inbox(robot), arrived)

    def send(self, msg: Message) -> None:
        pub = self._publishers.get(msg.dst)
        if pub is None:
            pub = self._publishers[msg.dst] = self.session.declare_publisher(self.keys.outbox(msg.dst, self.robot))
        pub.put(self.signer.seal(encode(msg)))

    def close(self) -> None:
        self._sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()


class WallClockRunner:
    """Drives one agent from a thread: messages, timers on the host clock, and placements."""

    def __init__(self, agent: AssemblyAgent | InspectorAgent, placer: Callable[[int, Callable[[], None]], None] | None,
                 clock: Callable[[], float] | None = None,
                 on_delivery: Callable[[Message, float], None] | None = None,
                 scanner: Callable[[tuple[int, ...], Callable[[tuple[tuple[int, int], ...]], None]], None] | None = None,
                 checker: Callable[[int, Callable[[Checked], None]], None] | None = None) -> None:
        """`clock` (default: seconds since this runner was made) is the agent's `now`; a team
        shares one so that its robots' times compare. `on_delivery(msg, now)` sees each message
        as the agent gets it: what a run log records. The scanning robot's runner has a
        `scanner(tiles, done)` in place of a placer: it inspects the tiles and calls `done(q^s)`."""
        self.agent = agent
        self.placer = placer
        self.scanner = scanner
        self.checker = checker  # the robot's look at a spot before placing: checker(tile, done(Checked))
        self.transport: Transport | None = None
        self.events: queue.Queue = queue.Queue()
        self._timers: list[tuple[float, int, tuple]] = []
        self._counter = itertools.count()
        t0 = time.monotonic()
        self._clock = clock or (lambda: time.monotonic() - t0)
        self._on_delivery = on_delivery
        self.error: BaseException | None = None
        self._halted = threading.Event()
        self.killed = False   # `kill`: the robot's process is gone (m3lab team --fail); it handles nothing more
        self.alive_token = None   # its Zenoh liveliness token, while it has one
        self._stepping = threading.Lock()   # held while the agent handles an event: `read` sees it between steps
        self.thread = threading.Thread(target=self._loop, name=f"robot-{agent.me}", daemon=True)

    def now(self) -> float:
        return self._clock()

    def read(self, look: Callable[[AssemblyAgent | InspectorAgent], T]) -> T:
        """`look(agent)` from another thread, between two of the agent's steps (a device thread's
        view of the agent's state: what it returns must be a copy)."""
        with self._stepping:
            return look(self.agent)

    def deliver(self, msg: Message) -> None:
        self.events.put(msg)

    def start(self, go: bool = False) -> None:
        if go:
            self.events.put(StartSignal())
        self.thread.start()

    def halt(self) -> None:
        """End the loop at its next turn, whatever the agent's state (a robot stopped or estopped)."""
        self._halted.set()

    def kill(self) -> None:
        """Stop at once, as a robot whose process died: no event is handled from now on."""
        self.killed = True

    def join(self, timeout: float) -> bool:
        self.thread.join(timeout)
        return not self.thread.is_alive()

    def _loop(self) -> None:
        try:
            while not self.agent.stopped and not self.killed and not self._halted.is_set():
                wait = 0.05
                if self._timers:
                    wait = max(0.0, min(wait, self._timers[0][0] - self.now()))
                try:
                    event = self.events.get(timeout=wait)
                except queue.Empty:
                    event = None
                if event is not None:
                    self._handle(event)
                while self._timers and self._timers[0][0] <= self.now():
                    _, _, token = heapq.heappop(self._timers)
                    self._handle(TimerFired(token))
        except BaseException as exc:  # surfaced to the caller by join()
            if not self.killed:  # a killed robot's transport closes under it: that is the failure, not an error
                self.error = exc

    def _handle(self, event: object) -> None:
        if self.killed:
            return
        now = self.now()
        if self._on_delivery is not None and isinstance(event, Message):
            self._on_delivery(event, now)
        with self._stepping:
            out = self.agent.handle(event, now)
        for msg in out.messages:
            assert self.transport is not None
            self.transport.send(msg)
        for delay, token in out.timers:
            heapq.heappush(self._timers, (self.now() + delay, next(self._counter), token))
        for action in out.actions:
            if isinstance(action, Build):
                assert self.placer is not None, "an agent without a placer asked to build"
                tile = action.tile
                self.placer(tile, lambda tile=tile: self.events.put(PlacementDone(tile)))
            elif isinstance(action, Check):
                assert self.checker is not None, "an agent without a checker asked to look before placing"
                self.checker(action.tile, self.events.put)
            elif isinstance(action, Scan):
                assert self.scanner is not None, "an agent without a scanner asked to scan"
                self.scanner(action.tiles, lambda sensed: self.events.put(ScanDone(tuple(sensed))))
