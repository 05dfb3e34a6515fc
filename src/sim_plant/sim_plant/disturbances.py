"""External disturbance torques on the body, in body axes [N m].

Each disturbance is a callable object ``torque(t_s, q) -> (tx, ty, tz)`` of the time and the
attitude (the gravity torque of a centre-of-mass offset depends on the attitude). They are
evaluated at the RK4 stage times (DERIVATION.md section 7). ``depends_on_attitude = False``
marks those that ignore q, so the integrator evaluates them once per stage time.
"""
import math

G0 = 9.80665  # standard gravity, m/s^2


class NoTorque:
    """Zero disturbance."""

    depends_on_attitude = False

    def __call__(self, t, q):
        """Return (0, 0, 0) N m."""
        return (0.0, 0.0, 0.0)


class HarmonicTorque:
    """tau_i(t) = a_i cos(w t + phase_i), body axes.

    The paper's section-6 torque, ``[0.03 cos 0.03t, 0.03 sin 0.03t, -0.03 cos 0.03t]`` N m, is
    ``amplitude_Nm=(0.03, 0.03, -0.03)``, ``frequency_rad_s=0.03``, ``phase_rad=(0, -pi/2, 0)``.
    """

    depends_on_attitude = False

    def __init__(self, amplitude_Nm, frequency_rad_s, phase_rad=(0.0, 0.0, 0.0)):
        self.a = tuple(float(v) for v in amplitude_Nm)
        self.w = float(frequency_rad_s)
        self.phase = tuple(float(v) for v in phase_rad)

    def __call__(self, t, q):
        """Torque at time t (s), N m."""
        a, w, p = self.a, self.w, self.phase
        return (a[0] * math.cos(w * t + p[0]), a[1] * math.cos(w * t + p[1]),
                a[2] * math.cos(w * t + p[2]))


class ConstantTorque:
    """A constant body-axis torque (for example a residual air-bearing torque), N m."""

    depends_on_attitude = False

    def __init__(self, torque_Nm):
        self.tau = tuple(float(v) for v in torque_Nm)

    def __call__(self, t, q):
        """Return the constant torque, N m."""
        return self.tau


class GravityOffsetTorque:
    """Gravity torque of a centre-of-mass offset from the air-bearing's centre of rotation.

    ``tau = r_cm x (m g_B)`` with ``g_B = A(q) (0, 0, -g)``: gravity points along -z of the lab
    frame (z up) and ``r_cm`` (m) is fixed in the body. This is the pendulum torque that makes an
    unbalanced air-bearing table swing; it is the dominant disturbance of real testbeds.
    """

    depends_on_attitude = True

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


class SumOfTorques:
    """Sum of several disturbances."""

    def __init__(self, parts):
        self.parts = list(parts)
        self.depends_on_attitude = any(getattr(p, 'depends_on_attitude', True)
                                       for p in self.parts)

    def __call__(self, t, q):
        """Return the summed torque, N m."""
        tx = ty = tz = 0.0
        for part in self.parts:
            a, b, c = part(t, q)
            tx += a
            ty += b
            tz += c
        return (tx, ty, tz)
