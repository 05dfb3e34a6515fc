"""The hand-written CDR encoders (testbed_common.cdr.encode) against independent references,
on random values (NaN, infinities and -0.0 included; stamps over the whole int32 range of
seconds; frame ids and names of every length, non-ASCII included):

* rosbags' serializer of the same message: the same bytes, byte for byte;
* rclpy's ``serialize_message`` of the same message built field by field with the real message
  classes: the same bytes outside its padding, which Fast CDR does not zero, and its trailing
  bytes (its buffer has the length of Fast CDR's size estimate, which pads an empty double
  sequence as if it had elements: JointState's effort);
* decoded back by rclpy, rosbags and testbed_common.cdr.fields: every field bit for bit, the
  stamp float bit-identical to conversions.stamp_to_s.

No rclpy.init: serialization needs no context.
"""
import struct

import numpy as np
from hypothesis import given, settings, strategies as st
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores

from testbed_common.cdr import encode as cdr_encode, fields as cdr_fields
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
NS = 10**9
SNAN = struct.unpack('<d', bytes.fromhex('010000000000f07f'))[0]   # signalling NaN
anyf = st.floats(width=64) | st.just(SNAN)
text = st.text(alphabet=st.characters(codec='utf-8', exclude_characters='\x00'), max_size=13)
stamps = st.integers(0, 10**4 * NS) | st.integers(-2**31 * NS, 2**31 * NS - 1)   # all int32 s
vec3 = st.lists(anyf, min_size=3, max_size=3)
vec4 = st.lists(anyf, min_size=4, max_size=4)
cov9 = st.lists(anyf, min_size=9, max_size=9)
cov36 = st.lists(anyf, min_size=36, max_size=36)
FEW = settings(max_examples=60, deadline=None)


def stamp_to_s(stamp):
    """Seconds of a builtin_interfaces/Time: ``sec + nanosec * 1e-9``, the expression every node
    uses (the decoded float must be bit-identical to it).
    """
    return stamp.sec + stamp.nanosec * 1e-9


def bits(values):
    return [struct.pack('<d', float(v)) for v in values]


def xyz(v):
    return (v.x, v.y, v.z)


def xyzw(q):
    return (q.x, q.y, q.z, q.w)


def set_xyz(v, values):
    v.x, v.y, v.z = values


def set_xyzw(q, values):
    q.x, q.y, q.z, q.w = values


def set_stamp(stamp, ns):
    stamp.sec, stamp.nanosec = ns // NS, ns % NS


def check_bytes(mine, msg, rosbags_msg, trailing_ok=False):
    """``mine`` against rosbags' bytes (exactly) and rclpy's (outside padding and trailing)."""
    assert isinstance(mine, bytes)
    assert mine == bytes(TS.serialize_cdr(rosbags_msg, rosbags_msg.__msgtype__))
    ref = serialize_message(msg)
    extra = len(ref) - len(mine)
    assert 0 <= extra < (24 if trailing_ok else 1), (len(ref), len(mine))
    differ = [i for i in range(len(mine)) if mine[i] != ref[i]]
    assert all(mine[i] == 0 for i in differ), differ    # Fast CDR's unzeroed padding only
    back = deserialize_message(mine, type(msg))
    return back, TS.deserialize_cdr(mine, rosbags_msg.__msgtype__)


def r_header(ns, frame):
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=ns // NS, nanosec=ns % NS), frame_id=frame)


def r_vec(v):
    return T['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2])


def r_quat(q):
    return T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])


def check_stamp(decoded_s, msg_stamp, ns):
    assert (msg_stamp.sec, msg_stamp.nanosec) == (ns // NS, ns % NS)
    assert bits([decoded_s]) == bits([stamp_to_s(msg_stamp)])


@FEW
@given(n=st.integers(0, 6), labels=st.lists(text, max_size=2), data=st.data())
def test_float64_multi_array(n, labels, data):
    values = data.draw(st.lists(anyf, min_size=n, max_size=n))
    dims = [(lb, 3, 3) for lb in labels]
    mine = cdr_encode.Float64MultiArray(n, dims).encode(values)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=lb, size=3, stride=3) for lb in labels]
    msg.data = values
    r = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](
            dim=[T['std_msgs/msg/MultiArrayDimension'](label=lb, size=3, stride=3)
                 for lb in labels], data_offset=0),
        data=np.array(values, dtype=float))
    back, rb = check_bytes(mine, msg, r, trailing_ok=n == 0)
    assert [d.label for d in back.layout.dim] == [d.label for d in rb.layout.dim] == labels
    assert bits(back.data) == bits(rb.data) == bits(cdr_fields.float64_array_data(mine)) \
        == bits(values)


