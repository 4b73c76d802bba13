"""A threaded server of the frame stream (`m3lab.drivers.framestream`): one request, one reply.

Each connection gets its own thread; a handler turns a request's meta into (meta, arrays). A
request that is not a frame-stream request (garbage, too long, not JSON) gets one ERROR line and
the connection is closed; a handler's M3labError (a bad op, a bad value) is an ERROR reply and
the connection stays. `stop()` closes the listening socket and every connection, so a client
blocked on a reply sees the server die at once.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from m3lab.drivers import framestream as fs
from m3lab.errors import DeviceError, M3labError, ProtocolError

log = logging.getLogger(__name__)

Handler = Callable[[dict], tuple[dict, Sequence[tuple[str, np.ndarray]]]]
MAX_REQUEST = 4096  # bytes: a request is a small JSON record
IDLE_TIMEOUT_S = 3600.0  # a connection that sends nothing for an hour is dropped


class FrameServer:
    """Serves `handler` on `kinect+tcp://127.0.0.1:PORT`-style URLs (`url`), or on a unix socket path."""

    def __init__(self, handler: Handler, scheme: str, host: str = "127.0.0.1", port: int = 0,
                 unix_path: str | Path | None = None, name: str = "frame server") -> None:
        self.handler = handler
        self.scheme = scheme
        self.name = name
        self.unix_path = str(unix_path) if unix_path is not None else None
        if self.unix_path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.unix_path)
            self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._listener.bind(self.unix_path)
        else:
            self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listener.bind((host, port))
        self._listener.listen(8)
        if self.unix_path is not None:
            self.url = f"{scheme}+unix://{self.unix_path}"
        else:
            bound_host, bound_port = self._listener.getsockname()[:2]
            self.url = f"{scheme}+tcp://{bound_host}:{bound_port}"
        self._connections: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._thread: threading.Thread | None = None
        self.requests = 0
        self.refused = 0

    def start(self) -> FrameServer:
        self._thread = threading.Thread(target=self._accept, name=f"{self.name} accept", daemon=True)
        self._thread.start()
        return self

    def _accept(self) -> None:
        while not self._stopped.is_set():
            try:
                conn, _ = self._listener.accept()
            except OSError:
                return  # the listener was closed: stop()
            with self._lock:
                if self._stopped.is_set():
                    conn.close()
                    return
                self._connections.add(conn)
            threading.Thread(target=self._serve, args=(conn,), name=f"{self.name} connection", daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        where = f"{self.name} request"
        try:
            while not self._stopped.is_set():
                try:
                    request = fs.read_message(conn, where, MAX_REQUEST, IDLE_TIMEOUT_S)
                except DeviceError:
                    return  # the client went away
                except ProtocolError as exc:
                    self.refused += 1
                    log.warning("%s: %s; connection closed", self.name, exc)
                    self._send(conn, fs.encode(fs.ERROR, {"error": str(exc)}))
                    return
                if request.kind != fs.REQUEST:
                    self.refused += 1
                    self._send(conn, fs.encode(fs.ERROR, {"error": f"{where}: a {fs.KINDS[request.kind]}, not a request"}))
                    return
                self.requests += 1
                try:
                    meta, arrays = self.handler(request.meta)
                    reply = fs.encode(fs.REPLY, meta, arrays)
                except M3labError as exc:
                    reply = fs.encode(fs.ERROR, {"error": str(exc)})
                if not self._send(conn, reply):
                    return
        finally:
            with self._lock:
                self._connections.discard(conn)
            conn.close()

    @staticmethod
    def _send(conn: socket.socket, data: bytes) -> bool:
        try:
            conn.sendall(data)
            return True
        except OSError:
            return False

    def stop(self) -> None:
        """Stop at once: the listener and every connection close (a client waiting sees EOF)."""
        self._stopped.set()
        with contextlib.suppress(OSError):
            self._listener.shutdown(socket.SHUT_RDWR)
        self._listener.close()
        with self._lock:
            for conn in list(self._connections):
                with contextlib.suppress(OSError):
                    conn.shutdown(socket.SHUT_RDWR)
                conn.close()
            self._connections.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.unix_path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.unix_path)

    def __enter__(self) -> FrameServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
