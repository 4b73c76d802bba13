"""A dynamixel-sdk PortHandler that opens any pyserial URL (a tty, a simulator's pty, spy://, replay://).

The SDK's own `setupPort` calls `serial.Serial(port=name)`, so pyserial URLs fail and every
device would need a real tty. This subclass opens the port through `m3lab.serialio.open_port`
and leaves the rest of the SDK (packet handling, sync write) as it is. Timing changes:

* The SDK waits for a status packet for 2 x LATENCY_TIMER + 2 ms, with LATENCY_TIMER hard-coded
  to 16 ms for FTDI adapters (DynamixelSDK issue #288). `latency_timer_ms` makes it a setting;
  the default keeps the SDK's 16 ms, so a servo that does not answer costs about 34 ms.
* The SDK polls the port with zero-timeout reads in a busy loop, which burns a core while it
  waits. When the port has a file descriptor, `readPort` sleeps in select() until a byte
  arrives or the packet timeout ends; the bytes read and the timeouts are the same.
* On a plain tty or pty (`serial.Serial` itself, not a URL handler) the port is driven with
  os.read/os.write on its descriptor: one select() and one read() per status packet. What a
  read brings beyond the bytes the SDK asked for waits in `_rx` for its next readPort, which is
  the same as leaving it in the driver's input buffer: `clearPort` (called by the SDK before
  every instruction) drops both, so stale bytes are still thrown away. Its tcflush is left out
  only when the input is known to be empty: nothing left in `_rx`, and the last read emptied
  the tty less than KNOWN_EMPTY_S (2 ms) ago, which is the case for the 2nd to 6th READ of a
  poll; after a timeout, leftover bytes or a pause, the input is flushed. URL handlers (spy://,
  record://, replay://, loop://) keep going through their own read() and write().
* Packet timeouts are timed on the monotonic clock (the SDK's `getCurrentTime` is wall time).
* A port that fails under a read, a write or a flush (the USB adapter pulled out: EIO, and
  tcflush's termios.error, which the SDK would let out as a traceback) is reopened under the
  same URL for up to `reconnect_s` (`link`, a `Reconnector`). A write is then sent again; a read
  returns nothing, so the SDK sees a timeout and the Arm tries the transaction again. The
  servos keep their torque and their goals meanwhile: the arm holds. Beyond the patience, a
  DeviceGone.
"""

from __future__ import annotations

import os
import select
import termios
import time

import serial
from dynamixel_sdk import PortHandler
from dynamixel_sdk.port_handler import LATENCY_TIMER

from m3lab.serialio import PORT_ERRORS, Reconnector, descriptor, open_port, read_descriptor

SDK_LATENCY_TIMER_MS = float(LATENCY_TIMER)
READ_CHUNK = 4096
#: How recently a read must have emptied the input for clearPort to skip its tcflush (s).
KNOWN_EMPTY_S = 0.002


