"""The ``sensor_link_driver`` node's parameters: one :class:`~testbed_common.parameters.Schema`
(pure, no rclpy).

The schema is the only place of a default. Per-parameter rules are here (type, length,
bounds, the chips' range tables, rotations, an invertible soft-iron matrix, distinct wheel
names); the rules across parameters (the back-off order, :func:`cross_check`) are checked by
the driver core (:class:`testbed_drivers.sensor_link.core.SensorLinkCore`).

Required (no safe default): ``port`` (which device is the sensor board is the lab's udev
rule) and ``wheel_directions`` (the encoder wiring: a wrong sign gives a wheel speed of the
wrong sign, and nothing on the link can tell). The full-scale ranges and the counts per
revolution have defaults, those of the stock firmware (firmware/lib/sensor_link.h): a wrong
one is safe, since the node compares them with the board's hello frame and publishes nothing
on a mismatch (ERROR on /diagnostics).

Settable at run time: the diagnostics thresholds ``hello_timeout_s``, ``link_timeout_s`` and
``stuck_samples`` (they change what /diagnostics reports, never the data); the rest is
read-only.
"""
import numpy as np

from testbed_common.parameters.schema import Param, REQUIRED, Schema
from testbed_common.validation import ConfigError
from testbed_drivers.sensor_link.gy80 import (ACCEL_RANGES_G, GYRO_SENSITIVITY_DPS_PER_LSB,
                                              HardwareConfigError, MAG_GAIN_LSB_PER_GAUSS,
                                              rotation_matrix)

NODE_NAME = 'sensor_link_driver'
# Standard termios rates plus the AVR-exact 250k/500k/1M (16 MHz / 16 / n); 57600 is the
# ROSArduinoBridge default. Native-USB boards (CDC-ACM) ignore the rate.
SUPPORTED_BAUDS = (2400, 9600, 19200, 38400, 57600, 115200, 230400, 250000, 500000, 1000000)
GYRO_FULL_SCALES_DPS = tuple(sorted(GYRO_SENSITIVITY_DPS_PER_LSB))
IDENTITY = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]


def _one_of(values):
    def check(v):
        return '' if v in values else (f'must be one of {", ".join(map(str, values))}, '
                                       f'got {v!r}')
    return check


def _text(values):
    return 'one of ' + ', '.join(map(str, values))


def _rotation(v):
    try:
        rotation_matrix(v, 'axes')
    except HardwareConfigError as exc:
        return str(exc).split(': ', 1)[1]
    return ''


def _invertible(v):
    det = float(np.linalg.det(np.reshape(v, (3, 3))))
    return '' if abs(det) >= 1e-9 else f'must be an invertible matrix, det = {det:.3g}'


def _names(v):
    if any(not n.strip() for n in v):
        return 'names must not be empty'
    return '' if len(set(v)) == len(v) else f'names must be distinct, got {v}'


def _signs(v):
    for i, d in enumerate(v):
        if d not in (1, -1):
            return f'element [{i}] must be +1 or -1, got {d}'
    return ''


def _not_empty(v):
    return '' if v.strip() else 'must not be empty'


def _axes(chip):
    return Param('double_array', IDENTITY, f'R_imu_link_chip of the {chip}, row-major 3x3 '
                 'rotation (v_imu_link = R v_chip).', length=9, check=_rotation,
                 check_text='a rotation (orthonormal, det +1)')


