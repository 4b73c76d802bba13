"""`Urg`: a Hokuyo URG on any pyserial URL (a device, a simulator's pty, record://, replay://).

At open it switches the sensor to SCIP 2.0 (the URG-04LX can boot in SCIP 1.1), optionally
probing baud rates as urg_library does, stops any stream left running, reads PP and VV, and
synchronises the sensor clock with TM. Scans come out in metres and radians; a reading below 20
is the sensor's error code, so its range is NaN and the code is kept beside it.
"""

from __future__ import annotations

import math
import select
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import serial

from m3lab.drivers.urg_lrf import scip
from m3lab.drivers.urg_lrf.timesync import SensorClock
from m3lab.errors import DeviceError, M3labError, ProtocolError, ReplayMismatch
from m3lab.serialio import PORT_ERRORS, DeviceGone, PortGone, Reconnector, descriptor, open_port, read_descriptor

DEFAULT_BAUD = 19200
PROBE_BAUDS = (19200, 57600, 115200)  # the order the field notes give for urg_library
ERROR_CODE_LIMIT = 20  # readings below this are error codes, not millimetres
REJECTED_CODE = -2  # `codes` of a reading the driver refused (its data line failed a check, or beyond DMAX)
FRAME_BYTES = 2200  # about one 682-step MD/GD reply
READ_CHUNK = 4096  # bytes asked of a plain tty's descriptor per read
READ_SLICE_S = 0.02  # the port's read timeout: how often a waiting loop checks its deadline (ports without a descriptor)


@dataclass(frozen=True)
class SensorInfo:
    """What VV and PP report; steps and angles follow PP's AMIN, AMAX, AFRT and ARES."""

    vendor: str
    product: str
    firmware: str
    protocol: str
    serial: str
    model: str
    dmin_mm: int
    dmax_mm: int
    ares: int
    amin: int
    amax: int
    afrt: int
    scan_rpm: int

    @property
    def scan_period_s(self) -> float:
        return 60.0 / self.scan_rpm

    @property
    def steps(self) -> int:
        return self.amax - self.amin + 1

    def angles(self, steps: np.ndarray) -> np.ndarray:
        """Radians, counter-clockwise from the front (REP-103): (step − AFRT)·2π/ARES."""
        return (np.asarray(steps, dtype=float) - self.afrt) * (2.0 * math.pi / self.ares)

    def to_json(self) -> dict[str, object]:
        return {
            "vendor": self.vendor, "product": self.product, "firmware": self.firmware,
            "protocol": self.protocol, "serial": self.serial, "dmin_mm": self.dmin_mm,
            "dmax_mm": self.dmax_mm, "ares": self.ares, "amin": self.amin, "amax": self.amax,
            "afrt": self.afrt, "scan_rpm": self.scan_rpm,
        }


def sensor_info(vv: dict[str, str], pp: dict[str, str]) -> SensorInfo:
    """Build SensorInfo from parsed VV and PP values; a missing or non-numeric one is a ProtocolError."""
    def number(key: str) -> int:
        text = pp.get(key, "")
        digits = text.split("(")[0].strip()  # some sensors add units, e.g. 'SCAN:600(rpm)'
        if not digits.isdigit():
            raise ProtocolError(f"PP value {key}={text!r} is not a number")
        return int(digits)

    info = SensorInfo(
        vendor=vv.get("VEND", ""), product=vv.get("PROD", ""), firmware=vv.get("FIRM", ""),
        protocol=vv.get("PROT", ""), serial=vv.get("SERI", ""), model=pp.get("MODL", ""),
        dmin_mm=number("DMIN"), dmax_mm=number("DMAX"), ares=number("ARES"), amin=number("AMIN"),
        amax=number("AMAX"), afrt=number("AFRT"), scan_rpm=number("SCAN"),
    )
    if info.ares <= 0 or info.scan_rpm <= 0 or info.amax < info.amin:
        raise ProtocolError(f"PP values are inconsistent: ARES {info.ares}, SCAN {info.scan_rpm}, AMIN {info.amin}, AMAX {info.amax}")
    return info


