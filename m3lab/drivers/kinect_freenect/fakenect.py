"""libfreenect's `fakenect` recording format, read and written by the project's own code.

Checked against libfreenect's fakenect/record.c and fakenect/fakenect.c:

- a directory with `INDEX.txt`, one file name per line, in the order they were recorded;
- names are `<type>-<time>-<timestamp>.<ext>` printed with `"%c-%f-%u.%s"`: time is the host's
  gettimeofday() in seconds with 6 decimals, timestamp the Kinect's uint32 frame timestamp;
- `d-….pgm`: `P5 640 480 65535\\n` then the raw DEPTH_11BIT buffer, uint16 in the recording
  machine's byte order (little-endian on x86), which is *not* PGM's big-endian, so cv2.imread
  misreads it;
- `r-….ppm`: `P6 640 480 255\\n` then packed RGB;
- `a-….dump`: the bare freenect_raw_tilt_state struct (accelerometer counts, tilt angle in
  half-degrees, motor status), written after the frames with the last frame's timestamp.
  This is where the tilt angle per frame lives, so m3lab needs no sidecar for it.

Debian's fakenect library cannot replace libfreenect under the Python binding (libfreenect_sync
needs freenect_camera_to_world, which fakenect lacks), so replay goes through this reader.
"""

from __future__ import annotations

import bisect
import re
import sys
import time as _time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from m3lab.drivers.kinect_freenect.calibration import HEIGHT, RAW_NO_DATA, WIDTH
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.errors import M3labError, ProtocolError

INDEX = "INDEX.txt"
NAME = re.compile(r"^(?P<kind>[dra])-(?P<time>\d+(?:\.\d*)?)-(?P<timestamp>\d+)\.(?P<ext>pgm|ppm|dump)$")
EXTENSIONS = {"d": "pgm", "r": "ppm", "a": "dump"}
RGB_PAIRING_WINDOW = 0.1  # s: an RGB frame further than this in host time from a depth frame is not paired


class RecordingError(M3labError):
    """A recording directory cannot be used: missing, malformed, or would overwrite data."""


@dataclass(frozen=True)
class IndexEntry:
    kind: str  # "d" depth, "r" rgb, "a" accelerometer/tilt state
    time: float
    timestamp: int
    name: str


def entry_name(kind: str, time: float, timestamp: int) -> str:
    """The file name fakenect-record gives this entry (C's "%c-%f-%u.%s")."""
    return f"{kind}-{time:f}-{timestamp & 0xFFFFFFFF:d}.{EXTENSIONS[kind]}"


def parse_entry(line: str, where: str) -> IndexEntry:
    match = NAME.match(line)
    if not match:
        raise ProtocolError(f"{where}: '{line}' is not a fakenect file name (<d|r|a>-<time>-<timestamp>.<pgm|ppm|dump>)")
    if EXTENSIONS[match["kind"]] != match["ext"]:
        raise ProtocolError(f"{where}: '{line}' has the wrong extension for its type")
    return IndexEntry(match["kind"], float(match["time"]), int(match["timestamp"]), line)


# --- PNM codecs (pure: bytes <-> arrays) ---------------------------------------------------


def encode_depth(raw: np.ndarray, byte_order: str = sys.byteorder) -> bytes:
    """A depth frame as fakenect writes it: the PGM header and uint16 in `byte_order`."""
    raw = np.asarray(raw)
    if raw.shape != (HEIGHT, WIDTH):
        raise ValueError(f"depth frame must be {HEIGHT}x{WIDTH}, got {raw.shape}")
    dtype = "<u2" if byte_order == "little" else ">u2"
    return f"P5 {WIDTH} {HEIGHT} 65535\n".encode() + raw.astype(dtype).tobytes()


def encode_rgb(rgb: np.ndarray) -> bytes:
    rgb = np.asarray(rgb)
    if rgb.shape != (HEIGHT, WIDTH, 3):
        raise ValueError(f"RGB frame must be {HEIGHT}x{WIDTH}x3, got {rgb.shape}")
    return f"P6 {WIDTH} {HEIGHT} 255\n".encode() + rgb.astype(np.uint8).tobytes()


