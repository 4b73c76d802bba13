"""Opening serial ports by pyserial URL.

Every device class opens its port here, so `/dev/ttyUSB0`, a simulator's pty, `spy://`,
`record://` and `replay://` all take the same code path. The project's own URL handlers
(`record://`, `replay://`) live in `m3lab.mocks.urlhandlers` and are registered with
pyserial's `protocol_handler_packages`, the mechanism pyserial provides for this.
"""

from __future__ import annotations

import os

import serial

from m3lab.errors import DeviceError

URL_HANDLER_PACKAGE = "m3lab.mocks.urlhandlers"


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
