"""Streaming sensor-link frame parser with resynchronisation at the next 0x00 delimiter.

Bytes arrive in arbitrary chunks. Everything up to a 0x00 is one COBS-encoded frame; a frame that
fails any check (COBS, CRC, version, type, length) is counted and dropped, and parsing restarts
at the byte after the next delimiter, so at most the damaged frame is lost. Bytes before the
first delimiter after :meth:`FrameParser.reset` (a frame cut by opening the port mid-stream) are
discarded without counting an error: the firmware sends one 0x00 at boot so that its first
hello is complete. A chunk longer than ``max_encoded_size`` without a delimiter is dropped as an
overflow (a babbling or wrong-baud device cannot grow memory without bound).
"""
from typing import List

from .cobs import cobs_decode, CobsError
from .messages import decode_frame, Frame, FrameError, MAX_FRAME_SIZE

# Encoded size limit: the largest v1 frame + COBS overhead, with room for future message types.
DEFAULT_MAX_ENCODED_SIZE = 256

ERROR_KINDS = ('cobs', 'crc', 'length', 'version', 'type', 'overflow')


class ParserStats:
    """Counters kept by :class:`FrameParser` (cumulative since construction)."""

    __slots__ = ('frames', 'bytes', 'resyncs', 'sync_discarded_bytes', 'errors', 'last_error')

    def __init__(self):
        self.frames = 0
        self.bytes = 0
        self.resyncs = 0
        self.sync_discarded_bytes = 0
        self.errors = dict.fromkeys(ERROR_KINDS, 0)
        self.last_error = ''

    @property
    def error_total(self) -> int:
        """Return the number of dropped frames of all kinds."""
        return sum(self.errors.values())


class FrameParser:
    """Incremental parser: :meth:`feed` bytes, get the valid frames back."""

    def __init__(self, max_encoded_size: int = DEFAULT_MAX_ENCODED_SIZE):
        if max_encoded_size < MAX_FRAME_SIZE + 2:
            raise ValueError(f'max_encoded_size {max_encoded_size} is smaller than the largest '
                             f'frame ({MAX_FRAME_SIZE + 2} bytes encoded)')
        self.max_encoded_size = max_encoded_size
        self.stats = ParserStats()
        self._tail = b''
        self._hunting = True  # discard up to the next delimiter (start-up or after overflow)
        self._hunting_is_error = False

    def reset(self) -> None:
        """Forget buffered bytes (e.g. after reopening the port); counters are kept."""
        self._tail = b''
        self._hunting = True
        self._hunting_is_error = False

    def _error(self, kind: str, message: str) -> None:
        stats = self.stats
        stats.errors[kind] += 1
        stats.resyncs += 1
        stats.last_error = message

    def feed(self, data: bytes) -> List[Frame]:
        """Consume ``data`` and return the frames completed by it, in order."""
        stats = self.stats
        stats.bytes += len(data)
        if self._tail:
            data = self._tail + data
        parts = data.split(b'\x00')
        tail = parts.pop()
        limit = self.max_encoded_size
        frames = []
        append = frames.append
        for part in parts:
            if self._hunting:
                self._hunting = False
                if self._hunting_is_error:
                    self._hunting_is_error = False
                elif part:
                    stats.sync_discarded_bytes += len(part)
                    stats.resyncs += 1
                continue
            if not part:
                continue  # back-to-back delimiters (e.g. the boot 0x00)
            if len(part) > limit:
                self._error('overflow', f'{len(part)} bytes without a delimiter (limit {limit})')
                continue
            try:
                frame = decode_frame(cobs_decode(part))
            except CobsError as exc:
                self._error('cobs', str(exc))
                continue
            except FrameError as exc:
                self._error(exc.kind, str(exc))
                continue
            stats.frames += 1
            append(frame)
        if len(tail) > limit:
            if not self._hunting:
                self._error('overflow', f'more than {limit} bytes without a delimiter')
                self._hunting_is_error = True
            self._hunting = True
            tail = b''
        self._tail = tail
        return frames
