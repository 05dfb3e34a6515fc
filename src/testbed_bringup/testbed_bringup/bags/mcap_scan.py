"""Serialized messages of an intact MCAP file, read chunk by chunk with ``struct``.

Why by hand: rosbags' MCAP reader and the ``mcap`` library parse every record through
file-like reads and build an object per record; the replay harness reads three messages per
control period, and that was a large share of its time. This reads the
summary with the ``mcap`` library (chunk index, channels), then each chunk's records straight
from the decompressed bytes. It only handles the easy case -- a summary whose chunks do not
overlap in time -- and returns None otherwise, so the caller falls back on rosbags (which also
reports any damage). Record layout: the MCAP specification (opcode u8, length u64, content;
Chunk 0x06: start u64, end u64, uncompressed size u64, crc u32, compression string, records
length u64, records; Message 0x05: channel id u16, sequence u32, log time u64, publish time
u64, data). ``src/testbed_bringup/test/test_storage.py`` compares it with rosbags message for
message.
"""
import struct

_CHUNK_HEAD = struct.Struct('<QQQII')      # start, end, uncompressed size, crc, len(compr.)
_U64 = struct.Struct('<Q')
_MESSAGE = struct.Struct('<HIQQ')          # channel id, sequence, log time, publish time
_RECORD = struct.Struct('<BQ')             # opcode, length


def _decompress(data, compression, size):
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f'unknown chunk compression {compression!r}')


def raw_messages(path, topics=None):
    """[(topic, log time ns, bytes)] of the channels of ``topics`` (None: all), in log-time
    order, or None when this file is not the easy case (no summary, overlapping chunks, a
    record that does not parse).
    """
    try:
        return _scan(path, topics)
    except (struct.error, ValueError, OSError):
        return None


def _scan(path, topics):
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:                                 # noqa: B902 (damaged: fall back)
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        wanted = {cid: ch.topic for cid, ch in summary.channels.items()
                  if topics is None or ch.topic in topics}
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.message_start_time)
        out, group, group_end = [], [], -1
        for ci in chunks:
            # chunks whose time ranges overlap (a recorder writes in callback order, not
            # quite in reception-time order) are merged before sorting
            if ci.message_start_time > group_end:
                out += _sorted(group)
                group = []
            group_end = max(group_end, ci.message_end_time)
            if any(cid in wanted for cid in ci.message_index_offsets):
                group += _chunk_messages(f, ci, wanted)
        out += _sorted(group)
    return out


def _sorted(part):
    part.sort(key=lambda m: m[0])             # stable: equal times keep file order
    return [(topic, t, data) for t, topic, data in part]


def _chunk_messages(f, ci, wanted):
    f.seek(ci.chunk_start_offset)
    rec = f.read(ci.chunk_length)
    opcode, _ = _RECORD.unpack_from(rec, 0)
    if opcode != 0x06:
        raise ValueError(f'no chunk at byte {ci.chunk_start_offset}')
    _, _, size, _, n = _CHUNK_HEAD.unpack_from(rec, 9)
    compression = rec[41:41 + n].decode()          # after opcode, length and _CHUNK_HEAD
    (length,) = _U64.unpack_from(rec, 41 + n)
    start = 49 + n
    buf = _decompress(rec[start:start + length], compression, size)
    if len(buf) != size:
        raise ValueError(f'chunk at byte {ci.chunk_start_offset}: {len(buf)} bytes, not {size}')
    pos, part = 0, []
    unpack_record, unpack_message = _RECORD.unpack_from, _MESSAGE.unpack_from
    while pos < size:
        op, ln = unpack_record(buf, pos)
        if op == 0x05:
            cid, _, t, _ = unpack_message(buf, pos + 9)
            topic = wanted.get(cid)
            if topic is not None:
                part.append((t, topic, buf[pos + 31:pos + 9 + ln]))
        pos += 9 + ln
    return part
