"""The estimator node as a separate process over a real ROS graph (rclpy + Fast DDS).

The node runs as ``python -m attitude_control.nodes.estimator_node`` (inheriting the isolated
ROS domain of conftest.py). A peer node here publishes the GY-80 model's readings of the
Fig. 6 manoeuvre on imu/data_raw and imu/mag (sensor-data QoS) and checks imu/data against the
truth (scipy rotations built from the Euler angles, independent of the project's quaternion code)
and the REP-145 fields, then sends bad input and reads the counters on /diagnostics.
Every wait polls with a deadline.
"""
import math
import time

from estimation_sim import Q_TILT
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed_common import quaternion as qa
from testbed_common.testing.ros_helpers import OutputNode, PeerNode, wait_for
from sim_plant.sensors import GY80Model, GY80Params
from testbed_common.testing.paths import CONFIG  # noqa: I100

pytestmark = pytest.mark.ros

PARAMS = CONFIG / 'estimator.yaml'
STARTUP_S = 30.0
T0 = 1000.0           # sensor stamps start here (s)
RATE_HZ = 100.0
DURATION_S = 12.0
TILT_EULER = qa.to_euler_321(Q_TILT)


def truth_rotation(t):
    """scipy body -> lab rotation of the truth: R_tilt * R_d (q = q_d (x) q_tilt)."""
    psi, th, ph = math.sin(0.1257 * t), math.cos(0.0785 * t), -math.sin(0.1047 * t)
    return Rotation.from_euler('ZYX', TILT_EULER) * Rotation.from_euler('ZYX', [psi, th, ph])


def truth_rate(t):
    dpsi = 0.1257 * math.cos(0.1257 * t)
    th, dth = math.cos(0.0785 * t), -0.0785 * math.sin(0.0785 * t)
    ph, dph = -math.sin(0.1047 * t), -0.1047 * math.cos(0.1047 * t)
    return np.array([dph - dpsi * math.sin(th),
                     dth * math.cos(ph) + dpsi * math.sin(ph) * math.cos(th),
                     -dth * math.sin(ph) + dpsi * math.cos(ph) * math.cos(th)])


class Estimator(OutputNode):
    """The node in a child process, output collected by a thread."""

    def __init__(self, *params):
        super().__init__('attitude_control.nodes.estimator_node', *params, params_file=PARAMS)


class Peer(PeerNode):
    """In-process node: publishes imu/data_raw + imu/mag, records imu/data and /diagnostics."""

    def __init__(self):
        from rclpy.qos import qos_profile_sensor_data
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu, MagneticField
        super().__init__('estimator_test_peer')
        self.Imu, self.MagneticField = Imu, MagneticField
        self.pub_imu = self.node.create_publisher(Imu, 'imu/data_raw', qos_profile_sensor_data)
        self.pub_mag = self.node.create_publisher(MagneticField, 'imu/mag',
                                                  qos_profile_sensor_data)
        self.out = []
        self.sub = self.node.create_subscription(Imu, 'imu/data', self._on_out,
                                                 qos_profile_sensor_data)
        self.diag = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.start()

    def _on_out(self, msg):
        self.out.append(msg)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith('estimator'):
                self.diag.append((st.level[0], st.message, {kv.key: kv.value for kv in st.values}))

    def stamp(self, t, msg):
        sec = math.floor(t)
        msg.header.stamp.sec = int(sec)
        msg.header.stamp.nanosec = int(round((t - sec) * 1e9)) % 1000000000
        msg.header.frame_id = 'imu_link'

    def publish_imu(self, t, gyro, accel):
        m = self.Imu()
        self.stamp(t, m)
        m.orientation_covariance[0] = -1.0
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, gyro)
        a = m.linear_acceleration
        a.x, a.y, a.z = map(float, accel)
        m.linear_acceleration_covariance = [1e-3, 0.0, 0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 2e-3]
        self.pub_imu.publish(m)

    def publish_mag(self, t, mag):
        m = self.MagneticField()
        self.stamp(t, m)
        f = m.magnetic_field
        f.x, f.y, f.z = map(float, mag)
        self.pub_mag.publish(m)


@pytest.fixture(scope='module')
def peer():
    p = Peer()
    yield p
    p.close()


