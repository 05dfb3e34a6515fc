"""Read rosbag2 bags: a bag directory, or a single ``.mcap`` / ``.db3`` storage file, written here
or by ``ros2 bag record`` (metadata versions 4 to 9).

Each storage file is opened on its own. ``rosbags`` reading a bag *directory* matches the QoS in
metadata.yaml against the storage file's and silently returns no message of a topic where they
differ, as real rosbag2 output can (docs/bags.md, "Reading"); opening the storage file itself
returns them all. metadata.yaml still supplies the offered QoS, the counts it promises and the
custom data.

Nothing is dropped silently. Every topic's messages are counted against what the storage index
and metadata.yaml promise; a damaged bag (truncated, corrupt, a message that does not decode)
raises :class:`BagError` naming the file, what is wrong and what could be read. With
``partial_ok=True`` the readable messages are returned instead and the damage is listed in
:attr:`Bag.problems`.
"""
from dataclasses import dataclass, field
from pathlib import Path

from . import mcap_scan
from .qos import from_profile
from .typestore import jazzy

SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}


class BagError(Exception):
    """A bag cannot be read as asked. ``path`` is the file or directory, ``readable`` maps
    topic -> number of messages that could be read (empty if none).
    """

    def __init__(self, path, problem, readable=None):
        self.path = Path(path)
        self.problem = problem
        self.readable = dict(readable or {})
        text = f'{self.path}: {problem}'
        if readable is not None:
            counts = ', '.join(f'{t} {n}' for t, n in sorted(self.readable.items()))
            text += '; readable: ' + (counts or 'no message')
        super().__init__(text)


@dataclass
class TopicInfo:
    """One topic of a bag: its type, the number of messages the bag promises, the QoS its
    publishers offered (metadata.yaml's, else the storage file's) and the storage file's.
    """

    name: str
    msgtype: str
    count: int = 0
    qos: list = field(default_factory=list)
    storage_qos: list = field(default_factory=list)


def _load_metadata(path):
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(path, f'metadata.yaml does not parse: {exc}') from exc
    info = (doc or {}).get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(path, 'metadata.yaml has no rosbag2_bagfile_information')
    return info


def _yaml_qos(value):
    """Offered QoS of a metadata.yaml topic: a list (v9) or a YAML string (v4-v8)."""
    import yaml
    if isinstance(value, str):
        value = yaml.safe_load(value) if value.strip() else []
    out = []
    for p in value or []:
        def enum(key, default, names):
            v = p.get(key, default)
            return names.get(v, v) if isinstance(v, int) else str(v).lower()
        out.append(from_profile(type('P', (), {
            'reliability': enum('reliability', 'reliable', {1: 'reliable', 2: 'best_effort',
                                                            0: 'reliable'}),
            'durability': enum('durability', 'volatile', {1: 'transient_local', 2: 'volatile',
                                                          0: 'volatile'}),
            'history': enum('history', 'keep_last', {1: 'keep_last', 2: 'keep_all',
                                                     0: 'keep_last'}),
            'depth': int(p.get('depth', 0) or 0)})))
    return out