@FEW
@given(ns=stamps, frame=text, q=vec4, w=vec3, a=vec3,
       covs=st.lists(cov9, min_size=3, max_size=3))
def test_imu(ns, frame, q, w, a, covs):
    mine = cdr_encode.Imu(frame, *covs).encode(ns, q, w, a)
    msg = Imu()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    set_xyzw(msg.orientation, q)
    set_xyz(msg.angular_velocity, w)
    set_xyz(msg.linear_acceleration, a)
    msg.orientation_covariance = covs[0]
    msg.angular_velocity_covariance = covs[1]
    msg.linear_acceleration_covariance = covs[2]
    r = T['sensor_msgs/msg/Imu'](
        header=r_header(ns, frame), orientation=r_quat(q),
        orientation_covariance=np.array(covs[0]), angular_velocity=r_vec(w),
        angular_velocity_covariance=np.array(covs[1]), linear_acceleration=r_vec(a),
        linear_acceleration_covariance=np.array(covs[2]))
    back, rb = check_bytes(mine, msg, r)
    stamp, fr, o, av = cdr_fields.imu_fields(mine)
    check_stamp(stamp, back.header.stamp, ns)
    assert fr == back.header.frame_id == rb.header.frame_id == frame
    assert bits(o) == bits(xyzw(back.orientation)) == bits(xyzw(rb.orientation)) == bits(q)
    assert bits(av) == bits(xyz(back.angular_velocity)) == bits(xyz(rb.angular_velocity)) \
        == bits(w)
    assert bits(xyz(back.linear_acceleration)) == bits(xyz(rb.linear_acceleration)) == bits(a)
    for got, want in ((back.orientation_covariance, covs[0]),
                      (rb.angular_velocity_covariance, covs[1]),
                      (back.linear_acceleration_covariance, covs[2])):
        assert bits(got) == bits(want)


@FEW
@given(ns=stamps, frame=text, b=vec3, cov=cov9)
def test_magnetic_field(ns, frame, b, cov):
    mine = cdr_encode.MagneticField(frame, cov).encode(ns, b)
    msg = MagneticField()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    set_xyz(msg.magnetic_field, b)
    msg.magnetic_field_covariance = cov
    r = T['sensor_msgs/msg/MagneticField'](header=r_header(ns, frame), magnetic_field=r_vec(b),
                                           magnetic_field_covariance=np.array(cov))
    back, rb = check_bytes(mine, msg, r)
    assert (back.header.frame_id, rb.header.frame_id) == (frame, frame)
    check_stamp(stamp_to_s(rb.header.stamp), back.header.stamp, ns)
    assert bits(xyz(back.magnetic_field)) == bits(xyz(rb.magnetic_field)) == bits(b)
    assert bits(back.magnetic_field_covariance) == bits(rb.magnetic_field_covariance) \
        == bits(cov)


@FEW
@given(ns=stamps, frame=text, names=st.lists(text, max_size=5), data=st.data())
def test_joint_state(ns, frame, names, data):
    n = len(names)
    pos = data.draw(st.lists(anyf, min_size=n, max_size=n))
    vel = data.draw(st.lists(anyf, min_size=n, max_size=n))
    mine = cdr_encode.JointState(frame, names).encode(ns, pos, vel)
    msg = JointState()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.name = names
    msg.position = pos
    msg.velocity = vel
    r = T['sensor_msgs/msg/JointState'](header=r_header(ns, frame), name=names,
                                        position=np.array(pos, dtype=float),
                                        velocity=np.array(vel, dtype=float),
                                        effort=np.array([], dtype=float))
    back, rb = check_bytes(mine, msg, r, trailing_ok=True)
    stamp, got_names, got_pos, got_vel = cdr_fields.joint_state_all(mine)
    check_stamp(stamp, back.header.stamp, ns)
    assert got_names == list(back.name) == list(rb.name) == names
    assert bits(got_pos) == bits(back.position) == bits(rb.position) == bits(pos)
    assert bits(got_vel) == bits(back.velocity) == bits(rb.velocity) == bits(vel)
    assert len(back.effort) == len(rb.effort) == 0


