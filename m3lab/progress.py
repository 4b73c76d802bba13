"""Progress on long runs, written to stderr so that --json output on stdout stays clean."""

from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress counter that redraws at most every 0.2 s, and only on a terminal.

    It counts runs done and, apart, runs that failed (a failed run is done too), and estimates
    the time left from the rate so far.
    """

    def __init__(self, total: int, label: str, enabled: bool | None = None) -> None:
        self.total = total
        self.label = label
        self.done = 0
        self.failed = 0
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._start = time.monotonic()
        self._last = 0.0

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self._start

    def eta_s(self) -> float:
        """Seconds left at the rate so far (0 before the first run ends)."""
        return self.elapsed_s / self.done * (self.total - self.done) if self.done else 0.0

    def line(self, note: str = "") -> str:
        failed = f", {self.failed} failed" if self.failed else ""
        text = (f"{self.label}: {self.done}/{self.total}{failed} "
                f"({self.elapsed_s:.0f} s, ~{self.eta_s():.0f} s left)")
        return f"{text} {note}" if note else text

    def step(self, n: int = 1, note: str = "", failed: int = 0) -> None:
        """`n` more runs done, `failed` of them failures."""
        self.done += n
        self.failed += failed
        now = time.monotonic()
        if self.enabled and (now - self._last > 0.2 or self.done >= self.total):
            self._last = now
            sys.stderr.write(f"\r{self.line(note)}\033[K")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
