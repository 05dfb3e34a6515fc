"""Benchmark of the hand-written CDR encoders and decoders against rclpy's object path.

    .venv/bin/python bench/bench_cdr.py [--quick]

Per message type of the hot path, in the same run, microseconds per message (median of 5
rounds):

1. build the message object field by field (as a node does) + ``serialize_message``, against
   ``testbed_common.cdr.encode``'s ``encode`` (one ``struct`` pack, the bytes that
   ``publisher.publish(bytes)`` sends);
2. ``deserialize_message`` into a message object, against the ``testbed_common.cdr.fields``
   reader (the fields the nodes use, straight from the bytes a raw subscription gives).

No DDS here: take and publish themselves cost on top of both sides (see the module docstrings).

No speed target is stated for these; bench/report.py's table shows the sums over the message
types against the rclpy baseline as figures without a target (info).
"""
import argparse
import statistics
import sys
import time

from rclpy.serialization import deserialize_message, serialize_message

from testbed_common.cdr import encode as cdr_encode, fields as cdr_fields
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

import report

NS = 10**9
T_NS = 123 * NS + 456_789_000
Q = (0.1, -0.2, 0.3, 0.927)
W = (0.01, -0.02, 0.03)
A = (0.1, 0.2, 9.81)
NAMES = ['wheel_x', 'wheel_y', 'wheel_z']


def stamp():
    return Time(sec=T_NS // NS, nanosec=T_NS % NS)


def build_f64():
    msg = Float64MultiArray()
    msg.data = list(W)
    return msg


def build_imu():
    msg = Imu()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'imu_link'
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.x, o.y, o.z, o.w = Q
    w.x, w.y, w.z = W
    a.x, a.y, a.z = A
    return msg


def build_mag():
    msg = MagneticField()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'imu_link'
    b = msg.magnetic_field
    b.x, b.y, b.z = W
    return msg


def build_js():
    msg = JointState()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'base_link'
    msg.name = NAMES
    msg.position = list(A)
    msg.velocity = list(W)
    return msg


def build_odom():
    msg = Odometry()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'lab'
    msg.child_frame_id = 'base_link'
    o, w = msg.pose.pose.orientation, msg.twist.twist.angular
    o.x, o.y, o.z, o.w = Q
    w.x, w.y, w.z = W
    return msg


def build_clock():
    return Clock(clock=stamp())


def build_v3():
    msg = Vector3Stamped()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'lab'
    v = msg.vector
    v.x, v.y, v.z = W
    return msg


def build_ref():
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp()
    msg.header.frame_id = 'lab'
    msg.joint_names = ['attitude']
    tf, vel, acc = Transform(), Twist(), Twist()
    r = tf.rotation
    r.x, r.y, r.z, r.w = Q
    vel.angular.x, vel.angular.y, vel.angular.z = W
    acc.angular.x, acc.angular.y, acc.angular.z = A
    msg.points = [MultiDOFJointTrajectoryPoint(
        transforms=[tf], velocities=[vel], accelerations=[acc],
        time_from_start=Duration(sec=1, nanosec=500_000_000))]
    return msg


def cases():
    """(name, message class, build, encode (no argument), decoder or None)."""
    f64 = cdr_encode.Float64MultiArray(3)
    imu = cdr_encode.Imu('imu_link')
    mag = cdr_encode.MagneticField('imu_link')
    js = cdr_encode.JointState('base_link', NAMES)
    odom = cdr_encode.Odometry('lab', 'base_link')
    clock = cdr_encode.Clock()
    v3 = cdr_encode.Vector3Stamped('lab')
    ref = cdr_encode.MultiDOFJointTrajectory('lab')
    return [
        ('std_msgs/Float64MultiArray (3)', Float64MultiArray, build_f64,
         lambda: f64.encode(W), cdr_fields.float64_array_data),
        ('sensor_msgs/Imu', Imu, build_imu, lambda: imu.encode(T_NS, Q, W, A),
         cdr_fields.imu_fields),
        ('sensor_msgs/MagneticField', MagneticField, build_mag, lambda: mag.encode(T_NS, W),
         None),
        ('sensor_msgs/JointState (3)', JointState, build_js, lambda: js.encode(T_NS, A, W),
         cdr_fields.joint_state_all),
        ('nav_msgs/Odometry', Odometry, build_odom, lambda: odom.encode(T_NS, Q, W),
         cdr_fields.odometry_fields),
        ('rosgraph_msgs/Clock', Clock, build_clock, lambda: clock.encode(T_NS), None),
        ('geometry_msgs/Vector3Stamped', Vector3Stamped, build_v3, lambda: v3.encode(T_NS, W),
         cdr_fields.vector3_stamped_fields),
        ('trajectory_msgs/MultiDOFJointTrajectory', MultiDOFJointTrajectory, build_ref,
         lambda: ref.encode(T_NS, Q, W, A, 1_500_000_000), cdr_fields.reference_fields),
    ]


def per_call_us(fn, n, rounds):
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n * 1e6)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer messages a round')
    args = ap.parse_args()
    n, rounds = (300, 3) if args.quick else (2000, 5)
    rep = report.Report(__file__, quick=args.quick)
    per_type = {}
    print(f'CDR by hand vs rclpy objects, us per message (median of {rounds} rounds of {n})')
    print(f'   {"message":40s} {"build+serialize":>15s} {"encode":>7s} {"x":>5s}'
          f'   {"deserialize":>11s} {"decoder":>7s} {"x":>5s}')
    for name, cls, build, encode, decode in cases():
        raw = encode()
        deserialize_message(raw, cls)               # the bytes are a valid message
        t_obj = per_call_us(lambda: serialize_message(build()), n, rounds)
        t_enc = per_call_us(encode, n, rounds)
        t_des = per_call_us(lambda: deserialize_message(raw, cls), n, rounds)
        line = (f'   {name:40s} {t_obj:15.2f} {t_enc:7.2f} {t_obj / t_enc:5.1f}'
                f'   {t_des:11.2f}')
        t_dec = None
        if decode is not None:
            t_dec = per_call_us(lambda: decode(raw), n, rounds)
            line += f' {t_dec:7.2f} {t_des / t_dec:5.1f}'
        else:
            line += f' {"-":>7s} {"":>5s}'
        print(line)
        per_type[name] = {'build_serialize_us': t_obj, 'encode_us': t_enc,
                          'deserialize_us': t_des, 'decoder_us': t_dec}
    print('   (encode: the bytes rclpy publishes with publish(bytes); decoder: the fields the '
          'nodes use)')
    with_dec = [v for v in per_type.values() if v['decoder_us'] is not None]
    rep.add(report.Target(
        'cdr.encode', f'cdr_encode, sum over the {len(per_type)} hot-path message types, us',
        sum(v['encode_us'] for v in per_type.values()), 'us',
        baseline=sum(v['build_serialize_us'] for v in per_type.values()),
        baseline_what='rclpy objects + serialize',
        source='README.md "Speed on the graph" (figures only)', details=per_type))
    rep.add(report.Target(
        'cdr.decode', f'cdr_fields readers, sum over the {len(with_dec)} types they read, us',
        sum(v['decoder_us'] for v in with_dec), 'us',
        baseline=sum(v['deserialize_us'] for v in with_dec),
        baseline_what='deserialize_message',
        source='README.md "Speed on the graph" (figures only)'))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
