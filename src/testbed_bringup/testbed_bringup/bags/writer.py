"""Write rosbag2 bags (metadata version 9, Jazzy's) with the ``rosbags`` library.

MCAP by default (Jazzy's default storage, zstd-compressed chunks as rosbag2's MCAP plugin writes
by default), sqlite3 on request. Every topic carries its Jazzy message definition and RIHS01
type hash and the QoS its publishers offered, so ``ros2 bag info`` and ``ros2 bag play`` on the
lab PC read the bag and play each topic with a compatible QoS. Messages are written as
serialized CDR, exactly as they were received.

Version guard: by default (``lean=True``) messages go through a trimmed subclass of rosbags'
writer (:func:`_lean_writer_class`) that reaches into rosbags internals (the MCAP writer's
pending chunk, its channel statistics, ``close_chunk``, the Writer's counters). It is used only
on a rosbags release listed in :data:`TESTED_ROSBAGS` -- where its output is stock rosbags',
byte for byte (src/testbed_bringup/test/test_writer_parity.py) -- and only if those internals
are there (:func:`trimmed_writer_supported`); otherwise the bag is written by rosbags' stock
writer, after one warning on stderr that says why. A release joins :data:`TESTED_ROSBAGS` once
that parity test passes on it.
"""
import dataclasses
import functools
from pathlib import Path
import struct

from testbed_common import library_guard
from .qos import to_rosbags
from .typestore import jazzy

STORAGES = ('mcap', 'sqlite3')

# MCAP Message record: opcode 0x05, record length, then channel id (uint16), sequence (uint32),
# log time and publish time (uint64 ns), then the data
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_CHUNK_LIMIT = 2 ** 20          # rosbags closes a chunk past 1 MiB

#: rosbags releases the trimmed writer was written against; on them its output is stock
#: rosbags', byte for byte (requirements.txt pins rosbags==0.11.9).
TESTED_ROSBAGS = ('0.11.9',)
#: What the trimmed writer reads or overrides, per rosbags class: (methods, instance
#: attributes its ``__init__`` sets).
ROSBAGS_INTERNALS = {
    'Writer': (('write',), ('storage', 'counts', 'min_timestamp', 'max_timestamp')),
    'McapWriter': (('write', 'close_chunk'),
                   ('chunk', 'channel_stats', 'message_start_time', 'message_end_time')),
}
#: The fields of rosbags' pending MCAP chunk the trimmed writer fills.
CHUNK_FIELDS = ('message_start_time', 'message_end_time', 'bio', 'msgs')


@functools.cache
def rosbags_version():
    """Version of the installed distribution ``rosbags`` if it holds the imported
    ``rosbags.rosbag2`` package, else None.
    """
    from rosbags import rosbag2
    return library_guard.holding_version('rosbags', 'rosbags/rosbag2/__init__.py',
                                         rosbag2.__file__)


def missing_rosbags_internals():
    """What the trimmed writer needs and the installed rosbags does not have, as text: the
    methods and ``__init__``-set attributes of :data:`ROSBAGS_INTERNALS`, the pending chunk's
    :data:`CHUNK_FIELDS`, the MCAP writer as the Writer's MCAP plugin, and its 1 MiB chunk
    limit.
    """
    from rosbags.rosbag2 import storage_mcap, StoragePlugin, Writer
    classes = {'Writer': Writer, 'McapWriter': getattr(storage_mcap, 'McapWriter', None)}
    missing = []
    for label, (methods, state) in ROSBAGS_INTERNALS.items():
        cls = classes[label]
        if cls is None:
            missing.append(f'storage_mcap.{label}')
            continue
        init = getattr(getattr(cls, '__init__', None), '__code__', None)
        named = set(init.co_names) if init is not None else set()
        missing += [f'{label}.{name}' for name in methods if not hasattr(cls, name)]
        missing += [f'{label}.{name}' for name in state if name not in named]
    chunk = getattr(storage_mcap, 'PendingChunk', None)
    fields = {f.name for f in dataclasses.fields(chunk)} if dataclasses.is_dataclass(chunk) \
        else set()
    missing += [f'PendingChunk.{name}' for name in CHUNK_FIELDS if name not in fields]
    mcap_writer = classes['McapWriter']
    if mcap_writer is not None:
        if getattr(Writer, 'STORAGE_PLUGINS', {}).get(StoragePlugin.MCAP) is not mcap_writer:
            missing.append('Writer.STORAGE_PLUGINS[MCAP] = McapWriter')
        write = getattr(getattr(mcap_writer, 'write', None), '__code__', None)
        if write is None or _CHUNK_LIMIT not in write.co_consts:
            missing.append('McapWriter.write closing a chunk past 2**20 bytes')
    return missing


def trimmed_writer_supported():
    """The version guard: (True, '') if the trimmed writer may write on the installed rosbags,
    else (False, why): it may on a release of :data:`TESTED_ROSBAGS` that has every internal
    it uses (:func:`missing_rosbags_internals`).
    """
    version = rosbags_version()
    tested = ', '.join(TESTED_ROSBAGS)
    if version not in TESTED_ROSBAGS:
        return False, (f'rosbags is {version or "of an unknown version"}; the trimmed writer '
                       f'is tested with rosbags {tested} only (it uses rosbags internals)')
    missing = missing_rosbags_internals()
    if missing:
        return False, f'rosbags {version} lacks what the trimmed writer uses: ' + \
            ', '.join(missing)
    return True, ''


def _warn_once(text):
    """``text`` as one ``[WARN] [bag writer]`` line on stderr, once per process."""
    library_guard.warn_once('bag writer', text)


@functools.cache
def _lean_writer_class():
    """The ``Writer`` of rosbags with two costs of its per-message path removed (only where
    :func:`trimmed_writer_supported`; the output is byte for byte stock rosbags',
    src/testbed_bringup/test/test_writer_parity.py):

    * ``Writer.write`` searched its list of connections for every message (dataclass
      comparisons, up to one per topic): :class:`BagWriter` only writes to connections this
      writer returned;
    * the MCAP writer wrote each Message record's six fields through a fresh BytesIO, one
      ``int.to_bytes`` call each: here one ``struct`` pack.

    The main job's recorder pays this per message in the process that also monitors the loop.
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
        (:func:`_lean_writer_class`) where the version guard allows it
        (:func:`trimmed_writer_supported`; else stock rosbags after one warning); False: stock
        rosbags (the tests' reference). ``trimmed`` tells which writes this bag.
        """
        from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin, Writer,
                                     WriterError)
        self.trimmed = False
        if lean:
            self.trimmed, why = trimmed_writer_supported()
            if not self.trimmed:
                _warn_once(f"rosbags' stock writer instead of the trimmed one: {why}")
        writer_class = _lean_writer_class() if self.trimmed else Writer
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
        (:class:`~.qos.QosValues`); a topic is registered once.
        """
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
