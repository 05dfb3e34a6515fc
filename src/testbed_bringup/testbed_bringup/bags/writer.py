"""Write rosbag2 bags (metadata version 9, Jazzy's) with the ``rosbags`` library.

MCAP by default (Jazzy's default storage, zstd-compressed chunks as rosbag2's MCAP plugin writes
by default), sqlite3 on request. Every topic carries its Jazzy message definition and RIHS01
type hash and the QoS its publishers offered, so ``ros2 bag info`` and ``ros2 bag play`` on the
lab PC read the bag and play each topic with a compatible QoS. Messages are written as
serialized CDR, exactly as they were received.
"""
import functools
from pathlib import Path
import struct

from .qos import to_rosbags
from .typestore import jazzy

STORAGES = ('mcap', 'sqlite3')

# MCAP Message record: opcode 0x05, record length, then channel id (uint16), sequence (uint32),
# log time and publish time (uint64 ns), then the data
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_CHUNK_LIMIT = 2 ** 20          # rosbags closes a chunk past 1 MiB


@functools.cache
def _lean_writer_class():
    """rosbags' ``Writer`` with two costs of its per-message path removed (rosbags==0.11.9;
    the output is byte for byte stock rosbags', test/bags/test_storage.py):

    * ``Writer.write`` searched its list of connections for every message (dataclass
      comparisons, up to one per topic): :class:`BagWriter` only writes to connections this
      writer returned;
    * the MCAP writer wrote each Message record's six fields through a fresh BytesIO, one
      ``int.to_bytes`` call each: here one ``struct`` pack.

    Together about 24 -> 6 us a message, which the main job's recorder pays ~126 000 times
    per 100 s run in the process that also monitors the loop.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import McapWriter

    class LeanMcapWriter(McapWriter):
        def write(self, connection, timestamp, data):
            chunk = self.chunk
            if timestamp < self.message_start_time:
                self.message_start_time = timestamp
            if timestamp > self.message_end_time:
                self.message_end_time = timestamp
            if timestamp < chunk.message_start_time:
                chunk.message_start_time = timestamp
            if timestamp > chunk.message_end_time:
                chunk.message_end_time = timestamp
            cid = connection.id
            self.channel_stats[cid] += 1
            bio = chunk.bio
            chunk.msgs[cid].append((timestamp, bio.tell()))
            bio.write(_MESSAGE.pack(0x05, _MESSAGE_FIELDS + len(data), cid, 0, timestamp,
                                    timestamp))
            bio.write(data)
            if bio.tell() > _CHUNK_LIMIT:
                self.close_chunk()

    class LeanWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: LeanMcapWriter}

        def write(self, connection, timestamp, data):
            self.storage.write(connection, timestamp, data)   # chunk-compressed: no per-message
            self.counts[connection.id] += 1                   # compression to apply
            if timestamp < self.min_timestamp:
                self.min_timestamp = timestamp
            if timestamp > self.max_timestamp:
                self.max_timestamp = timestamp

    return LeanWriter


class BagWriteError(RuntimeError):
    """The bag cannot be written (path exists, unknown type or storage, ...)."""


class BagWriter:
    """A new bag at ``path`` (a directory that must not exist yet).

    Args:
        path: bag directory; its storage file is ``<path>/<name>.mcap`` or ``.db3``.
        storage: 'mcap' or 'sqlite3'.
        compress: zstd-compress MCAP chunks (ignored for sqlite3).
        custom_data: str -> str pairs for metadata.yaml's ``custom_data`` (e.g. the
            controller's parameters, so a replay needs nothing but the bag).
    """

    def __init__(self, path, storage='mcap', compress=True, custom_data=None, lean=True):
        """``lean``: rosbags' writer with its per-message overhead trimmed
        (:func:`_lean_writer_class`); False: stock rosbags (the tests' reference)."""
        from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin, Writer,
                                     WriterError)
        writer_class = _lean_writer_class() if lean else Writer
        if storage not in STORAGES:
            raise BagWriteError(f'{path}: unknown storage {storage!r} (one of {STORAGES})')
        self.path = Path(path)
        self.storage = storage
        self.typestore = jazzy()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        try:
            self._writer = writer_class(self.path, version=9, storage_plugin=plugin)
        except WriterError as exc:
            raise BagWriteError(str(exc)) from exc
        if compress and storage == 'mcap':
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._writer.open()
        self._conns = {}
        self.counts = {}
        self.closed = False

    def add_topic(self, topic, msgtype, offered_qos=()):
        """Register ``topic`` (fully qualified) with its type and offered QoS
        (:class:`~.qos.QosValues`); a topic is registered once."""
        if topic in self._conns:
            return
        if msgtype not in self.typestore.types:
            raise BagWriteError(f'{self.path}: topic {topic}: message type {msgtype!r} is not '
                                f'in the Jazzy type store')
        self._conns[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore,
            offered_qos_profiles=[to_rosbags(q) for q in offered_qos])
        self.counts[topic] = 0

    def has_topic(self, topic):
        return topic in self._conns

    def write(self, topic, t_ns, raw):
        """One serialized (CDR) message of a registered topic at log time ``t_ns``."""
        self._writer.write(self._conns[topic], int(t_ns), raw)
        self.counts[topic] += 1

    def write_message(self, topic, t_ns, msg):
        """A rosbags message object (serialized with the Jazzy type store)."""
        conn = self._conns[topic]
        self.write(topic, t_ns, self.typestore.serialize_cdr(msg, conn.msgtype))

    def close(self):
        """Finish the bag: the MCAP summary and metadata.yaml."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
