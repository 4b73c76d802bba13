"""Frames over a local socket: the wire format and the client that the Kinect and camera drivers use.

A simulated lab renders its Kinect and overhead camera frames in another process and serves them
on a socket (`m3lab.mocks.frame_server`); the drivers read them through a source URL
(`kinect+tcp://HOST:PORT`, `camera+tcp://HOST:PORT`, or `...+unix:///PATH`) exactly as they read
a device. Nothing from the socket is trusted: every message is checked before an array is made.

A message is a 12-byte header, a JSON meta record and the arrays' raw bytes::

    magic b"M3FS" | version u8 | kind u8 | meta length u16 | body length u32   (little-endian)
    meta: UTF-8 JSON, at most MAX_META bytes; body: the arrays that meta lists, back to back

Kinds: REQUEST (client to server), REPLY and ERROR (server to client; an ERROR's meta is
`{"error": "one line"}`). A reply's meta lists its arrays (`name`, `dtype`, `shape`); the client
says which arrays, dtypes and shapes it accepts, and anything else (a wrong size, a dtype not
allowed, bytes left over) is a ProtocolError naming the source. A server that stops answering is
a DeviceError after `timeout_s`, never a hang.
"""

from __future__ import annotations

import math
import socket
import struct
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import msgspec
import numpy as np

from m3lab.errors import ConfigError, DeviceError, ProtocolError

MAGIC = b"M3FS"
VERSION = 1
HEADER = struct.Struct("<4sBBHI")
REQUEST, REPLY, ERROR = 1, 2, 3
KINDS = {REQUEST: "request", REPLY: "reply", ERROR: "error"}
MAX_META = 4096
#: the dtypes a frame may carry (little-endian, as the server writes them)
DTYPES = ("|u1", "<u2", "<f4")


class ArraySpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    name: str
    dtype: str
    shape: list[int]


@dataclass(frozen=True)
class Message:
    kind: int
    meta: dict
    body: bytes


def parse_url(url: str, scheme: str) -> tuple[int, str | tuple[str, int]]:
    """`SCHEME+tcp://HOST:PORT` or `SCHEME+unix:///PATH` as (address family, address)."""
    tcp, unix = f"{scheme}+tcp://", f"{scheme}+unix://"
    if url.startswith(unix):
        path = url[len(unix):]
        if not path.startswith("/"):
            raise ConfigError(f"{url}: expected {unix}/ABSOLUTE/PATH")
        return socket.AF_UNIX, path
    if url.startswith(tcp):
        host, sep, port = url[len(tcp):].rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError(f"{url}: expected {tcp}HOST:PORT, e.g. {tcp}127.0.0.1:7700")
        host = host.strip("[]")
        return (socket.AF_INET6 if ":" in host else socket.AF_INET), (host, int(port))
    raise ConfigError(f"{url}: expected {tcp}HOST:PORT or {unix}/PATH")


def encode(kind: int, meta: Mapping, arrays: Sequence[tuple[str, np.ndarray]] = ()) -> bytes:
    """One message; each array is sent little-endian and C-contiguous, listed in meta["arrays"]."""
    specs, parts = [], []
    for name, array in arrays:
        a = np.ascontiguousarray(array)
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        if a.dtype.str not in DTYPES:
            raise ValueError(f"array {name!r}: dtype {a.dtype.str} is not one of {DTYPES}")
        specs.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape)})
        parts.append(a.tobytes())
    record = dict(meta)
    if specs:
        record["arrays"] = specs
    meta_bytes = msgspec.json.encode(record)
    if len(meta_bytes) > MAX_META:
        raise ValueError(f"meta of {len(meta_bytes)} bytes is over {MAX_META}")
    body = b"".join(parts)
    return HEADER.pack(MAGIC, VERSION, kind, len(meta_bytes), len(meta_bytes) + len(body)) + meta_bytes + body


def check_header(data: bytes, where: str, max_body: int) -> tuple[int, int, int]:
    """(kind, meta length, body length) of a header, or ProtocolError naming what is wrong."""
    magic, version, kind, meta_len, body_len = HEADER.unpack(data)
    if magic != MAGIC:
        raise ProtocolError(f"{where}: not a frame stream (starts {data[:4]!r}, expected {MAGIC!r})")
    if version != VERSION:
        raise ProtocolError(f"{where}: frame stream version {version}, this driver speaks {VERSION}")
    if kind not in KINDS:
        raise ProtocolError(f"{where}: unknown message kind {kind}")
    if meta_len > MAX_META or meta_len > body_len:
        raise ProtocolError(f"{where}: meta of {meta_len} bytes (at most {MAX_META}, within a body of {body_len})")
    if body_len > max_body:
        raise ProtocolError(f"{where}: a message of {body_len} bytes, more than the {max_body} expected")
    return kind, meta_len, body_len


