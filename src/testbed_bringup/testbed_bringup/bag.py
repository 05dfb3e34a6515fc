"""rosbag2 bags of graph runs, written and read with the ``rosbags`` library (no ROS install).

:class:`BagRecorder` subscribes to topics in raw (serialized CDR) form and writes them unchanged
into an MCAP bag with rosbag2 metadata version 9, the format ``ros2 bag record`` writes on Jazzy,
so ``ros2 bag play`` on the lab PC replays it. :func:`read_messages` reads a bag back, decoded
with the Jazzy type store.
"""
from pathlib import Path

#: Topics recorded by default, with their message types and QoS (see docs/interfaces.md).
GRAPH_TOPICS = {
    'imu/data': ('sensor_msgs/msg/Imu', 'sensor'),
    'imu/data_raw': ('sensor_msgs/msg/Imu', 'sensor'),
    'imu/mag': ('sensor_msgs/msg/MagneticField', 'sensor'),
    'wheels/state': ('sensor_msgs/msg/JointState', 'sensor'),
    'wheels/voltage_cmd': ('std_msgs/msg/Float64MultiArray', 'reliable'),
    'attitude/reference': ('trajectory_msgs/msg/MultiDOFJointTrajectory', 'reliable'),
    'attitude/ground_truth': ('nav_msgs/msg/Odometry', 'reliable'),
    'controller/sliding_surface': ('geometry_msgs/msg/Vector3Stamped', 'reliable'),
    'controller/voltage': ('geometry_msgs/msg/Vector3Stamped', 'reliable'),
    'controller/inertia_estimate': ('std_msgs/msg/Float64MultiArray', 'reliable'),
    'controller/disturbance_estimate': ('geometry_msgs/msg/Vector3Stamped', 'reliable'),
    '/clock': ('rosgraph_msgs/msg/Clock', 'reliable'),
}


def _typestore():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)     # pinned: Stores.LATEST is a newer distro


def _bag_qos(kind):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    inf = QosTime(sec=9223372036, nsec=854775807)
    rel = QosReliability.BEST_EFFORT if kind == 'sensor' else QosReliability.RELIABLE
    depth = 5 if kind == 'sensor' else 10
    return Qos(QosHistory.KEEP_LAST, depth, rel, QosDurability.VOLATILE, inf, inf,
               QosLiveliness.AUTOMATIC, inf, False)


class BagRecorder:
    """Record topics of a running graph into ``path`` (must not exist) from an rclpy node."""

    def __init__(self, node, path, topics=None):
        import importlib
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = Path(path)
        self.typestore = _typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.count = 0
        self._clock = node.get_clock()
        for topic, (msgtype, kind) in (topics or GRAPH_TOPICS).items():
            pkg, _, name = msgtype.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
            conn = self.writer.add_connection(topic if topic.startswith('/') else f'/{topic}',
                                              msgtype, typestore=self.typestore,
                                              offered_qos_profiles=[_bag_qos(kind)])
            qos = QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.BEST_EFFORT if kind == 'sensor'
                             else ReliabilityPolicy.RELIABLE)
            node.create_subscription(cls, topic, self._writer_for(conn), qos, raw=True)

    def _writer_for(self, conn):
        def write(raw):
            self.writer.write(conn, self._clock.now().nanoseconds, raw)
            self.count += 1
        return write

    def close(self):
        """Finish the bag (writes the metadata and the MCAP summary)."""
        self.writer.close()


def read_messages(path, topics=None):
    """[(topic, log_time_ns, decoded message)] of a bag directory or storage file, in order."""
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t, raw in reader.messages(connections=conns):
            out.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
    return out


def read_raw(path, topics=None):
    """[(topic, log_time_ns, raw CDR bytes)] of a bag, in order (for re-publishing)."""
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t, raw in reader.messages(connections=conns):
            out.append((conn.topic, t, bytes(raw)))
    return out