def _split_header(data: bytes, magic: bytes, maxval: int, where: str) -> tuple[int, int, bytes]:
    """fakenect's header is one line: `<magic> <width> <height> <maxval>\\n`."""
    newline = data.find(b"\n", 0, 64)
    if newline < 0:
        raise ProtocolError(f"{where}: no one-line PNM header")
    fields = data[:newline].split()
    if len(fields) != 4 or fields[0] != magic:
        raise ProtocolError(f"{where}: header {data[:newline]!r}, expected '{magic.decode()} W H {maxval}'")
    try:
        width, height, value = (int(f) for f in fields[1:])
    except ValueError:
        raise ProtocolError(f"{where}: header {data[:newline]!r} has non-numeric fields") from None
    if value != maxval:
        raise ProtocolError(f"{where}: maxval {value}, expected {maxval}")
    return width, height, data[newline + 1 :]


def decode_depth(data: bytes, where: str = "depth frame", byte_order: str = "auto") -> np.ndarray:
    """Raw 11-bit disparity from a fakenect `d-….pgm`.

    `byte_order="auto"` picks the order in which every value fits in 11 bits (a frame in the
    wrong order has high bits set almost everywhere); ties go to little-endian, as on x86.
    """
    width, height, body = _split_header(data, b"P5", 65535, where)
    if len(body) != width * height * 2:
        raise ProtocolError(f"{where}: {len(body)} bytes of pixels, expected {width * height * 2} for {width}x{height}x2")
    little = np.frombuffer(body, dtype="<u2").reshape(height, width)
    if byte_order == "little":
        return little.astype(np.uint16)
    big = np.frombuffer(body, dtype=">u2").reshape(height, width)
    if byte_order == "big":
        return big.astype(np.uint16)
    if little.max() <= RAW_NO_DATA:
        return little.astype(np.uint16)
    if big.max() <= RAW_NO_DATA:
        return big.astype(np.uint16)
    raise ProtocolError(f"{where}: values exceed 11 bits in either byte order; not a DEPTH_11BIT frame")


def decode_rgb(data: bytes, where: str = "RGB frame") -> np.ndarray:
    width, height, body = _split_header(data, b"P6", 255, where)
    if len(body) != width * height * 3:
        raise ProtocolError(f"{where}: {len(body)} bytes of pixels, expected {width * height * 3}")
    return np.frombuffer(body, dtype=np.uint8).reshape(height, width, 3).copy()


# --- reader -----------------------------------------------------------------------------


class FakenectReader:
    """Replays a fakenect directory as KinectFrames, one per depth frame."""

    def __init__(self, directory: str | Path, byte_order: str = "auto") -> None:
        self.directory = Path(directory)
        self.byte_order = byte_order
        index = self.directory / INDEX
        if not self.directory.is_dir():
            raise RecordingError(f"recording directory not found: {self.directory}")
        if not index.is_file():
            raise RecordingError(f"{self.directory} has no {INDEX}: not a fakenect recording")
        from m3lab.config import read_text

        lines = [line.strip() for line in read_text(index, "fakenect index").splitlines()]
        self.entries = [parse_entry(line, f"{index}:{n}") for n, line in enumerate(lines, 1) if line]

    def __len__(self) -> int:
        return sum(1 for e in self.entries if e.kind == "d")

    def _read(self, entry: IndexEntry) -> bytes:
        path = self.directory / entry.name
        try:
            return path.read_bytes()
        except FileNotFoundError:
            raise RecordingError(f"{path} is listed in {INDEX} but missing") from None

    def tilt_state(self, entry: IndexEntry) -> TiltState | None:
        data = self._read(entry)
        try:
            return TiltState.unpack(data, str(self.directory / entry.name))
        except ProtocolError:
            return None  # an older record's struct layout; fakenect substitutes dummy values too

    def frames(self, with_rgb: bool = True) -> Iterator[KinectFrame]:
        """Each depth frame with the tilt state recorded for it and the nearest RGB frame."""
        tilt_for = self._tilt_entries()
        rgb = sorted((e for e in self.entries if e.kind == "r"), key=lambda e: e.time)
        rgb_times = [e.time for e in rgb]
        for i, entry in enumerate(self.entries):
            if entry.kind != "d":
                continue
            depth = decode_depth(self._read(entry), str(self.directory / entry.name), self.byte_order)
            rgb_entry = _nearest(rgb, rgb_times, entry.time) if with_rgb else None
            tilt_entry = tilt_for.get(i)
            yield KinectFrame(
                depth=depth,
                depth_format="11bit",
                rgb=decode_rgb(self._read(rgb_entry), str(self.directory / rgb_entry.name)) if rgb_entry else None,
                timestamp=entry.timestamp,
                time=entry.time,
                tilt=self.tilt_state(tilt_entry) if tilt_entry else None,
            )

    def _tilt_entries(self) -> dict[int, IndexEntry]:
        """For each depth entry, its tilt snapshot.

        record.c snapshots the tilt state after every USB event batch, tagged with the last
        frame's timestamp: so the first snapshot after a depth frame (before the next one) is
        its own; failing that, the latest before it, or for the very first frames the first one.
        """
        result: dict[int, IndexEntry] = {}
        last: IndexEntry | None = None
        waiting: list[int] = []  # depth entries that have no snapshot after them yet
        for i, entry in enumerate(self.entries):
            if entry.kind == "d":
                for j in waiting:  # the next frame came first: keep the snapshot before
                    if last is not None:
                        result[j] = last
                waiting = [i]
            elif entry.kind == "a":
                for j in waiting:
                    result[j] = entry
                waiting = []
                last = entry
        for j in waiting:
            if last is not None:
                result[j] = last
        first = next((e for e in self.entries if e.kind == "a"), None)
        for i, entry in enumerate(self.entries):
            if entry.kind == "d" and i not in result and first is not None:
                result[i] = first
        return result


