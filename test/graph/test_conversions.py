"""The topic contract's message layouts against independent references (scipy, hand values)."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from attitude_control import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.nodes import conversions as conv
from attitude_control.nodes import topics


def test_reference_message_round_trip_and_ros_orientation():
    ref = T.section6_path().reference(12.3)
    msg = conv.reference(conv.time_from_s(12.3), 12.3, ref)
    assert msg.header.frame_id == topics.LAB_FRAME and msg.joint_names == ['attitude']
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
    msg = conv.voltage_command([1.5, -2.0, math.pi])
    assert list(msg.data) == [1.5, -2.0, math.pi]
    assert msg.layout.dim[0].label == 'wheel_x,wheel_y,wheel_z' and msg.layout.dim[0].size == 3


def test_inertia_estimate_layout():
    J = np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
    msg = conv.inertia_estimate(J)
    assert list(msg.data) == [1.0, 0.1, 0.2, 2.0, 0.3, 3.0]
    assert msg.layout.dim[0].label == 'J11,J12,J13,J22,J23,J33'


def test_diagnostic_status_values_hand_formatted():
    """One text form for /diagnostics values in every node of attitude_control and sim_plant."""
    st = conv.status('x', 2, 'fault', {'armed': True, 'estop': False, 'gain': 1.0 / 3.0,
                                       'tick': 7, 'fault': 'none'}, hardware_id='hw')
    assert st.level == b'\x02' and st.name == 'x' and st.hardware_id == 'hw'
    assert {kv.key: kv.value for kv in st.values} == {
        'armed': 'true', 'estop': 'false', 'gain': '0.333333333', 'tick': '7', 'fault': 'none'}
    assert conv.status('x', conv.WARN, 'w', {}).level == b'\x01'


def test_plant_diagnostics_use_the_same_form():
    from sim_plant.nodes import conversions as plant_conv
    arr = plant_conv.diagnostics('plant', 1, 'lockstep', 'sim', {'finished': True, 't_s': 0.5},
                                 conv.time_from_s(2.0))
    (st,) = arr.status
    assert arr.header.stamp.sec == 2 and st.level == b'\x01'
    assert {kv.key: kv.value for kv in st.values} == {'finished': 'true', 't_s': '0.5'}
