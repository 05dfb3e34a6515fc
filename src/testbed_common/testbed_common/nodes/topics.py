"""The topic contract for nodes: the names, frames and labels of :mod:`testbed_common.contract`
(where every topic and service is written once, with type, QoS, publishers, subscribers and
content) and its QoS profiles as rclpy ``QoSProfile`` objects, plus the publish helpers.
"""
import time

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from testbed_common import contract
from testbed_common.contract import (  # noqa: F401 (the names nodes import from here)
    ARM_SERVICE, ATTITUDE_ERROR, BODY_FRAME, CALIBRATE_GYRO_SERVICE, CLOCK, CONTROLLER_STATUS,
    DIAGNOSTICS, DISTURBANCE_ESTIMATE, ESTOP, GROUND_TRUTH, IMU_DATA, IMU_FRAME, IMU_MAG,
    IMU_RAW, INERTIA_ESTIMATE, INERTIA_LABELS, LAB_FRAME, REFERENCE, RESET_ESTIMATES_SERVICE,
    RESET_ESTOP_SERVICE, RESTART_TRAJECTORY_SERVICE, SLIDING, VOLTAGE_CMD, VOLTAGE_TELEMETRY,
    WHEEL_NAMES, WHEELS_STATE)


def qos_profile(values):
    """rclpy ``QoSProfile`` of a :class:`testbed_common.contract.QosValues` (deadline,
    lifespan and liveliness: rclpy's defaults, as in its predefined profiles); ValueError
    naming the policy if ``values`` is not a valid contract profile.
    """
    if values.problems():
        raise ValueError(f'QoS {values}: {"; ".join(values.problems())}')
    return QoSProfile(history=HistoryPolicy[values.history.upper()], depth=int(values.depth),
                      reliability=ReliabilityPolicy[values.reliability.upper()],
                      durability=DurabilityPolicy[values.durability.upper()])


#: Sensor topics: best effort, keep last 5 (rclpy's qos_profile_sensor_data; subscribe best
#: effort too).
SENSOR_QOS = qos_profile(contract.PROFILES['sensor'])
#: Wheel voltage commands: reliable, keep last 10.
COMMAND_QOS = qos_profile(contract.PROFILES['command'])
#: E-stop, written and read: reliable and transient-local, so a late subscriber still sees a
#: latched true from a transient-local writer.
ESTOP_QOS = qos_profile(contract.PROFILES['estop_latched'])
#: E-stop, read a second time: reliable and volatile, so a volatile writer (``ros2 topic pub``
#: with its default QoS) reaches every node too (a transient-local reader never matches it).
ESTOP_VOLATILE_QOS = qos_profile(contract.PROFILES['estop_volatile'])
#: Telemetry and reference: reliable, keep last 10.
TELEMETRY_QOS = qos_profile(contract.PROFILES['telemetry'])
#: Lockstep runs: every per-period topic reliable and keep-all, written and read. A reader that
#: falls behind fills the writer's history (Fast DDS holds 5000 samples) and then holds the
#: writer back (:func:`publish_held`) instead of losing a period: back-pressure, not loss.
LOCKSTEP_QOS = qos_profile(contract.PROFILES['lockstep'])


class BackPressureTimeout(RuntimeError):
    """A keep-all writer could not hand a sample over for longer than its give-up time."""


def publish_now(pub, msg):
    """Publish ``msg`` as it is (a keep-last writer never refuses): :func:`publish_held`'s
    counterpart for the nodes' ``_send`` outside lockstep.
    """
    pub.publish(msg)


def publish_held(pub, msg, give_up_s=60.0):
    """Publish ``msg`` on a :data:`LOCKSTEP_QOS` publisher, waiting while a reader is behind.

    Fast DDS refuses a keep-all write once the writer's history is full of samples a reliable
    reader has not acknowledged: it blocks for its max_blocking_time (100 ms), then fails, and
    rclpy raises RCLError 'cannot publish data'. That is a slow reader, not an error: try
    again until it catches up. After ``give_up_s`` of refusals raise
    :class:`BackPressureTimeout` naming the topic (a reader that is stuck, not slow). Any
    other error (e.g. a context already shut down) is raised at once.
    """
    deadline = None                     # set at the first refusal (the hot path: none)
    while True:
        try:
            pub.publish(msg)
            return
        except _rclpy.RCLError as exc:
            if _HISTORY_FULL not in str(exc):
                raise
            now = time.monotonic()
            deadline = deadline or now + give_up_s
            if now > deadline:
                raise BackPressureTimeout(
                    f'{pub.topic_name}: its {pub.get_subscription_count()} reader(s) took no '
                    f'sample for {give_up_s:g} s (keep-all history full)') from None
        time.sleep(0.001)


_HISTORY_FULL = 'cannot publish data'     # rmw_fastrtps' message for a refused write
