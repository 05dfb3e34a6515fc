"""The hand-written CDR field readers (testbed_common.cdr.fields) against rosbags' deserializer
(the reference), on random messages in both byte orders: frame ids and names of every length
exercise the alignment, floats include NaN, infinities and -0.0. Truncated and malformed bytes
must raise CdrError naming the offset. The encoder round trip is in test_cdr_encode.py.
"""
import re
import struct

import numpy as np
from hypothesis import given, settings, strategies as st
import pytest
from rosbags.typesys import get_typestore, Stores

from testbed_common.cdr import fields as cdr_fields
from testbed_common.cdr.fields import CdrError

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
SNAN = struct.unpack('<d', bytes.fromhex('010000000000f07f'))[0]   # signalling NaN
anyf = st.floats(width=64) | st.just(SNAN)
text = st.text(alphabet=st.characters(codec='utf-8', exclude_characters='\x00'), max_size=13)
secs = st.integers(0, 10**4) | st.integers(-2**31, 2**31 - 1)    # small: where the float rounds
nsecs = st.integers(0, 999_999_999)


def bits(values):
    return [struct.pack('<d', float(v)) for v in values]


def stamp_s(stamp):
    """The reference stamp float: conversions.stamp_to_s's expression."""
    return stamp.sec + stamp.nanosec * 1e-9


def header(sec, nsec, frame):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                                    frame_id=frame)


def vec(v):
    return T['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2])


def quat(q):
    return T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])


def xyz(v):
    return (v.x, v.y, v.z)


def xyzw(q):
    return (q.x, q.y, q.z, q.w)


def imu(sec, nsec, frame, q, w):
    return T['sensor_msgs/msg/Imu'](
        header=header(sec, nsec, frame), orientation=quat(q),
        orientation_covariance=np.arange(9.0), angular_velocity=vec(w),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=vec([1.0, 2.0, 3.0]),
        linear_acceleration_covariance=np.ones(9))


def joint_state(frame, names, pos, vel, effort=()):
    return T['sensor_msgs/msg/JointState'](
        header=header(5, 7, frame), name=names, position=np.array(pos, dtype=float),
        velocity=np.array(vel, dtype=float), effort=np.array(effort, dtype=float))


def odometry(sec, nsec, frame, child, q, w):
    pose = T['geometry_msgs/msg/PoseWithCovariance'](
        pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=1.0, y=2.0, z=3.0), orientation=quat(q)),
        covariance=np.arange(36.0))
    twist = T['geometry_msgs/msg/TwistWithCovariance'](
        twist=T['geometry_msgs/msg/Twist'](linear=vec([4.0, 5.0, 6.0]), angular=vec(w)),
        covariance=-np.arange(36.0))
    return T['nav_msgs/msg/Odometry'](header=header(sec, nsec, frame), child_frame_id=child,
                                      pose=pose, twist=twist)


def transform(q, t=(0.0, 0.0, 0.0)):
    return T['geometry_msgs/msg/Transform'](translation=vec(t), rotation=quat(q))


def twist(w, v=(0.0, 0.0, 0.0)):
    return T['geometry_msgs/msg/Twist'](linear=vec(v), angular=vec(w))


def trajectory(sec, nsec, frame, joints, points):
    """points: list of (transforms, velocities, accelerations, (sec, nanosec))."""
    pts = [T['trajectory_msgs/msg/MultiDOFJointTrajectoryPoint'](
        transforms=tf, velocities=v, accelerations=a,
        time_from_start=T['builtin_interfaces/msg/Duration'](sec=d[0], nanosec=d[1]))
        for tf, v, a, d in points]
    return T['trajectory_msgs/msg/MultiDOFJointTrajectory'](
        header=header(sec, nsec, frame), joint_names=joints, points=pts)


def cdr(msg, little):
    return bytes(TS.serialize_cdr(msg, msg.__msgtype__, little_endian=little))


@settings(max_examples=150, deadline=None)
@given(sec=secs, nsec=nsecs, frame=text, q=st.lists(anyf, min_size=4, max_size=4),
       w=st.lists(anyf, min_size=3, max_size=3), little=st.booleans())
def test_imu_fields_match_rosbags(sec, nsec, frame, q, w, little):
    raw = cdr(imu(sec, nsec, frame, q, w), little)
    ref = TS.deserialize_cdr(raw, 'sensor_msgs/msg/Imu')
    stamp, fr, o, av = cdr_fields.imu_fields(raw)
    assert bits([stamp]) == bits([stamp_s(ref.header.stamp)])
    assert fr == ref.header.frame_id == frame
    assert bits(o) == bits(xyzw(ref.orientation)) == bits(q)
    assert bits(av) == bits(xyz(ref.angular_velocity)) == bits(w)