@FEW
@given(ns=stamps, frame=text, child=text, q=vec4, w=vec3,
       covs=st.lists(cov36, min_size=2, max_size=2))
def test_odometry(ns, frame, child, q, w, covs):
    mine = cdr_encode.Odometry(frame, child, *covs).encode(ns, q, w)
    msg = Odometry()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.child_frame_id = child
    set_xyzw(msg.pose.pose.orientation, q)
    set_xyz(msg.twist.twist.angular, w)
    msg.pose.covariance = covs[0]
    msg.twist.covariance = covs[1]
    r = T['nav_msgs/msg/Odometry'](
        header=r_header(ns, frame), child_frame_id=child,
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                orientation=r_quat(q)),
            covariance=np.array(covs[0])),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=r_vec([0.0] * 3), angular=r_vec(w)),
            covariance=np.array(covs[1])))
    back, rb = check_bytes(mine, msg, r)
    stamp, fr, ch, o, av = cdr_fields.odometry_fields(mine)
    check_stamp(stamp, back.header.stamp, ns)
    assert (fr, ch) == (back.header.frame_id, back.child_frame_id) == (frame, child)
    assert (rb.header.frame_id, rb.child_frame_id) == (frame, child)
    assert bits(o) == bits(xyzw(back.pose.pose.orientation)) \
        == bits(xyzw(rb.pose.pose.orientation)) == bits(q)
    assert bits(av) == bits(xyz(back.twist.twist.angular)) \
        == bits(xyz(rb.twist.twist.angular)) == bits(w)
    assert bits(xyz(back.pose.pose.position) + xyz(rb.twist.twist.linear)) == bits([0.0] * 6)
    assert bits(back.pose.covariance) == bits(rb.pose.covariance) == bits(covs[0])
    assert bits(back.twist.covariance) == bits(rb.twist.covariance) == bits(covs[1])


