"""External disturbance torques on the body, in body axes [N m].

Each disturbance is a callable object ``torque(t_s, q) -> (tx, ty, tz)`` of the time and the
attitude (the gravity torque of a centre-of-mass offset depends on the attitude), evaluated at
the RK4 stage times (docs/model.md, section Discrete implementation). For the compiled
integrator each one also says how it splits (:meth:`split`): a time-only torque
``f(ts) -> (len(ts), 3) array`` evaluated for an array of times at once, plus the first moment
``M = m g r_cm`` (N m) of a centre-of-mass offset, whose torque ``A(q) e_z x M`` the kernel
evaluates at each stage attitude. A user-defined disturbance without ``split`` still works (on
the slower generic integrator).
"""
import math

import numpy as np

G0 = 9.80665  # standard gravity, m/s^2
_ZERO3 = (0.0, 0.0, 0.0)


class NoTorque:
    """Zero disturbance."""

    def __call__(self, t, q):
        """Return (0, 0, 0) N m."""
        return _ZERO3

    def split(self):
        """(time-only torque of an array of times, gravity first moment)."""
        return _zeros_at, np.zeros(3)


def _zeros_at(ts):
    return np.zeros((len(ts), 3))


class HarmonicTorque:
    """tau_i(t) = a_i cos(w t + phase_i), body axes.

    The paper's section-6 torque, ``[0.03 cos 0.03t, 0.03 sin 0.03t, -0.03 cos 0.03t]`` N m, is
    ``amplitude_Nm=(0.03, 0.03, -0.03)``, ``frequency_rad_s=0.03``, ``phase_rad=(0, -pi/2, 0)``.
    """

    def __init__(self, amplitude_Nm, frequency_rad_s, phase_rad=(0.0, 0.0, 0.0)):
        self.a = tuple(float(v) for v in amplitude_Nm)
        self.w = float(frequency_rad_s)
        self.phase = tuple(float(v) for v in phase_rad)

    def at(self, t):
        """Torque at time t (s), N m."""
        a, w, p = self.a, self.w, self.phase
        return (a[0] * math.cos(w * t + p[0]), a[1] * math.cos(w * t + p[1]),
                a[2] * math.cos(w * t + p[2]))

    def __call__(self, t, q):
        """Torque at time t (s), N m (independent of the attitude)."""
        return self.at(t)

    def at_times(self, ts):
        """Torques at an array of times (s), shape (len(ts), 3), N m."""
        x = self.w * np.asarray(ts)[:, None] + np.array(self.phase)
        return np.array(self.a) * np.cos(x)

    def split(self):
        """(time-only torque of an array of times, gravity first moment)."""
        return self.at_times, np.zeros(3)


class ConstantTorque:
    """A constant body-axis torque (for example a residual air-bearing torque), N m."""

    def __init__(self, torque_Nm):
        self.tau = tuple(float(v) for v in torque_Nm)

    def __call__(self, t, q):
        """Return the constant torque, N m."""
        return self.tau

    def split(self):
        """(time-only torque of an array of times, gravity first moment)."""
        tau = np.array(self.tau)
        return (lambda ts: np.tile(tau, (len(ts), 1))), np.zeros(3)


class GravityOffsetTorque:
    """Gravity torque of a centre-of-mass offset from the air-bearing's centre of rotation.

    ``tau = r_cm x (m g_B)`` with ``g_B = A(q) (0, 0, -g)``: gravity points along -z of the lab
    frame (z up) and ``r_cm`` (m) is fixed in the body. This is the pendulum torque that makes an
    unbalanced air-bearing table swing; it is the dominant disturbance of real testbeds.
    """

    def __init__(self, mass_kg, r_cm_m, g_m_s2=G0):
        self.m = float(mass_kg)
        self.r = tuple(float(v) for v in r_cm_m)
        self.g = float(g_m_s2)

    def __call__(self, t, q):
        """Torque at attitude q, N m (body axes)."""
        w, x, y, z = q
        # Third column of A(q) (A maps lab -> body) times -m g.
        s = -self.m * self.g
        gx = s * 2.0 * (x * z - w * y)
        gy = s * 2.0 * (y * z + w * x)
        gz = s * (w * w - x * x - y * y + z * z)
        rx, ry, rz = self.r
        return (ry * gz - rz * gy, rz * gx - rx * gz, rx * gy - ry * gx)

    def split(self):
        """(no time-only torque, first moment m g r_cm in N m)."""
        return _zeros_at, self.m * self.g * np.array(self.r)


class SumOfTorques:
    """Sum of several disturbances."""

    def __init__(self, parts):
        self.parts = list(parts)

    def __call__(self, t, q):
        """Return the summed torque, N m."""
        tx = ty = tz = 0.0
        for part in self.parts:
            a, b, c = part(t, q)
            tx += a
            ty += b
            tz += c
        return (tx, ty, tz)

    def split(self):
        """Split of the sum, or None if a part cannot be split."""
        if not all(hasattr(p, 'split') for p in self.parts):
            return None
        splits = [p.split() for p in self.parts]
        funcs = [f for f, _ in splits]
        M = sum((m for _, m in splits), np.zeros(3))

        def time_part(ts):
            return sum(f(ts) for f in funcs)
        return time_part, M
