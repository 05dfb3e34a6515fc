"""Input plausibility of the estimator: absurd, non-finite or wrongly stamped samples never reach
the MEKF.

Pure part: :mod:`attitude_control.estimation.imu_checks` (bounds, causes, fixed counters, the
stamp gate and its re-anchoring). Graph part: the real estimator node in a child process, fed
sample by sample by a probe node here (each imu/data_raw waits for its imu/data, each imu/mag
for its count on /diagnostics, so the order of the filter's calls is the one sent). A reference
run gets the good samples only; a second run of the same node also gets a 1e9 rad/s gyro, a 1 T
field, a sample stamped 1e6 s, a non-finite one, one stamped back and a 1e4 m/s^2 one: every
imu/data it publishes must equal the reference's to the last bit (the filter state was
untouched), /diagnostics must turn ERROR naming each topic and cause, and come back to OK.
"""
import math
import struct

import numpy as np
import pytest

from testbed_common import quaternion as qa
from attitude_control.estimation import imu_checks
from attitude_control.estimation.imu_checks import (COUNTER_KEYS, ImuInputChecks, ImuLimits,
                                                    RESYNC_SAMPLES)
from testbed_common.testing.paths import CONFIG  # noqa: I100

PARAMS = CONFIG / 'estimator.yaml'
G = 9.80665
B_LAB = np.array([2.2e-5, 0.0, -4.2e-5])
A_TRUE = qa.attitude_matrix(qa.from_euler_321(0.8, -0.3, 0.4))
ACC = A_TRUE @ [0.0, 0.0, G]
MAG = A_TRUE @ B_LAB
GYRO = (0.01, -0.02, 0.005)


# ---------------------------------------------------------------------- pure checks
def test_good_samples_pass_and_nothing_is_counted():
    c = ImuInputChecks()
    for k in range(50):
        assert c.imu(10.0 + 0.01 * k, GYRO, ACC).ok
        assert c.mag(10.0 + 0.01 * k, MAG).ok
    assert c.imu(10.49, GYRO, ACC).ok                    # an equal stamp is a re-send
    assert c.rejected_total == 0 and set(c.counters.values()) == {0}
    assert tuple(c.counters) == COUNTER_KEYS and len(COUNTER_KEYS) == 8


@pytest.mark.parametrize('topic, sample, field, cause', [
    ('imu/data_raw', dict(gyro=(1e9, 0.0, 0.0)), 'angular_velocity', 'out_of_bounds'),
    ('imu/data_raw', dict(gyro=(0.0, -20.001, 0.0)), 'angular_velocity', 'out_of_bounds'),
    ('imu/data_raw', dict(accel=(0.0, 0.0, 161.0)), 'linear_acceleration', 'out_of_bounds'),
    ('imu/data_raw', dict(gyro=(math.nan, 0.0, 0.0)), 'angular_velocity', 'non_finite'),
    ('imu/data_raw', dict(gyro=(math.inf, 0.0, 0.0)), 'angular_velocity', 'non_finite'),
    ('imu/data_raw', dict(accel=(0.0, -math.inf, 0.0)), 'linear_acceleration', 'non_finite'),
    ('imu/data_raw', dict(t=20.0 - 0.001), 'stamp', 'stamp_back'),
    ('imu/data_raw', dict(t=1e6), 'stamp', 'stamp_jump'),
    ('imu/data_raw', dict(t=21.0 + 1e-6), 'stamp', 'stamp_jump'),
    ('imu/mag', dict(mag=(1.0, 0.0, 0.0)), 'magnetic_field', 'out_of_bounds'),
    ('imu/mag', dict(mag=(0.0, 0.0, -1.001e-3)), 'magnetic_field', 'out_of_bounds'),
    ('imu/mag', dict(mag=(0.0, math.nan, 0.0)), 'magnetic_field', 'non_finite'),
    ('imu/mag', dict(t=19.0), 'stamp', 'stamp_back'),
    ('imu/mag', dict(t=1e6), 'stamp', 'stamp_jump'),
])
def test_each_bad_sample_is_rejected_with_its_cause(topic, sample, field, cause):
    c = ImuInputChecks()
    assert c.imu(20.0, GYRO, ACC).ok and c.mag(20.0, MAG).ok
    t = sample.get('t', 20.01)
    if topic == 'imu/data_raw':
        v = c.imu(t, sample.get('gyro', GYRO), sample.get('accel', ACC))
    else:
        v = c.mag(t, sample.get('mag', MAG))
    rej = v.rejection
    assert not v.ok and (rej.topic, rej.field, rej.cause) == (topic, field, cause)
    assert rej.key == f'rejected {topic} {cause}' and c.counters[rej.key] == 1
    assert sum(c.counters.values()) == 1 == c.rejected_total and c.last_rejection == rej
    assert rej.reason and not rej.reason.startswith(topic)       # the topic is said once
    # the anchor did not move: the next good sample of the stream is accepted
    nxt = c.imu(20.01, GYRO, ACC) if topic == 'imu/data_raw' else c.mag(20.01, MAG)
    assert nxt.ok and nxt.reanchored is None


