"""SCIP 2.0, the Hokuyo URG's serial protocol, as pure code from bytes to values and back.

No port in here: `encode_command` makes a command line, `ReplyFramer` cuts a byte stream into
replies (incrementally, resynchronising after damage), `parse_reply` checks a reply's echo,
status and line sums, and the `parse_*` functions turn replies into typed values. Scan data is
decoded with numpy because a 682-step scan is 2046 characters in 32 checked lines.

Facts from the SCIP 2.0 specification (Hokuyo C-42-03320B) and the project's field notes:
a line's sum is (sum of its bytes & 0x3F) + 0x30; in VV/PP/II lines `LABEL:VALUE;S` the sum
covers `LABEL:VALUE`; each character carries 6 bits plus 0x30; data lines hold 64 characters.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from m3lab.errors import DeviceError, ProtocolError

LF = 0x0A
CHAR_MIN, CHAR_MAX = 0x30, 0x6F  # 6 bits of payload plus 0x30
DATA_LINE_CHARS = 64
MAX_TAG = 16
MAX_LINE = 4096  # longer runs without LF are garbage, not SCIP
TIMESTAMP_BITS = 24


class ChecksumError(ProtocolError):
    """A line's sum character does not match its bytes."""


class StatusError(ProtocolError, DeviceError):
    """The sensor answered a command with an error status; `code` is the 2-character status.

    It is a DeviceError (the device reports a fault) and a ProtocolError (the decoders reject the
    reply), so a caller of the decoders only ever has to catch ProtocolError.
    """

    def __init__(self, command: str, code: str, meaning: str) -> None:
        super().__init__(f"URG refused {command}: status {code!r}: {meaning}")
        self.command = command
        self.code = code
        self.meaning = meaning


# Status codes from the SCIP 2.0 specification, as data. Ranges are expanded by `status_meaning`.
STATUS_MEANINGS: dict[str, str] = {
    "00": "ok",
    "99": "streamed scan",
    "0A": "unable to create transmission data or reply internally",
    "0B": "buffer shortage, or a command repeated that is already being processed",
    "0C": "command with insufficient parameters (1)",
    "0D": "undefined command (1)",
    "0E": "undefined command (2), or SCIP2.0 sent when already in SCIP 2.0",
    "0F": "command with insufficient parameters (2)",
    "0G": "string characters (tag) longer than 16",
    "0H": "string characters (tag) with invalid letters",
    "0I": "sensor is in firmware update mode",
    "10": "the laser is off",
    "98": "resumption of processing after confirming normal laser operation",
}
COMMAND_STATUS: dict[str, dict[str, str]] = {
    "scan": {
        "01": "starting step has a non-numeric value",
        "02": "end step has a non-numeric value",
        "03": "cluster count has a non-numeric value",
        "04": "end step is out of range",
        "05": "end step is smaller than the starting step",
        "06": "scan interval has a non-numeric value",
        "07": "number of scans has a non-numeric value",
    },
    "BM": {"01": "unable to switch the laser on (malfunction)", "02": "the laser is already on"},
    "TM": {
        "01": "invalid control code",
        "02": "adjust mode on requested when already on",
        "03": "adjust mode off requested when already off",
        "04": "time requested while adjust mode is off",
    },
}
SCAN_COMMANDS = ("GD", "GS", "MD", "MS")
ENCODING_WIDTH = {"GD": 3, "MD": 3, "GS": 2, "MS": 2}


def status_meaning(command: str, code: str) -> str:
    """A person-readable meaning of a status code for a command."""
    group = "scan" if command in SCAN_COMMANDS else command
    if code in COMMAND_STATUS.get(group, {}):
        return COMMAND_STATUS[group][code]
    if code in STATUS_MEANINGS:
        return STATUS_MEANINGS[code]
    if code.isdigit() and 21 <= int(code) <= 49:
        return "processing stopped to verify an error"
    if code.isdigit() and 50 <= int(code) <= 97:
        return "hardware trouble (laser, motor or other malfunction)"
    return "unknown status"


