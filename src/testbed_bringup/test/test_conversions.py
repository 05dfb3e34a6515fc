"""The topic contract's message layouts against independent references (scipy, hand values,
rclpy's deserializer for the serialized messages the nodes publish).
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.nodes import controller_messages as conv
from testbed_common.nodes import topics


def test_reference_message_round_trip_and_ros_orientation():
    ref = T.section6_path().reference(12.3)
    raw = conv.Outgoing().reference(12_300_000_000, 12.3, ref)
    msg = deserialize_message(raw, MultiDOFJointTrajectory)        # rclpy's own reader
    assert msg.header.frame_id == topics.LAB_FRAME and msg.joint_names == ['attitude']
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 300_000_000)
    r = msg.points[0].transforms[0].rotation
    # geometry_msgs/Quaternion is the body (desired frame) orientation in the lab: scipy reads
    # it as the active rotation desired -> lab, whose matrix is A(q_d)^T
    R = Rotation.from_quat([r.x, r.y, r.z, r.w])
    np.testing.assert_allclose(R.as_matrix(), Q.attitude_matrix(ref.q_d).T, atol=1e-15)
    stamp, q_d, w_d, w_dot_d = conv.reference_fields(msg)
    assert stamp == pytest.approx(12.3, abs=1e-9)
    np.testing.assert_array_equal(q_d, ref.q_d)
    np.testing.assert_array_equal(w_d, ref.omega_d)
    np.testing.assert_array_equal(w_dot_d, ref.omega_dot_d)
    assert msg.points[0].time_from_start.sec == 12
    assert msg.points[0].time_from_start.nanosec == 300_000_000


def test_time_conversion_hand_values():
    t = conv.time_from_s(1.000000001)
    assert (t.sec, t.nanosec) == (1, 1)
    t = conv.time_from_s(12345 * 0.01)        # 123.45 s, a lockstep instant
    assert (t.sec, t.nanosec) == (123, 450_000_000)
    assert conv.stamp_to_s(t) == pytest.approx(123.45, abs=1e-12)


def test_voltage_command_layout():
    msg = deserialize_message(conv.Outgoing().voltage_command([1.5, -2.0, math.pi]),
                              Float64MultiArray)
    assert list(msg.data) == [1.5, -2.0, math.pi]
    assert msg.layout.dim[0].label == 'wheel_x,wheel_y,wheel_z' and msg.layout.dim[0].size == 3
    assert msg.layout.dim[0].stride == 3 and msg.layout.data_offset == 0


def test_telemetry_vector_layout():
    msg = deserialize_message(conv.Outgoing().vector3_stamped(2_000_000_001, (0.5, -1.0, 1e-9)),
                              Vector3Stamped)
    assert msg.header.frame_id == topics.BODY_FRAME
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 1)
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (0.5, -1.0, 1e-9)


def test_inertia_estimate_layout():
    J = np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
    msg = deserialize_message(conv.Outgoing().inertia_estimate(J), Float64MultiArray)
    assert list(msg.data) == [1.0, 0.1, 0.2, 2.0, 0.3, 3.0]
    assert msg.layout.dim[0].label == 'J11,J12,J13,J22,J23,J33'


def _plant_reference_messages(stamp, data, sample, q, w, pos, vel, ori, gdat, graw, acc, mag):
    """The plant's messages built field by field with rclpy's classes, as docs/interfaces.md
    lays them out (the reference for the serialized ones).
    """
    def diag(v):
        return [v[0], 0.0, 0.0, 0.0, v[1], 0.0, 0.0, 0.0, v[2]]

    def vec(target, v):
        target.x, target.y, target.z = (float(x) for x in v)

    def quat(target, q):
        target.x, target.y, target.z, target.w = float(q[1]), float(q[2]), float(q[3]), float(q[0])

    t = Time(sec=stamp // 10 ** 9, nanosec=stamp % 10 ** 9)
    wheels = JointState(name=['wheel_x', 'wheel_y', 'wheel_z'], position=list(pos),
                        velocity=list(vel))
    wheels.header.stamp, wheels.header.frame_id = t, 'base_link'
    imu = Imu(orientation_covariance=diag(ori), angular_velocity_covariance=diag(gdat),
              linear_acceleration_covariance=diag(acc))
    imu.header.stamp, imu.header.frame_id = t, 'imu_link'
    quat(imu.orientation, data.q)
    vec(imu.angular_velocity, data.angular_velocity_rad_s)
    vec(imu.linear_acceleration, data.linear_acceleration_m_s2)
    raw = Imu(orientation_covariance=[-1.0] + [0.0] * 8, angular_velocity_covariance=diag(graw),
              linear_acceleration_covariance=diag(acc))       # orientation: the default
    raw.header.stamp, raw.header.frame_id = t, 'imu_link'
    vec(raw.angular_velocity, sample.gyro_rad_s)
    vec(raw.linear_acceleration, sample.accel_m_s2)
    field = MagneticField(magnetic_field_covariance=diag(mag))
    field.header.stamp, field.header.frame_id = t, 'imu_link'
    vec(field.magnetic_field, sample.mag_T)
    truth = Odometry(child_frame_id='base_link')
    truth.header.stamp, truth.header.frame_id = t, 'lab'
    quat(truth.pose.pose.orientation, q)
    vec(truth.twist.twist.angular, w)
    return {'joint_state': wheels, 'imu_data': imu, 'imu_raw': raw, 'magnetic_field': field,
            'ground_truth': truth, 'clock': Clock(clock=t)}


def test_plant_messages_decode_to_the_documented_layout():
    """The plant's serialized messages, read back by rclpy, equal the messages built field by
    field (frames, joint names, REP-145 covariance flag, covariance diagonals, values).
    """
    from sim_plant.nodes import plant_messages as plant_conv
    from sim_plant.sensors import GY80Model, GY80Params
    from sim_plant.plant_runtime import ImuData
    rng = np.random.default_rng(4)
    ori, gdat, graw, acc, mag = ((0.1, 0.2, 0.3), (0.0, 0.0, 0.0), (1e-5, 2e-5, 3e-5),
                                 (4e-4, 5e-4, 6e-4), (7e-9, 8e-9, 9e-9))
    out = plant_conv.Outgoing(ori, gdat, graw, acc, mag)
    gy80 = GY80Model(GY80Params(), seed=1)
    types = {'joint_state': JointState, 'imu_data': Imu, 'imu_raw': Imu,
             'magnetic_field': MagneticField, 'ground_truth': Odometry, 'clock': Clock}
    for k in range(5):
        stamp = int(rng.integers(0, 10 ** 12))
        q = Q.normalize(rng.normal(size=4))
        w, a = rng.normal(size=3), rng.normal(size=3)
        data = ImuData(q=q, angular_velocity_rad_s=w, linear_acceleration_m_s2=a)
        s = gy80.sample(0.01 * k, q, w)
        pos, vel = tuple(rng.normal(size=3)), tuple(rng.normal(size=3))
        expected = _plant_reference_messages(stamp, data, s, q, w, pos, vel, ori, gdat, graw,
                                             acc, mag)
        got = {'joint_state': out.joint_state(stamp, pos, vel),
               'imu_data': out.imu_data(stamp, data), 'imu_raw': out.imu_raw(stamp, s),
               'magnetic_field': out.magnetic_field(stamp, s),
               'ground_truth': out.ground_truth(stamp, q, w), 'clock': out.clock(stamp)}
        for name, raw in got.items():
            assert deserialize_message(raw, types[name]) == expected[name], name


def test_diagnostic_status_values_hand_formatted():
    """One text form for /diagnostics values in every node (testbed_common.nodes.diagnostics)."""
    from testbed_common.nodes import diagnostics as diag
    st = diag.status('x', 2, 'fault', 'hw', {'armed': True, 'estop': False, 'gain': 1.0 / 3.0,
                                             'tick': 7, 'fault': 'none'})
    assert st.level == b'\x02' and st.name == 'x' and st.hardware_id == 'hw'
    assert {kv.key: kv.value for kv in st.values} == {
        'armed': 'true', 'estop': 'false', 'gain': '0.333333333', 'tick': '7', 'fault': 'none'}
    assert diag.status('x', diag.WARN, 'w').level == b'\x01'


def test_plant_diagnostics_use_the_same_form():
    from sim_plant.nodes import plant_messages as plant_conv
    arr = plant_conv.diagnostics('plant', 1, 'lockstep', 'sim', {'finished': True, 't_s': 0.5},
                                 conv.time_from_s(2.0))
    (st,) = arr.status
    assert arr.header.stamp.sec == 2 and st.level == b'\x01'
    assert {kv.key: kv.value for kv in st.values} == {'finished': 'true', 't_s': '0.5'}


def test_a_published_object_arrives_as_the_encoders_bytes():
    """What a raw subscription receives for a message published as an rclpy object (Fast DDS's
    own serialization, zero padding, no trailing bytes) is byte for byte what cdr_encode
    writes: the nodes' bytes are the wire form, not just an equivalent of it.
    """
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from testbed_common.cdr import encode as cdr_encode
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('wire_form_test', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got = {}
        js = JointState(name=['wheel_x', 'wheel_y', 'wheel_z'], position=[1.0, -2.0, 3.5],
                        velocity=[0.25, 0.0, -7.0])
        js.header.stamp, js.header.frame_id = Time(sec=12, nanosec=345), 'base_link'
        cmd = Float64MultiArray(data=[1.5, -2.0, math.pi])
        cases = {'js': (JointState, js, cdr_encode.JointState('base_link', js.name).encode(
                     12 * 10 ** 9 + 345, js.position, js.velocity)),
                 'cmd': (Float64MultiArray, cmd, cdr_encode.Float64MultiArray(3).encode(
                     cmd.data))}
        pubs = {}
        for key, (msg_type, _, _) in cases.items():
            node.create_subscription(msg_type, f'wire_{key}', lambda raw, k=key: got.setdefault(
                k, raw), qos, raw=True)
            pubs[key] = node.create_publisher(msg_type, f'wire_{key}', qos)
        deadline = time.monotonic() + 20.0
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            assert time.monotonic() < deadline, 'the readers did not match'
            ex.spin_once(timeout_sec=0.05)
        for key, (_, msg, _) in cases.items():
            pubs[key].publish(msg)
        while len(got) < len(cases):
            assert time.monotonic() < deadline, f'received only {sorted(got)}'
            ex.spin_once(timeout_sec=0.05)
        for key, (_, _, expected) in cases.items():
            assert got[key] == expected, key
    finally:
        rclpy.try_shutdown(context=ctx)
