"""The topics a testbed bag holds by default: the whole topic contract (docs/interfaces.md),
with message types and the QoS their publishers offer. Names are relative, as in the contract;
a bag stores them resolved (``/imu/data``, or under a namespace)."""
from .qos import LATCHED, RELIABLE, SENSOR

#: name -> (message type, offered QoS)
TOPICS = {
    'imu/data_raw': ('sensor_msgs/msg/Imu', SENSOR),
    'imu/mag': ('sensor_msgs/msg/MagneticField', SENSOR),
    'imu/data': ('sensor_msgs/msg/Imu', SENSOR),
    'wheels/state': ('sensor_msgs/msg/JointState', SENSOR),
    'wheels/voltage_cmd': ('std_msgs/msg/Float64MultiArray', RELIABLE),
    'estop': ('std_msgs/msg/Bool', LATCHED),
    'attitude/reference': ('trajectory_msgs/msg/MultiDOFJointTrajectory', RELIABLE),
    'attitude/ground_truth': ('nav_msgs/msg/Odometry', RELIABLE),
    'controller/sliding_surface': ('geometry_msgs/msg/Vector3Stamped', RELIABLE),
    'controller/attitude_error': ('geometry_msgs/msg/Vector3Stamped', RELIABLE),
    'controller/inertia_estimate': ('std_msgs/msg/Float64MultiArray', RELIABLE),
    'controller/disturbance_estimate': ('geometry_msgs/msg/Vector3Stamped', RELIABLE),
    'controller/voltage': ('geometry_msgs/msg/Vector3Stamped', RELIABLE),
    'controller/status': ('diagnostic_msgs/msg/DiagnosticStatus', RELIABLE),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', RELIABLE),
    '/clock': ('rosgraph_msgs/msg/Clock', RELIABLE),
}

#: wheels/state joint names, in wheel order x, y, z (attitude_control.nodes.topics has them
#: too, beside the QoS profiles that need rclpy; a test keeps the two equal).
WHEEL_NAMES = ('wheel_x', 'wheel_y', 'wheel_z')


def resolve(name, namespace=''):
    """Fully qualified topic name: relative names go under ``namespace`` (default: root)."""
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{name}'