# --- characters, sums and numbers -----------------------------------------------------------
def checksum(data: bytes) -> int:
    """The SCIP sum character of `data`: (sum of bytes & 0x3F) + 0x30."""
    return (sum(data) & 0x3F) + 0x30


def encode_value(value: int, width: int) -> bytes:
    """`value` in `width` 6-bit characters (2, 3 or 4), most significant first."""
    if not 0 <= value < 1 << (6 * width):
        raise ValueError(f"{value} does not fit in {width} SCIP characters")
    return bytes(((value >> (6 * (width - 1 - i))) & 0x3F) + 0x30 for i in range(width))


def decode_value(chars: bytes) -> int:
    """The number that 6-bit characters encode; a character outside 0x30..0x6F is a ProtocolError."""
    value = 0
    for c in chars:
        if not CHAR_MIN <= c <= CHAR_MAX:
            raise ProtocolError(f"SCIP character {bytes([c])!r} outside '0'..'o' in {bytes(chars)!r}")
        value = (value << 6) | (c - 0x30)
    return value


def encode_values(values: np.ndarray, width: int) -> bytes:
    """Many values in `width` characters each (for the simulator): the inverse of `decode_values`."""
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * width)):
        raise ValueError(f"values outside 0..{(1 << (6 * width)) - 1} for {width} characters")
    shifts = 6 * np.arange(width - 1, -1, -1)
    return (((v[:, None] >> shifts) & 0x3F) + 0x30).astype(np.uint8).tobytes()


def decode_values(chars: np.ndarray, width: int) -> np.ndarray:
    """Vectorised decoding of a run of characters (uint8 array) into int64 values."""
    if chars.size % width:
        raise ProtocolError(f"{chars.size} data characters do not split into {width}-character values")
    six_bits = chars - np.uint8(0x30)  # below '0' wraps round to 0xD0.., so one test finds both ends
    if six_bits.size and six_bits.max() > 0x3F:
        bad = chars[six_bits > 0x3F][0]
        raise ProtocolError(f"SCIP data character {bytes([bad])!r} outside '0'..'o'")
    return six_bits.reshape(-1, width).astype(np.int64) @ _WEIGHTS[width]


_WEIGHTS = {w: np.array([1 << (6 * (w - 1 - i)) for i in range(w)], dtype=np.int64) for w in (2, 3, 4)}


def add_sum(line: bytes) -> bytes:
    """A line with its sum character appended (used to build replies)."""
    return line + bytes([checksum(line)])


def check_line(line: bytes, what: str) -> bytes:
    """The content of a line whose last byte is its sum; a wrong sum is a ChecksumError."""
    if len(line) < 2:
        raise ProtocolError(f"{what}: line {line!r} too short to carry a sum")
    content, got = line[:-1], line[-1]
    if checksum(content) != got:
        raise ChecksumError(f"{what}: bad sum in {line!r}: expected {chr(checksum(content))!r}, got {chr(got)!r}")
    return content


# --- commands -------------------------------------------------------------------------------
_TAG = re.compile(rb"[\x21-\x3a\x3c-\x7e]{0,16}")  # visible ASCII except ';'


def encode_command(command: str, params: str = "", tag: str = "") -> bytes:
    """A command line: two letters (or SCIP2.0), its parameters, an optional `;tag`, then LF."""
    body = (command + params).encode("ascii")
    if tag:
        raw_tag = tag.encode("ascii")
        if len(raw_tag) > MAX_TAG or not _TAG.fullmatch(raw_tag):
            raise ValueError(f"SCIP tag {tag!r} must be up to {MAX_TAG} visible characters without ';'")
        body += b";" + raw_tag
    if b"\n" in body or b"\r" in body:
        raise ValueError(f"SCIP command {body!r} contains a line end")
    return body + b"\n"


