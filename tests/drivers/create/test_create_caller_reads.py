"""Who reads the Create's stream: a caller waiting in next_reading() reads and parses the port
itself (one wake-up a frame), and the reader thread stands by until no caller has read for
HANDOVER_S. Every frame is still parsed once and handed out once, in order, whoever read it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from m3lab.drivers.create_oi import device
from m3lab.drivers.create_oi.device import HANDOVER_S, Create
from m3lab.errors import DeviceError
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.pty_device import PtyDevice


@pytest.fixture
def create_pty() -> Iterator[PtyDevice]:
    with PtyDevice(FakeCreate()) as dev:
        yield dev


def _readers(create: Create) -> list[str]:
    """Record the name of the thread of every _read_chunk that produced readings."""
    names: list[str] = []
    real = create._read_chunk

    def chunk(timeout: float):  # type: ignore[no-untyped-def]
        new = real(timeout)
        names.extend(threading.current_thread().name for _ in new)
        return new

    create._read_chunk = chunk  # type: ignore[method-assign]
    return names


def test_a_caller_in_next_reading_reads_the_port_itself(create_pty: PtyDevice) -> None:
    with Create(create_pty.path) as create:
        create.stream()
        names = _readers(create)
        seqs = [create.next_reading(1.0).seq for _ in range(40)]
        assert seqs == list(range(seqs[0], seqs[0] + 40))
        # the reader thread may finish the frame it was waiting for; from then on the caller reads
        assert set(names[2:]) == {threading.current_thread().name}


def test_the_reader_thread_takes_the_port_back_when_no_caller_reads(create_pty: PtyDevice) -> None:
    with Create(create_pty.path) as create:
        create.stream()
        first = create.next_reading(1.0)
        names = _readers(create)
        # the standing-by reader looks every HANDOVER_S, so it takes over within two of them;
        # the deadline leaves room for a loaded machine
        deadline = time.monotonic() + 2 * HANDOVER_S + 3.0
        latest = create.latest
        while time.monotonic() < deadline and not (latest is not None and latest.seq > first.seq + 10):
            time.sleep(0.05)
            latest = create.latest
        assert latest is not None and latest.seq > first.seq + 10  # kept current without a caller
        assert "create-stream" in names
        # and the frames read meanwhile wait for the caller, oldest first, none lost
        seqs = [create.next_reading(1.0).seq for _ in range(latest.seq - first.seq + 5)]
        assert seqs == list(range(first.seq + 1, first.seq + 1 + len(seqs)))


def test_two_callers_share_the_stream_without_losing_or_repeating_a_frame(create_pty: PtyDevice) -> None:
    with Create(create_pty.path) as create:
        create.stream()
        got: dict[str, list[int]] = {"a": [], "b": []}

        def take(name: str) -> None:
            for _ in range(30):
                got[name].append(create.next_reading(1.0).seq)

        threads = [threading.Thread(target=take, args=(n,)) for n in got]
        for t in threads:
            t.start()
        for t in threads:
            t.join(10)
        every = sorted(got["a"] + got["b"])
        assert every == list(range(every[0], every[0] + 60))
        assert got["a"] == sorted(got["a"]) and got["b"] == sorted(got["b"])


def test_pause_waits_for_a_caller_that_is_reading(create_pty: PtyDevice) -> None:
    with Create(create_pty.path) as create:
        create.stream()
        create.next_reading(1.0)
        errors: list[BaseException] = []

        def wait_long() -> None:
            try:
                while True:
                    create.next_reading(0.3)
            except DeviceError as exc:  # the stream is paused: no frame within the timeout
                errors.append(exc)

        caller = threading.Thread(target=wait_long)
        caller.start()
        time.sleep(0.1)
        create.pause_stream()
        caller.join(2)
        assert not caller.is_alive() and errors
        assert create.query([35])["oi_mode"] in (1, 2, 3)  # the port is the query's alone again


def test_a_read_error_in_the_caller_ends_the_stream_for_every_later_call(
        create_pty: PtyDevice, monkeypatch: pytest.MonkeyPatch) -> None:
    """A port that keeps failing after each reopen is one outage: beyond the patience, the error."""
    with Create(create_pty.path, reconnect_s=0.3) as create:
        create.stream()
        create.next_reading(1.0)

        def broken(fd: int, size: int) -> bytes:
            raise OSError(5, "Input/output error")

        monkeypatch.setattr(device, "read_descriptor", broken)
        for _ in range(2):
            with pytest.raises(DeviceError, match="gone for .* reading the stream failed"):
                while True:
                    create.next_reading(1.0)  # readings already parsed come first
