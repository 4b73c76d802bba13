"""The iRobot Create on a serial port: SI commands in, checked sensor readings and a pose out.

The port is opened by pyserial URL (`/dev/ttyUSB0`, a simulator's pty, `spy://`, `replay://`),
at 57600 baud for the Create 1 and 115200 for the Create 2. The stream feeds the incremental
parser and the odometry, every frame. A caller waiting in `next_reading()` reads and parses the
port itself, so a loop over the readings wakes once a frame with no thread hand-off; while
nobody waits there, a reader thread does it (and keeps `latest` and `pose` current). A watchdog stops the wheels when no
motion command has come for `watchdog_s`, and closing (also on an error, through `with`)
stops the wheels and leaves the OI passive before the port is released. `make_safe()` does the
same without closing and refuses motion from then on: what `m3lab.runtime.safety` runs on a
signal. Every motion command is held to the speed limit (and the acceleration limit, if set).
"""

from __future__ import annotations

import bisect
import collections
import contextlib
import logging
import math
import queue
import select
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import serial

from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import FrameLayout, Layout, SensorValues
from m3lab.drivers.create_oi.models import ModelSpec, model_spec
from m3lab.drivers.create_oi.odometry import Create1Odometry, Create2Odometry, Pose
from m3lab.drivers.create_oi.stream import StreamParser, StreamStats
from m3lab.errors import DeviceError, M3labError, ProtocolError, ReplayMismatch
from m3lab.serialio import PORT_ERRORS, PortGone, Reconnector, descriptor, open_port, read_descriptor

log = logging.getLogger(__name__)

FRAME_PERIOD_S = 0.015
#: the Create's own top wheel speed: the default speed limit
MAX_WHEEL_SPEED_M_S = 0.5
#: a command raises a wheel's speed by at most the acceleration limit times the time since the
#: last command, counted up to this long: a caller that wants full speed commands at 10 Hz or more
ACCEL_WINDOW_S = 0.1
MAX_BACKLOG = 1024  # readings kept for a caller that has not asked for them
# The reader thread stands by while callers of next_reading() read the port themselves; it takes
# the port back when no caller has read it for this long (the pose and `latest` then lag once).
HANDOVER_S = 0.25
OI_MODES = {0: "off", 1: "passive", 2: "safe", 3: "full"}
# Packets streamed for odometry and safety, per model. The Create 1's requested velocities
# (39-42) say what the wheels were asked to do during each frame, for its angle fix.
ODOMETRY_STREAM = {
    "create1": (7, 19, 20, 22, 35, 39, 40, 41, 42),
    "create2": (7, 19, 20, 22, 35, 43, 44),
}


#: odometry poses kept for pose_at: about 4 s of frames at 15 ms (1 s in a 4 times dilated lab)
ODOMETRY_HISTORY = 256


@dataclass(frozen=True, slots=True)
class Reading:
    """One stream frame: its values in device units, when it was decoded, and the pose after it."""

    values: SensorValues
    t: float  # time.monotonic() when the frame's last byte had been parsed
    seq: int
    pose: Pose | None


def wheel_speeds_for_drive(velocity_mm_s: float, radius_mm: int, axle_mm: float) -> tuple[float, float]:
    """(right, left) wheel speeds that a Drive command asks for (radius 0, never sent, counts as straight)."""
    if radius_mm in (codec.RADIUS_STRAIGHT, codec.RADIUS_STRAIGHT_ALT, 0):
        return velocity_mm_s, velocity_mm_s
    if radius_mm == codec.RADIUS_SPIN_CW:
        return -velocity_mm_s, velocity_mm_s
    if radius_mm == codec.RADIUS_SPIN_CCW:
        return velocity_mm_s, -velocity_mm_s
    return (velocity_mm_s * (radius_mm + axle_mm / 2) / radius_mm,
            velocity_mm_s * (radius_mm - axle_mm / 2) / radius_mm)


def _mm(value_m: float) -> int:
    return int(round(value_m * 1000.0))


