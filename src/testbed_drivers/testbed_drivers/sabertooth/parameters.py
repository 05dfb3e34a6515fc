"""The ``sabertooth_driver`` node's parameters: one :class:`~testbed_common.parameters.Schema`
(pure, no rclpy).

The schema is the only place of a default. Per-parameter rules (type, length, bounds, choices)
are here; rules across parameters (each (address, channel) once, rate against baud, serial
timeout against rate, legacy limits, back-off order) stay in
:meth:`testbed_drivers.sabertooth.config.SabertoothConfig.validate`.

Required (no safe default): ``port`` (which device is the motor line is the lab's udev rule,
not the driver's guess), ``wheel_addresses``, ``wheel_channels``, ``wheel_signs`` (the wiring:
a wrong guess turns the wrong wheel or turns it the wrong way) and ``voltage_limit_v`` (the
motors' rating, and the controller's ``e_max_V`` is set to the same value at start).

Settable at run time: ``command_timeout_s`` only (staged by the core, applied at its next
period). ``voltage_limit_v`` is read-only: the controller's ``e_max_V`` equals it, and a
change of one alone breaks that invariant.
"""
from testbed_common.parameters.schema import Param, REQUIRED, Schema
from testbed_drivers.sabertooth.protocol import ADDRESS_MAX, ADDRESS_MIN

NODE_NAME = 'sabertooth_driver'
PROTOCOLS = ('packet_crc', 'packet_checksum', 'legacy')
BAUD_RATES = (2400, 9600, 19200, 38400, 115200)
COMPENSATION_MODES = ('battery', 'fixed')
WHEEL_NAMES = ('x', 'y', 'z')
#: the Sabertooth 2x32's largest battery voltage (8S LiPo full), V
MAX_BATTERY_V = 33.6


def _one_of(values):
    def check(v):
        return '' if v in values else (f'must be one of {", ".join(map(str, values))}, '
                                       f'got {v!r}')
    return check


def _signs(values):
    for i, s in enumerate(values):
        if s not in (1.0, -1.0):
            return f'element [{i}] (wheel {WHEEL_NAMES[i]}) must be +1 or -1, got {s:g}'
    return ''


def _not_empty(v):
    return '' if v.strip() else 'must not be empty'


SCHEMA = Schema(NODE_NAME, {
    'port': Param('string', REQUIRED, 'Serial device of the Sabertooth line (udev name), '
                  'opened exclusively.', check=_not_empty, check_text='not empty'),
    'baud': Param('integer', 115200, 'Baud rate; must match DEScribe.', 'bit/s',
                  check=_one_of(BAUD_RATES),
                  check_text='one of ' + ', '.join(map(str, BAUD_RATES))),
    'protocol': Param('string', 'packet_crc', 'packet_crc (recommended), packet_checksum or '
                      'legacy (4-byte packets, no read-back).', choices=PROTOCOLS),
    'wheel_addresses': Param('integer_array', REQUIRED, 'Sabertooth packet-serial address of '
                             'wheels x, y, z (DIP switches).', length=3, ge=ADDRESS_MIN,
                             le=ADDRESS_MAX),
    'wheel_channels': Param('integer_array', REQUIRED, 'Motor channel (1 = M1, 2 = M2) of '
                            'wheels x, y, z; each (address, channel) once.', length=3, ge=1,
                            le=2),
    'wheel_signs': Param('double_array', REQUIRED, 'Sign applied to the voltage of wheels x, '
                         'y, z (motor polarity).', length=3, check=_signs,
                         check_text='each +1 or -1'),
    'voltage_limit_v': Param('double', REQUIRED, 'Commands are clamped to +-this voltage (the '
                             "controller's e_max_V is set to it at start).", 'V', gt=0.0,
                             le=MAX_BATTERY_V),
    'compensation_mode': Param('string', 'battery', 'battery: V_ref = battery voltage read '
                               'back (Get); fixed: V_ref = fixed_compensation_v (DEScribe '
                               'Fixed Battery Compensation).', choices=COMPENSATION_MODES),
    'fixed_compensation_v': Param('double', 24.0, 'Full-scale output voltage with fixed '
                                  'compensation (= DEScribe).', 'V', ge=1.0, le=MAX_BATTERY_V),
    'min_battery_v': Param('double', 6.0, 'Battery read-backs below this are not trusted for '
                           'compensation.', 'V', ge=0.0, le=MAX_BATTERY_V),
    'rate_hz': Param('double', 100.0, 'Command streaming rate.', 'Hz', ge=1.0, le=400.0),
    'command_timeout_s': Param('double', 0.25, 'A command older than this is stale: 0 V.', 's',
                               ge=0.01, le=10.0, settable=True),
    'serial_timeout_s': Param('double', 0.1, "The Sabertooth's own serial timeout, set at "
                              'every (re)connect (a few command periods).', 's', ge=0.001,
                              le=16.383),
    'telemetry_period_s': Param('double', 1.0, 'Period of the battery, current and '
                                'temperature read-back.', 's', ge=0.1, le=60.0),
    'reconnect_initial_s': Param('double', 0.2, 'First reconnect delay (doubles up to '
                                 'reconnect_max_s).', 's', ge=0.01, le=10.0),
    'reconnect_max_s': Param('double', 2.0, 'Largest reconnect delay.', 's', ge=0.01, le=60.0),
    'diagnostics_period_s': Param('double', 1.0, 'Period of /diagnostics.', 's', ge=0.05,
                                  le=60.0),
})

#: Parameters of the node itself, not of the bus core (not fields of SabertoothConfig).
NODE_ONLY = ('diagnostics_period_s',)
#: What :class:`~testbed_drivers.sabertooth.bus.SabertoothDriverCore` can change while it runs.
RUNTIME = ('command_timeout_s',)


def default(name):
    """The schema's default of ``name`` (ValueError for a required parameter: it has none)."""
    p = SCHEMA[name]
    if p.required:
        raise ValueError(f'{name}: required parameter, no default')
    return list(p.default) if isinstance(p.default, (list, tuple)) else p.default