def decode_meta(data: bytes, where: str) -> dict:
    try:
        meta = msgspec.json.decode(data)
    except (msgspec.DecodeError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"{where}: meta is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ProtocolError(f"{where}: meta is a {type(meta).__name__}, not a record")
    return meta


def decode_arrays(message: Message, expected: Mapping[str, tuple[str, tuple[int, ...]]], where: str,
                  required: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """The arrays of a reply, each checked against `expected` (name -> dtype, shape); copies, writable."""
    try:
        specs = msgspec.convert(message.meta.get("arrays", []), list[ArraySpec])
    except msgspec.ValidationError as exc:
        raise ProtocolError(f"{where}: bad array list in meta ({exc})") from None
    arrays: dict[str, np.ndarray] = {}
    offset = 0
    for spec in specs:
        if spec.name not in expected or spec.name in arrays:
            raise ProtocolError(f"{where}: unexpected array {spec.name!r} (expected {', '.join(expected)})")
        dtype, shape = expected[spec.name]
        if spec.dtype != dtype or tuple(spec.shape) != tuple(shape):
            raise ProtocolError(f"{where}: array {spec.name!r} is {spec.dtype} {tuple(spec.shape)}, "
                                f"expected {dtype} {tuple(shape)}")
        size = np.dtype(dtype).itemsize * math.prod(shape)
        if offset + size > len(message.body):
            raise ProtocolError(f"{where}: array {spec.name!r} needs {size} bytes, {len(message.body) - offset} left")
        chunk = message.body[offset:offset + size]
        arrays[spec.name] = np.frombuffer(chunk, dtype=np.dtype(dtype)).reshape(shape).astype(dtype[1:], copy=True)
        offset += size
    if offset != len(message.body):
        raise ProtocolError(f"{where}: {len(message.body) - offset} bytes after the arrays")
    missing = [name for name in required if name not in arrays]
    if missing:
        raise ProtocolError(f"{where}: no {', '.join(missing)} in the reply")
    return arrays


def read_message(sock: socket.socket, where: str, max_body: int, timeout_s: float) -> Message:
    """One whole message from `sock` within `timeout_s`, checked; DeviceError if it does not come."""
    deadline = time.monotonic() + timeout_s
    header = recv_exact(sock, HEADER.size, where, deadline)
    kind, meta_len, body_len = check_header(header, where, max_body)
    payload = recv_exact(sock, body_len, where, deadline)
    return Message(kind, decode_meta(payload[:meta_len], where), payload[meta_len:])


def recv_exact(sock: socket.socket, size: int, where: str, deadline: float) -> bytes:
    buffer = bytearray(size)
    view, got = memoryview(buffer), 0
    while got < size:
        left = deadline - time.monotonic()
        if left <= 0:
            raise DeviceError(f"{where}: no answer within the time limit (the server is stalled)")
        sock.settimeout(left)
        try:
            n = sock.recv_into(view[got:])
        except TimeoutError:
            raise DeviceError(f"{where}: no answer within the time limit (the server is stalled)") from None
        except OSError as exc:
            raise DeviceError(f"{where}: the connection failed ({exc.strerror or exc})") from None
        if n == 0:
            raise DeviceError(f"{where}: the server closed the connection")
        got += n
    return bytes(buffer)


class FrameStreamClient:
    """One connection to a frame server: `ask(meta)` sends a request and returns the checked reply.

    After any error the connection is closed (a stream out of step cannot be trusted again) and
    every later call raises DeviceError.
    """

    def __init__(self, url: str, scheme: str, max_body: int, timeout_s: float = 2.0) -> None:
        self.url = url
        self.max_body = max_body
        self.timeout_s = timeout_s
        family, address = parse_url(url, scheme)
        self._sock: socket.socket | None = socket.socket(family, socket.SOCK_STREAM)
        self._sock.settimeout(timeout_s)
        try:
            self._sock.connect(address)
        except OSError as exc:
            self._sock.close()
            self._sock = None
            raise DeviceError(f"{url}: cannot connect ({exc.strerror or exc}): is the frame server running?") from None
        self._broken = ""

    def send(self, meta: Mapping) -> None:
        sock = self._require()
        try:
            sock.sendall(encode(REQUEST, meta))
        except OSError as exc:
            self._fail(f"{self.url}: cannot send a request ({exc.strerror or exc})")

    def receive(self) -> Message:
        """The reply to the request sent last; an ERROR reply is a DeviceError with its line."""
        sock = self._require()
        try:
            message = read_message(sock, self.url, self.max_body, self.timeout_s)
        except (DeviceError, ProtocolError) as exc:
            self._fail(str(exc), type(exc))
        if message.kind == ERROR:
            raise DeviceError(f"{self.url}: the server refused: {str(message.meta.get('error', '?'))[:200]}")
        if message.kind != REPLY:
            self._fail(f"{self.url}: a {KINDS[message.kind]} where a reply was expected", ProtocolError)
        return message

    def ask(self, meta: Mapping) -> Message:
        self.send(meta)
        return self.receive()

    def fail(self, reason: str, error: type[Exception] = ProtocolError) -> None:
        """Close the connection because of a bad reply (raises `error` with the reason)."""
        self._fail(reason, error)

    def _fail(self, reason: str, error: type[Exception] = DeviceError) -> None:
        self._broken = reason
        self.close()
        raise error(reason)

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise DeviceError(f"{self.url}: the connection is closed" + (f" after: {self._broken}" if self._broken else ""))
        return self._sock

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