SCHEMA = Schema(NODE_NAME, {
    'port': Param('string', REQUIRED, 'Serial device of the sensor MCU (udev symlink).',
                  check=_not_empty, check_text='not empty'),
    'baud': Param('integer', 250000, 'Serial rate; = the firmware.', 'bit/s',
                  check=_one_of(SUPPORTED_BAUDS), check_text=_text(SUPPORTED_BAUDS)),
    'frame_id': Param('string', 'imu_link', 'frame_id of imu/data_raw and imu/mag.',
                      check=_not_empty, check_text='not empty'),
    'gyro_full_scale_dps': Param('integer', 250, 'L3G4200D full scale (checked against the '
                                 'hello frame).', 'deg/s', check=_one_of(GYRO_FULL_SCALES_DPS),
                                 check_text=_text(GYRO_FULL_SCALES_DPS)),
    'accel_range_g': Param('integer', 2, 'ADXL345 range (checked against the hello frame).',
                           'g', check=_one_of(ACCEL_RANGES_G), check_text=_text(ACCEL_RANGES_G)),
    'accel_full_resolution': Param('bool', True, 'ADXL345 FULL_RES (3.9 mg/LSB at every '
                                   'range; checked against the hello frame).'),
    'mag_gain_lsb_per_gauss': Param('integer', 1090, 'HMC5883L gain (checked against the hello '
                                    'frame).', 'LSB/G', check=_one_of(MAG_GAIN_LSB_PER_GAUSS),
                                    check_text=_text(MAG_GAIN_LSB_PER_GAUSS)),
    'gyro_axes': _axes('L3G4200D'),
    'accel_axes': _axes('ADXL345'),
    'mag_axes': _axes('HMC5883L'),
    'mag_hard_iron_t': Param('double_array', [0.0, 0.0, 0.0], 'Hard-iron offset h (imu_link '
                             'frame), B = S (b - h).', 'T', length=3),
    'mag_soft_iron': Param('double_array', IDENTITY, 'Soft-iron matrix S, row-major 3x3, '
                           'B = S (b - h).', length=9, check=_invertible,
                           check_text='invertible'),
    'angular_velocity_stddev_rad_s': Param('double', 0.0, 'Gyro noise sigma; 0 = datasheet '
                                           'value.', 'rad/s', ge=0.0, le=10.0),
    'linear_acceleration_stddev_m_s2': Param('double', 0.0, 'Accelerometer noise sigma; 0 = '
                                             'datasheet value.', 'm/s^2', ge=0.0, le=100.0),
    'magnetic_field_stddev_t': Param('double', 0.0, 'Magnetometer noise sigma; 0 = datasheet '
                                     'value.', 'T', ge=0.0, le=1e-3),
    'wheel_names': Param('string_array', ['wheel_x', 'wheel_y', 'wheel_z'], 'JointState names '
                         'of encoders 0, 1, 2.', length=3, check=_names,
                         check_text='distinct, not empty'),
    'wheel_directions': Param('integer_array', REQUIRED, '+1/-1 per encoder: sign of the count '
                              'against the wheel angle (encoder wiring).', length=3,
                              check=_signs, check_text='each +1 or -1'),
    'counts_per_revolution': Param('integer', 4096, 'Quadrature counts (x4) per wheel '
                                   'revolution; must match the hello frame.', ge=1, le=1 << 30),
    'max_wheel_speed_rad_s': Param('double', 700.0, 'Fastest physically possible wheel speed '
                                   '(spike bound).', 'rad/s', ge=1.0, le=1e5),
    'max_wheel_accel_rad_s2': Param('double', 2000.0, 'Largest possible wheel acceleration '
                                    '(spike bound); 0 disables the acceleration test.',
                                    'rad/s^2', ge=0.0, le=1e7),
    'encoder_margin_counts': Param('integer', 4, 'Tolerance added to the spike bounds.',
                                   'counts', ge=0, le=1 << 20),
    'velocity_window_s': Param('double', 0.02, 'Wheel speed = count difference over at least '
                               'this MCU time.', 's', ge=0.0, le=1.0),
    'gyro_bias_at_startup': Param('bool', True, 'Estimate the gyro bias after the first hello; '
                                  'imu/data_raw is held back during the window.'),
    'gyro_bias_window_s': Param('double', 1.0, 'Duration of the at-rest gyro bias estimate '
                                '(start-up and service).', 's', ge=0.05, le=60.0),
    'gyro_bias_max_std_rad_s': Param('double', 0.015, 'Refuse the bias estimate above this '
                                     'gyro std (moving).', 'rad/s', ge=1e-6, le=1.0),
    'hello_timeout_s': Param('double', 3.0, 'ERROR if no hello frame this long after opening '
                             'the port.', 's', ge=0.1, le=60.0, settable=True),
    'link_timeout_s': Param('double', 0.5, 'ERROR if no valid frame for this long while '
                            'streaming.', 's', ge=0.01, le=60.0, settable=True),
    'reconnect_backoff_initial_s': Param('double', 0.2, 'First retry delay after a failed '
                                         'open.', 's', ge=0.01, le=60.0),
    'reconnect_backoff_max_s': Param('double', 2.0, 'Longest retry delay (doubling back-off); '
                                     '>= reconnect_backoff_initial_s.', 's', ge=0.01, le=600.0),
    'diagnostics_period_s': Param('double', 1.0, 'Period of /diagnostics.', 's', ge=0.05,
                                  le=60.0),
    'stuck_samples': Param('integer', 200, 'WARN when a sensor repeats identical registers this '
                           'many samples.', 'samples', ge=2, le=1 << 30, settable=True),
})


def cross_check(values):
    """The rules across parameters: None, or a ConfigError whose message starts with the
    parameter's name.
    """
    if values['reconnect_backoff_max_s'] < values['reconnect_backoff_initial_s']:
        raise ConfigError(f'reconnect_backoff_max_s: {values["reconnect_backoff_max_s"]:g} s is '
                          f'below reconnect_backoff_initial_s = '
                          f'{values["reconnect_backoff_initial_s"]:g} s (rule: '
                          f'reconnect_backoff_max_s >= reconnect_backoff_initial_s)')
