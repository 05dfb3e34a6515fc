"""Record a live simulated run, play the bag into a fresh graph (another ROS domain) and record
it again: every message equal after decoding, order and spacing kept at rate 1 (its timing is a
benchmark, bench/bench_bags.py). And the
player loses nothing of a bag whose metadata.yaml QoS differs from its storage file's.
"""
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from testbed_bringup.bags.reader import open_bag
from testbed_bringup.run_on_graph import run_graph
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

FIG6 = CONFIG / 'scenarios' / 'fig6.yaml'


def other_domain_env():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(1 + (int(os.environ['ROS_DOMAIN_ID']) + 50) % 101)
    return env


def tool(module, *args, env):
    return subprocess.Popen([sys.executable, '-m', module, *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def equal(a, b):
    """Decoded rosbags messages equal field by field (arrays by value)."""
    if hasattr(a, '__dataclass_fields__'):
        return type(a) is type(b) and all(equal(getattr(a, f), getattr(b, f))
                                          for f in a.__dataclass_fields__)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and bool(np.all(a == b))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b))
    return a == b


@pytest.fixture(scope='module')
def live_bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('round_trip')
    sc = load_scenario(FIG6)
    sc.simulation.duration_s, sc.simulation.transient_s = 2.0, 1.0
    # a live run paced to the wall clock, as in the lab (the plant in real-time mode)
    run_graph(sc, workdir=str(tmp / 'run'), record=False, progress=False,
              plant_overrides={'time_mode': 'realtime'}, bag_path=str(tmp / 'bag1'))
    return tmp / 'bag1'


def play_and_record(bag, out):
    """Play ``bag`` at rate 1 into a recorder in another ROS domain; the player's report."""
    env = other_domain_env()
    rec = tool('testbed_bringup.nodes.bag_recorder', '-o', str(out), env=env)
    play = tool('testbed_bringup.nodes.bag_player', str(bag), '--wait-for-subscribers', '20',
                env=env)
    try:
        _, err = play.communicate(timeout=120)
        assert play.returncode == 0, err
    finally:
        rec.send_signal(2)
        _, rec_err = rec.communicate(timeout=30)
    assert rec.returncode == 0, rec_err
    return err


@pytest.fixture(scope='module')
def round_trip(live_bag):
    play_and_record(live_bag, live_bag.parent / 'bag2')
    return live_bag.parent


def test_every_message_equal_and_in_order(round_trip):
    tmp = round_trip
    with open_bag(tmp / 'bag1') as b1, open_bag(tmp / 'bag2') as b2:
        m1, m2 = b1.read(), b2.read()
        assert set(b1.topics) == set(b2.topics)
        assert b2.topics['/imu/data'].qos[0].reliability == 'best_effort'   # as offered
        assert b2.topics['/wheels/voltage_cmd'].qos[0].reliability == 'reliable'
    assert len(m1) > 2000 and len(m1) == len(m2)
    for topic in b1.topics:
        a = [m for t, _, m in m1 if t == topic]
        b = [m for t, _, m in m2 if t == topic]
        assert len(a) == len(b), topic
        assert all(equal(x, y) for x, y in zip(a, b)), f'{topic}: a message differs'


def log_times(bag):
    """{topic: log times, ns} of a bag, in its order."""
    out = {}
    with open_bag(bag) as b:
        for topic, t, _ in b.messages(decode=False):
            out.setdefault(topic, []).append(t)
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def test_rate_1_keeps_the_spacing(round_trip):
    """At rate 1 the replay lasts as long as the original, per topic and in all: the player
    keeps the recorded spacing, neither bunching the messages (as fast as possible) nor
    stretching them. (Same messages per topic in the same order: the test above.) The bound,
    25 % of the span, holds on any machine; how close the timing is (p99 within 1 ms of a bare
    sleep loop) is a speed target of bench/bench_bags.py, ``bags.player_timing``.
    """
    t1, t2 = log_times(round_trip / 'bag1'), log_times(round_trip / 'bag2')
    assert t1.keys() == t2.keys()
    for topic in t1:
        a, b = t1[topic], t2[topic]
        assert len(a) == len(b), topic
        if len(a) >= 10:
            span_a, span_b = a[-1] - a[0], b[-1] - b[0]
            assert abs(span_b - span_a) <= 0.25 * span_a, (topic, span_a * 1e-9, span_b * 1e-9)
    a_all, b_all = np.concatenate(list(t1.values())), np.concatenate(list(t2.values()))
    span_a, span_b = np.ptp(a_all), np.ptp(b_all)
    assert span_a > 1e9 and abs(span_b - span_a) <= 0.25 * span_a, (span_a, span_b)


def test_player_loses_nothing_of_a_qos_mismatched_bag(tmp_path):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from testbed_common.testing.ros_helpers import Probe, wait_until
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from test_storage import write_bag
    src = write_bag(tmp_path / 'src', compress=False, n=300)
    path = tmp_path / 'mismatch'
    shutil.copytree(src, path)
    (path / 'src.mcap').rename(path / 'mismatch.mcap')
    text = (path / 'metadata.yaml').read_text().replace('src.mcap', 'mismatch.mcap')
    (path / 'metadata.yaml').write_text(text.replace('reliability: best_effort',
                                                     'reliability: reliable'))
    probe = Probe('mismatch_probe')
    probe.collect(Imu, '/imu/data', QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                                               reliability=ReliabilityPolicy.RELIABLE))
    try:
        play = tool('testbed_bringup.nodes.bag_player', str(path), '--rate', '5', '--topics',
                    '/imu/data', '--wait-for-subscribers', '20', env=dict(os.environ))
        out, err = play.communicate(timeout=60)
        assert play.returncode == 0, err
        assert 'metadata.yaml offers reliable' in err            # the mismatch is reported
        wait_until(lambda: len(probe.messages('/imu/data')) >= 300, 10.0, what='300 messages')
    finally:
        probe.close()
    got = [m.angular_velocity.x for _, m in probe.messages('/imu/data')]
    assert got == [k * 1e-3 for k in range(300)]
