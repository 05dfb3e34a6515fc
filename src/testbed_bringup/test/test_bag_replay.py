"""Record a graph run as a rosbag2 bag (rosbags, MCAP, metadata v9), read it back, and replay
its inputs into a fresh controller node over DDS: the node's commands equal the recorded ones,
and equal the deterministic replay harness's (testbed_bringup.bags.replay).
"""
import time

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import NodeProcess, Probe, wait_until
from testbed_bringup.bags.reader import open_bag
from testbed_bringup.bags.replay import replay
from testbed_bringup.run_on_graph import run_graph
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

FIG6 = CONFIG / 'scenarios' / 'fig6.yaml'
N = 150                 # periods recorded (1.5 s of simulated time)


def read_messages(path, topics=None, decode=True):
    with open_bag(path) as bag:
        return bag.read(topics, decode=decode)


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('bag')
    sc = load_scenario(FIG6)
    sc.simulation.duration_s, sc.simulation.transient_s = N / 100.0, 0.5
    run_graph(sc, workdir=str(tmp / 'run'), record=False, progress=False,
              bag_path=str(tmp / 'bag'))
    return tmp


def test_bag_is_rosbag2_mcap_and_decodes(recorded):
    bag = recorded / 'bag'
    meta = (bag / 'metadata.yaml').read_text()
    assert 'version: 9' in meta and 'storage_identifier: mcap' in meta
    assert sum(f.stat().st_size for f in bag.iterdir()) < 1_000_000
    msgs = read_messages(bag)
    truth = [m for t, _, m in msgs if t == '/attitude/ground_truth']
    # every instant once; t0 may come twice (the plant re-sends it until a command arrives)
    stamps = [stamp_ns(m) for m in truth]
    assert sorted(set(stamps)) == [k * 10_000_000 for k in range(N + 1)]
    assert all(s == 0 for s in stamps[:len(stamps) - N - 1])
    for m in truth:
        o = m.pose.pose.orientation
        assert abs(o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2 - 1.0) < 1e-12
    cmds = [m.data for t, _, m in msgs if t == '/wheels/voltage_cmd']
    # one command per instant, then (maybe) the controller's 0 V on shutdown
    assert len(cmds) >= N + 1 and all(len(c) == 3 and np.all(np.abs(c) <= 40.0) for c in cmds)
    assert all(not np.any(c) for c in cmds[N + 1:])
    ref = [m for t, _, m in msgs if t == '/attitude/reference']
    assert [stamp_ns(m) for m in ref] == [k * 10_000_000 for k in range(N + 1)]   # one a step


def test_replayed_inputs_reproduce_the_recorded_commands(recorded):
    bag = recorded / 'bag'
    decoded = read_messages(bag, ['/imu/data', '/wheels/state', '/clock'])
    raw = read_messages(bag, ['/imu/data', '/wheels/state', '/clock'], decode=False)
    by_stamp = {}
    for (topic, _, msg), (_, _, data) in zip(decoded, raw):
        ns = msg.clock.sec * 10 ** 9 + msg.clock.nanosec if topic == '/clock' else stamp_ns(msg)
        by_stamp.setdefault(ns, {}).setdefault(topic, data)       # the first (t0 may repeat)
    recorded_cmds = [m.data for t, _, m in read_messages(bag, ['/wheels/voltage_cmd'])]

    probe = Probe('replay')
    be = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = {'/imu/data': probe.node.create_publisher(Imu, topics.IMU_DATA, be),
            '/wheels/state': probe.node.create_publisher(JointState, topics.WHEELS_STATE, be),
            '/clock': probe.node.create_publisher(Clock, '/clock', 10)}
    probe.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    ctl = NodeProcess('attitude_control.nodes.controller_node',
                      params_file=str(recorded / 'run' / 'controller.yaml'),
                      params={'use_sim_time': 'true'})
    try:
        wait_until(lambda: pubs['/imu/data'].get_subscription_count() > 0
                   and probe.node.count_publishers(topics.VOLTAGE_CMD) > 0, 30.0,
                   what='the controller on the graph')
        time.sleep(0.5)
        for k, ns in enumerate(sorted(by_stamp)):
            before = len(probe.messages(topics.VOLTAGE_CMD))
            for topic in ('/clock', '/wheels/state', '/imu/data'):
                pubs[topic].publish(by_stamp[ns][topic])
            wait_until(lambda: len(probe.messages(topics.VOLTAGE_CMD)) > before, 10.0,
                       what=f'the command of instant {k}')
    finally:
        ctl.stop()
        probe.close()
    replayed = [m.data for _, m in probe.messages(topics.VOLTAGE_CMD)][:N + 1]
    assert len(replayed) == N + 1
    np.testing.assert_allclose(np.array(replayed), np.array(recorded_cmds[:N + 1]), rtol=0,
                               atol=1e-12)
    with open_bag(bag) as b:                     # the harness computes what the node did
        res = replay(b)
    assert res.ok, res.summary()
    np.testing.assert_allclose(res.computed[:N + 1], np.array(replayed), rtol=0, atol=1e-12)