class Bag:
    """An opened bag (see :func:`open_bag`)."""

    def __init__(self, path):
        self.path = Path(path)
        self.metadata = None
        self.problems = []
        self.custom_data = {}
        self.promised = {}          # topic -> messages metadata.yaml says it has
        if not self.path.exists():
            raise BagError(self.path, 'no such file or directory')
        if self.path.is_dir():
            meta = self.path / 'metadata.yaml'
            if meta.exists():
                self.metadata = _load_metadata(meta)
                names = self.metadata.get('relative_file_paths') or []
                self.files = [self.path / n for n in names]
                self.custom_data = dict(self.metadata.get('custom_data') or {})
            else:                          # a bag without metadata.yaml (ros2 bag reindex input)
                self.files = sorted(p for p in self.path.iterdir() if p.suffix in SUFFIXES)
            if not self.files:
                raise BagError(self.path, 'the bag has no storage file (.mcap or .db3)')
            for f in self.files:
                if not f.exists():
                    raise BagError(f, 'storage file listed in metadata.yaml is missing')
        elif self.path.suffix in SUFFIXES:
            self.files = [self.path]
        else:
            raise BagError(self.path, 'not a bag: expected a bag directory, a .mcap or a .db3 '
                                      'file')
        self.storage = SUFFIXES.get(self.files[0].suffix, 'unknown')
        self.topics = {}
        self._readers = {}          # file -> its open rosbags Reader
        self._damaged = {}          # file -> problem, for files rosbags cannot open
        for f in self.files:
            self._index(f)
        if self.metadata is not None:
            self._merge_metadata()
        if self._damaged and not self._readers and not self.topics:
            raise BagError(self.path, '; '.join(
                p if f == self.path else f'{f.name}: {p}' for f, p in self._damaged.items()), {})
        if not self.topics or (not self._damaged and self.message_count == 0):
            raise BagError(self.path, f'empty bag: {len(self.topics)} topics, no message')
        self.typestore = self._typestore()

    # --- opening ------------------------------------------------------------------------
    def _index(self, f):
        from rosbags.rosbag2 import Reader
        if f.stat().st_size == 0:
            self._damaged[f] = 'the storage file is empty (0 bytes)'
            return
        try:
            reader = Reader(f)
            reader.open()
        except Exception as exc:            # noqa: B902 (rosbags' ReaderError, sqlite, zstd)
            self._damaged[f] = _describe(f, exc)
            if f.suffix == '.mcap':
                for topic, msgtype in _stream_mcap_channels(f):
                    self.topics.setdefault(topic, TopicInfo(topic, msgtype))
            return
        self._readers[f] = reader
        for c in reader.connections:
            info = self.topics.setdefault(c.topic, TopicInfo(c.topic, c.msgtype))
            info.count += c.msgcount
            qos = [from_profile(q) for q in getattr(c.ext, 'offered_qos_profiles', [])]
            info.storage_qos = info.storage_qos or qos
            info.qos = info.qos or qos

    def _merge_metadata(self):
        for entry in self.metadata.get('topics_with_message_count') or []:
            tm = entry.get('topic_metadata') or {}
            name = tm.get('name')
            if not name:
                continue
            self.promised[name] = int(entry.get('message_count') or 0)
            info = self.topics.setdefault(name, TopicInfo(name, tm.get('type', '')))
            qos = _yaml_qos(tm.get('offered_qos_profiles'))
            if qos:
                info.qos = qos
            if info.storage_qos and qos and info.storage_qos != qos:
                self.problems.append(
                    f'{name}: metadata.yaml offers {_short(qos)}, the storage file '
                    f'{_short(info.storage_qos)} (messages read from the storage file; '
                    "played with metadata.yaml's)")

    def _typestore(self):
        """Jazzy's store, plus any type the bag defines that Jazzy does not have."""
        from rosbags.typesys import get_types_from_idl, get_types_from_msg
        store = jazzy()
        missing = {}
        for reader in self._readers.values():
            for c in reader.connections:
                if c.msgtype not in store.types and c.msgtype not in missing:
                    missing[c.msgtype] = c
        if not missing:
            return store
        from rosbags.typesys import get_typestore, Stores
        store = get_typestore(Stores.ROS2_JAZZY)          # a private copy to extend
        for msgtype, c in missing.items():
            msgdef = getattr(c, 'msgdef', None)
            data = getattr(msgdef, 'data', '') if msgdef is not None else ''
            if not data:
                self.problems.append(f'{c.topic}: unknown message type {msgtype!r}: not a Jazzy '
                                     f'type and the bag has no definition of it')
                continue
            fmt = getattr(getattr(msgdef, 'format', None), 'name', 'MSG')
            try:
                store.register(get_types_from_idl(data) if fmt == 'IDL'
                               else get_types_from_msg(data, msgtype))
            except Exception as exc:                      # noqa: B902 (parser errors)
                self.problems.append(f"{c.topic}: the bag's definition of {msgtype!r} does "
                                     f'not parse: {exc}')
        return store

    # --- reading ------------------------------------------------------------------------
    @property
    def message_count(self):
        return sum(t.count for t in self.topics.values())

    def require(self, topics):
        """Raise :class:`BagError` naming the topics missing from the bag."""
        missing = [t for t in topics if t not in self.topics]
        if missing:
            raise BagError(self.path, f'missing topic{"s" if len(missing) > 1 else ""} '
                                      f'{", ".join(missing)} (the bag has '
                                      f'{", ".join(sorted(self.topics)) or "no topic"})')

    def messages(self, topics=None, decode=True, partial_ok=False):
        """Yield (topic, log time ns, message) in log-time order per storage file, the files in
        order; ``decode=False`` gives the serialized CDR bytes. See the module docstring for
        how damage is reported.
        """
        if topics is not None:
            self.require(topics)
        wanted = None if topics is None else set(topics)
        read = {}
        undecodable = {}
        problems = [f'{f.name}: {p}' for f, p in self._damaged.items()]
        for f in self.files:
            if f in self._damaged:
                if f.suffix == '.mcap':
                    yield from self._salvage(f, wanted, read, decode, problems, partial_ok)
                continue
            reader = self._readers[f]
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not conns:
                continue
            fast = mcap_scan.raw_messages(f, wanted) if f.suffix == '.mcap' else None
            # an intact MCAP file: the quick scan; else rosbags' reader
            source = fast if fast is not None else (
                (c.topic, t, raw) for c, t, raw in reader.messages(connections=conns))
            try:
                yield from self._decoded(f, source, decode, read, undecodable, problems,
                                         partial_ok)
            except BagError:
                raise
            except Exception as exc:                      # noqa: B902 (storage errors)
                text = f'{f.name}: reading stopped: {_describe(f, exc)}'
                if not partial_ok:
                    raise BagError(f, text.split(': ', 1)[1], read) from exc
                problems.append(text)
        self._check_counts(wanted, read, undecodable, problems, partial_ok)

    def _decoded(self, f, messages, decode, read, undecodable, problems, partial_ok):
        """(topic, t, message or bytes) of (topic, t, raw) of file ``f``, counted in ``read``;
        a message that does not decode is an error (or, with ``partial_ok``, a problem).
        """
        types = {name: info.msgtype for name, info in self.topics.items()}
        for topic, t, raw in messages:
            if decode:
                try:
                    msg = self.typestore.deserialize_cdr(raw, types[topic])
                except Exception as exc:                  # noqa: B902 (any decode failure)
                    n = undecodable.get(topic, 0)
                    undecodable[topic] = n + 1
                    text = (f'{f.name}: {topic} message {read.get(topic, 0) + n} at {t} ns '
                            f'does not decode as {types[topic]} ({exc})')
                    if not partial_ok:
                        raise BagError(f, text.split(': ', 1)[1], read) from exc
                    problems.append(text)
                    continue
            else:
                msg = bytes(raw)
            read[topic] = read.get(topic, 0) + 1
            yield topic, t, msg

    def _salvage(self, f, wanted, read, decode, problems, partial_ok):
        """Messages of complete MCAP chunks before the damage of a file rosbags cannot open."""
        if not partial_ok:
            readable = {}
            for topic, _, _ in _stream_mcap(f, wanted, problems=[]):
                readable[topic] = readable.get(topic, 0) + 1
            raise BagError(f, self._damaged[f], readable)
        for topic, msgtype, t, raw in _stream_mcap(f, wanted, problems, with_type=True):
            try:
                msg = self.typestore.deserialize_cdr(raw, msgtype) if decode else bytes(raw)
            except Exception as exc:                      # noqa: B902
                problems.append(f'{f.name}: {topic} message at {t} ns does not decode ({exc})')
                continue
            read[topic] = read.get(topic, 0) + 1
            yield topic, t, msg

    def _check_counts(self, wanted, read, undecodable, problems, partial_ok):
        short = []
        for name, info in sorted(self.topics.items()):
            if wanted is not None and name not in wanted:
                continue
            expected = max(info.count, self.promised.get(name, 0))
            got = read.get(name, 0) + undecodable.get(name, 0)
            if got < expected:
                short.append(f'{name}: {read.get(name, 0)} of {expected} messages read')
        if short:
            text = 'damaged bag, messages missing: ' + '; '.join(short)
            if not partial_ok:
                raise BagError(self.path, text, read)
            problems.append(text)
        for p in problems:
            if p not in self.problems:
                self.problems.append(p)

    def read(self, topics=None, decode=True, partial_ok=False):
        """All of :meth:`messages` as a list."""
        return list(self.messages(topics, decode, partial_ok))

    def close(self):
        for reader in self._readers.values():
            reader.close()
        self._readers = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def summary(self):
        """Text like ``ros2 bag info``: files, storage, duration, topics with counts and QoS."""
        lines = [f'bag: {self.path}', f'storage: {self.storage} ({len(self.files)} file'
                 f'{"s" if len(self.files) > 1 else ""})', f'messages: {self.message_count}']
        for name, t in sorted(self.topics.items()):
            lines.append(f'  {name:34s} {t.msgtype:45s} {t.count:7d}  {_short(t.qos)}')
        lines += [f'problem: {p}' for p in self.problems]
        return '\n'.join(lines)