def scan_command(command: str, start: int, end: int, cluster: int = 1, interval: int = 0, scans: int = 0, tag: str = "") -> bytes:
    """GD/GS (`start`, `end`, `cluster`) or MD/MS (also `interval` skipped scans and `scans`, 0 = forever)."""
    if command not in SCAN_COMMANDS:
        raise ValueError(f"{command!r} is not a scan command")
    if not (0 <= start <= end <= 9999 and 0 <= cluster <= 99):
        raise ValueError(f"bad scan range {start}..{end} cluster {cluster}")
    params = f"{start:04d}{end:04d}{cluster:02d}"
    if command[0] == "M":
        if not (0 <= interval <= 9 and 0 <= scans <= 99):
            raise ValueError(f"bad scan interval {interval} or number of scans {scans}")
        params += f"{interval:1d}{scans:02d}"
    return encode_command(command, params, tag)


# --- framing --------------------------------------------------------------------------------
class ReplyFramer:
    """Cuts a byte stream into replies: lines up to an empty line.

    A reply's lines come out without their LFs. When a line holds one of `echoes` (the command
    echoes the host is waiting for, such as a stream's frame echo) while a reply is still open,
    the open reply lost its closing LF: it is closed there, so one damaged frame never swallows
    the next one.
    """

    def __init__(self) -> None:
        self.echoes: tuple[bytes, ...] = ()
        self._partial = bytearray()
        self._lines: list[bytes] = []
        self.discarded = 0  # bytes thrown away as garbage (overlong lines)

    def feed(self, data: bytes) -> list[list[bytes]]:
        self._partial += data
        buf = self._partial
        if data.find(b"\n") < 0 and len(buf) <= MAX_LINE:
            return []
        text = bytes(buf)
        if self._echoes_where_replies_start(text):
            replies = self._split(text)
        else:
            replies = self._scan(text)
        if len(buf) > MAX_LINE:
            self.discarded += len(buf)
            buf.clear()
        return replies

    def _echoes_where_replies_start(self, text: bytes) -> bool:
        """Does every expected echo in `text` begin a line that opens a new reply? Then no open
        reply needs closing at an echo, and the lines can be cut without looking into each one."""
        for echo in self.echoes:
            i = text.find(echo)
            while i >= 0:
                if i == 0:
                    if self._lines:
                        return False
                elif text[i - 1] != LF or (i >= 2 and text[i - 2] != LF) or (i == 1 and self._lines):
                    return False
                i = text.find(echo, i + 1)
        return True

    def _split(self, text: bytes) -> list[list[bytes]]:
        """Replies cut at empty lines only (no echo inside an open reply or after garbage)."""
        replies: list[list[bytes]] = []
        *complete, rest = text.split(b"\n")
        lines = self._lines
        for line in complete:
            if line:
                lines.append(line)
            elif lines:
                replies.append(lines)
                lines = []
        self._lines = lines
        buf = self._partial
        del buf[:len(buf) - len(rest)]
        return replies

    def _scan(self, text: bytes) -> list[list[bytes]]:
        """Line by line, closing an open reply where an expected echo starts."""
        replies: list[list[bytes]] = []
        start = 0
        while True:
            end = text.find(b"\n", start)
            if end < 0:
                break
            line = text[start:end]
            start = end + 1
            if not line:
                if self._lines:
                    replies.append(self._lines)
                    self._lines = []
                continue
            if self.echoes:
                cut = self._echo_at(line)
                if cut > 0:  # garbage, then an echo: the garbage ends the open reply
                    self._lines.append(line[:cut])
                    line = line[cut:]
                if cut >= 0 and self._lines:
                    replies.append(self._lines)
                    self._lines = []
            self._lines.append(line)
        del self._partial[:start]
        return replies

    def _echo_at(self, line: bytes) -> int:
        """Where the first expected echo starts in `line`, or -1."""
        found = [i for i in (line.find(e) for e in self.echoes) if i >= 0]
        return min(found) if found else -1

    def reset(self) -> None:
        self._partial.clear()
        self._lines = []


# --- replies --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Reply:
    """A reply with its echo split up and its status checked; `lines` still carry their sums."""

    echo: bytes
    command: str
    params: str
    tag: str
    status: str
    lines: list[bytes] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status in ("00", "99")

    def raise_for_status(self, accept: tuple[str, ...] = ("00",)) -> None:
        if self.status not in accept:
            raise StatusError(self.command, self.status, status_meaning(self.command, self.status))