@settings(max_examples=150, deadline=None)
@given(frame=text, names=st.lists(text, max_size=4), data=st.data(), little=st.booleans())
def test_joint_state_fields_match_rosbags(frame, names, data, little):
    n = len(names)
    pos = data.draw(st.lists(anyf, min_size=0, max_size=n + 1))
    vel = data.draw(st.lists(anyf, min_size=0, max_size=n + 1))
    eff = data.draw(st.lists(finite, max_size=2))
    raw = cdr(joint_state(frame, names, pos, vel, eff), little)
    ref = TS.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
    stamp, got_names, got_pos, got_vel = cdr_fields.joint_state_all(raw)
    assert bits([stamp]) == bits([stamp_s(ref.header.stamp)]) == bits([5 + 7e-9])
    assert got_names == list(ref.name) == names
    assert bits(got_pos) == bits(ref.position) == bits(pos)
    assert bits(got_vel) == bits(ref.velocity) == bits(vel)
    s2, n2, v2 = cdr_fields.joint_state_fields(raw)
    assert (s2, n2, bits(v2)) == (stamp, names, bits(vel))


@settings(max_examples=100, deadline=None)
@given(labels=st.lists(text, max_size=3), values=st.lists(anyf, max_size=6),
       little=st.booleans())
def test_float64_array_data_matches_rosbags(labels, values, little):
    dims = [T['std_msgs/msg/MultiArrayDimension'](label=lb, size=3, stride=3) for lb in labels]
    msg = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0),
        data=np.array(values, dtype=float))
    assert bits(cdr_fields.float64_array_data(cdr(msg, little))) == bits(values)


@settings(max_examples=150, deadline=None)
@given(sec=secs, nsec=nsecs, frame=text, child=text, q=st.lists(anyf, min_size=4, max_size=4),
       w=st.lists(anyf, min_size=3, max_size=3), little=st.booleans())
def test_odometry_fields_match_rosbags(sec, nsec, frame, child, q, w, little):
    raw = cdr(odometry(sec, nsec, frame, child, q, w), little)
    ref = TS.deserialize_cdr(raw, 'nav_msgs/msg/Odometry')
    stamp, fr, ch, o, av = cdr_fields.odometry_fields(raw)
    assert bits([stamp]) == bits([stamp_s(ref.header.stamp)])
    assert (fr, ch) == (ref.header.frame_id, ref.child_frame_id) == (frame, child)
    assert bits(o) == bits(xyzw(ref.pose.pose.orientation)) == bits(q)
    assert bits(av) == bits(xyz(ref.twist.twist.angular)) == bits(w)


@settings(max_examples=100, deadline=None)
@given(sec=secs, nsec=nsecs, frame=text, v=st.lists(anyf, min_size=3, max_size=3),
       little=st.booleans())
def test_vector3_stamped_fields_match_rosbags(sec, nsec, frame, v, little):
    msg = T['geometry_msgs/msg/Vector3Stamped'](header=header(sec, nsec, frame), vector=vec(v))
    raw = cdr(msg, little)
    ref = TS.deserialize_cdr(raw, 'geometry_msgs/msg/Vector3Stamped')
    stamp, fr, got = cdr_fields.vector3_stamped_fields(raw)
    assert bits([stamp]) == bits([stamp_s(ref.header.stamp)])
    assert fr == ref.header.frame_id == frame
    assert bits(got) == bits(xyz(ref.vector)) == bits(v)


vec3s = st.lists(anyf, min_size=3, max_size=3)
quats = st.lists(anyf, min_size=4, max_size=4)
point = st.tuples(st.lists(st.tuples(quats, vec3s), min_size=1, max_size=3),
                  st.lists(st.tuples(vec3s, vec3s), min_size=1, max_size=3),
                  st.lists(st.tuples(vec3s, vec3s), min_size=1, max_size=3),
                  st.tuples(secs, nsecs))


@settings(max_examples=150, deadline=None)
@given(sec=secs, nsec=nsecs, frame=text, joints=st.lists(text, max_size=3),
       points=st.lists(point, min_size=1, max_size=3), little=st.booleans())
def test_reference_fields_match_rosbags(sec, nsec, frame, joints, points, little):
    pts = [([transform(q, t) for q, t in tfs], [twist(w, v) for w, v in vels],
            [twist(a, v) for a, v in accs], d) for tfs, vels, accs, d in points]
    raw = cdr(trajectory(sec, nsec, frame, joints, pts), little)
    ref = TS.deserialize_cdr(raw, 'trajectory_msgs/msg/MultiDOFJointTrajectory')
    stamp, q, w, a = cdr_fields.reference_fields(raw)
    p = ref.points[0]
    assert bits([stamp]) == bits([stamp_s(ref.header.stamp)])
    assert bits(q) == bits(xyzw(p.transforms[0].rotation)) == bits(points[0][0][0][0])
    assert bits(w) == bits(xyz(p.velocities[0].angular)) == bits(points[0][1][0][0])
    assert bits(a) == bits(xyz(p.accelerations[0].angular)) == bits(points[0][2][0][0])