def test_estimator_node_tracks_truth_and_reports(peer):
    model = GY80Model(GY80Params(), seed=21)
    samples = []
    for k in range(int(DURATION_S * RATE_HZ)):
        t = k / RATE_HZ
        q = qa.from_rotation(truth_rotation(t))
        samples.append(model.sample(T0 + t, q, truth_rate(t)))
    bias_true = model.true_gyro_bias_rad_s
    node = Estimator('diagnostics_period_s:=0.25')
    try:
        assert wait_for(lambda: peer.pub_imu.get_subscription_count() >= 1
                        and peer.pub_mag.get_subscription_count() >= 1
                        and peer.sub.get_publisher_count() >= 1, STARTUP_S), node.output
        sent_accel = {}
        for k, s in enumerate(samples):        # twice real time; the filter uses the stamps
            if s.mag_new:
                peer.publish_mag(s.t_s, s.mag_T)
            peer.publish_imu(s.t_s, s.gyro_rad_s, s.accel_m_s2)
            sent_accel[round(s.t_s, 6)] = s.accel_m_s2
            time.sleep(0.5 / RATE_HZ)
        last_stamp = samples[-1].t_s
        assert wait_for(lambda: peer.out and abs(
            peer.out[-1].header.stamp.sec + 1e-9 * peer.out[-1].header.stamp.nanosec
            - last_stamp) < 0.5, 10.0), node.output
        out = list(peer.out)
        assert len(out) > 0.5 * len(samples)
        errs = []
        for msg in out:
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            assert msg.header.frame_id == 'imu_link'
            o = msg.orientation
            r_est = Rotation.from_quat([o.x, o.y, o.z, o.w])
            if t - T0 > 6.0:
                errs.append(math.degrees((truth_rotation(t - T0).inv() * r_est).magnitude()))
                w = msg.angular_velocity
                np.testing.assert_allclose([w.x, w.y, w.z], truth_rate(t - T0), atol=0.03)
            cov = np.array(msg.orientation_covariance).reshape(3, 3)
            np.testing.assert_allclose(cov, cov.T, atol=0.0)
            assert np.linalg.eigvalsh(cov).min() > 0.0 and math.sqrt(np.trace(cov)) < 0.1
            assert msg.angular_velocity_covariance[0] > 0.0
            a = msg.linear_acceleration
            np.testing.assert_array_equal([a.x, a.y, a.z], sent_accel[round(t, 6)])
            assert list(msg.linear_acceleration_covariance) == [1e-3, 0, 0, 0, 1e-3, 0, 0, 0,
                                                                2e-3]
        print(f'\nnode over DDS: {len(out)}/{len(samples)} imu/data messages, attitude error '
              f'after 6 s: RMS {math.sqrt(np.mean(np.square(errs))):.3f} deg, '
              f'max {max(errs):.3f} deg')
        assert max(errs) < 1.0
        assert wait_for(lambda: peer.diag and peer.diag[-1][0] in (0, 2), 5.0)
        level, message, vals = [d for d in peer.diag if d[2].get('initialised') == 'true'][-1]
        est_b = [float(vals[f'gyro_bias_{ax}_dps']) for ax in 'xyz']
        np.testing.assert_allclose(est_b, np.degrees(bias_true), atol=0.2)
        for key in ('nis_accel_mean', 'nis_mag_mean', 'rejected_mag_gate', 'rejected_mag_norm',
                    'rejected_out_of_order', 'rejected_accel_nonfinite', 'attitude_sigma_deg'):
            assert key in vals
        # bad input through the graph: NaN mag, zero accel, a stamp out of order. Best-effort
        # QoS may drop messages and the two topics are not ordered: repeat until counted.
        good = samples[-1]

        def counted():
            d = peer.diag[-1][2]
            return (int(d['rejected_mag_nonfinite']) >= 1
                    and int(d['rejected_accel_zero_norm']) >= 1
                    and int(d['rejected_out_of_order']) >= 1)
        t_bad = last_stamp
        deadline = time.monotonic() + 15.0
        while not counted() and time.monotonic() < deadline:
            t_bad += 0.02
            peer.publish_mag(t_bad, [math.nan, 0.0, 0.0])
            peer.publish_imu(t_bad, np.zeros(3), np.zeros(3))
            peer.publish_imu(t_bad - 1.0, np.zeros(3), [0.0, 0.0, 9.8])
            peer.publish_imu(t_bad + 0.01, good.gyro_rad_s, good.accel_m_s2)
            t_bad += 0.01
            time.sleep(0.1)
        assert counted(), peer.diag[-1]
    finally:
        rc = node.stop()
    assert rc == 0, node.output


def test_parameters_declared_with_descriptions_and_ranges():
    import rclpy
    from rclpy.parameter import Parameter
    from attitude_control.estimation.estimator_schema import SCHEMA
    from attitude_control.nodes.estimator_node import EstimatorNode
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = EstimatorNode(context=ctx)
        try:
            assert all(node.has_parameter(name) for name in SCHEMA.params)
            for name, p in SCHEMA:
                d = node.describe_parameter(name)
                assert d.description.startswith(p.description) and d.read_only, name
                if p.unit:
                    assert d.description.endswith(f'[{p.unit}]'), name
                assert d.additional_constraints == p.rule(), name
                if p.kind == 'double' and p.ge is not None and p.le is not None:
                    (r,) = d.floating_point_range
                    assert (r.from_value, r.to_value) == (p.ge, p.le), name
                if p.kind == 'integer':
                    (r,) = d.integer_range
                    assert (r.from_value, r.to_value) == (p.ge, p.le), name
            assert node.parameters.values == SCHEMA.defaults()
            assert node.get_parameter('frame_id').value == 'imu_link'
            assert node.filter.p.gyro_noise_density_rad_s_sqrtHz == pytest.approx(
                0.03 * math.pi / 180.0)
            assert node.checks.limits.gyro_max_rad_s == 20.0
            assert node.gyro_var == pytest.approx((0.03 * math.pi / 180.0) ** 2 * 50.0)
            # read-only: a run-time change is refused and changes nothing
            result = node.set_parameters([Parameter('gravity_m_s2', value=9.8)])[0]
            assert not result.successful
            assert node.get_parameter('gravity_m_s2').value == 9.80665
            assert node.filter.p.gravity_m_s2 == 9.80665
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_schema_defaults_are_the_lab_file_values():
    """config/estimator.yaml's section matches the node in any namespace, names only schema
    parameters, and every value it sets is the built-in default (the file documents them).
    """
    import yaml
    from attitude_control.estimation.estimator_schema import SCHEMA
    from testbed_common.parameters import files
    assert list(yaml.safe_load(PARAMS.read_text())) == ['/**/estimator']
    for fqn in ('/estimator', '/tb1/estimator'):
        assert files.file_sections(str(PARAMS), fqn)
    given = files.node_values([str(PARAMS)], '/estimator')
    assert set(given) <= set(SCHEMA.params)
    values, _ = SCHEMA.resolve(given, {n: str(PARAMS) for n in given})
    defaults = SCHEMA.defaults()
    for name, value in given.items():
        assert type(value) is type(defaults[name]), name      # floats written as floats
        assert values[name] == defaults[name], name
    assert values == defaults