def split_echo(echo: bytes) -> tuple[str, str, str]:
    """(command, parameters, tag) of an echo line."""
    try:
        text = echo.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"echo {echo!r} is not ASCII") from None
    body, _, tag = text.partition(";")
    if body.startswith("SCIP"):
        return body, "", tag
    return body[:2], body[2:], tag


def parse_reply(lines: list[bytes]) -> Reply:
    """Check the status line of a framed reply. SCIP 1.1 answers (a 1-character status) pass as-is."""
    if len(lines) < 2:
        raise ProtocolError(f"reply {b'|'.join(lines)!r} has no status line")
    echo, status_line = lines[0], lines[1]
    command, params, tag = split_echo(echo)
    if len(status_line) == 3 and all(0x20 < c < 0x7F for c in status_line[:2]):
        status = check_line(status_line, f"{command} status").decode("ascii")
    elif len(status_line) == 1 and 0x20 < status_line[0] < 0x7F:
        status = status_line.decode("ascii")  # SCIP 1.1 style, as from a sensor that booted in 1.1
    else:
        raise ProtocolError(f"{command}: bad status line {status_line!r}")
    return Reply(echo, command, params, tag, status, lines[2:])


def parse_info(reply: Reply, lenient_sums: bool = False) -> dict[str, str]:
    """VV, PP and II replies: `LABEL:VALUE;S` lines into a dict. The sum covers `LABEL:VALUE`.

    `lenient_sums` also accepts a sum that includes the `;`: used for VV, since some firmware is
    reported to send bad VV sums (urg_c PR #4); the exact form of that bug is not confirmed.
    """
    reply.raise_for_status()
    values: dict[str, str] = {}
    for line in reply.lines:
        label_value, sep, sums = line.rpartition(b";")
        if not sep or len(sums) != 1 or b":" not in label_value:
            raise ProtocolError(f"{reply.command}: line {line!r} is not LABEL:VALUE;SUM")
        if checksum(label_value) != sums[0] and not (lenient_sums and checksum(label_value + b";") == sums[0]):
            raise ChecksumError(
                f"{reply.command}: bad sum in {line!r}: expected {chr(checksum(label_value))!r}, got {chr(sums[0])!r}"
            )
        label, _, value = label_value.partition(b":")
        try:
            values[label.decode("ascii")] = value.decode("ascii")
        except UnicodeDecodeError:
            raise ProtocolError(f"{reply.command}: line {line!r} is not ASCII") from None
    return values


def parse_timestamp(reply: Reply) -> int:
    """The 4-character sensor time of a TM1 reply, in ms (24-bit counter)."""
    reply.raise_for_status()
    if len(reply.lines) != 1:
        raise ProtocolError(f"{reply.command}: expected one time line, got {len(reply.lines)}")
    return _timestamp(reply.lines[0], reply.command)


def _timestamp(line: bytes, what: str) -> int:
    content = check_line(line, f"{what} time stamp")
    if len(content) != 4:
        raise ProtocolError(f"{what}: time stamp {content!r} is not 4 characters")
    return decode_value(content)


@dataclass(frozen=True)
class ScanRequest:
    """The parameters of a scan command, as read back from its echo."""

    command: str
    start: int
    end: int
    cluster: int
    interval: int = 0
    scans: int = 0  # for MD/MS: in a streamed frame's echo, the scans remaining

    @property
    def width(self) -> int:
        return ENCODING_WIDTH[self.command]

    @property
    def count(self) -> int:
        """How many values the reply carries."""
        c = max(1, self.cluster)
        return (self.end - self.start) // c + 1

    @functools.cached_property
    def echo_prefix(self) -> bytes:
        """The echo without its changing remaining-scans field: what marks every frame's start."""
        body = f"{self.command}{self.start:04d}{self.end:04d}{self.cluster:02d}"
        if self.command[0] == "M":
            body += f"{self.interval:1d}"
        return body.encode("ascii")