@dataclass(frozen=True)
class Scan:
    """One scan. `ranges` in metres (NaN where the sensor gave an error code), `angles` in radians.

    `ranges_mm` keeps the sensor's raw values (error codes included), `codes` the error code of
    each step or -1 where the reading is a distance. A reading the driver refused (its data line
    failed its sum, length or character check, or it lies beyond DMAX) has range NaN,
    `ranges_mm` -1 and code REJECTED_CODE (-2); `rejected` counts them. `timestamp_ms` is the sensor's own 24-bit
    time stamp (of step 0), `time` the host time it maps to once the clock is synchronised, and
    `received_at` the host time the frame's last byte was decoded (both `time.monotonic()`).
    """

    timestamp_ms: int
    time: float | None
    received_at: float
    steps: np.ndarray
    angles: np.ndarray
    ranges: np.ndarray
    ranges_mm: np.ndarray
    codes: np.ndarray
    rejected: int = 0


@dataclass
class UrgStats:
    """What went wrong and how often, so that a caller can report every bad frame."""

    scans: int = 0
    bad_frames: int = 0
    partial_scans: int = 0  # scans returned with some readings refused (a data line failed its check)
    rejected_readings: int = 0
    errors: Counter[str] = field(default_factory=Counter)
    reconnects: int = 0
    skipped_replies: int = 0  # replies to something else, passed over while waiting for an answer
    stale_scans: int = 0  # good scans of a `newest` stream passed over: a newer one had arrived behind them
    last_error: str = ""
    last_bad_at: float | None = None  # monotonic time of the latest bad frame

    def bad(self, kind: str, message: str) -> None:
        self.bad_frames += 1
        self.errors[kind] += 1
        self.last_error = message
        self.last_bad_at = time.monotonic()


