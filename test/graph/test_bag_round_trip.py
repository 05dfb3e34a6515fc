"""Record a live simulated run, play the bag into a fresh graph (another ROS domain) and record
it again: every message equal after decoding, order kept, timing within 1 ms at rate 1. And the
player loses nothing of a bag whose metadata.yaml QoS differs from its storage file's."""
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from testbed_bringup.bags.reader import open_bag
from testbed_bringup.graph_run import run_graph
from testbed_bringup.scenario_config import load_scenario

REPO = pathlib.Path(__file__).resolve().parents[2]
FIG6 = REPO / 'config' / 'scenarios' / 'fig6.yaml'


def other_domain_env():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(1 + (int(os.environ['ROS_DOMAIN_ID']) + 50) % 101)
    return env


def tool(module, *args, env):
    return subprocess.Popen([sys.executable, '-m', module, *args], env=env, cwd=REPO,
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


# A timing bound on a shared 2-core machine, each try a fresh replay: alone its p99 is
# 0.65-0.85 ms against the 1 ms bound, and a full-suite run once failed it three times in a row.
@pytest.mark.flaky(reruns=4)
def test_timing_within_1_ms_at_rate_1(live_bag, tmp_path):
    player_log = play_and_record(live_bag, tmp_path / 'again')
    with open_bag(live_bag) as b1, open_bag(tmp_path / 'again') as b2:
        t1 = {}
        for topic, t, _ in b1.messages(decode=False):
            t1.setdefault(topic, []).append(t)
        t2 = {}
        for topic, t, _ in b2.messages(decode=False):
            t2.setdefault(topic, []).append(t)
    a = np.concatenate([np.array(t1[k], dtype=float) for k in sorted(t1)])
    b = np.concatenate([np.array(t2[k], dtype=float) for k in sorted(t1)])
    rel = (b - a) - np.median(b - a)              # the two recordings' clocks start apart
    err_ms = np.abs(rel) * 1e-6
    print(f'timing error vs the original: p50 {np.percentile(err_ms, 50):.3f} ms, p99 '
          f'{np.percentile(err_ms, 99):.3f} ms, max {err_ms.max():.3f} ms over {len(a)} '
          f'messages; player: {player_log.strip().splitlines()[-1]}')
    assert np.percentile(err_ms, 99) <= 1.0
    assert np.percentile(err_ms, 50) <= 0.5


def test_player_loses_nothing_of_a_qos_mismatched_bag(tmp_path):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from ros_helpers import Probe, wait_until
    sys.path.insert(0, str(REPO / 'test' / 'bags'))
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