def parse_scan_request(command: str, params: str) -> ScanRequest:
    if command not in SCAN_COMMANDS:
        raise ProtocolError(f"{command!r} is not a scan reply")
    size = 10 if command[0] == "G" else 13
    if len(params) != size or not params.isdigit():
        raise ProtocolError(f"{command}: echo parameters {params!r} are not {size} digits")
    start, end, cluster = int(params[0:4]), int(params[4:8]), int(params[8:10])
    if end < start:
        raise ProtocolError(f"{command}: echo has end step {end} before start step {start}")
    if command[0] == "G":
        return ScanRequest(command, start, end, cluster)
    return ScanRequest(command, start, end, cluster, int(params[10]), int(params[11:13]))


@dataclass(frozen=True)
class ScanData:
    """A decoded scan: raw values in mm (values below 20 are error codes), and the sensor time.

    `rejected` (salvaged scans only) marks the values that had a character on a data line that
    failed its check: their value is 0 and must not be used."""

    request: ScanRequest
    timestamp_ms: int
    values: np.ndarray
    rejected: np.ndarray | None = None


def parse_scan(reply: Reply, salvage: bool = False) -> ScanData:
    """A GD/GS reply (status 00) or a streamed MD/MS frame (status 99), every line sum checked.

    With `salvage`, a data line that fails its sum, its length or its characters' range costs
    only the values on it (`rejected`); the echo, the status, the time stamp and the number of
    data lines must still be right, or the whole reply is refused."""
    request = parse_scan_request(reply.command, reply.params)
    reply.raise_for_status(("00",) if request.command[0] == "G" else ("99",))
    if not reply.lines:
        raise ProtocolError(f"{reply.command}: scan reply has no time stamp")
    timestamp = _timestamp(reply.lines[0], reply.command)
    try:
        values = decode_data_lines(reply.lines[1:], request.width, reply.command)
    except ProtocolError:
        if not salvage:
            raise
        values, rejected = decode_data_lines_salvaged(reply.lines[1:], request.width, request.count, reply.command)
        return ScanData(request, timestamp, values, rejected)
    if values.size != request.count:
        raise ProtocolError(f"{reply.command}: {values.size} values, expected {request.count} for steps {request.start}..{request.end}")
    return ScanData(request, timestamp, values)


