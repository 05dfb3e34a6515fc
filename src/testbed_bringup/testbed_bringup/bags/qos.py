"""QoS profiles as plain values (:class:`QosValues`, the contract's own), converted to and from
rosbags' ``Qos`` (what metadata.yaml and the MCAP channel record) and rclpy's ``QoSProfile``
(duck-typed here: this module imports neither rclpy nor its enums).
"""
from testbed_common.contract import PROFILES, QosValues  # noqa: F401 (part of this API)

#: rmw's "infinite" duration (RMW_DURATION_INFINITE as rosbag2 writes it): sec, nsec.
INFINITE = (9223372036, 854775807)

SENSOR = PROFILES['sensor']             # qos_profile_sensor_data
RELIABLE = PROFILES['telemetry']        # reliable, volatile, keep last 10
LATCHED = PROFILES['estop_latched']     # reliable, transient local, keep last 1


def to_rosbags(v):
    """rosbags ``Qos`` of :class:`QosValues` (deadline, lifespan, lease: infinite)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    inf = QosTime(sec=INFINITE[0], nsec=INFINITE[1])
    return Qos(QosHistory[v.history.upper()], int(v.depth),
               QosReliability[v.reliability.upper()], QosDurability[v.durability.upper()],
               inf, inf, QosLiveliness.AUTOMATIC, inf, False)


def _name(enum_value):
    return str(getattr(enum_value, 'name', enum_value)).lower()


def from_profile(p):
    """:class:`QosValues` of a rosbags ``Qos`` or an rclpy ``QoSProfile`` (same field names)."""
    return QosValues(_name(p.reliability), _name(p.durability), _name(p.history),
                     int(p.depth))


def adapted(offered):
    """What a recorder or player should use for a topic whose publishers offered ``offered``
    (a list of :class:`QosValues`), as rosbag2 does: best effort if any publisher is best
    effort, transient local only if all of them are, deep enough not to drop a burst.
    """
    if not offered:
        return RELIABLE
    rel = 'best_effort' if any(o.reliability == 'best_effort' for o in offered) else 'reliable'
    dur = ('transient_local' if all(o.durability == 'transient_local' for o in offered)
           else 'volatile')
    return QosValues(rel, dur, 'keep_last', max(max(o.depth for o in offered), 10))