def test_limits_are_parameters_and_must_be_positive():
    c = ImuInputChecks(ImuLimits(gyro_max_rad_s=1.0, accel_max_m_s2=10.0, mag_max_T=1e-4,
                                 stamp_jump_max_s=0.05))
    assert c.imu(0.0, (0.9, 0.0, 0.0), (0.0, 0.0, 9.9)).ok
    assert c.imu(0.01, (1.1, 0.0, 0.0), ACC).rejection.cause == 'out_of_bounds'
    assert c.imu(0.07, GYRO, (0.0, 0.0, 9.9)).rejection.cause == 'stamp_jump'
    assert c.mag(0.0, (2e-4, 0.0, 0.0)).rejection.cause == 'out_of_bounds'
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='mag_max_T'):
            ImuLimits(mag_max_T=bad)


def test_the_filter_counters_of_the_same_events_are_kept():
    c = ImuInputChecks()
    c.imu(5.0, GYRO, ACC)
    c.imu(4.0, GYRO, ACC)
    c.imu(5.01, (math.nan, 0.0, 0.0), ACC)
    c.imu(5.01, (50.0, 0.0, 0.0), ACC)
    c.mag(5.0, (math.nan, 0.0, 0.0))
    c.imu(5.01, GYRO, (1e3, 0.0, 0.0))                   # no filter key: counted here only
    fe = c.filter_equivalent
    assert (fe['out_of_order'], fe['gyro_nonfinite'], fe['gyro_range'], fe['mag_nonfinite'],
            fe['accel_nonfinite'], fe['time_invalid']) == (1, 1, 1, 1, 0, 0)
    assert c.rejected_total == 5


def test_a_lone_wild_stamp_is_dropped_but_a_real_discontinuity_reanchors():
    c = ImuInputChecks()
    assert c.imu(100.0, GYRO, ACC).ok
    assert c.imu(1e6, GYRO, ACC).rejection.cause == 'stamp_jump'
    assert c.imu(100.01, GYRO, ACC).ok                   # the stream goes on
    # a 5 s gap in the data: RESYNC_SAMPLES consistent samples re-anchor (the last accepted)
    verdicts = [c.imu(105.0 + 0.01 * i, GYRO, ACC) for i in range(RESYNC_SAMPLES + 1)]
    assert [v.ok for v in verdicts] == [False] * (RESYNC_SAMPLES - 1) + [True, True]
    assert verdicts[RESYNC_SAMPLES - 1].reanchored == 'forward'
    assert verdicts[RESYNC_SAMPLES].reanchored is None
    # a source restarted at 0 s: back, re-anchored the same way
    verdicts = [c.imu(0.01 * i, GYRO, ACC) for i in range(RESYNC_SAMPLES)]
    assert [v.rejection.cause for v in verdicts[:-1]] == ['stamp_back'] * (RESYNC_SAMPLES - 1)
    assert verdicts[-1].reanchored == 'back' and c.reanchors['imu/data_raw'] == 2
    # inconsistent wild stamps never re-anchor
    for t in (1e6, 3e5, 7e7, 2e4, 9e8, 5e5):
        assert c.imu(t, GYRO, ACC).rejection.cause == 'stamp_jump'
    assert c.imu(0.01 * RESYNC_SAMPLES, GYRO, ACC).ok