def decode_data_lines_salvaged(lines: list[bytes], width: int, count: int, what: str = "scan") -> tuple[np.ndarray, np.ndarray]:
    """Decode `count` values, checking each data line on its own: (values, rejected mask).

    A line is placed by its index (64 characters each), so the reply must have exactly the
    number of lines `count` implies: a line lost or split (a damaged LF) moves every line after
    it, and is a ProtocolError. A value with any character on a failed line is rejected (a
    3-character value can straddle two lines)."""
    total = count * width
    n_lines = -(-total // DATA_LINE_CHARS)
    if len(lines) != n_lines:
        raise ProtocolError(f"{what}: {len(lines)} data lines, expected {n_lines} for {count} values")
    chars = np.full(total, 0x30, dtype=np.uint8)
    bad = np.zeros(total, dtype=bool)
    for k, line in enumerate(lines):
        lo = k * DATA_LINE_CHARS
        hi = min(lo + DATA_LINE_CHARS, total)
        content = np.frombuffer(line[:-1], dtype=np.uint8)
        if (len(line) != hi - lo + 1 or (int(content.sum()) & 0x3F) + 0x30 != line[-1]
                or ((content - np.uint8(0x30)) > 0x3F).any()):
            bad[lo:hi] = True
        else:
            chars[lo:hi] = content
    rejected = bad.reshape(count, width).any(axis=1)
    values = decode_values(chars, width)
    values[rejected] = 0
    return values, rejected


def decode_data_lines(lines: list[bytes], width: int, what: str = "scan") -> np.ndarray:
    """Check every data line's sum and decode the values, vectorised over the whole block.

    Every line but the last holds 64 characters and its sum, so those lines are one n×65 matrix.
    """
    if not lines:
        return np.zeros(0, dtype=np.int64)
    full = len(lines) - 1
    last = lines[-1]
    if not 2 <= len(last) <= DATA_LINE_CHARS + 1 or (full and not min(map(len, lines[:-1])) == max(map(len, lines[:-1])) == DATA_LINE_CHARS + 1):
        _raise_line_length(lines, what)
    joined = b"".join(lines)
    buf = np.frombuffer(joined, dtype=np.uint8)
    block = buf[:full * (DATA_LINE_CHARS + 1)].reshape(full, DATA_LINE_CHARS + 1)
    sums = (block[:, :DATA_LINE_CHARS].sum(axis=1, dtype=np.int64) & 0x3F) + 0x30
    if (sums != block[:, DATA_LINE_CHARS]).any():
        bad = int(np.flatnonzero(sums != block[:, DATA_LINE_CHARS])[0])
        raise ChecksumError(
            f"{what}: bad sum on data line {bad + 1}: expected {chr(int(sums[bad]))!r}, got {chr(int(block[bad, -1]))!r}"
        )
    if checksum(last[:-1]) != last[-1]:
        raise ChecksumError(f"{what}: bad sum on data line {full + 1}: expected {chr(checksum(last[:-1]))!r}, got {chr(last[-1])!r}")
    chars = np.concatenate((block[:, :DATA_LINE_CHARS].reshape(-1), buf[len(buf) - len(last):-1]))
    return decode_values(chars, width)


def _raise_line_length(lines: list[bytes], what: str) -> None:
    for n, line in enumerate(lines, start=1):
        chars = len(line) - 1
        if (n < len(lines) and chars != DATA_LINE_CHARS) or not 1 <= chars <= DATA_LINE_CHARS:
            expected = f"{DATA_LINE_CHARS}" if n < len(lines) else f"1..{DATA_LINE_CHARS}"
            raise ProtocolError(f"{what}: data line {n} has {chars} characters, expected {expected}")
    raise ProtocolError(f"{what}: bad data line lengths")  # not reached: the lengths above add up


def decode_data_lines_pure(lines: list[bytes], width: int) -> list[int]:
    """The straightforward per-character decoder: the oracle the numpy one is tested and timed against."""
    chars = bytearray()
    for line in lines:
        content = check_line(line, "scan data")
        chars += content
    if len(chars) % width:
        raise ProtocolError(f"{len(chars)} data characters do not split into {width}-character values")
    values = []
    for i in range(0, len(chars), width):
        value = 0
        for c in chars[i:i + width]:
            if not CHAR_MIN <= c <= CHAR_MAX:
                raise ProtocolError(f"SCIP data character {bytes([c])!r} outside '0'..'o'")
            value = (value << 6) | (c - 0x30)
        values.append(value)
    return values


# --- building replies (the simulator's side of the codec) -------------------------------------
def build_reply(echo: bytes, status: str, lines: Sequence[bytes] = ()) -> bytes:
    """A complete reply: echo, status with its sum, the lines given (sums included), an empty line."""
    out = echo + b"\n" + add_sum(status.encode("ascii")) + b"\n"
    for line in lines:
        out += line + b"\n"
    return out + b"\n"


def info_lines(values: dict[str, str]) -> list[bytes]:
    """VV/PP/II lines `LABEL:VALUE;S`."""
    out = []
    for label, value in values.items():
        lv = f"{label}:{value}".encode("ascii")
        out.append(lv + b";" + bytes([checksum(lv)]))
    return out


def data_lines(values: np.ndarray, width: int) -> list[bytes]:
    """Encoded values cut into lines of 64 characters, each with its sum."""
    chars = encode_values(values, width)
    return [add_sum(chars[i:i + DATA_LINE_CHARS]) for i in range(0, len(chars), DATA_LINE_CHARS)]


def timestamp_line(ms: int) -> bytes:
    return add_sum(encode_value(ms % (1 << TIMESTAMP_BITS), 4))
