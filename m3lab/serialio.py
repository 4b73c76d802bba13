"""Opening serial ports by pyserial URL.

Every device class opens its port here, so `/dev/ttyUSB0`, a simulator's pty, `spy://`,
`record://` and `replay://` all take the same code path. The project's own URL handlers
(`record://`, `replay://`) live in `m3lab.mocks.urlhandlers` and are registered with
pyserial's `protocol_handler_packages`, the mechanism pyserial provides for this.

`Reconnector` is the one way a driver rides out a port that goes away and comes back: it
reopens the same URL for up to a set patience and tells listeners (a behaviour that pauses).
"""

from __future__ import annotations

import logging
import os
import termios
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import serial

from m3lab.errors import DeviceError

URL_HANDLER_PACKAGE = "m3lab.mocks.urlhandlers"
log = logging.getLogger(__name__)
T = TypeVar("T")


def register_url_handlers() -> None:
    if URL_HANDLER_PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(URL_HANDLER_PACKAGE)


def open_port(url: str, baudrate: int, timeout: float | None = 0.1, **kwargs: object) -> serial.SerialBase:
    """Open `url` with pyserial; a missing or busy port becomes a DeviceError naming it."""
    register_url_handlers()
    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, **kwargs)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceError(f"cannot open port {url!r}: {exc}") from None


def descriptor(port: serial.SerialBase) -> int | None:
    """The port's file descriptor if select() can wait on it (a tty, a pty, spy://), else None
    (URL handlers without one, such as replay://)."""
    try:
        fd = port.fileno()
    except (AttributeError, NotImplementedError, OSError, ValueError, serial.SerialException):
        return None
    return fd if isinstance(fd, int) and fd >= 0 else None


def read_descriptor(fd: int, size: int) -> bytes:
    """os.read on a port's descriptor after select() said it is ready; an empty read there means
    the device went away, which becomes the SerialException serial.Serial.read raises for it."""
    data = os.read(fd, size)
    if not data:
        raise serial.SerialException("device reports readiness to read but returned no data "
                                     "(device disconnected or multiple access on port?)")
    return data


# --- a port that goes away and comes back -----------------------------------------------------
#: What a read, write or flush raises when the port has gone (a USB adapter pulled out): pyserial's
#: SerialException, OSError (EIO, EBADF), termios.error (tcflush on a dead tty: not an OSError).
PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)


class PortGone(DeviceError):
    """The port failed under a read or a write: the device is unplugged, or its cable is."""


class DeviceGone(DeviceError):
    """The port stayed gone (or the device silent) for longer than the driver's patience."""


@dataclass(frozen=True)
class LinkEvent:
    """A device's port was lost ("lost") or reopened ("back", after `gone_s`)."""

    device: str
    url: str
    state: str
    detail: str
    gone_s: float = 0.0


LinkListener = Callable[[LinkEvent], None]


class Reconnector:
    """Reopens a device's port after it went away, for up to `patience_s`, and tells listeners.

    A real device comes back under its udev name (and a simulator under its symlink), so the
    same URL is opened again every `poll_s` until it works or the patience runs out, which is a
    DeviceGone naming the device, the URL and why it was lost.
    """

    def __init__(self, device: str, url: str, patience_s: float = 10.0, poll_s: float = 0.05) -> None:
        self.device = device
        self.url = url
        self.patience_s = patience_s
        self.poll_s = poll_s
        self.listeners: list[LinkListener] = []
        self.reopens = 0
        self.lost_at: float | None = None  # time.monotonic() when the port was lost, while it is gone
        self.last_gone_s = 0.0

    def lost(self, detail: str) -> None:
        """Note that the port is gone (once per outage) and tell the listeners."""
        if self.lost_at is not None:
            return
        self.lost_at = time.monotonic()
        log.warning("%s on %s lost: %s; reopening it for up to %.1f s", self.device, self.url, detail, self.patience_s)
        self._tell(LinkEvent(self.device, self.url, "lost", detail))

    def back(self) -> None:
        """The port works again: tell the listeners how long it was gone."""
        if self.lost_at is None:
            return
        self.last_gone_s = time.monotonic() - self.lost_at
        self.lost_at = None
        self.reopens += 1
        log.warning("%s on %s back after %.2f s", self.device, self.url, self.last_gone_s)
        self._tell(LinkEvent(self.device, self.url, "back", "reopened", self.last_gone_s))

    def remaining_s(self) -> float:
        """Patience left in the current outage."""
        return self.patience_s if self.lost_at is None else self.lost_at + self.patience_s - time.monotonic()

    def give_up(self, detail: str) -> DeviceGone:
        gone = 0.0 if self.lost_at is None else time.monotonic() - self.lost_at
        return DeviceGone(f"{self.device} on {self.url} gone for {gone:.1f} s, longer than its {self.patience_s:g} s "
                          f"of patience: {detail}")

    def reopen(self, open_once: Callable[[], T], detail: str) -> T:
        """Call `open_once` (open the port; DeviceError when it cannot) until it works. The
        caller calls `back()` once the device answers: a port that opens and fails again at once
        is the same outage, tried again every `poll_s` until the patience is spent."""
        if self.lost_at is not None:  # the same outage: the last reopen did not bring the device back
            if self.remaining_s() <= 0:
                raise self.give_up(detail)
            time.sleep(self.poll_s)
        self.lost(detail)
        while True:
            try:
                return open_once()
            except DeviceError as exc:
                detail = f"{detail}; reopening: {exc}"
                if self.remaining_s() <= 0:
                    raise self.give_up(detail) from None
                time.sleep(min(self.poll_s, max(0.0, self.remaining_s())))

    def _tell(self, event: LinkEvent) -> None:
        for listener in list(self.listeners):
            try:
                listener(event)
            except Exception as exc:  # noqa: BLE001 (a listener's bug must not take the device down)
                log.error("link listener %r failed on %s: %s", listener, event, exc)
