"""Incremental parser of the Create's sensor stream, with resynchronisation and fault counters.

Bytes arrive in any chunks. A frame is accepted only when its header, length, packet ids and
checksum all match the requested layout. After a bad frame the search restarts one byte after
the failed header, so the next good frame is found even when the bad one was short (a dropped
byte) and the following header sits inside its span.

One hazard is handled on purpose: when a byte of value 19 is dropped, the frame shifted by
one byte and closed by the next frame's header 19 still sums to zero. Such a candidate always
ends in 19. So a candidate whose checksum byte is 19 is refused as soon as a good frame is
seen to start on that byte (the drop case: the next frame is then returned without delay),
and accepted only once the frame right behind it is seen to start where it should. A genuine frame whose checksum
happens to be 19 (1 in 256) is therefore returned one frame period late.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.drivers.create_oi.codec import STREAM_HEADER, FrameLayout, SensorValues


@dataclass
class StreamStats:
    """What the parser saw: good frames, frames lost to bad bytes, and why."""

    frames_ok: int = 0
    frames_bad: int = 0
    checksum_errors: int = 0
    bytes_skipped: int = 0
    bytes_before_sync: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class StreamParser:
    """Feed bytes, get decoded frames (device-unit values by name) in order."""

    layout: FrameLayout
    stats: StreamStats = field(default_factory=StreamStats)
    _buf: bytearray = field(default_factory=bytearray)
    _gap: int = 0
    _synced: bool = False

    def feed(self, data: bytes | bytearray) -> list[SensorValues]:
        buf = self._buf
        layout = self.layout
        if not buf and len(data) == layout.length and data[-1] != STREAM_HEADER:
            # The common case: exactly one frame, read on its own. A frame that ends in 19 (the
            # shifted-frame hazard) takes the general path below, which waits for the next one.
            values = layout.decode_if_frame(data)
            if values is not None:
                self._close_gap()
                return [values]
        buf += data
        length = layout.length
        out: list[SensorValues] = []
        i = 0
        n = len(buf)
        while True:
            j = buf.find(STREAM_HEADER, i)
            if j < 0:
                self._gap += n - i
                i = n
                break
            self._gap += j - i
            i = j
            if n - i < length:
                break
            if not layout.is_frame_at(buf, i):
                if layout.has_structure_at(buf, i):
                    self.stats.checksum_errors += 1
                i += 1
                self._gap += 1
                continue
            if buf[i + length - 1] == STREAM_HEADER:
                # A shifted frame borrows the next header as its checksum: then a good frame
                # starts on that last byte. A genuine one is followed by a good frame.
                if n - i >= 2 * length - 1 and layout.is_frame_at(buf, i + length - 1):
                    i += 1
                    self._gap += 1
                    continue
                if n - i < 2 * length:
                    break  # wait for the next frame to vouch for this one
                if not self._vouches(buf, i + length):
                    i += 1
                    self._gap += 1
                    continue
            out.append(layout.decode_at(buf, i))
            self._close_gap()
            i += length
        del buf[:i]
        return out

    def _vouches(self, buf: bytearray, j: int) -> bool:
        """Does what follows a candidate at `j` show that the candidate was not shifted?

        A good frame at `j` does. So does a frame there with the right header, length and ids
        but a bad checksum: were the candidate shifted, `j` would hold the next frame's length
        byte, and faking a header there would take two bad bytes in one frame. That reasoning
        needs the length and the first id to differ from 19 and from each other.
        """
        layout = self.layout
        if layout.is_frame_at(buf, j):
            return True
        return self._structure_vouches and buf[j] == STREAM_HEADER and layout.has_structure_at(buf, j)

    @property
    def _structure_vouches(self) -> bool:
        n, first_id = self.layout.body_length, self.layout.id_checks[0][1]
        return STREAM_HEADER not in (n, first_id) and n != first_id

    def _close_gap(self) -> None:
        stats = self.stats
        stats.frames_ok += 1
        if self._gap:
            stats.bytes_skipped += self._gap
            if self._synced:
                stats.frames_bad += -(-self._gap // self.layout.length)
            else:
                stats.bytes_before_sync += self._gap
            self._gap = 0
        self._synced = True

    def reset(self) -> None:
        """Forget buffered bytes (after a pause); counters are kept."""
        self._buf.clear()
        self._gap = 0
        self._synced = False

    @property
    def pending(self) -> int:
        """Bytes held, not yet part of a frame or of a gap."""
        return len(self._buf)