def open_bag(path):
    """Open a bag directory or a single ``.mcap`` / ``.db3`` file; raises :class:`BagError`."""
    return Bag(path)


def _short(qos):
    if not qos:
        return 'no QoS'
    return ', '.join(f'{q.reliability}/{q.durability}/{q.history} {q.depth}' for q in qos)


def _describe(f, exc):
    text = str(exc) or type(exc).__name__
    if f.suffix == '.mcap' and ('magic' in text.lower() or 'end of file' in text.lower()):
        return f'truncated or not an MCAP file ({text}; {f.stat().st_size} bytes)'
    if 'malformed' in text or 'not a database' in text:
        return f'corrupt or truncated sqlite3 file ({text})'
    return text


def _mcap_records(f, problems):
    """The complete records of an MCAP file in file order, until the first damaged or missing
    byte (noted in ``problems`` with its offset).
    """
    from mcap.stream_reader import StreamReader
    with open(f, 'rb') as fh:
        try:
            yield from StreamReader(fh, validate_crcs=True).records
        except Exception as exc:                          # noqa: B902 (EndOfFile, bad record)
            problems.append(f'{f.name}: unreadable from byte {fh.tell()} of '
                            f'{f.stat().st_size}: {type(exc).__name__} {exc}'.rstrip())


def _stream_mcap(f, wanted, problems, with_type=False):
    """(topic[, msgtype], log time, data) of the messages :func:`_mcap_records` reaches."""
    from mcap.records import Channel, Message, Schema
    schemas, channels = {}, {}
    for rec in _mcap_records(f, problems):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec.name
        elif isinstance(rec, Channel):
            channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ''))
        elif isinstance(rec, Message) and rec.channel_id in channels:
            topic, msgtype = channels[rec.channel_id]
            if wanted is None or topic in wanted:
                yield ((topic, msgtype, rec.log_time, rec.data) if with_type
                       else (topic, rec.log_time, rec.data))


def _stream_mcap_channels(f):
    """(topic, msgtype) of the channels :func:`_mcap_records` reaches."""
    from mcap.records import Channel, Schema
    schemas, out = {}, []
    for rec in _mcap_records(f, []):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec.name
        elif isinstance(rec, Channel):
            out.append((rec.topic, schemas.get(rec.schema_id, '')))
    return out