# ---------------------------------------------------------------------- the node over DDS
STARTUP_S = 120.0
REACT_S = 30.0
T0 = 500.0
N = 260
MAG_EVERY = 10
#: the bad samples of the second run, sent just before good sample k (stamps between k-1, k)
BAD = {100: ('imu', 'gyro 1e9 rad/s', 'imu/data_raw', 'out_of_bounds'),
       110: ('mag', 'field 1 T', 'imu/mag', 'out_of_bounds'),
       120: ('imu', 'stamp 1e6 s', 'imu/data_raw', 'stamp_jump'),
       130: ('imu', 'gyro NaN', 'imu/data_raw', 'non_finite'),
       140: ('imu', 'stamp 0.5 s back', 'imu/data_raw', 'stamp_back'),
       150: ('imu', 'accel 1e4 m/s^2', 'imu/data_raw', 'out_of_bounds')}


def t_of(k):
    return T0 + 0.01 * k


def good_imu(k):
    gyro = (0.05 * math.sin(0.7 * k), 0.03 * math.cos(0.5 * k), 0.02)
    accel = ACC + 0.02 * np.array([math.sin(k), math.cos(1.3 * k), 0.0])
    return gyro, accel


def good_mag(k):
    return MAG * (1.0 + 0.01 * math.sin(k))


def bad_sample(k, what):
    """(stamp, gyro, accel) or (stamp, mag) of a bad sample before good sample k."""
    t = t_of(k - 1) + 0.004
    gyro, accel = good_imu(k)
    return {'gyro 1e9 rad/s': (t, (1e9, 0.0, 0.0), accel),
            'field 1 T': (t, (1.0, 0.0, 0.0)),
            'stamp 1e6 s': (1e6, gyro, accel),
            'gyro NaN': (t, (0.0, math.nan, 0.0), accel),
            'stamp 0.5 s back': (t_of(k - 1) - 0.5, gyro, accel),
            'accel 1e4 m/s^2': (t, gyro, (0.0, 1e4, 0.0))}[what]


