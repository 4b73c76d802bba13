"""What every behaviour machine shares, as mixins beside python-statemachine's StateMachine,
and the transition log that `m3lab behave ... --log FILE` writes."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from m3lab.drivers.crustcrawler.kinematics import ToolPose
from m3lab.errors import ConfigError

_LISTENERS: list[object] = []  # attached to every machine made while a transition log is open


class Behaviour:
    """The machine's one active state by name, and the open transition logs attached to it."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[call-arg]
        for listener in _LISTENERS:
            self.add_listener(listener)  # type: ignore[attr-defined]

    @property
    def state(self) -> str:
        return next(iter(self.configuration)).id  # type: ignore[attr-defined]


class TransitionLog:
    """A python-statemachine listener writing one JSON object a line per transition:
    `{"t": s since the log opened, "machine", "event", "from", "to", "reason"}`."""

    def __init__(self, out: IO[str]) -> None:
        self.out = out
        self.t0 = time.monotonic()
        self.lock = threading.Lock()  # a placer runs its cycle in its own thread

    def after_transition(self, event: str, source, target, machine) -> None:  # type: ignore[no-untyped-def]
        line = {"t": round(time.monotonic() - self.t0, 4), "machine": type(machine).__name__, "event": str(event),
                "from": source.id, "to": target.id, "reason": getattr(machine, "reason", "") or ""}
        with self.lock:
            if not self.out.closed:  # a machine may outlive the log it was made under
                self.out.write(json.dumps(line) + "\n")
                self.out.flush()


@contextlib.contextmanager
def transition_log(path: str | Path | None) -> Iterator[None]:
    """While open, every behaviour machine made logs its transitions to `path` (a new file)."""
    if path is None:
        yield
        return
    try:
        out = open(path, "x")
    except FileExistsError:
        raise ConfigError(f"--log {path}: the file exists; m3lab does not overwrite a log") from None
    except OSError as exc:
        raise ConfigError(f"--log {path}: cannot write it ({exc.strerror or exc})") from None
    listener = TransitionLog(out)
    _LISTENERS.append(listener)
    try:
        yield
    finally:
        _LISTENERS.remove(listener)
        out.close()


@contextlib.contextmanager
def transitions_to(listener: object) -> Iterator[None]:
    """While open, every behaviour machine made reports its transitions to `listener` (a
    python-statemachine listener: `after_transition(event, source, target, machine)`)."""
    _LISTENERS.append(listener)
    try:
        yield
    finally:
        _LISTENERS.remove(listener)


class ArmMotion(Behaviour):
    """An arm behaviour about one point (`self.point`, arm frame): tool poses above it, and an
    abort that ends the machine with its reason (`fail` must lead every state to `failed`)."""

    def _tool(self, dz: float) -> ToolPose:
        x, y, z = self.point  # type: ignore[attr-defined]
        return ToolPose(float(x), float(y), float(z + dz), self.settings.pitch_rad)  # type: ignore[attr-defined]

    def abort(self, reason: str) -> None:
        self.reason = reason
        self.send("fail")  # type: ignore[attr-defined]