class UrlPortHandler(PortHandler):
    """PortHandler on `serial_for_url(url)`; use like the SDK's (openPort, setBaudRate, closePort)."""

    def __init__(self, url: str, latency_timer_ms: float = SDK_LATENCY_TIMER_MS, reconnect_s: float = 10.0) -> None:
        super().__init__(url)
        self.latency_timer_ms = latency_timer_ms
        self.link = Reconnector("arm bus", url, reconnect_s)
        self._fd: int | None = None
        self._direct = False  # a plain serial.Serial: read and write its descriptor directly
        self._rx = bytearray()
        self._drained_at: float | None = None  # when a read last left the input empty (monotonic)
        self._chunk_drained = False
        self.flushes_skipped = 0  # clearPort calls that had no tcflush to do (known-empty input)

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (the SDK's name)
        if self.is_open:
            self.closePort()
        self.ser = open_port(self.port_name, self.baudrate, timeout=0)
        self.is_open = True
        self.ser.reset_input_buffer()
        self._rx.clear()
        self._drained_at = None
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        self._fd = descriptor(self.ser)  # None for a URL handler without one: the SDK's polling then
        self._direct = self._fd is not None and type(self.ser) is serial.Serial
        return True

    def closePort(self) -> None:
        self._rx.clear()
        self._drained_at = None
        self._direct = False
        self._fd = None
        try:
            super().closePort()
        except PORT_ERRORS:
            self.is_open = False  # closing a port that is gone: nothing is left to release

    def _reopen(self, exc: BaseException, what: str) -> None:
        """The port failed under `what`: reopen it (same URL, same baud) within the patience."""
        baud = self.baudrate
        self.link.reopen(lambda: self.setupPort(baud), f"{what} failed: {exc}")

    def clearPort(self) -> None:
        try:
            self._clear()
        except PORT_ERRORS as exc:
            self._reopen(exc, "flushing the input")

    def _clear(self) -> None:
        leftover = bool(self._rx)
        self._rx.clear()
        if self._direct:
            # Skipped only when the input is known to be empty: the last read took every byte the
            # tty held (asked for READ_CHUNK, got less) and the SDK consumed all of it, less than
            # KNOWN_EMPTY_S ago. A byte arriving in that window would equally arrive just after a
            # tcflush; any other case (a timeout, bytes left over, a reply after the tick's
            # sleep) is flushed as before.
            drained_at = self._drained_at
            if not leftover and drained_at is not None and time.monotonic() - drained_at < KNOWN_EMPTY_S:
                self.flushes_skipped += 1
                return
            termios.tcflush(self._fd, termios.TCIFLUSH)  # what serial.Serial.reset_input_buffer does
        else:
            self.ser.reset_input_buffer()

    def getBytesAvailable(self) -> int:
        try:
            return len(self._rx) + self.ser.in_waiting
        except PORT_ERRORS as exc:
            self._reopen(exc, "asking for the bytes waiting")
            return 0

    def getCurrentTime(self) -> float:
        # milliseconds, as the SDK's, but monotonic: a wall-clock step cannot stretch or cut a timeout
        return time.monotonic() * 1000.0

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802
        self.packet_start_time = time.monotonic() * 1000.0
        self.packet_timeout = (self.tx_time_per_byte * packet_length) + (self.latency_timer_ms * 2.0) + 2.0

    def writePort(self, packet) -> int:  # type: ignore[no-untyped-def]
        while True:
            try:
                return self._write(packet)
            except PORT_ERRORS as exc:
                self._reopen(exc, "writing")  # then the packet goes out on the reopened port

    def _write(self, packet) -> int:  # type: ignore[no-untyped-def]
        if not self._direct:
            return self.ser.write(packet)
        data = bytes(packet)
        try:
            written = os.write(self._fd, data)
            while written < len(data):
                written += os.write(self._fd, data[written:])
        except OSError as exc:
            raise serial.SerialException(f"write failed: {exc}") from None
        return written

    def readPort(self, length: int) -> bytes:  # noqa: N802
        try:
            data = self._read(length)
        except PORT_ERRORS as exc:
            self._reopen(exc, "reading")
            return b""  # this status packet is lost: the SDK times out and the Arm asks again
        if data and self.link.lost_at is not None:
            self.link.back()  # a servo answered on the reopened port: the outage is over
        return data

    def _read(self, length: int) -> bytes:
        if not self._direct:
            return self._read_handler(length)
        rx = self._rx
        if rx:  # the rest of what the last read brought
            data = bytes(rx[:length])
            del rx[:length]
            if not rx and self._chunk_drained:
                self._drained_at = time.monotonic()
            return data
        self._drained_at = None
        remaining_s = (self.packet_timeout - (time.monotonic() * 1000.0 - self.packet_start_time)) / 1000.0
        if not select.select((self._fd,), (), (), max(0.0, remaining_s))[0]:
            return b""
        try:
            chunk = read_descriptor(self._fd, READ_CHUNK)
        except OSError as exc:
            raise serial.SerialException(f"read failed: {exc}") from None
        self._chunk_drained = drained = len(chunk) < READ_CHUNK
        if len(chunk) <= length:
            if drained and len(chunk) == length:
                self._drained_at = time.monotonic()
            return chunk
        rx += chunk
        data = bytes(rx[:length])
        del rx[:length]
        return data

    def _read_handler(self, length: int) -> bytes:
        """A URL handler's own read(); while nothing has come, one select() up to the packet timeout."""
        data = self.ser.read(length)
        if data or self._fd is None:
            return data
        remaining_ms = self.packet_timeout - self.getTimeSinceStart()
        if remaining_ms > 0:
            select.select([self._fd], [], [], remaining_ms / 1000.0)
            data = self.ser.read(length)
        return data
