"""Write rosbag2 bags (metadata version 9, Jazzy's) with the ``rosbags`` library.

MCAP by default (Jazzy's default storage, zstd-compressed chunks as rosbag2's MCAP plugin writes
by default), sqlite3 on request. Every topic carries its Jazzy message definition and RIHS01
type hash and the QoS its publishers offered, so ``ros2 bag info`` and ``ros2 bag play`` on the
lab PC read the bag and play each topic with a compatible QoS. Messages are written as
serialized CDR, exactly as they were received.
"""
from pathlib import Path

from .qos import to_rosbags
from .typestore import jazzy

STORAGES = ('mcap', 'sqlite3')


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

    def __init__(self, path, storage='mcap', compress=True, custom_data=None):
        from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin, Writer,
                                     WriterError)
        if storage not in STORAGES:
            raise BagWriteError(f'{path}: unknown storage {storage!r} (one of {STORAGES})')
        self.path = Path(path)
        self.storage = storage
        self.typestore = jazzy()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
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
