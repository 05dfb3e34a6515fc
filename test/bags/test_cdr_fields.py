"""The hand-written CDR field readers against rosbags' deserializer (the reference), on random
messages in both byte orders: frame ids and joint names of every length exercise the alignment.
"""
import numpy as np
from hypothesis import given, settings, strategies as st
import pytest

from testbed_bringup.bags import cdr_fields
from testbed_bringup.bags.typestore import jazzy

TS = jazzy()
T = TS.types
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
text = st.text(alphabet=st.characters(codec='utf-8', exclude_characters='\x00'), max_size=13)


def header(sec, nsec, frame):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                                    frame_id=frame)


def vec(v):
    return T['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2])


@settings(max_examples=150, deadline=None)
@given(sec=st.integers(0, 2**31 - 1), nsec=st.integers(0, 999_999_999), frame=text,
       q=st.lists(finite, min_size=4, max_size=4), w=st.lists(finite, min_size=3, max_size=3),
       little=st.booleans())
def test_imu_fields_match_rosbags(sec, nsec, frame, q, w, little):
    msg = T['sensor_msgs/msg/Imu'](
        header=header(sec, nsec, frame),
        orientation=T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3]),
        orientation_covariance=np.arange(9.0), angular_velocity=vec(w),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=vec([1.0, 2.0, 3.0]),
        linear_acceleration_covariance=np.ones(9))
    raw = TS.serialize_cdr(msg, 'sensor_msgs/msg/Imu', little_endian=little)
    ref = TS.deserialize_cdr(raw, 'sensor_msgs/msg/Imu')
    stamp, fr, o, av = cdr_fields.imu_fields(raw)
    assert stamp == ref.header.stamp.sec + ref.header.stamp.nanosec * 1e-9
    assert fr == ref.header.frame_id == frame
    assert o == (ref.orientation.x, ref.orientation.y, ref.orientation.z, ref.orientation.w)
    assert av == (ref.angular_velocity.x, ref.angular_velocity.y, ref.angular_velocity.z)


@settings(max_examples=150, deadline=None)
@given(frame=text, names=st.lists(text, max_size=4), data=st.data(), little=st.booleans())
def test_joint_state_fields_match_rosbags(frame, names, data, little):
    n = len(names)
    pos = data.draw(st.lists(finite, min_size=n, max_size=n))
    vel = data.draw(st.lists(finite, min_size=0, max_size=n + 1))
    msg = T['sensor_msgs/msg/JointState'](header=header(5, 7, frame), name=names,
                                          position=np.array(pos, dtype=float),
                                          velocity=np.array(vel, dtype=float),
                                          effort=np.array([], dtype=float))
    raw = TS.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=little)
    stamp, got_names, got_vel = cdr_fields.joint_state_fields(raw)
    assert stamp == 5 + 7e-9 and got_names == names and got_vel == vel


@settings(max_examples=100, deadline=None)
@given(labels=st.lists(text, max_size=3), values=st.lists(finite, max_size=6),
       little=st.booleans())
def test_float64_array_data_matches_rosbags(labels, values, little):
    dims = [T['std_msgs/msg/MultiArrayDimension'](label=lb, size=3, stride=3) for lb in labels]
    msg = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0),
        data=np.array(values, dtype=float))
    raw = TS.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray', little_endian=little)
    assert cdr_fields.float64_array_data(raw) == values


def test_truncated_and_foreign_bytes_are_rejected():
    msg = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
        data=np.array([1.0, 2.0, 3.0]))
    raw = bytes(TS.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))
    with pytest.raises(cdr_fields.CdrError, match='ends at byte'):
        cdr_fields.float64_array_data(raw[:-5])
    with pytest.raises(cdr_fields.CdrError, match='not a CDR message'):
        cdr_fields.float64_array_data(b'\x07\x07' + raw[2:])
