"""Bags written by BagWriter and read by open_bag, checked against independent readers
(rosbags' own Reader, Foxglove's mcap-ros2-support), rosbag2's metadata format, and damaged
or odd bags (one whose metadata.yaml QoS differs from the storage file's, as real
``ros2 bag record`` output can). No ROS graph.
"""
from pathlib import Path
import shutil

import numpy as np
import pytest
import yaml

from testbed_bringup.bags.qos import LATCHED, RELIABLE, SENSOR
from testbed_bringup.bags.reader import BagError, open_bag
from testbed_bringup.bags.writer import BagWriteError, BagWriter

from bag_messages import cmd, imu, T, TS  # noqa: E402,I100 (this folder, conftest.py)
N = 3000          # messages per topic: several 1 MiB chunks uncompressed


def write_bag(path, storage='mcap', compress=True, n=N, lean=True):
    with BagWriter(path, storage=storage, compress=compress,
                   custom_data={'testbed.scenario': 'unit'}, lean=lean) as w:
        w.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR])
        w.add_topic('/wheels/voltage_cmd', 'std_msgs/msg/Float64MultiArray', [RELIABLE])
        w.add_topic('/estop', 'std_msgs/msg/Bool', [LATCHED])
        for k in range(n):
            w.write_message('/imu/data', k * 10_000_000, imu(k))
            w.write_message('/wheels/voltage_cmd', k * 10_000_000 + 300_000, cmd(k))
        w.write_message('/estop', 5, T['std_msgs/msg/Bool'](data=True))
    return path


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('bags')
    return {'mcap': write_bag(tmp / 'm'), 'sqlite3': write_bag(tmp / 's', 'sqlite3'),
            'plain': write_bag(tmp / 'p', compress=False), 'tmp': tmp}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_equal_in_order_with_rosbag2_metadata(bags, storage):
    path = bags[storage]
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == storage
    assert meta['custom_data'] == {'testbed.scenario': 'unit'}
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    imu_meta = topics['/imu/data']['topic_metadata']
    assert imu_meta['type_description_hash'] == TS.hash_rihs01('sensor_msgs/msg/Imu')
    assert imu_meta['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert topics['/estop']['topic_metadata']['offered_qos_profiles'][0]['durability'] == \
        'transient_local'
    with open_bag(path) as bag:
        assert bag.topics['/imu/data'].qos == [SENSOR]
        msgs = bag.read()
    assert len(msgs) == 2 * N + 1
    assert [t for _, t, _ in msgs] == sorted(t for _, t, _ in msgs)
    got_imu = [m for topic, _, m in msgs if topic == '/imu/data']
    got_cmd = [m.data for topic, _, m in msgs if topic == '/wheels/voltage_cmd']
    for k in (0, 1, 1234, N - 1):
        assert got_imu[k].angular_velocity.x == k * 1e-3
        assert got_imu[k].orientation.z == np.sin(k * 1e-3)
        np.testing.assert_array_equal(got_cmd[k], cmd(k).data)


def test_mcap_decodes_with_foxglove_mcap_ros2_support(bags):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (f,) = sorted(bags['mcap'].glob('*.mcap'))
    seen = {}
    with open(f, 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((schema, message, ros_msg))
    assert len(seen['/imu/data']) == N and len(seen['/wheels/voltage_cmd']) == N
    schema, message, ros_msg = seen['/imu/data'][777]
    assert message.log_time == 777 * 10_000_000 and ros_msg.header.frame_id == 'imu_link'
    assert ros_msg.angular_velocity.x == 777 * 1e-3
    assert list(seen['/wheels/voltage_cmd'][42][2].data) == list(cmd(42).data)
    assert schema.name == 'sensor_msgs/msg/Imu' and schema.encoding == 'ros2msg'


def test_qos_mismatch_between_metadata_and_storage_loses_nothing(bags):
    # ros2 bag record can leave a metadata.yaml whose offered QoS differs from the storage
    # file's; rosbags' directory reader then returns nothing for that topic
    from rosbags.rosbag2 import Reader
    path = bags['tmp'] / 'mismatch'
    shutil.copytree(bags['plain'], path)
    (path / 'p.mcap').rename(path / 'mismatch.mcap')
    text = (path / 'metadata.yaml').read_text().replace('p.mcap', 'mismatch.mcap')
    assert 'reliability: best_effort' in text
    (path / 'metadata.yaml').write_text(text.replace('reliability: best_effort',
                                                     'reliability: reliable'))
    with Reader(path) as r:                     # the trap this reader avoids
        assert not any(c.topic == '/imu/data' for c, _, _ in r.messages())
    with open_bag(path) as bag:
        msgs = bag.read(['/imu/data'])
        assert len(msgs) == N
        assert any('metadata.yaml offers reliable' in p for p in bag.problems)
        assert bag.topics['/imu/data'].qos[0].reliability == 'reliable'     # played as listed


def test_single_storage_files_open_without_metadata(bags):
    for path in (next(bags['mcap'].glob('*.mcap')), next(bags['sqlite3'].glob('*.db3'))):
        with open_bag(path) as bag:
            assert len(bag.read(['/wheels/voltage_cmd'])) == N


def test_missing_topic_names_what_the_bag_has(bags):
    with open_bag(bags['mcap']) as bag, pytest.raises(BagError) as err:
        bag.read(['/imu/data', '/attitude/ground_truth'])
    assert str(bags['mcap']) in str(err.value)
    assert 'missing topic /attitude/ground_truth' in str(err.value)
    assert '/imu/data' in str(err.value).split('the bag has')[1]


def test_truncated_mcap_reports_what_is_readable(bags):
    src = next(bags['plain'].glob('*.mcap'))
    cut = bags['tmp'] / 'cut.mcap'
    cut.write_bytes(src.read_bytes()[: int(src.stat().st_size * 0.9)])   # past chunk 1 (1 MiB)
    with pytest.raises(BagError) as err:
        open_bag(cut).read()
    text = str(err.value)
    assert str(cut) in text and 'truncated' in text
    readable = err.value.readable
    assert 0 < readable['/imu/data'] < N            # the complete chunks before the cut
    bag = open_bag(cut)
    part = bag.read(partial_ok=True)
    assert len(part) == sum(readable.values())
    assert any('unreadable from byte' in p for p in bag.problems)


def test_corrupt_mcap_is_an_error_not_fewer_messages(bags):
    src = next(bags['plain'].glob('*.mcap'))
    bad = bags['tmp'] / 'bad.mcap'
    data = bytearray(src.read_bytes())
    rng = np.random.default_rng(3)
    start = len(data) // 3
    data[start:start + 4000] = rng.integers(0, 256, 4000, dtype=np.uint8).tobytes()
    bad.write_bytes(bytes(data))
    with pytest.raises(BagError) as err:
        open_bag(bad).read()
    assert str(bad) in str(err.value)
    assert 'damaged' in str(err.value) or 'decode' in str(err.value) or 'reading' in str(
        err.value)


@pytest.mark.parametrize('kind', ['empty_file', 'empty_bag', 'not_a_bag', 'no_such', 'db3'])
def test_unreadable_inputs_name_the_file_and_the_problem(tmp_path, kind):
    if kind == 'empty_file':
        path = tmp_path / 'x.mcap'
        path.write_bytes(b'')
        expect = 'empty'
    elif kind == 'empty_bag':
        path = tmp_path / 'nothing'
        with BagWriter(path) as w:
            w.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR])
        expect = 'empty bag'
    elif kind == 'not_a_bag':
        path = tmp_path / 'notes.txt'
        path.write_text('hello')
        expect = 'not a bag'
    elif kind == 'no_such':
        path = tmp_path / 'missing'
        expect = 'no such file'
    else:
        src = next(write_bag(tmp_path / 's', 'sqlite3', n=200).glob('*.db3'))
        path = tmp_path / 'cut.db3'
        path.write_bytes(src.read_bytes()[:3000])
        expect = 'sqlite3'
    with pytest.raises(BagError) as err:
        open_bag(path).read()
    assert str(path) in str(err.value) and expect in str(err.value)


