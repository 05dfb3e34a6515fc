"""Checks on what the controller receives, before anything reaches a control law (pure).

Each check takes plain Python values (the node unpacks the message) and returns the checked
quantities or raises :class:`InputError` whose message names what is wrong.
"""
import math

import numpy as np


class InputError(ValueError):
    """A message that must not be trusted; the message says why."""


def _finite(values, what):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise InputError(f'{what}[{i}] is not finite ({v})')


def check_stamp(stamp_s, last_stamp_s, topic):
    """Reject a stamp that goes back in time (equal is allowed: a re-sent message)."""
    if not math.isfinite(stamp_s):
        raise InputError(f'{topic}: stamp is not finite')
    if last_stamp_s is not None and stamp_s < last_stamp_s:
        raise InputError(f'{topic}: stamp {stamp_s:.9f} s goes back '
                         f'(last {last_stamp_s:.9f} s)')


def check_attitude(xyzw, omega, frame_id, expected_frames, norm_tolerance):
    """imu/data content -> (q paper quaternion, omega rad/s).

    Args:
        xyzw: orientation (x, y, z, w) of the body in the lab frame.
        omega: angular velocity, rad/s, body axes.
        frame_id: header.frame_id of the message.
        expected_frames: accepted frame ids (empty: any).
        norm_tolerance: accepted | |q| - 1 |.
    """
    _finite(xyzw, 'orientation')
    _finite(omega, 'angular_velocity')
    if expected_frames and frame_id not in expected_frames:
        raise InputError(f'frame_id {frame_id!r} is not one of {", ".join(expected_frames)}')
    x, y, z, w = xyzw
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(n - 1.0) > norm_tolerance:
        raise InputError(f'orientation is not a unit quaternion (|q| = {n:.6g}, tolerance '
                         f'{norm_tolerance:g})')
    return np.array([w, x, y, z]) / n, np.array(omega, dtype=float)


def check_wheels(names, velocity, wheel_names):
    """wheels/state content -> Omega (rad/s) in the order of ``wheel_names``.

    Names may come in any order; every wheel must be present exactly once and the velocity
    array must have one entry per name.
    """
    if len(velocity) != len(names):
        raise InputError(f'{len(names)} names but {len(velocity)} velocities')
    if sorted(names) != sorted(wheel_names):
        raise InputError(f'joint names {list(names)} are not {list(wheel_names)}')
    _finite(velocity, 'velocity')
    index = {n: i for i, n in enumerate(names)}
    return np.array([velocity[index[n]] for n in wheel_names], dtype=float)