class Create:
    """An iRobot Create 1 or 2. Use as a context manager so that the wheels stop on any exit."""

    make_safe_first = True  # m3lab.runtime.safety stops the wheels before it holds the arm

    def __init__(self, url: str, model: str = "create1", *, baudrate: int | None = None, timeout_s: float = 0.5,
                 watchdog_s: float | None = 0.5, max_speed_m_s: float = MAX_WHEEL_SPEED_M_S,
                 max_accel_m_s2: float | None = None, reconnect_s: float = 10.0) -> None:
        """`max_speed_m_s` caps every wheel's commanded speed; `max_accel_m_s2` (None: the Create's
        own ramp only) caps how fast a command may raise it. Slowing down is never limited."""
        if not (math.isfinite(max_speed_m_s) and max_speed_m_s > 0):
            raise codec.CommandRangeError(f"the speed limit must be a positive number of m/s, got {max_speed_m_s}")
        if max_accel_m_s2 is not None and not (math.isfinite(max_accel_m_s2) and max_accel_m_s2 > 0):
            raise codec.CommandRangeError(f"the acceleration limit must be a positive number of m/s², got {max_accel_m_s2}")
        self.max_speed_mm_s = min(max_speed_m_s, MAX_WHEEL_SPEED_M_S) * 1000.0
        self.max_accel_mm_s2 = None if max_accel_m_s2 is None else max_accel_m_s2 * 1000.0
        self.limited_commands = 0  # motion commands the limits changed
        self.motion_refused: str | None = None  # set by make_safe(): why motion is refused
        self.spec: ModelSpec = model_spec(model)
        self.url = url
        self.timeout_s = timeout_s
        self.watchdog_s = watchdog_s
        self.watchdog_trips = 0
        self.link = Reconnector("Create", url, reconnect_s)
        self._baudrate = baudrate or self.spec.baudrate
        self._port = open_port(url, self._baudrate, timeout=0.05)
        # a plain tty or pty is waited on and read on its descriptor; URL handlers through read()
        self._fd = descriptor(self._port) if type(self._port) is serial.Serial else None
        self._generation = 0  # counts reopens, so that one outage is reopened once
        self._reopen_lock = threading.Lock()
        self._stream_ids: list[int] | None = None  # what the stream sends, to ask for again after a reopen
        self._write_lock = threading.RLock()  # reentrant: make_safe() may run in a signal handler mid-send
        self._readings: queue.SimpleQueue[Reading | BaseException] = queue.SimpleQueue()
        self._latest: Reading | None = None
        self._seq = 0
        self._reader: threading.Thread | None = None
        self._reading_stream = threading.Event()
        self._reader_wake = threading.Event()  # set to end a reader thread's standby at once
        # Whoever reads the port and feeds the parser and the odometry holds _io: the reader
        # thread, or a caller waiting in next_reading(). _caller_read_at (monotonic) is when a
        # caller last claimed the port; the reader thread stands by for HANDOVER_S after it.
        self._io = threading.Lock()
        self._caller_read_at = -math.inf
        self._parser: StreamParser | None = None
        self._rx_since_frame = 0  # bytes received since the last good frame
        self._checksum_errors_at_frame = 0
        self._commanded = (0.0, 0.0)  # right, left mm/s, as last sent
        self._last_was_drive = False  # Drive (velocity, radius) rather than Drive Direct
        self._last_motion = time.monotonic()
        self._moved = threading.Event()
        self._closed = False
        self._left_passive = False  # safe() or full() was sent: close() ends with Start (passive)
        self.odometry: Create1Odometry | Create2Odometry = (
            Create2Odometry(self.spec.axle_m, self.spec.encoder_mm_per_count or 0.0)
            if self.spec.name == "create2" else Create1Odometry(self.spec.axle_m))
        # (monotonic time, pose) of the last ODOMETRY_HISTORY frames: a camera pose is paired with
        # the odometry of its picture's time (pose_at), not of its arrival
        self._history: collections.deque[tuple[float, Pose]] = collections.deque(maxlen=ODOMETRY_HISTORY)
        try:
            self.mode = self._wake()
        except BaseException:
            self._port.close()
            raise
        self._watchdog: threading.Thread | None = None
        if watchdog_s:
            self._watchdog = threading.Thread(target=self._watch, name="create-watchdog", daemon=True)
            self._watchdog.start()

    # -- life cycle -----------------------------------------------------------------------------
    def __enter__(self) -> Create:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the wheels and the stream, leave the OI passive, then release the port."""
        if self._closed:
            return
        try:
            self._send(codec.drive_direct(0, 0), reopen=False)  # on the way out: no waiting for a lost port
            self._commanded = (0.0, 0.0)
            if self._reader is not None:
                self._send(codec.pause_stream(), reopen=False)
            if self._left_passive:  # a session that only read sensors never left passive
                self._send(codec.start(), reopen=False)
                self.mode = "passive"
        except DeviceError as exc:
            log.warning("could not stop the Create on %s: %s", self.url, exc)
        self._closed = True
        self._moved.set()
        self._stop_reader()
        self._port.close()

    WAKE_TRIES = 3  # a Create busy booting, or a simulated one on a loaded machine, may miss the first

    def _wake(self) -> str:
        """Start the OI, silence any stream left running, and check that a Create answers."""
        for attempt in range(self.WAKE_TRIES):
            self._send(codec.start())
            self._send(codec.pause_stream())
            self._drain(0.05)
            self._send(codec.query_list(self.spec, [35]))
            try:
                mode = self._read_exact(1, "a Query List of the OI mode")[0]
                break
            except DeviceError:
                if attempt + 1 == self.WAKE_TRIES:
                    raise DeviceError(
                        f"no answer from {self.url} ({self.WAKE_TRIES} tries of {self.timeout_s} s): is it an iRobot "
                        f"{self.spec.name} switched on, at {self._port.baudrate} baud?") from None
                log.info("no answer from %s to its wake-up (try %d): trying again", self.url, attempt + 1)
        extra = self._read_some(0.03)
        if extra or mode not in OI_MODES:
            raise DeviceError(f"wrong device on {self.url}: its reply to a Query List of the OI mode was "
                              f"{bytes([mode]) + extra!r}, not one byte 0-3")
        return OI_MODES[mode]

    # -- modes ----------------------------------------------------------------------------------
    def start(self) -> None:
        self._send(codec.start())
        self.mode = "passive"

    def passive(self) -> None:
        self.start()

    def safe(self) -> None:
        self._send(codec.safe())
        self.mode = "safe"
        self._left_passive = True

    def full(self) -> None:
        self._send(codec.full())
        self.mode = "full"
        self._left_passive = True

    def set_baud(self, rate: int) -> None:
        """Change the OI's baud rate and follow it; the OI needs 100 ms to switch."""
        self._send(codec.baud(rate))
        time.sleep(0.1)
        self._port.baudrate = rate

    # -- motion, SI -----------------------------------------------------------------------------
    def drive(self, velocity_m_s: float, radius_m: float) -> None:
        """Drive along a circle of `radius_m` (positive turns left); `math.inf` drives straight."""
        if math.isinf(radius_m):
            self.drive_straight(velocity_m_s)
            return
        velocity, radius = _mm(velocity_m_s), _mm(radius_m)
        if radius in (0, codec.RADIUS_SPIN_CW, codec.RADIUS_SPIN_CCW):
            raise codec.CommandRangeError(f"radius {radius_m} m is a special radius; use spin() to turn in place")
        self._motion(codec.drive(velocity, radius), wheel_speeds_for_drive(velocity, radius, self.spec.axle_m * 1e3))

    def drive_oi(self, velocity_mm_s: int, radius_mm: int) -> None:
        """Drive in the OI's own units, special radii included: for diagnostics at the testbed."""
        self._motion(codec.drive(velocity_mm_s, radius_mm),
                     wheel_speeds_for_drive(velocity_mm_s, radius_mm, self.spec.axle_m * 1e3))

    def drive_straight(self, velocity_m_s: float) -> None:
        velocity = _mm(velocity_m_s)
        self._motion(codec.drive_straight(velocity), (velocity, velocity))

    def spin(self, omega_rad_s: float) -> None:
        """Turn in place; positive is counter-clockwise (REP-103)."""
        wheel = _mm(abs(omega_rad_s) * self.spec.axle_m / 2.0)
        radius = codec.RADIUS_SPIN_CCW if omega_rad_s > 0 else codec.RADIUS_SPIN_CW
        self._motion(codec.spin(wheel, clockwise=omega_rad_s < 0),
                     wheel_speeds_for_drive(wheel, radius, self.spec.axle_m * 1e3))

    def drive_direct(self, right_m_s: float, left_m_s: float) -> None:
        right, left = _mm(right_m_s), _mm(left_m_s)
        self._motion(codec.drive_direct(right, left), (right, left))

    def twist(self, linear_m_s: float, angular_rad_s: float) -> None:
        """Body velocity (forward, counter-clockwise) as wheel speeds."""
        half = angular_rad_s * self.spec.axle_m / 2.0
        self.drive_direct(linear_m_s + half, linear_m_s - half)

    def stop(self) -> None:
        self._motion(codec.drive_direct(0, 0), (0.0, 0.0))

    def make_safe(self) -> None:
        """Wheels stopped, the OI passive, and every later motion command but a stop refused.

        Safe to call from a signal handler and from any thread; a no-op once the port is closed.
        """
        if self._closed:
            return
        self.motion_refused = "the Create was made safe (stopped, passive)"
        self._motion(codec.drive_direct(0, 0), (0.0, 0.0))
        self._send(codec.start())
        self.mode = "passive"

    def _limited(self, wheels_mm_s: tuple[float, float]) -> tuple[float, float]:
        """The wheel speeds the limits allow for a command asking for `wheels_mm_s`."""
        top = max(abs(w) for w in wheels_mm_s)
        if top > self.max_speed_mm_s:
            k = self.max_speed_mm_s / top  # scale both wheels: the same curve, slower
            wheels_mm_s = (wheels_mm_s[0] * k, wheels_mm_s[1] * k)
        if self.max_accel_mm_s2 is None:
            return wheels_mm_s
        step = self.max_accel_mm_s2 * min(time.monotonic() - self._last_motion, ACCEL_WINDOW_S)
        out = []
        for want, now in zip(wheels_mm_s, self._commanded):
            slowing = abs(want) <= abs(now) and want * now >= 0
            out.append(want if slowing else now + max(-step, min(step, want - now)))
        return out[0], out[1]

    def _motion(self, command: bytes, wheels_mm_s: tuple[float, float]) -> None:
        # the refusal is checked and the command written under the write lock, so a command that
        # passed the check before make_safe() (another thread: an estop) is written before
        # make_safe's stop, never after it; a port that fails is reopened outside the lock, and
        # the command checked again before it is sent again
        while True:
            with self._write_lock:
                if self.motion_refused and wheels_mm_s != (0.0, 0.0):
                    raise DeviceError(f"motion refused on {self.url}: {self.motion_refused}")
                limited = self._limited(wheels_mm_s)
                sent_wheels, sent = wheels_mm_s, command
                if limited != wheels_mm_s:
                    self.limited_commands += 1
                    sent_wheels = (float(round(limited[0])), float(round(limited[1])))
                    sent = codec.drive_direct(int(sent_wheels[0]), int(sent_wheels[1]))
                generation = self._generation
                try:
                    self._send(sent, reopen=False)
                except PortGone as exc:
                    if self.motion_refused or self._closed:
                        raise
                    why = str(exc)
                else:
                    self._last_was_drive = sent[0] == codec.Opcode.DRIVE
                    self._commanded = sent_wheels
                    self._last_motion = time.monotonic()
                    break
            self._reopen(generation, why)
        self._moved.set()

    def _watch(self) -> None:
        """Sleep while the wheels are still; while they move, wake when the last command expires."""
        assert self.watchdog_s
        while not self._closed:
            if self._commanded == (0.0, 0.0):
                self._moved.wait(1.0)
                self._moved.clear()
                continue
            remaining = self._last_motion + self.watchdog_s - time.monotonic()
            if remaining > 0:
                time.sleep(remaining)
                continue
            log.warning("watchdog: no motion command for %.2f s, stopping the wheels", self.watchdog_s)
            self.watchdog_trips += 1
            try:
                self.stop()
            except DeviceError:
                return

    # -- LEDs and songs -------------------------------------------------------------------------
    def leds(self, on: Sequence[str] = (), power_color: int = 0, power_intensity: int = 0) -> None:
        """Light the named LEDs (the model's `led_bits`); power colour 0 green .. 255 red."""
        bits = 0
        for name in on:
            if name not in self.spec.led_bits:
                raise codec.CommandRangeError(f"{self.spec.name} has no LED {name!r}: {', '.join(self.spec.led_bits)}")
            bits |= self.spec.led_bits[name]
        self._send(codec.leds(bits, power_color, power_intensity))

    def song(self, number: int, notes: Sequence[tuple[int, float]]) -> None:
        """Define a song of (MIDI note, duration in seconds)."""
        self._send(codec.song(self.spec, number, [(note, int(round(d * 64))) for note, d in notes]))

    def play(self, number: int) -> None:
        self._send(codec.play(self.spec, number))

    # -- sensors on request ---------------------------------------------------------------------
    def query(self, ids: Sequence[int]) -> SensorValues:
        """Query List: one reply of bare data for `ids` (no checksum on the wire)."""
        return self._request(codec.query_list(self.spec, ids), Layout.of(self.spec, ids),
                             f"a Query List of packets {list(ids)}")

    def sensors(self, packet_id: int) -> SensorValues:
        return self._request(codec.sensors(self.spec, packet_id), Layout.of(self.spec, [packet_id]),
                             f"Sensors packet {packet_id}")

    def _request(self, command: bytes, layout: Layout, what: str, retries: int = 1) -> SensorValues:
        """Send a query and decode its bare reply, checked by its length and ranges only. A reply
        that fails them is asked for again (`retries`), after the line has gone quiet, and so is
        one lost to a port that went away (reopened first). A transcript (replay://) holds no
        second try: there, the first outcome stands."""
        if self._reader is not None:
            raise DeviceError("the stream is running; pause_stream() before a query")
        last: M3labError | None = None
        for attempt in range(retries + 1):
            generation = self._generation
            try:
                if last is not None and not isinstance(last, PortGone):
                    self._drain(0.02)  # the rest of a reply that came longer than it should
                self._send(command)
                return layout.decode(self._read_exact(layout.size, what))
            except ReplayMismatch:
                if last is None:
                    raise
                raise last from None
            except PortGone as exc:
                last = exc
                if attempt == retries:
                    raise
                self._reopen(generation, str(exc))
            except ProtocolError as exc:
                last = exc
                if attempt == retries:
                    raise
        raise AssertionError("not reached")

    def read_all(self) -> SensorValues:
        """Every sensor in one checksummed stream frame (group 6, or 100 on the Create 2)."""
        self.stream([self.spec.full_group])
        try:
            return self.next_reading().values
        finally:
            self.pause_stream()

    # -- the stream -----------------------------------------------------------------------------
    def stream(self, ids: Sequence[int] | None = None) -> None:
        """Start streaming `ids` (default: what the odometry needs) every 15 ms."""
        ids = list(ids) if ids is not None else list(ODOMETRY_STREAM[self.spec.name])
        layout = FrameLayout(self.spec, ids)
        wire_s = layout.length * 10 / self._port.baudrate  # 8N1: ten bits a byte
        if wire_s > FRAME_PERIOD_S:
            raise codec.CommandRangeError(
                f"a stream of packets {ids} is {layout.length} bytes a frame, {wire_s * 1e3:.1f} ms at "
                f"{self._port.baudrate} baud: more than the {FRAME_PERIOD_S * 1e3:.0f} ms between frames")
        self._stop_reader()
        self._parser = StreamParser(layout)
        self._rx_since_frame = self._checksum_errors_at_frame = 0
        self._stream_ids = ids
        self._send(codec.stream(self.spec, ids))
        self._start_reader()

    def pause_stream(self) -> None:
        self._stream_ids = None
        self._send(codec.pause_stream())
        self._stop_reader()
        self._drain(2 * FRAME_PERIOD_S)

    def resume_stream(self) -> None:
        if self._parser is None:
            raise DeviceError("no stream to resume: call stream() first")
        self._parser.reset()
        self._stream_ids = list(self._parser.layout.layout.ids)
        self._send(codec.resume_stream())
        self._start_reader()

    @property
    def stream_stats(self) -> StreamStats:
        return self._parser.stats if self._parser else StreamStats()

    @property
    def latest(self) -> Reading | None:
        return self._latest

    @property
    def pose(self) -> Pose:
        return self.odometry.pose

    def pose_at(self, t: float) -> Pose:
        """The odometry pose at monotonic time `t`: the last one read by then (the oldest kept if
        `t` is before it; the current one if `t` is now or later, or none is kept)."""
        history = list(self._history)
        if not history or t >= history[-1][0]:
            return self.odometry.pose
        k = bisect.bisect_right([at for at, _ in history], t)
        return history[max(0, k - 1)][1]

    def next_reading(self, timeout_s: float | None = None) -> Reading:
        """The oldest reading not yet returned, waiting up to `timeout_s` for one.

        While it waits, the call reads and parses the port itself (the reader thread stands by),
        so a loop over the readings costs one wake-up a frame. At most MAX_BACKLOG readings wait;
        older ones are dropped. What stopped the stream (a dead port, say) is raised here, to
        this call and every later one.
        """
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        readings = self._readings
        deadline = time.monotonic() + timeout_s
        while True:
            if readings.empty() and self._reading_stream.is_set():
                reading = self._read_as_caller(readings, deadline)
                if reading is not None:
                    return reading
            try:
                item = readings.get(timeout=max(0.0, deadline - time.monotonic()))
                break
            except queue.Empty:
                if self.link.lost_at is None or not self._reading_stream.is_set():
                    raise self._silence_error(timeout_s) from None
            # the port is being reopened: the caller waits (a behaviour pauses) while there is patience left
            if self.link.remaining_s() <= 0:
                raise self.link.give_up("no stream frame since the port was lost") from None
            deadline = time.monotonic() + min(timeout_s, self.link.remaining_s())
        if isinstance(item, BaseException):
            readings.put(item)
            raise item
        return item

    def _read_as_caller(self, readings: queue.SimpleQueue[Reading | BaseException], deadline: float) -> Reading | None:
        """Read the port in the calling thread until `deadline`: the first new reading (any others
        are queued), or None when readings came by the queue, the stream stopped, the time ran
        out, or reading failed (the error is then queued)."""
        now = self._caller_read_at = time.monotonic()  # the reader thread stands by from its next frame on
        io = self._io
        if not io.acquire(timeout=max(0.0, deadline - now)):
            return None
        try:
            timeout = self._port.timeout
            while readings.empty() and self._reading_stream.is_set():
                new = self._read_chunk(min(timeout, deadline - now))
                if new:
                    if len(new) > 1:
                        self._publish(new[1:])
                    return new[0]
                now = self._caller_read_at = time.monotonic()
                if now >= deadline:
                    break
        except (serial.SerialException, OSError, TypeError) as exc:
            self._fail(DeviceError(f"reading the stream from {self.url} failed: {exc}"))
        except Exception as exc:  # noqa: BLE001 (a parser or odometry bug ends the stream, as in the reader thread)
            self._fail(exc)
        finally:
            self._caller_read_at = time.monotonic()
            io.release()
        return None

    def _silence_error(self, timeout_s: float) -> DeviceError | ProtocolError:
        """Why no frame came: checksum failures, bytes that are no frame, or nothing at all."""
        failed = self.stream_stats.checksum_errors - self._checksum_errors_at_frame
        if failed:
            return ProtocolError(f"checksum error: {failed} stream frames from {self.url} failed "
                                 f"their checksum in {timeout_s} s and none passed")
        if self._rx_since_frame:
            return DeviceError(f"wrong device on {self.url}: {self._rx_since_frame} bytes in {timeout_s} s "
                               f"but no Create stream frame")
        return DeviceError(f"no answer from {self.url}: no stream frame in {timeout_s} s")

    def _start_reader(self) -> None:
        self._readings = queue.SimpleQueue()  # a reading from before is of another stream or another time
        self._reader_wake = threading.Event()
        self._caller_read_at = -math.inf
        self._reading_stream.set()
        self._reader = threading.Thread(target=self._read_stream, name="create-stream", daemon=True)
        self._reader.start()

    def _stop_reader(self) -> None:
        self._reading_stream.clear()
        self._reader_wake.set()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=1.0)
        self._reader = None
        if self._io.acquire(timeout=1.0):  # a caller reading the port ends its read first
            self._io.release()

    def _read_stream(self) -> None:
        """The reader thread; whatever stops it is handed to the caller by next_reading()."""
        try:
            self._read_frames()
        except (serial.SerialException, OSError, TypeError) as exc:
            self._fail(DeviceError(f"reading the stream from {self.url} failed: {exc}"))
        except M3labError as exc:  # the port stayed gone: one line to the caller, no thread traceback
            self._fail(exc)
        except BaseException as exc:
            self._fail(exc)
            raise

    def _fail(self, exc: BaseException) -> None:
        """End the stream with `exc`, which next_reading() raises after the readings before it."""
        self._reading_stream.clear()
        self._reader_wake.set()
        self._readings.put(exc)

    def _read_frames(self) -> None:
        io = self._io
        wake = self._reader_wake
        timeout = self._port.timeout
        while self._reading_stream.is_set():
            idle = time.monotonic() - self._caller_read_at
            if idle < HANDOVER_S:  # a caller is reading the port: stand by
                wake.wait(HANDOVER_S - idle)
                continue
            if not io.acquire(timeout=HANDOVER_S):
                continue
            try:
                if self._reading_stream.is_set() and (new := self._read_chunk(timeout)):
                    self._publish(new)
            finally:
                io.release()

    def _read_chunk(self, timeout: float) -> list[Reading]:
        """Wait up to `timeout` for stream bytes, feed them to the parser; the new readings.

        Called with _io held. On a plain tty or pty it waits in select() and reads the descriptor
        itself: one wake-up and two system calls a frame, without pyserial's per-read Python.
        URL handlers (spy://, record://, replay://) keep going through their own read().
        """
        parser = self._parser
        assert parser is not None
        length = parser.layout.length
        # Ask for the rest of the frame in progress: a whole frame then costs one read.
        want = length - parser.pending % length
        generation, fd = self._generation, self._fd
        try:
            if fd is None:
                data = self._port.read(want)  # waits up to the port's own timeout
            elif not select.select((fd,), (), (), timeout)[0]:
                return []
            else:
                data = read_descriptor(fd, want)
        except (*PORT_ERRORS, ValueError) as exc:  # ValueError: select() on a descriptor closed meanwhile
            self._reopen(generation, f"reading the stream failed: {exc}")
            return []
        if not data:
            return []
        self._rx_since_frame += len(data)
        frames = parser.feed(data)
        if not frames:
            return []
        self._rx_since_frame = parser.pending
        self._checksum_errors_at_frame = parser.stats.checksum_errors
        if self.link.lost_at is not None:
            self.link.back()  # a frame came on the reopened port: the outage is over
        now = time.monotonic()
        new = []
        for values in frames:
            self._seq += 1
            pose = self._update_odometry(values)
            if pose is not None:
                self._history.append((now, pose))
            new.append(Reading(values, now, self._seq, pose))
        self._latest = new[-1]
        return new

    def _publish(self, new: list[Reading]) -> None:
        """Queue readings for next_reading(), keeping the newest MAX_BACKLOG."""
        readings = self._readings
        try:
            while readings.qsize() > max(0, MAX_BACKLOG - len(new)):
                readings.get_nowait()  # nobody is reading: keep the newest
        except queue.Empty:
            pass
        for reading in new[-MAX_BACKLOG:]:
            readings.put(reading)

    def _update_odometry(self, values: SensorValues) -> Pose | None:
        if isinstance(self.odometry, Create2Odometry):
            if "left_encoder_counts" not in values:
                return None
            return self.odometry.update(values["left_encoder_counts"], values["right_encoder_counts"])
        if "distance_mm" not in values or "angle_deg" not in values:
            return None
        right, left = self._requested_wheels(values)
        if "oi_mode" in values and values["oi_mode"] < 2:
            right = left = 0.0  # in passive (or after a safety stop) the wheels do not follow commands
        return self.odometry.update(values["distance_mm"], values["angle_deg"], right, left, FRAME_PERIOD_S)

    def _requested_wheels(self, values: SensorValues) -> tuple[float, float]:
        """The wheel speeds the Create was executing during this frame.

        The frame's own requested-velocity packets are timed right even when frames arrive late;
        packets 39/40 belong to Drive and 41/42 to Drive Direct, so the kind of the last command
        sent picks the pair. Without them, the last command sent is the estimate.
        """
        if self._last_was_drive and "requested_radius_mm" in values:
            return wheel_speeds_for_drive(values["requested_velocity_mm_s"], values["requested_radius_mm"],
                                          self.spec.axle_m * 1e3)
        if not self._last_was_drive and "requested_right_velocity_mm_s" in values:
            return values["requested_right_velocity_mm_s"], values["requested_left_velocity_mm_s"]
        return self._commanded

    # -- bytes ----------------------------------------------------------------------------------
    def _send(self, data: bytes, reopen: bool = True) -> None:
        """Write a command; a port that fails under it is reopened (see _reopen) and it is sent again."""
        while True:
            if self._closed:
                raise DeviceError(f"the Create on {self.url} is closed")
            generation = self._generation
            with self._write_lock:
                try:
                    self._port.write(data)
                    return
                except PORT_ERRORS as exc:
                    why = f"writing failed: {exc}"
            if not reopen or self.motion_refused:  # closing, or made safe (maybe in a signal handler): no waiting
                raise PortGone(f"{self.url}: {why}")
            self._reopen(generation, why)

    def _reopen(self, generation: int, why: str) -> None:
        """Reopen a port that failed, within `link.patience_s`; then DeviceGone. The first thing
        written to the new port is a stop when the last command was motion: the Open Interface
        has no command timeout, so a Create whose port went away drove on, and nothing could
        stop it meanwhile. A stream that was running is asked for again."""
        with self._reopen_lock:
            if generation != self._generation or self._closed:
                return  # another thread reopened it already (or the Create is being closed)
            self._fd = None
            with contextlib.suppress(*PORT_ERRORS):
                self._port.close()
            while True:
                port = self.link.reopen(lambda: open_port(self.url, self._baudrate, timeout=0.05), why)
                try:
                    with self._write_lock:
                        if self._commanded != (0.0, 0.0):
                            port.write(codec.drive_direct(0, 0))
                            self._commanded = (0.0, 0.0)
                            log.warning("Create on %s: stopped at once on the reopened port (it drove on its last "
                                        "command while the port was gone)", self.url)
                        if self._stream_ids is not None:
                            port.write(codec.stream(self.spec, self._stream_ids))
                    break
                except PORT_ERRORS as exc:
                    why = f"writing to the reopened port failed: {exc}"
                    with contextlib.suppress(*PORT_ERRORS):
                        port.close()
            self._port = port
            self._fd = descriptor(port) if type(port) is serial.Serial else None
            if self._parser is not None:
                self._parser.reset()  # the bytes before the outage end no frame
            self._rx_since_frame = 0
            self._generation += 1
            if self._stream_ids is None:
                self.link.back()  # nothing streams to show it back: the port that took the writes has to do
            # else the first frame on the reopened port ends the outage (in _read_chunk)

    def _read_exact(self, n: int, what: str) -> bytes:
        deadline = time.monotonic() + self.timeout_s
        buf = bytearray()
        while len(buf) < n and time.monotonic() < deadline:
            try:
                buf += self._port.read(n - len(buf))
            except PORT_ERRORS as exc:
                raise PortGone(f"reading from {self.url} failed: {exc}") from None
        if len(buf) < n:
            raise DeviceError(f"no answer from {self.url} to {what}: {len(buf)} of {n} bytes in {self.timeout_s} s")
        return bytes(buf)

    def _read_some(self, wait_s: float) -> bytes:
        deadline = time.monotonic() + wait_s
        buf = bytearray()
        while time.monotonic() < deadline:
            try:
                buf += self._port.read(self._port.in_waiting or 1)
            except PORT_ERRORS as exc:
                raise PortGone(f"reading from {self.url} failed: {exc}") from None
        return bytes(buf)

    def _drain(self, quiet_s: float, limit_s: float = 0.5) -> None:
        """Discard input until the line has been quiet for `quiet_s` (or `limit_s` has passed)."""
        deadline = time.monotonic() + limit_s
        while self._read_some(quiet_s) and time.monotonic() < deadline:
            pass
