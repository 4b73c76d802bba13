"""Behaviour machines' transitions as run events, for a robot process or the demo to emit live.

`TransitionEvents(sink, robot, clock).attach(machine)` says the machine started (a transition
with source "", into its current state) and then every transition it makes, as
`BehaviourTransition`s on the run's clock; with each, the robot's state (`RobotState`) follows.
It is a python-statemachine listener, as m3lab.behaviours.base.TransitionLog is.
"""

from __future__ import annotations

from collections.abc import Callable

from m3lab.viz.events import BehaviourTransition, EventSink, RobotState


class TransitionEvents:
    def __init__(self, sink: EventSink, robot: str, clock: Callable[[], float], tile: int | None = None) -> None:
        """`clock()` gives seconds on the run's clock; `tile` is what the machines work on (set it
        for each fetch-and-place)."""
        self.sink = sink
        self.robot = robot
        self.clock = clock
        self.tile = tile

    def attach(self, machine) -> None:  # type: ignore[no-untyped-def]
        """Follow `machine` from now on (its start is said at once)."""
        t = self.clock()
        state = next(iter(machine.configuration)).id
        self.sink.emit(BehaviourTransition(t, self.robot, type(machine).__name__, "start", "", state))
        self.sink.emit(RobotState(t, self.robot, state, self.tile))
        machine.add_listener(self)

    def after_transition(self, event: str, source, target, machine) -> None:  # type: ignore[no-untyped-def]
        t = self.clock()
        self.sink.emit(BehaviourTransition(t, self.robot, type(machine).__name__, str(event), source.id, target.id,
                                           getattr(machine, "reason", "") or ""))
        self.sink.emit(RobotState(t, self.robot, target.id, self.tile))
