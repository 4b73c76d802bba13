"""What an assembly robot's coordinator takes in and gives out, besides messages.

`AssemblyAgent.handle(event, now)` takes a Message, a TimerFired, a PlacementDone, a
StartSignal or a `correction.Checked`, and returns an Output. Kept apart from the agent so
that its parts (trading, splits, error correction, ending, failure) and the hosts that run it
share these without importing the agent.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.coordinator.messages import Message


@dataclass(frozen=True, slots=True)
class TimerFired:
    token: tuple


@dataclass(frozen=True, slots=True)
class PlacementDone:
    tile: int


@dataclass(frozen=True, slots=True)
class StartSignal:
    """The operator's go: the robot that receives it starts and broadcasts the start."""


@dataclass(frozen=True, slots=True)
class PeerLost:
    """The transport says that robot `peer` is gone (over Zenoh: its liveliness token was
    dropped, its session closed or its lease ran out): it is declared failed at once."""

    peer: int


@dataclass(frozen=True, slots=True)
class Build:
    tile: int


@dataclass
class Output:
    messages: list[Message] = field(default_factory=list)
    timers: list[tuple[float, tuple]] = field(default_factory=list)   # (delay s, token)
    actions: list[Build] = field(default_factory=list)
    stopped: bool = False
