"""Leave every device safe on every exit the process can catch.

The Create 1's Open Interface has no command timeout: a process that dies while the wheels turn
leaves them turning, and the driver's watchdog is a thread of that very process. So a process
that commands devices makes them safe itself before it goes: it registers each device with the
process's one `Safeguard`, which runs their `make_safe()` (wheels stopped, Create passive, arm
holding, further motion refused) on SIGINT, SIGTERM and SIGHUP, on an uncaught exception in any
thread, at the interpreter's exit, on leaving its `with` block, and when a `Deadman` that the
peers' messages or the poses feed runs out. SIGKILL and a power cut cannot be caught; see
docs/safety.md for what the lab does about them.
"""

from __future__ import annotations

import atexit
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable
from types import FrameType, TracebackType
from typing import Protocol, TypeVar

log = logging.getLogger(__name__)

#: the signals a device-commanding process catches to make its devices safe before it exits
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class SafeDevice(Protocol):
    def make_safe(self) -> None: ...


#: a device class whose `make_safe_first` is true is made safe before the others: the wheels,
#: which keep going, before the arm, which only has to hold
FIRST = "make_safe_first"


D = TypeVar("D", bound=SafeDevice)


class Safeguard:
    """The registry of "make safe" actions of one process, and the hooks that run them.

    Use it as a context manager around the code that commands devices, and `watch()` each
    device as it is opened. A signal makes the devices safe inside the handler, before the
    program unwinds, then ends the program: KeyboardInterrupt for SIGINT, SystemExit(128 + N)
    for the others. A second signal while unwinding only makes safe again.
    """

    def __init__(self) -> None:
        self._actions: dict[int, tuple[str, Callable[[], None], bool]] = {}
        self._next = 0
        self._lock = threading.RLock()
        self.trips: list[tuple[float, str]] = []  # (time.monotonic(), reason) of each make_safe
        self._previous_signals: dict[int, object] = {}
        self._previous_hooks: tuple | None = None
        self._exiting = False
        self._installed = False

    # -- the registry --------------------------------------------------------------------------
    def add(self, name: str, action: Callable[[], None], first: bool = False) -> int:
        """Run `action` whenever the process makes its devices safe (`first`: before the others);
        returns a token for forget()."""
        with self._lock:
            token = self._next
            self._next += 1
            self._actions[token] = (name, action, first)
            return token

    def forget(self, token: int) -> None:
        with self._lock:
            self._actions.pop(token, None)

    def watch(self, device: D, name: str | None = None) -> D:
        """Register `device.make_safe` and return the device, for `x = guard.watch(Open(...))`."""
        self.add(name or type(device).__name__, device.make_safe, bool(getattr(device, FIRST, False)))
        return device

    def make_safe(self, reason: str) -> list[str]:
        """Run every action, those marked first and then the newest first, each whatever the others
        do; the failures, one line each."""
        with self._lock:
            newest_first = list(self._actions.values())[::-1]
            self.trips.append((time.monotonic(), reason))
        failures = []
        for name, action, _ in sorted(newest_first, key=lambda a: not a[2]):
            try:
                action()
            except BaseException as exc:  # noqa: BLE001 (one device failing must not stop the others)
                failures.append(f"{name}: {exc}")
                log.error("making %s safe (%s) failed: %s", name, reason, exc)
        return failures

    # -- the hooks -----------------------------------------------------------------------------
    def install(self) -> None:
        """Catch SIGINT, SIGTERM and SIGHUP (from the main thread only), uncaught exceptions and exit."""
        if self._installed:
            return
        self._installed = True
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self._previous_signals[sig] = signal.signal(sig, self._on_signal)
        self._previous_hooks = (sys.excepthook, threading.excepthook)
        sys.excepthook = self._on_uncaught
        threading.excepthook = self._on_thread_uncaught
        atexit.register(self.make_safe, "interpreter exit")

    def uninstall(self) -> None:
        if not self._installed:
            return
        self._installed = False
        for sig, previous in self._previous_signals.items():
            signal.signal(sig, previous)  # type: ignore[arg-type]
        self._previous_signals.clear()
        if self._previous_hooks is not None:
            sys.excepthook, threading.excepthook = self._previous_hooks
        atexit.unregister(self.make_safe)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        failures = self.make_safe(name)
        if self._exiting:
            return
        self._exiting = True
        said = "; failed: " + "; ".join(failures) if failures else ""
        print(f"m3lab: {name}: devices made safe{said}", file=sys.stderr, flush=True)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    def _on_uncaught(self, kind: type[BaseException], exc: BaseException, tb: TracebackType | None) -> None:
        self.make_safe(f"uncaught {kind.__name__}")
        assert self._previous_hooks is not None
        self._previous_hooks[0](kind, exc, tb)

    def _on_thread_uncaught(self, args: threading.ExceptHookArgs) -> None:
        if args.exc_type is not SystemExit:
            name = args.thread.name if args.thread else "a thread"
            self.make_safe(f"uncaught {args.exc_type.__name__} in {name}")
        assert self._previous_hooks is not None
        self._previous_hooks[1](args)

    def __enter__(self) -> Safeguard:
        self.install()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        try:
            self.make_safe("leaving" if kind is None else f"{kind.__name__}: {exc}")
        finally:
            self.uninstall()


class Deadman:
    """Makes the devices safe when nothing has fed it for `timeout_s`.

    A robot feeds one with every authenticated message from a peer, and another with every good
    pose: when it has lost every peer, or its pose, for longer than the setting, it stops. It
    trips once per silence; a feed after a trip arms it again (the devices stay latched until
    the process decides otherwise).
    """

    def __init__(self, guard: Safeguard, timeout_s: float, what: str,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not timeout_s > 0:
            raise ValueError(f"a deadman's timeout must be > 0 s, got {timeout_s}")
        self.guard, self.timeout_s, self.what, self._clock = guard, timeout_s, what, clock
        self._last = clock()
        self._tripped = False
        self.trips = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name=f"deadman-{what}", daemon=True)
        self._thread.start()

    def feed(self) -> None:
        self._last = self._clock()
        self._tripped = False

    def check(self) -> bool:
        """Trip if the silence is too long; True if it tripped now."""
        silent = self._clock() - self._last
        if silent <= self.timeout_s or self._tripped:
            return False
        self._tripped = True
        self.trips += 1
        log.warning("no %s for %.1f s (limit %.1f s): making the devices safe", self.what, silent, self.timeout_s)
        self.guard.make_safe(f"no {self.what} for {silent:.1f} s")
        return True

    def _watch(self) -> None:
        while not self._stop.wait(min(0.05, self.timeout_s / 4)):
            self.check()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