class Urg:
    """A URG sensor on a pyserial URL. Use as a context manager, or call open() and close().

    Faults: a damaged GD/GS reply is asked for again `retries` times; a stream skips bad frames
    and reconnects after `max_consecutive_errors` of them in a row or a stall; a port that fails
    under a read or a write is reopened. Reconnecting goes on every `reconnect_wait_s` for up to
    `reconnect_s` (and `max_reconnects` tries, if given), then a DeviceGone. `link` tells
    listeners when the port is lost and back (see docs/device_faults.md)."""

    def __init__(
        self,
        url: str,
        baudrate: int = DEFAULT_BAUD,
        *,
        probe_bauds: bool = False,
        timeout: float = 1.0,
        sync_clock: bool = True,
        max_consecutive_errors: int = 10,
        max_reconnects: int | None = None,
        reconnect_wait_s: float = 0.05,
        reconnect_s: float = 10.0,
        retries: int = 2,
    ) -> None:
        self.url = url
        self.baudrate = baudrate
        self.bauds: tuple[int, ...] = tuple(dict.fromkeys((baudrate, *PROBE_BAUDS))) if probe_bauds else (baudrate,)
        self.timeout = timeout
        self.want_clock_sync = sync_clock
        self.max_consecutive_errors = max_consecutive_errors
        self.max_reconnects = max_reconnects
        self.reconnect_wait_s = reconnect_wait_s
        self.retries = retries  # more tries of a GD/GS scan whose reply was damaged or did not come
        self.link = Reconnector("URG", url, reconnect_s, poll_s=reconnect_wait_s)
        self.port: serial.SerialBase | None = None
        self.info: SensorInfo | None = None
        self.clock = SensorClock()
        self.stats = UrgStats()
        self._framer = scip.ReplyFramer()
        self._pending: list[list[bytes]] = []
        self._laser_on = False
        self._streaming = False
        self._fd: int | None = None
        self._direct = False  # a plain serial.Serial: its descriptor is read directly
        self._geometry: tuple[tuple[object, ...], np.ndarray, np.ndarray] | None = None  # see _make_scan

    # --- opening ---------------------------------------------------------------------------
    def __enter__(self) -> "Urg":
        return self if self.port is not None else self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> "Urg":
        if self.port is not None:
            raise DeviceError(f"URG on {self.url} is already open")
        self.port = open_port(self.url, self.baudrate, timeout=READ_SLICE_S)
        self._fd = descriptor(self.port)
        self._direct = self._fd is not None and type(self.port) is serial.Serial
        try:
            self._connect()
        except PORT_ERRORS as exc:  # the port failed under the set-up (a flush on a tty being unplugged)
            self._close_port()
            raise PortGone(f"{self.url}: the port failed while setting the sensor up: {exc}") from None
        except BaseException:
            self._close_port()
            raise
        return self

    def _connect(self) -> None:
        self._handshake()
        self._transact(scip.encode_command("QT")).raise_for_status()  # stops a stream left running
        self._laser_on = self._streaming = False
        pp = scip.parse_info(self._transact(scip.encode_command("PP")))
        vv = scip.parse_info(self._transact(scip.encode_command("VV")), lenient_sums=True)
        self.info = sensor_info(vv, pp)
        if self.want_clock_sync:
            self.sync_clock()

    def _handshake(self) -> None:
        """Send SCIP2.0 at each baud rate until the sensor answers: '0Ee' (already 2.0) is fine."""
        port = self._port()
        command = scip.encode_command("SCIP2.0")
        for baud in self.bauds:
            port.baudrate = baud
            port.reset_input_buffer()
            self._framer.reset()
            self._pending.clear()
            try:
                # a stream left running may finish sending its current frame first
                reply = self._transact(command, timeout=self.timeout + FRAME_BYTES * 10 / baud)
            except DeviceError:
                continue
            if reply.status in ("0", "00", "0E"):
                self.baudrate = baud
                return
            raise DeviceError(f"{self.url}: SCIP2.0 answered with status {reply.status!r}: {scip.status_meaning('SCIP2.0', reply.status)}")
        bauds = ", ".join(str(b) for b in self.bauds)
        raise DeviceError(f"no SCIP reply from {self.url} at {bauds} baud: not a URG, or not powered")

    def close(self) -> None:
        if self.port is not None and (self._streaming or self._laser_on):
            try:
                self._write(scip.encode_command("QT"))
            except DeviceError:
                pass
        self._streaming = self._laser_on = False
        self._close_port()

    def _close_port(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except PORT_ERRORS:
                pass
            self.port = None
            self._fd = None
            self._direct = False

    def reconnect(self) -> None:
        """Close and reopen the port, and set the sensor up again (after a cable glitch or a stall)."""
        if self.port is not None:
            self.close()  # QT first, at best effort: a stream still running would delay the handshake
        self._streaming = self._laser_on = False
        self._close_port()
        self._framer.reset()
        self._pending.clear()
        self.stats.reconnects += 1
        self.open()

    # --- commands --------------------------------------------------------------------------
    def status(self) -> dict[str, str]:
        """The II values (model, laser, motor speed, measuring mode, bit rate, time, status)."""
        return scip.parse_info(self._transact(scip.encode_command("II")))

    def laser_on(self) -> None:
        reply = self._transact(scip.encode_command("BM"))
        reply.raise_for_status(("00", "02"))  # 02: already on
        self._laser_on = True

    def laser_off(self) -> None:
        self._transact(scip.encode_command("QT")).raise_for_status()
        self._laser_on = self._streaming = False

    def reset(self) -> None:
        self._transact(scip.encode_command("RS")).raise_for_status()
        self._laser_on = self._streaming = False

    def sync_clock(self, samples: int = 5) -> float:
        """Learn host − sensor time with TM0, TM1 ×`samples`, TM2; returns the best round trip in s.

        The sensor switches its laser off in adjust mode, so this is done before scanning.
        """
        self._transact(scip.encode_command("TM", "0")).raise_for_status(("00", "02"))
        self._laser_on = False
        clock = SensorClock()
        try:
            for _ in range(samples):
                before = time.monotonic()
                reply = self._transact(scip.encode_command("TM", "1"))
                after = time.monotonic()
                clock.add_sample(before, after, scip.parse_timestamp(reply))
        finally:
            self._transact(scip.encode_command("TM", "2")).raise_for_status(("00", "03"))
        self.clock = clock
        return clock.round_trip_s or 0.0

    def scan(self, start: int | None = None, end: int | None = None, cluster: int = 1, encoding: str = "GD") -> Scan:
        """One scan with GD (3 characters a value) or GS (2), switching the laser on if needed.

        A damaged reply (counted in `stats`) or none is asked for again, `retries` more times, and
        the last try keeps the data lines that pass their checks (the others' readings refused,
        see Scan); a port that went away, or a sensor that stays silent, is reconnected for up to
        `link.patience_s`. A reply still damaged beyond its data lines is a ProtocolError."""
        failures = 0
        last: M3labError | None = None
        while True:
            try:
                return self._scan_once(start, end, cluster, encoding, salvage=failures >= self.retries)
            except ReplayMismatch:
                if last is None:
                    raise
                raise last from None  # a transcript holds no second try: its first outcome stands
            except PortGone as exc:
                self._recover(str(exc))
            except ProtocolError as exc:  # a checksum, framing or status error (StatusError included)
                last = exc
                self.stats.bad("status" if isinstance(exc, scip.StatusError) else "checksum"
                               if isinstance(exc, scip.ChecksumError) else "framing", str(exc))
                if isinstance(exc, scip.StatusError):
                    self._laser_on = False  # e.g. a sensor that rebooted unseen: its laser is off
                failures += 1
                if failures > self.retries:
                    raise
            except DeviceError as exc:  # no reply in time, or a reply whose echo did not survive
                last = exc
                failures += 1
                if failures > self.retries:
                    self._recover(str(exc))
                    failures = 0

    def _scan_once(self, start: int | None, end: int | None, cluster: int, encoding: str, salvage: bool) -> Scan:
        info = self._info()
        if not self._laser_on:
            self.laser_on()
        command = scip.scan_command(encoding, info.amin if start is None else start, info.amax if end is None else end, cluster)
        reply = self._transact(command, timeout=self._reply_timeout(info.steps))
        return self._make_scan(scip.parse_scan(reply, salvage=salvage), time.monotonic())

    def stream(
        self, start: int | None = None, end: int | None = None, cluster: int = 1, interval: int = 0,
        scans: int = 0, encoding: str = "MD", newest: bool = False,
    ) -> Iterator[Scan]:
        """Scans streamed with MD/MS, forever when `scans` is 0. Bad frames are counted in `stats`
        and skipped; after `max_consecutive_errors` of them, or a stall, the driver reconnects.
        More than 99 scans (the most MD can ask for) are streamed without end and stopped here.

        With `newest`, a scan is passed over when a newer one has already arrived behind it
        (`stats.stale_scans`): a control loop that fell behind (its process did not get the CPU)
        acts on where the robot is, not on a backlog of where it was."""
        request = self.start_stream(start, end, cluster, interval, scans if scans <= 99 else 0, encoding)
        stall_s = self.stall_timeout(request)
        delivered = 0
        try:
            while not scans or delivered < scans:
                try:
                    outcome = self.read_frame(request, stall_s)
                    if newest and isinstance(outcome, Scan):
                        outcome = self._newest_arrived(request, outcome)
                except PortGone as exc:
                    outcome = str(exc)
                if isinstance(outcome, Scan):
                    delivered += 1
                    yield outcome
                    continue
                self._recover(outcome, lambda: self._send_stream_command(request))
        finally:
            self.stop_stream()

    def _recover(self, why: str, restart: Callable[[], None] = lambda: None) -> None:
        """Reconnect (reopen the port, set the sensor up again, `restart` what was running)
        until it works, for up to `link.patience_s` and `max_reconnects` tries; then a DeviceGone."""
        link = self.link
        link.lost(why)
        tries = 0
        while True:
            if self.max_reconnects is not None and tries >= self.max_reconnects:
                raise DeviceGone(f"{self.url}: {why}; gave up after {tries} reconnects (last error: {self.stats.last_error})")
            if tries and link.remaining_s() <= 0:
                raise link.give_up(f"{why}; gave up after {tries} reconnects (last error: {self.stats.last_error})")
            tries += 1
            try:
                self.reconnect()
                restart()
            except DeviceError as exc:
                self.stats.last_error = str(exc)
                time.sleep(min(self.reconnect_wait_s, max(0.0, link.remaining_s())))
                continue
            link.back()
            return

    def start_stream(
        self, start: int | None = None, end: int | None = None, cluster: int = 1, interval: int = 0,
        scans: int = 0, encoding: str = "MD",
    ) -> scip.ScanRequest:
        """Send MD/MS and wait for its acknowledgement; then call `read_frame` for each scan."""
        info = self._info()
        command = scip.scan_command(encoding, info.amin if start is None else start, info.amax if end is None else end,
                                    cluster, interval, scans)
        request = scip.parse_scan_request(encoding, command[2:15].decode("ascii"))
        self._send_stream_command(request)
        return request

    def stop_stream(self) -> None:
        """Stop a stream with QT (best effort: the port may be gone)."""
        if self._streaming and self.port is not None:
            self._streaming = False
            self._framer.echoes = ()
            try:
                self.laser_off()
            except (DeviceError, ProtocolError):
                pass

    def stall_timeout(self, request: scip.ScanRequest) -> float:
        """How long without a good frame counts as a stall: five scan periods, and the time to send one."""
        return max(1.0, 5 * self._info().scan_period_s * (request.interval + 1)) + self._reply_timeout(request.count)

    def _send_stream_command(self, request: scip.ScanRequest) -> None:
        command = scip.scan_command(request.command, request.start, request.end, request.cluster, request.interval, request.scans)
        self._framer.echoes = (request.echo_prefix,)
        self._transact(command).raise_for_status()
        self._streaming = self._laser_on = True

    def read_frame(self, request: scip.ScanRequest, stall_s: float) -> Scan | str:
        """The next good frame of a stream, or the reason there is none: no frame for `stall_s`,
        or `max_consecutive_errors` bad frames in a row (each one counted in `stats`)."""
        deadline = time.monotonic() + stall_s
        consecutive = 0
        while True:
            for lines in self._replies(deadline):
                scan = self._stream_frame(request, lines)
                if scan is not None:
                    return scan
                consecutive += 1
                if consecutive >= self.max_consecutive_errors:
                    return f"{consecutive} bad frames in a row"
            if time.monotonic() >= deadline:
                self.stats.errors["stall"] += 1
                return f"no frame for {stall_s:.1f} s"

    def _stream_frame(self, request: scip.ScanRequest, lines: list[bytes]) -> Scan | None:
        """One framed reply of a stream as a scan; None for a bad one, counted in `stats`."""
        try:
            reply = scip.parse_reply(lines)
            if not reply.echo.startswith(request.echo_prefix):
                raise ProtocolError(f"frame echo {reply.echo[:20]!r} is not {request.echo_prefix!r}")
            data = scip.parse_scan(reply, salvage=True)
        except scip.StatusError as exc:
            self.stats.bad(f"status {exc.code}", str(exc))
        except scip.ChecksumError as exc:
            self.stats.bad("checksum", str(exc))
        except ProtocolError as exc:
            self.stats.bad("framing", str(exc))
        else:
            return self._make_scan(data, time.monotonic())
        return None

    def _newest_arrived(self, request: scip.ScanRequest, scan: Scan) -> Scan:
        """The last good scan among `scan` and those already arrived behind it, without waiting."""
        while True:
            if not self._pending:
                data = self._read_ready()
                if data:
                    self._pending.extend(self._framer.feed(data))
            if not self._pending:
                return scan
            newer = self._stream_frame(request, self._pending.pop(0))
            if newer is not None:
                self.stats.stale_scans += 1
                scan = newer

    # --- bytes ------------------------------------------------------------------------------
    def _transact(self, command: bytes, timeout: float | None = None) -> scip.Reply:
        """Write a command and wait for the reply whose echo matches it; others are skipped."""
        echo = command[:-1]
        wait = self.timeout if timeout is None else timeout
        self._write(command)
        deadline = time.monotonic() + wait
        while True:
            for lines in self._replies(deadline):
                if lines and lines[0] == echo:
                    return scip.parse_reply(lines)
                self.stats.skipped_replies += 1
            if time.monotonic() >= deadline:
                raise DeviceError(f"no reply to {echo.decode('ascii', 'replace')!r} from {self.url} within {wait:.1f} s")

    def _replies(self, deadline: float) -> Iterator[list[bytes]]:
        """Framed replies as they arrive, until none more came before `deadline`."""
        while True:
            if self._pending:
                yield self._pending.pop(0)
                continue
            if time.monotonic() >= deadline:
                return
            data = self._read(deadline)
            if data:
                self._pending.extend(self._framer.feed(data))

    def _read_ready(self) -> bytes:
        """What has already arrived, without waiting (a plain tty's descriptor; other ports: nothing)."""
        if not self._direct:
            return b""
        try:
            if not select.select((self._fd,), (), (), 0)[0]:
                return b""
            return read_descriptor(self._fd, READ_CHUNK)
        except (*PORT_ERRORS, ValueError) as exc:
            raise PortGone(f"{self.url}: read failed: {exc}") from None

    def _read(self, deadline: float) -> bytes:
        """What has arrived, waiting for it until `deadline` at most.

        On a port with a file descriptor the wait is one select() up to the deadline, so an idle
        stream costs one wake-up per burst of bytes instead of one every READ_SLICE_S. On a plain
        tty or pty (`serial.Serial` itself) the descriptor is then read directly; URL handlers
        are read through their own read() (spy:// and record:// see the bytes). A URL handler
        without a descriptor (replay://) waits in its read() timeout, READ_SLICE_S.
        """
        port = self._port()
        if self._direct:
            # a plain tty or pty: one select() and one read() of its descriptor per burst of bytes
            remaining = deadline - time.monotonic()
            try:
                if remaining <= 0 or not select.select((self._fd,), (), (), remaining)[0]:
                    return b""
                return read_descriptor(self._fd, READ_CHUNK)
            except (*PORT_ERRORS, ValueError) as exc:
                raise PortGone(f"{self.url}: read failed: {exc}") from None
        try:
            waiting = port.in_waiting
            if not waiting and self._fd is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([self._fd], [], [], remaining)[0]:
                    return b""
                waiting = port.in_waiting
            return port.read(max(1, waiting))
        except (*PORT_ERRORS, ValueError) as exc:
            raise PortGone(f"{self.url}: read failed: {exc}") from None

    def _write(self, data: bytes) -> None:
        try:
            self._port().write(data)
        except PORT_ERRORS as exc:
            raise PortGone(f"{self.url}: write failed: {exc}") from None

    def _port(self) -> serial.SerialBase:
        if self.port is None:
            raise DeviceError(f"URG on {self.url} is not open")
        return self.port

    def _info(self) -> SensorInfo:
        if self.info is None:
            raise DeviceError(f"URG on {self.url} is not open")
        return self.info

    def _reply_timeout(self, values: int) -> float:
        """Enough time for a scan reply at the current baud rate (10 bits a byte), plus a margin."""
        chars = values * 3 * 65 / 64 + 64
        return self.timeout + chars * 10.0 / max(1, self._port().baudrate)

    def _make_scan(self, data: scip.ScanData, received_at: float) -> Scan:
        info = self._info()
        request = data.request
        raw = data.values
        # Steps and angles follow from the request and PP alone: computed once per stream, and
        # each scan gets its own copies.
        key = (request.start, request.end, request.cluster, raw.size, info.afrt, info.ares)
        if self._geometry is None or self._geometry[0] != key:
            width = max(1, request.cluster)
            steps = request.start + np.arange(raw.size) * width
            centres = np.minimum(steps + (width - 1) / 2.0, request.end)
            self._geometry = (key, steps, info.angles(centres))
        _, steps, angles = self._geometry
        is_code = raw < ERROR_CODE_LIMIT
        refused = raw > info.dmax_mm  # no distance beyond DMAX: a damage that passed the line's 6-bit sum
        if data.rejected is not None:
            refused |= data.rejected
        self.stats.scans += 1
        ranges = np.where(is_code, np.nan, raw / 1000.0)
        codes = np.where(is_code, raw, -1)
        rejected = int(refused.sum())
        if rejected:
            ranges[refused] = np.nan
            codes[refused] = REJECTED_CODE
            raw = np.where(refused, -1, raw)
            self.stats.partial_scans += 1
            self.stats.rejected_readings += rejected
        return Scan(
            timestamp_ms=data.timestamp_ms,
            time=self.clock.to_host(data.timestamp_ms),
            received_at=received_at,
            steps=steps.copy(),
            angles=angles.copy(),
            ranges=ranges,
            ranges_mm=raw,
            codes=codes,
            rejected=rejected,
        )