@FEW
@given(ns=stamps)
def test_clock(ns):
    mine = cdr_encode.Clock().encode(ns)
    msg = Clock()
    set_stamp(msg.clock, ns)
    r = T['rosgraph_msgs/msg/Clock'](
        clock=T['builtin_interfaces/msg/Time'](sec=ns // NS, nanosec=ns % NS))
    back, rb = check_bytes(mine, msg, r)
    assert (back.clock.sec, back.clock.nanosec) == (rb.clock.sec, rb.clock.nanosec) \
        == (ns // NS, ns % NS)


@FEW
@given(ns=stamps, frame=text, v=vec3)
def test_vector3_stamped(ns, frame, v):
    mine = cdr_encode.Vector3Stamped(frame).encode(ns, v)
    msg = Vector3Stamped()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    set_xyz(msg.vector, v)
    r = T['geometry_msgs/msg/Vector3Stamped'](header=r_header(ns, frame), vector=r_vec(v))
    back, rb = check_bytes(mine, msg, r)
    stamp, fr, got = cdr_fields.vector3_stamped_fields(mine)
    check_stamp(stamp, back.header.stamp, ns)
    assert fr == back.header.frame_id == rb.header.frame_id == frame
    assert bits(got) == bits(xyz(back.vector)) == bits(xyz(rb.vector)) == bits(v)


@FEW
@given(ns=stamps, frame=text, joints=st.lists(text, max_size=3), q=vec4, w=vec3, a=vec3,
       t_ns=stamps)
def test_multi_dof_joint_trajectory(ns, frame, joints, q, w, a, t_ns):
    mine = cdr_encode.MultiDOFJointTrajectory(frame, joints).encode(ns, q, w, a, t_ns)
    msg = MultiDOFJointTrajectory()
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.joint_names = joints
    tf, vel, acc = Transform(), Twist(), Twist()
    set_xyzw(tf.rotation, q)
    set_xyz(vel.angular, w)
    set_xyz(acc.angular, a)
    msg.points = [MultiDOFJointTrajectoryPoint(
        transforms=[tf], velocities=[vel], accelerations=[acc],
        time_from_start=Duration(sec=t_ns // NS, nanosec=t_ns % NS))]
    zero = r_vec([0.0] * 3)
    r = T['trajectory_msgs/msg/MultiDOFJointTrajectory'](
        header=r_header(ns, frame), joint_names=joints,
        points=[T['trajectory_msgs/msg/MultiDOFJointTrajectoryPoint'](
            transforms=[T['geometry_msgs/msg/Transform'](translation=zero, rotation=r_quat(q))],
            velocities=[T['geometry_msgs/msg/Twist'](linear=zero, angular=r_vec(w))],
            accelerations=[T['geometry_msgs/msg/Twist'](linear=zero, angular=r_vec(a))],
            time_from_start=T['builtin_interfaces/msg/Duration'](
                sec=t_ns // NS, nanosec=t_ns % NS))])
    back, rb = check_bytes(mine, msg, r)
    stamp, got_q, got_w, got_a = cdr_fields.reference_fields(mine)
    check_stamp(stamp, back.header.stamp, ns)
    assert back.header.frame_id == rb.header.frame_id == frame
    assert list(back.joint_names) == list(rb.joint_names) == joints
    p, rp = back.points[0], rb.points[0]
    assert len(back.points) == len(rb.points) == 1
    assert bits(got_q) == bits(xyzw(p.transforms[0].rotation)) \
        == bits(xyzw(rp.transforms[0].rotation)) == bits(q)
    assert bits(got_w) == bits(xyz(p.velocities[0].angular)) \
        == bits(xyz(rp.velocities[0].angular)) == bits(w)
    assert bits(got_a) == bits(xyz(p.accelerations[0].angular)) \
        == bits(xyz(rp.accelerations[0].angular)) == bits(a)
    assert (p.time_from_start.sec, p.time_from_start.nanosec) \
        == (rp.time_from_start.sec, rp.time_from_start.nanosec) == (t_ns // NS, t_ns % NS)


def test_out_of_range_or_wrong_values_raise():
    imu = cdr_encode.Imu('imu')
    q, w = (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    imu.encode(2**31 * NS - 1, q, w, w)
    imu.encode(-2**31 * NS, q, w, w)
    for ns in (2**31 * NS, -2**31 * NS - 1):             # sec outside int32: no wrapping
        with pytest.raises(struct.error):
            imu.encode(ns, q, w, w)
    with pytest.raises(struct.error):
        imu.encode(1.5e9, q, w, w)                         # a float stamp
    with pytest.raises(struct.error):
        imu.encode(0, q[:3], w, w)                         # a value missing
    with pytest.raises(struct.error):
        imu.encode(0, q, w + (1.0,), w)                    # one too many
    traj = cdr_encode.MultiDOFJointTrajectory('lab')
    with pytest.raises(struct.error):
        traj.encode(0, q, w, w, 2**31 * NS)                # time_from_start sec outside int32
    js = cdr_encode.JointState('base', ['a', 'b'])
    with pytest.raises(struct.error):
        js.encode(0, [1.0, 2.0, 3.0], [1.0])
    with pytest.raises(struct.error):
        cdr_encode.JointState('base', []).encode(0, [1.0], [])
    with pytest.raises(struct.error):
        cdr_encode.Float64MultiArray(3).encode([1.0, 2.0])
    with pytest.raises(ValueError, match='NUL'):
        cdr_encode.Vector3Stamped('a\x00b')
    with pytest.raises(ValueError, match='needs 9 values'):
        cdr_encode.MagneticField('m', [0.0] * 8)


def test_one_encode_is_one_pack_of_a_precomputed_struct():
    # the constant parts are packed once: the encoder holds them as bytes runs
    imu = cdr_encode.Imu('imu_link', orientation_covariance=[1.0] * 9)
    assert imu._pack.__self__.format.count('s') == 5
    assert imu.encode(0, (0, 0, 0, 1), (1, 2, 3), (4, 5, 6)) == imu.encode(
        0, (0.0, 0.0, 0.0, 1.0), np.array([1.0, 2.0, 3.0]), [4.0, 5.0, 6.0])
