"""Checks on what the controller and the estimator receive, before anything reaches a control
law or a filter (pure).

Each check takes plain Python values (the node unpacks the message) and returns the checked
quantities or raises :class:`InputError`, whose message names what is wrong and whose
:attr:`~InputError.cause` is one of :data:`CAUSES` (the diagnostics count rejections by cause,
a fixed key set whatever the messages contain).

Plausibility: a finite value can still be absurd (a body rate of 1e9 rad/s from a corrupted
frame). :class:`Bounds` holds the physical limits beyond which a sample is rejected; they are
parameters of the nodes (docs/safety.md).
"""
from dataclasses import dataclass
import math

import numpy as np

#: Why an input was rejected (the diagnostics' counter names).
CAUSES = ('non_finite', 'stamp_back', 'stamp_jump', 'out_of_bounds', 'not_unit', 'frame',
          'malformed', 'undecodable')


class InputError(ValueError):
    """A message that must not be trusted; the message says why, ``cause`` is in CAUSES."""

    def __init__(self, text, cause='malformed'):
        super().__init__(text)
        assert cause in CAUSES, cause
        self.cause = cause


@dataclass(frozen=True)
class Bounds:
    """Physical plausibility limits of the inputs (SI).

    Attributes:
        omega_max_rad_s: largest accepted |body rate| component, rad/s.
        Omega_max_rad_s: largest accepted |wheel speed| component, rad/s.
        accel_max_m_s2: largest accepted |specific force| component, m/s^2.
        mag_max_T: largest accepted |magnetic field| component, T.
        stamp_jump_max_s: largest accepted step of a stamp forwards over the last accepted one
            of the same topic, s (backwards is always rejected).
    """

    omega_max_rad_s: float = 20.0
    Omega_max_rad_s: float = 2000.0
    accel_max_m_s2: float = 160.0
    mag_max_T: float = 1e-3
    stamp_jump_max_s: float = 1.0


def _finite(values, what):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise InputError(f'{what}[{i}] is not finite ({v})', 'non_finite')


def check_bound(values, limit, what, unit):
    """Every |value| <= limit, else InputError('out_of_bounds') naming the component."""
    if max(map(abs, values)) <= limit:         # (the hot path: one pass in C)
        return
    for i, v in enumerate(values):
        if abs(v) > limit:
            raise InputError(f'{what}[{i}] = {v:.6g} {unit} exceeds the plausible '
                             f'{limit:g} {unit}', 'out_of_bounds')


def check_stamp(stamp_s, last_stamp_s, topic, jump_max_s=math.inf):
    """Reject a stamp that goes back in time (equal is allowed: a re-sent message) or that jumps
    forwards by more than ``jump_max_s`` over the last accepted one (s).
    """
    if not math.isfinite(stamp_s):
        raise InputError(f'{topic}: stamp is not finite', 'non_finite')
    if last_stamp_s is None:
        return
    if stamp_s < last_stamp_s:
        raise InputError(f'{topic}: stamp {stamp_s:.9f} s goes back '
                         f'(last {last_stamp_s:.9f} s)', 'stamp_back')
    if stamp_s - last_stamp_s > jump_max_s:
        raise InputError(f'{topic}: stamp {stamp_s:.9f} s jumps {stamp_s - last_stamp_s:.6g} s '
                         f'ahead of the last ({last_stamp_s:.9f} s; at most {jump_max_s:g} s)',
                         'stamp_jump')


def check_attitude(xyzw, omega, frame_id, expected_frames, norm_tolerance,
                   omega_max_rad_s=math.inf):
    """imu/data content -> (q paper quaternion, omega rad/s).

    Args:
        xyzw: orientation (x, y, z, w) of the body in the lab frame.
        omega: angular velocity, rad/s, body axes.
        frame_id: header.frame_id of the message.
        expected_frames: accepted frame ids (empty: any).
        norm_tolerance: accepted | |q| - 1 |.
        omega_max_rad_s: plausibility bound of each body-rate component, rad/s.
    """
    _finite(xyzw, 'orientation')
    _finite(omega, 'angular_velocity')
    if expected_frames and frame_id not in expected_frames:
        raise InputError(f'frame_id {frame_id!r} is not one of {", ".join(expected_frames)}',
                         'frame')
    x, y, z, w = xyzw
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(n - 1.0) > norm_tolerance:
        raise InputError(f'orientation is not a unit quaternion (|q| = {n:.6g}, tolerance '
                         f'{norm_tolerance:g})', 'not_unit')
    check_bound(omega, omega_max_rad_s, 'angular_velocity', 'rad/s')
    return np.array([w, x, y, z]) / n, np.array(omega, dtype=float)


def check_wheels(names, velocity, wheel_names, Omega_max_rad_s=math.inf):
    """wheels/state content -> Omega (rad/s) in the order of ``wheel_names``.

    Names may come in any order; every wheel must be present exactly once and the velocity
    array must have one entry per name; each |speed| at most ``Omega_max_rad_s``.
    """
    if len(velocity) != len(names):
        raise InputError(f'{len(names)} names but {len(velocity)} velocities')
    if sorted(names) != sorted(wheel_names):
        raise InputError(f'joint names {list(names)} are not {list(wheel_names)}')
    _finite(velocity, 'velocity')
    check_bound(velocity, Omega_max_rad_s, 'velocity', 'rad/s')
    index = {n: i for i, n in enumerate(names)}
    return np.array([velocity[index[n]] for n in wheel_names], dtype=float)