def test_unknown_type_decodes_from_the_bags_own_definition(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    msgdef = 'float64 torque_nm\nstring wheel\n'
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(msgdef, 'lab_msgs/msg/WheelTorque'))
    W = store.types['lab_msgs/msg/WheelTorque']
    path = tmp_path / 'custom'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/lab/torque', 'lab_msgs/msg/WheelTorque', typestore=store)
        w.write(c, 1, store.serialize_cdr(W(torque_nm=0.25, wheel='x'),
                                          'lab_msgs/msg/WheelTorque'))
    with open_bag(path) as bag:                 # not a Jazzy type: from the MCAP schema
        ((_, _, m),) = bag.read()
    assert m.torque_nm == 0.25 and m.wheel == 'x'


def test_writer_refuses_to_overwrite_and_unknown_types(bags):
    with pytest.raises(BagWriteError, match='exists'):
        BagWriter(bags['mcap'])
    with BagWriter(Path(bags['tmp']) / 'w2') as w:
        with pytest.raises(BagWriteError, match='not in the Jazzy'):
            w.add_topic('/x', 'lab_msgs/msg/Nope')


@pytest.mark.parametrize('kind', ['mcap', 'plain'])
def test_fast_mcap_scan_equals_rosbags_message_for_message(bags, kind):
    from rosbags.rosbag2 import Reader
    from testbed_bringup.bags import mcap_scan
    (f,) = bags[kind].glob('*.mcap')
    with Reader(f) as r:
        ref = [(c.topic, t, bytes(d)) for c, t, d in r.messages()]
        ref_cmd = [(c.topic, t, bytes(d)) for c, t, d in
                   r.messages(connections=[c for c in r.connections
                                           if c.topic == '/wheels/voltage_cmd'])]
    got = mcap_scan.raw_messages(f)
    assert got is not None and len(got) == len(ref) == 2 * N + 1
    assert [(t, topic, bytes(d)) for topic, t, d in got] == [(t, c, d) for c, t, d in ref]
    assert [(topic, t, bytes(d)) for topic, t, d in
            mcap_scan.raw_messages(f, {'/wheels/voltage_cmd'})] == ref_cmd


def test_fast_mcap_scan_declines_what_it_cannot_read(bags):
    from testbed_bringup.bags import mcap_scan
    src = next(bags['plain'].glob('*.mcap'))
    cut = bags['tmp'] / 'cut2.mcap'
    cut.write_bytes(src.read_bytes()[:-100])       # no summary: rosbags' path reports it
    assert mcap_scan.raw_messages(cut) is None
