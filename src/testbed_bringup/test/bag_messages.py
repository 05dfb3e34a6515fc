"""Messages the bag tests write (rosbags' Jazzy types): an IMU sample and a voltage command
per period k (10 ms).
"""
import numpy as np

from testbed_bringup.bags.typestore import jazzy

TS = jazzy()
T = TS.types


def imu(k):
    st = T['builtin_interfaces/msg/Time'](sec=k // 100, nanosec=(k % 100) * 10_000_000)
    return T['sensor_msgs/msg/Imu'](
        header=T['std_msgs/msg/Header'](stamp=st, frame_id='imu_link'),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=np.sin(k * 1e-3),
                                                      w=np.cos(k * 1e-3)),
        orientation_covariance=np.zeros(9),
        angular_velocity=T['geometry_msgs/msg/Vector3'](x=k * 1e-3, y=-1.0, z=0.5),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.full(9, -1.0))


def cmd(k):
    return T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
        data=np.array([k * 0.01, -k * 0.02, 1.5]))