def _nearest(entries: list[IndexEntry], times: list[float], t: float) -> IndexEntry | None:
    """The entry nearest in host time, if within the pairing window."""
    k = bisect.bisect_left(times, t)
    best = min((entries[j] for j in (k - 1, k) if 0 <= j < len(entries)), key=lambda e: abs(e.time - t), default=None)
    return best if best is not None and abs(best.time - t) <= RGB_PAIRING_WINDOW else None


# --- writer -----------------------------------------------------------------------------


class FakenectWriter:
    """Writes frames as fakenect-record does, never overwriting a file.

    A directory that already holds files is refused unless `append` is set; then the new
    entries are appended to the existing INDEX.txt (recorded data is never lost).
    """

    def __init__(self, directory: str | Path, append: bool = False) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise RecordingError(f"{self.directory} exists and is not a directory")
        if self.directory.is_dir() and any(self.directory.iterdir()) and not append:
            raise RecordingError(f"{self.directory} is not empty; refusing to record into it (use --force to add to it)")
        self.count = 0

    def _write(self, kind: str, time: float, timestamp: int, payload: bytes) -> Path:
        self.directory.mkdir(parents=True, exist_ok=True)  # only now: a failed grab leaves nothing behind
        return self._write_file(kind, time, timestamp, payload)

    def _write_file(self, kind: str, time: float, timestamp: int, payload: bytes) -> Path:
        name = entry_name(kind, time, timestamp)
        path = self.directory / name
        try:
            with open(path, "xb") as fh:
                fh.write(payload)
        except FileExistsError:
            raise RecordingError(f"{path} already exists; refusing to overwrite it") from None
        with open(self.directory / INDEX, "a") as index:
            index.write(name + "\n")
        return path

    def write_depth(self, raw: np.ndarray, timestamp: int, time: float | None = None) -> Path:
        return self._write("d", _time.time() if time is None else time, timestamp, encode_depth(raw))

    def write_rgb(self, rgb: np.ndarray, timestamp: int, time: float | None = None) -> Path:
        return self._write("r", _time.time() if time is None else time, timestamp, encode_rgb(rgb))

    def write_tilt(self, tilt: TiltState, timestamp: int, time: float | None = None) -> Path:
        return self._write("a", _time.time() if time is None else time, timestamp, tilt.pack())

    def write_frame(self, frame: KinectFrame) -> None:
        """Depth, then RGB, then the tilt snapshot tagged with the frame's timestamp."""
        if frame.depth_format != "11bit":
            raise RecordingError(f"fakenect stores raw 11-bit depth only, this frame is {frame.depth_format}")
        if frame.depth is not None:
            self.write_depth(frame.depth, frame.timestamp, frame.time)
        if frame.rgb is not None:
            self.write_rgb(frame.rgb, frame.timestamp, frame.time)
        if frame.tilt is not None:
            self.write_tilt(frame.tilt, frame.timestamp, frame.time)
        self.count += 1
