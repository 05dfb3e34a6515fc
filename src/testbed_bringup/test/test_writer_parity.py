"""BagWriter's trimmed rosbags writer against rosbags' stock writer, and its version guard.

The same messages -- four topics, payloads of 0 to 3000 bytes (several 1 MiB chunks), log times
out of order -- are written once through the trimmed path and once through stock rosbags: the
files must be equal byte for byte (what the trimmed path claims), for MCAP with and without
zstd chunks and for sqlite3. The trimmed bag is also read back, message for message, by
rosbags' AnyReader and by Foxglove's ``mcap`` reader and compared with what was written. On a
rosbags release it was not written against, or one without an internal it uses, BagWriter
falls back to the stock writer after one warning. No ROS graph.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from testbed_common import library_guard

from testbed_bringup.bags import writer as bag_writer
from testbed_bringup.bags.qos import LATCHED, RELIABLE, SENSOR
from testbed_bringup.bags.writer import BagWriter, TESTED_ROSBAGS, trimmed_writer_supported
from testbed_common.testing.paths import REPO

from bag_messages import imu, T, TS  # noqa: E402,I100 (this folder, conftest.py)
TOPICS = {'/imu/data': ('sensor_msgs/msg/Imu', SENSOR),
          '/wheels/voltage_cmd': ('std_msgs/msg/Float64MultiArray', RELIABLE),
          '/monitor/text': ('std_msgs/msg/String', RELIABLE),
          '/estop': ('std_msgs/msg/Bool', LATCHED)}
N = 1500


def messages():
    """(topic, log time ns, CDR bytes) in write order: distinct log times, two of them logged
    late (earlier than the message before), the first one not the earliest.
    """
    out = [('/estop', 7_000, TS.serialize_cdr(T['std_msgs/msg/Bool'](data=True),
                                              'std_msgs/msg/Bool'))]
    for k in range(N):
        t = 10_000 + k * 10_000_000
        out.append(('/imu/data', t, TS.serialize_cdr(imu(k), 'sensor_msgs/msg/Imu')))
        cmd = T['std_msgs/msg/Float64MultiArray'](
            layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
            data=np.array([k * 0.01, -k * 0.02, 1.5]))
        out.append(('/wheels/voltage_cmd', t + 300_000,
                    TS.serialize_cdr(cmd, 'std_msgs/msg/Float64MultiArray')))
        text = T['std_msgs/msg/String'](data='x' * ((k * 37) % 3001))
        out.append(('/monitor/text', t + 600_000, TS.serialize_cdr(text, 'std_msgs/msg/String')))
    out.append(('/monitor/text', 5_000, out[-1][2]))                    # logged late
    out.insert(N, ('/estop', N // 2 * 10_000_000 + 1, out[0][2]))      # amid the others
    return out


MESSAGES = messages()


def write(path, storage, compress, lean):
    with BagWriter(path, storage=storage, compress=compress,
                   custom_data={'testbed.scenario': 'parity'}, lean=lean) as w:
        for topic, (msgtype, qos) in TOPICS.items():
            w.add_topic(topic, msgtype, [qos])
        for topic, t, raw in MESSAGES:
            w.write(topic, t, raw)
    return w


def files(path):
    return {f.name: f.read_bytes() for f in sorted(path.iterdir())}


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """(storage, compress) -> {'trimmed': path, 'stock': path} (the trimmed path asserted to
    have been used).
    """
    tmp = tmp_path_factory.mktemp('parity')
    out = {}
    for storage, compress in (('mcap', True), ('mcap', False), ('sqlite3', False)):
        key = f'{storage}-{"zstd" if compress else "plain"}'
        trimmed = write(tmp / key / 'trimmed' / 'bag', storage, compress, lean=True)
        stock = write(tmp / key / 'stock' / 'bag', storage, compress, lean=False)
        assert trimmed.trimmed and type(trimmed._writer).__name__ == 'LeanWriter'
        assert not stock.trimmed and type(stock._writer).__name__ == 'Writer'
        out[key] = {'trimmed': trimmed.path, 'stock': stock.path}
    return out


KEYS = ('mcap-zstd', 'mcap-plain', 'sqlite3-plain')


@pytest.mark.parametrize('key', KEYS)
def test_trimmed_writer_writes_stock_rosbags_bytes(bags, key):
    trimmed, stock = files(bags[key]['trimmed']), files(bags[key]['stock'])
    assert trimmed.keys() == stock.keys()
    for name, data in trimmed.items():
        assert data == stock[name], name


def in_log_time_order():
    return sorted(MESSAGES, key=lambda m: m[1])


@pytest.mark.parametrize('key', KEYS)
def test_trimmed_bag_reads_back_message_for_message_with_anyreader(bags, key):
    from rosbags.highlevel import AnyReader
    with AnyReader([bags[key]['trimmed']], default_typestore=TS) as reader:
        got = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert {c.topic: c.msgtype for c in reader.connections} == \
            {topic: msgtype for topic, (msgtype, _) in TOPICS.items()}
    assert got == [(topic, t, raw) for topic, t, raw in in_log_time_order()]
    k = 777
    imu_msgs = [raw for topic, _, raw in got if topic == '/imu/data']
    decoded = TS.deserialize_cdr(imu_msgs[k], 'sensor_msgs/msg/Imu')
    assert decoded.angular_velocity.x == k * 1e-3 and decoded.header.frame_id == 'imu_link'


@pytest.mark.parametrize('key', ['mcap-zstd', 'mcap-plain'])
def test_trimmed_bag_reads_back_message_for_message_with_the_mcap_package(bags, key):
    from mcap.reader import make_reader
    (path,) = bags[key]['trimmed'].glob('*.mcap')
    with open(path, 'rb') as fh:
        reader = make_reader(fh)
        got = [(channel.topic, message.log_time, message.publish_time, message.sequence,
                bytes(message.data))
               for _, channel, message in reader.iter_messages(log_time_order=True)]
        summary = reader.get_summary()
    assert got == [(topic, t, t, 0, raw) for topic, t, raw in in_log_time_order()]
    stats = summary.statistics
    assert stats.message_count == len(MESSAGES)
    assert (stats.message_start_time, stats.message_end_time) == \
        (min(t for _, t, _ in MESSAGES), max(t for _, t, _ in MESSAGES))
    assert len(summary.chunk_indexes) >= 3          # several chunks (the 1 MiB limit)


# --- the version guard -----------------------------------------------------------------------

@pytest.mark.skipif(REPO is None, reason='no requirements.txt in an install tree')
def test_guard_accepts_the_pinned_rosbags():
    pins = [line.split('==')[1].strip() for line in
            (REPO / 'requirements.txt').read_text().splitlines()
            if line.split('==')[0].strip() == 'rosbags']
    assert len(pins) == 1 and pins[0] in TESTED_ROSBAGS
    if bag_writer.rosbags_version() != pins[0]:
        pytest.skip(f'rosbags {pins[0]} is not the installed one')
    assert trimmed_writer_supported() == (True, '')


@pytest.mark.parametrize('version,expect', [('0.12.0', 'rosbags is 0.12.0'),
                                            (None, 'unknown version')])
def test_untested_rosbags_falls_back_to_stock_with_one_warning(
        tmp_path, monkeypatch, capsys, version, expect):
    monkeypatch.setattr(bag_writer, 'rosbags_version', lambda: version)
    monkeypatch.setattr(library_guard, 'WARNED', set())
    supported, why = trimmed_writer_supported()
    assert not supported and expect in why and 'tested with rosbags 0.11.9' in why
    first = write(tmp_path / 'first' / 'bag', 'mcap', True, lean=True)
    second = write(tmp_path / 'second' / 'bag', 'mcap', True, lean=True)
    assert not first.trimmed and not second.trimmed
    assert type(first._writer).__name__ == 'Writer'
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith('[WARN]') and expect in err[0], err
    stock = write(tmp_path / 'stock' / 'bag', 'mcap', True, lean=False)
    assert files(first.path) == files(stock.path)


def test_guard_names_a_missing_rosbags_internal(monkeypatch):
    from rosbags.rosbag2 import storage_mcap

    @dataclasses.dataclass
    class PendingChunkWithoutMsgs:
        message_start_time: int
        message_end_time: int
        bio: object

    class McapWriterWithoutStats(storage_mcap.McapWriter):
        def __init__(self, path, compression):       # sets no channel_stats
            self.path = Path(path)

    monkeypatch.setattr(storage_mcap, 'PendingChunk', PendingChunkWithoutMsgs)
    supported, why = trimmed_writer_supported()
    assert not supported and why.endswith('lacks what the trimmed writer uses: '
                                          'PendingChunk.msgs')
    monkeypatch.setattr(storage_mcap, 'McapWriter', McapWriterWithoutStats)
    supported, why = trimmed_writer_supported()
    assert not supported
    for name in ('McapWriter.chunk', 'McapWriter.channel_stats',
                 'Writer.STORAGE_PLUGINS[MCAP] = McapWriter'):
        assert name in why