class Feeder:
    """Probe publishers for imu/data_raw and imu/mag, collectors of imu/data and the
    estimator's /diagnostics statuses.
    """

    def __init__(self, probe):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, qos_profile_sensor_data
        from sensor_msgs.msg import Imu, MagneticField
        self.Imu, self.MagneticField = Imu, MagneticField
        self.probe, n = probe, probe.node
        self.pub_imu = n.create_publisher(Imu, 'imu/data_raw', qos_profile_sensor_data)
        self.pub_mag = n.create_publisher(MagneticField, 'imu/mag', qos_profile_sensor_data)
        self.out = {}
        self.sub = n.create_subscription(Imu, 'imu/data', self._on_out, qos_profile_sensor_data)
        probe.collect(DiagnosticArray, '/diagnostics', QoSProfile(depth=100))

    def _on_out(self, msg):
        with self.probe.lock:
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.out.setdefault(ns, []).append(msg)

    def statuses(self):
        return [(st.level[0], st.message, {kv.key: kv.value for kv in st.values})
                for _, arr in self.probe.messages('/diagnostics') for st in arr.status
                if st.name.startswith('estimator')]

    def counter(self, key):
        sts = self.statuses()
        return int(sts[-1][2][key]) if sts else 0

    @staticmethod
    def _stamp(msg, t):
        ns = int(round(t * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        msg.header.frame_id = 'imu_link'
        return ns

    def imu(self, t, gyro, accel):
        m = self.Imu()
        ns = self._stamp(m, t)
        m.orientation_covariance[0] = -1.0
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, gyro)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = map(
            float, accel)
        self.pub_imu.publish(m)
        return ns

    def mag(self, t, field):
        m = self.MagneticField()
        self._stamp(m, t)
        m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z = map(float, field)
        self.pub_mag.publish(m)

    def counted(self, key, before, what):
        """Wait until the diagnostics counter ``key`` exceeds ``before``."""
        from testbed_common.testing.ros_helpers import wait_until
        wait_until(lambda: self.counter(key) > before, REACT_S, what=what)


def bits(msg):
    """Every number of an imu/data message as its IEEE-754 bytes."""
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    values = ([o.x, o.y, o.z, o.w] + list(msg.orientation_covariance) + [w.x, w.y, w.z]
              + list(msg.angular_velocity_covariance) + [a.x, a.y, a.z]
              + list(msg.linear_acceleration_covariance))
    return b''.join(struct.pack('<d', v) for v in values)


def run_estimator(feeder, with_bad):
    """One estimator process fed the good samples (and the bad ones); returns (imu/data by
    stamp ns, statuses, {k: index of the first status counting bad sample k}, its log).
    """
    from testbed_common.testing.ros_helpers import OutputNode, wait_until
    with feeder.probe.lock:
        feeder.out = {}
        feeder.probe.received['/diagnostics'] = []
    node = OutputNode('attitude_control.nodes.estimator_node', 'mag_reference_from_startup:=false',
                      'diagnostics_period_s:=0.05', 'input_timeout_s:=600.0',
                      params_file=PARAMS)
    seen = {}
    try:
        wait_until(lambda: feeder.pub_imu.get_subscription_count() >= 1
                   and feeder.pub_mag.get_subscription_count() >= 1
                   and feeder.sub.get_publisher_count() >= 1, STARTUP_S,
                   what=f'the estimator\n{node.output}')
        # warm-up: samples the checks reject (non-finite, stamp-free: no anchor) until the
        # node counts them, so its readers surely take this writer's samples from now on
        for key, send in (('rejected imu/data_raw non_finite',
                           lambda: feeder.imu(T0 - 1.0, (math.nan,) * 3, ACC)),
                          ('rejected imu/mag non_finite',
                           lambda: feeder.mag(T0 - 1.0, (math.nan,) * 3))):
            wait_until(lambda: (send(), feeder.counter(key) >= 1)[1], REACT_S, period=0.1,
                       what=f'warm-up {key}')
        for k in range(N):
            if with_bad and k in BAD:
                kind, what, topic, cause = BAD[k]
                key = f'rejected {topic} {cause}'
                before = feeder.counter(key)
                sample = bad_sample(k, what)
                (feeder.imu if kind == 'imu' else feeder.mag)(*sample)
                feeder.counted(key, before, f'{what} counted')
                seen[k] = next(i for i, (_, _, v) in enumerate(feeder.statuses())
                               if int(v[key]) > before)
            if k % MAG_EVERY == 0:
                before = feeder.counter('mag_received')
                feeder.mag(t_of(k), good_mag(k))
                feeder.counted('mag_received', before, f'mag {k}')
            ns = feeder.imu(t_of(k), *good_imu(k))
            wait_until(lambda: ns in feeder.out, REACT_S, what=f'imu/data of sample {k}')
        if with_bad:                 # back to OK by itself once the rejections stopped
            last = max(seen.values())
            wait_until(lambda: any(lv == 0 for lv, _, _ in feeder.statuses()[last:]),
                       REACT_S, what='OK again')
        assert node.proc.poll() is None, node.output
    finally:
        rc = node.stop()
    assert rc == 0, node.output
    return dict(feeder.out), feeder.statuses(), seen, node.output


@pytest.mark.ros
def test_rejected_samples_leave_the_filter_untouched():
    from testbed_common.testing.ros_helpers import Probe
    probe = Probe('estimator_bounds_probe')
    try:
        feeder = Feeder(probe)
        ref, _, _, _ = run_estimator(feeder, with_bad=False)
        out, statuses, seen, log = run_estimator(feeder, with_bad=True)
    finally:
        probe.close()
    stamps = [int(round(t_of(k) * 1e9)) for k in range(N)]
    # one imu/data per good sample, none for a bad one, in both runs
    assert sorted(ref) == stamps and sorted(out) == stamps
    assert all(len(ref[s]) == 1 and len(out[s]) == 1 for s in stamps)
    differ = [k for k, s in enumerate(stamps) if bits(out[s][0]) != bits(ref[s][0])]
    assert differ == [], f'imu/data differs from the reference at samples {differ[:10]}'
    # the diagnostics name each cause: ERROR, topic and cause in the message, while it lasts
    for k, (_, what, topic, cause) in BAD.items():
        level, message, values = statuses[seen[k]]
        assert level == 2 and topic in message and cause in message, (what, message)
        assert cause in values['last_rejection'] and topic in values['last_rejection']
    final = statuses[-1][2]
    assert int(final['rejected imu/data_raw out_of_bounds']) >= 2
    for key in ('rejected imu/mag out_of_bounds', 'rejected imu/data_raw stamp_jump',
                'rejected imu/data_raw stamp_back'):
        assert int(final[key]) == 1, (key, final[key])
    assert int(final['rejected imu/data_raw non_finite']) >= 2      # warm-up + NaN gyro
    assert int(final['rejected_out_of_order']) == 1                 # the filter's old key
    assert {tuple(v) for _, _, v in statuses} == {tuple(final)}     # fixed keys
    assert any(lv == 0 for lv, _, _ in statuses[max(seen.values()):])
    # the warnings name topic and reason (throttled to one a second per topic)
    assert 'rejected imu/data_raw (' in log and 'rejected imu/mag (' in log


def test_counter_keys_cover_every_topic_and_cause():
    assert set(COUNTER_KEYS) == {f'rejected {t} {c}' for t in imu_checks.TOPICS
                                 for c in imu_checks.CAUSES}


# ---------------------------------------------------------------------- the node in process
@pytest.fixture
def estimator():
    """An EstimatorNode in this process (no DDS traffic needed: the callbacks are called)."""
    import rclpy
    from rclpy.parameter import Parameter
    from attitude_control.nodes.estimator_node import EstimatorNode
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = EstimatorNode(context=ctx, parameter_overrides=[
        Parameter('mag_reference_from_startup', value=False)])
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _imu_msg(t, gyro, accel):
    from sensor_msgs.msg import Imu
    m = Imu()
    ns = int(round(t * 1e9))
    m.header.stamp.sec, m.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, gyro)
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = map(float,
                                                                                    accel)
    return m