def one_of_each(little):
    """(decoder, bytes, unread tail size) for every reader: the tail is the trailing fields it
    does not read, so cutting anywhere before it must raise.
    """
    one = [([transform((0.0, 0.0, 0.0, 1.0))], [twist((1.0, 2.0, 3.0))],
            [twist((4.0, 5.0, 6.0))], (1, 2))]
    f64 = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](
            dim=[T['std_msgs/msg/MultiArrayDimension'](label='x,y', size=2, stride=2)],
            data_offset=0),
        data=np.array([1.0, 2.0, 3.0]))
    v3 = T['geometry_msgs/msg/Vector3Stamped'](header=header(3, 4, 'lab'),
                                               vector=vec([1.0, 2.0, 3.0]))
    return [
        (cdr_fields.imu_fields, cdr(imu(1, 2, 'imu_link', [0, 0, 0, 1], [1, 2, 3]), little),
         72 + 24 + 72),
        (cdr_fields.joint_state_all,
         cdr(joint_state('base', ['wheel_x', 'wy', 'w_z'], [1, 2, 3], [4, 5, 6]), little), 4),
        (cdr_fields.float64_array_data, cdr(f64, little), 0),
        (cdr_fields.odometry_fields,
         cdr(odometry(1, 2, 'odom', 'base_link', [0, 0, 0, 1], [1, 2, 3]), little), 288),
        (cdr_fields.vector3_stamped_fields, cdr(v3, little), 0),
        (cdr_fields.reference_fields, cdr(trajectory(1, 2, 'lab', ['attitude'], one), little),
         8),
    ]


@pytest.mark.parametrize('little', [True, False])
def test_truncated_bytes_raise_naming_the_offset(little):
    for decode, raw, tail in one_of_each(little):
        full = decode(raw)
        for k in range(len(raw)):
            if k >= len(raw) - tail:
                assert decode(raw[:k]) == full, (decode.__name__, k)
                continue
            with pytest.raises(CdrError) as exc:
                decode(raw[:k])
            msg = str(exc.value)
            if k < 4:
                assert msg.startswith('not a CDR message'), (decode.__name__, k, msg)
            else:
                assert f'ends at byte {k}' in msg and '(' in msg, (decode.__name__, k, msg)


def test_malformed_bytes_are_rejected():
    raw = cdr(imu(1, 2, 'imu', [0, 0, 0, 1], [1, 2, 3]), True)
    with pytest.raises(CdrError, match='not a CDR message'):
        cdr_fields.imu_fields(b'\x07\x07' + raw[2:])
    with pytest.raises(CdrError, match=r'string at byte 12 \(header.frame_id\) does not end'):
        cdr_fields.imu_fields(raw[:19] + b'x' + raw[20:])          # the NUL of 'imu'
    with pytest.raises(CdrError, match=r'string at byte 12 \(header.frame_id\) is not UTF-8'):
        cdr_fields.imu_fields(raw[:16] + b'\xff' + raw[17:])
    with pytest.raises(CdrError, match=r'bad string length 0 at byte 12 \(header.frame_id\)'):
        cdr_fields.imu_fields(raw[:12] + bytes(4) + raw[16:])
    js = cdr(joint_state('b', ['wheel_x'], [1.0], [2.0]), True)     # name count at byte 20
    with pytest.raises(CdrError, match=r'ends at byte 36, needs 40 \(name\[1\]\)'):
        cdr_fields.joint_state_all(js[:20] + struct.pack('<I', 2) + js[24:36])
    with pytest.raises(CdrError, match=r'string at byte 24 \(name\[0\]\) is not UTF-8'):
        cdr_fields.joint_state_all(js[:28] + b'\xc3' + js[29:])
    with pytest.raises(CdrError, match=r'needs \d+ \(position\)'):
        cdr_fields.joint_state_all(js[:36] + struct.pack('<I', 10**6) + js[40:])


@pytest.mark.parametrize('which', ['points', 'points[0].transforms', 'points[0].velocities',
                                   'points[0].accelerations'])
def test_reference_without_a_point_or_an_element_is_rejected(which):
    tf, v, a = [transform((0.0, 0.0, 0.0, 1.0))], [twist((1, 2, 3))], [twist((4, 5, 6))]
    pts = {'points': [],
           'points[0].transforms': [([], v, a, (0, 0))],
           'points[0].velocities': [(tf, [], a, (0, 0))],
           'points[0].accelerations': [(tf, v, [], (0, 0))]}[which]
    raw = cdr(trajectory(1, 2, 'lab', ['attitude'], pts), True)
    with pytest.raises(CdrError, match=re.escape(which) + r' is empty \(count at byte \d+\)$'):
        cdr_fields.reference_fields(raw)
