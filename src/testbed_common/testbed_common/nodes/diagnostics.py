r"""The diagnostics builder of every node: diagnostic_msgs messages from plain values
(diagnostic_updater, the usual helper, is not on PyPI).

Usage from a node::

    from testbed_common.nodes import diagnostics as diag
    st = diag.status('sabertooth_driver: link', diag.OK, 'streaming', '/dev/testbed_sabertooth',
                     {'packets_sent': 12, 'battery_v': '24.1'})
    pub.publish(diag.array([st], stamp=node.get_clock().now().to_msg()))

Publish on ``/diagnostics`` (absolute name, default reliable QoS) at about 1 Hz.
Levels are ``bytes`` of length 1 in rclpy (``b'\x00'`` ... ``b'\x03'``); ints 0..3 are
accepted and converted.
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = b'\x00'
WARN = b'\x01'
ERROR = b'\x02'
STALE = b'\x03'
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
TOPIC = '/diagnostics'


def level_bytes(level):
    """Return ``level`` (int 0..3 or 1-byte bytes) as the 1-byte ``bytes`` rclpy expects."""
    if isinstance(level, (bytes, bytearray)):
        if len(level) != 1 or level[0] > 3:
            raise ValueError(f'diagnostic level must be one of 0..3, got {level!r}')
        return bytes(level)
    if isinstance(level, int) and 0 <= level <= 3:
        return bytes([level])
    raise ValueError(f'diagnostic level must be one of 0..3, got {level!r}')


def level_int(level):
    """Return a DiagnosticStatus level (bytes or int) as an int 0..3."""
    return level_bytes(level)[0]


def value_text(value):
    """A /diagnostics value as text: true/false, floats to 9 significant digits, else str."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.9g}'
    return str(value)


def status(name, level, message, hardware_id='', values=None):
    """Build a DiagnosticStatus; ``values`` is a dict whose items become KeyValue strings."""
    st = DiagnosticStatus()
    st.name = str(name)
    st.level = level_bytes(level)
    st.message = str(message)
    st.hardware_id = str(hardware_id)
    st.values = [KeyValue(key=str(k), value=value_text(v)) for k, v in (values or {}).items()]
    return st


def array(statuses, stamp=None):
    """Build a DiagnosticArray from statuses; ``stamp`` is a builtin_interfaces/Time."""
    msg = DiagnosticArray()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg


def values_dict(st):
    """Return the KeyValue list of a DiagnosticStatus as a dict (handy in tests)."""
    return {kv.key: kv.value for kv in st.values}