def _mag_msg(t, field):
    from sensor_msgs.msg import MagneticField
    m = MagneticField()
    ns = int(round(t * 1e9))
    m.header.stamp.sec, m.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z = map(float, field)
    return m


def test_node_diagnostics_error_while_rejecting_then_ok_by_itself(estimator):
    node = estimator
    node.on_mag(_mag_msg(10.0, MAG))
    for k in range(20):
        node.on_imu(_imu_msg(10.0 + 0.01 * k, GYRO, ACC))
    assert node.filter.valid
    node.publish_diagnostics()
    st = node.diagnostic_status()
    assert st.level == b'\x00' and st.message == 'tracking'
    q, P = node.filter.q, node.filter.P
    node.on_imu(_imu_msg(10.2, (0.0, 0.0, 1e9), ACC))
    np.testing.assert_array_equal(node.filter.q, q)
    np.testing.assert_array_equal(node.filter.P, P)
    st = node.diagnostic_status()
    values = {kv.key: kv.value for kv in st.values}
    assert st.level == b'\x02' and 'imu/data_raw (out_of_bounds)' in st.message
    assert values['rejected imu/data_raw out_of_bounds'] == '1'
    assert values['rejected_gyro_range'] == '1'
    node.publish_diagnostics()                   # the period with the rejection ends
    node.on_imu(_imu_msg(10.2, GYRO, ACC))
    st = node.diagnostic_status()
    values = {kv.key: kv.value for kv in st.values}
    assert st.level == b'\x00' and st.message == 'tracking'   # nothing latched
    assert 'out_of_bounds' in values['last_rejection']


def test_node_restarts_the_filter_when_the_source_restarts(estimator):
    node = estimator
    node.on_mag(_mag_msg(100.0, MAG))
    for k in range(10):
        node.on_imu(_imu_msg(100.0 + 0.01 * k, GYRO, ACC))
    old = node.filter
    assert old.valid and old.t_s == pytest.approx(100.09)
    node.on_mag(_mag_msg(100.5, MAG))            # pending (ahead of every IMU stamp)
    for k in range(RESYNC_SAMPLES):              # the source restarted at 0 s
        node.on_imu(_imu_msg(0.01 * k, GYRO, ACC))
    assert node.filter is not old and node.filter.t_s == pytest.approx(0.01 * (
        RESYNC_SAMPLES - 1))
    assert node.filter.counters['out_of_order'] == 0 and node.pending_mag == []
    assert node.checks.counters['rejected imu/data_raw stamp_back'] == RESYNC_SAMPLES - 1
    for k in range(RESYNC_SAMPLES):              # the magnetometer's stream restarted too
        node.on_mag(_mag_msg(0.05 + 0.01 * k, MAG))
    for k in range(5, 10):
        node.on_imu(_imu_msg(0.01 * k + 0.005, GYRO, ACC))
    assert node.filter.valid and node.filter.counters['reinit'] == 0
