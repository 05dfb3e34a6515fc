"""Reference trajectories with analytic q_d, omega_d and omega_dot_d.

Every trajectory returns a :class:`Reference` at time t: the desired attitude q_d (paper
quaternion), the desired body rate omega_d (rad/s) and its derivative omega_dot_d (rad/s^2),
both in desired-frame axes, so that ``q_d_dot = 1/2 omega_d_bar (x) q_d`` exactly. Rates and
accelerations are closed-form, never finite differences (the tests compare them with finite
differences of q_d).

Kinds:

* :class:`Hold` - regulation to a fixed attitude;
* :class:`EulerHarmonic321` - 3-2-1 Euler angles, each ``offset + a sin(w t + phase)``: the paper's
  section-6 path ``[psi, theta, phi] = [sin 0.1257t, cos 0.0785t, -sin 0.1047t]`` rad and the
  section-7 path ``[cos 0.1257t, cos 0.0785t, -cos 0.1047t]`` rad (docs/model.md, section
  Parameters);
* :class:`EigenAxisSlew` - rest-to-rest rotation about a fixed axis with a quintic (minimum-jerk)
  angle profile: zero rate and acceleration at both ends.
"""
from dataclasses import dataclass
import math

import numpy as np

from testbed_common import quaternion as Q


@dataclass
class Reference:
    """q_d (unit quaternion), omega_d (rad/s) and omega_dot_d (rad/s^2), desired-frame axes."""

    q_d: np.ndarray
    omega_d: np.ndarray
    omega_dot_d: np.ndarray


class Hold:
    """Regulation: a constant q_d with zero rate and acceleration."""

    name = 'hold'

    def __init__(self, q_d):
        self.q_d = Q.normalize(np.asarray(q_d, dtype=float))

    def reference(self, t):
        """Reference at time t (s)."""
        return Reference(self.q_d.copy(), np.zeros(3), np.zeros(3))


@dataclass(frozen=True)
class Harmonic:
    """angle(t) = offset + amplitude sin(frequency t + phase); rad, rad/s, rad."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def value(self, t):
        """Angle and its first two derivatives (rad, rad/s, rad/s^2)."""
        x = self.frequency * t + self.phase
        a, w = self.amplitude, self.frequency
        return (self.offset + a * math.sin(x), a * w * math.cos(x), -a * w * w * math.sin(x))


class EulerHarmonic321:
    """3-2-1 Euler-angle path: yaw psi(t), pitch theta(t), roll phi(t), each a :class:`Harmonic`.

    Body rates of the desired frame (docs/model.md, section Conventions)::

        p = phi_dot - psi_dot s_theta
        q = theta_dot c_phi + psi_dot s_phi c_theta
        r = -theta_dot s_phi + psi_dot c_phi c_theta

    and omega_dot_d is their exact time derivative.
    """

    name = 'euler_harmonic'

    def __init__(self, yaw, pitch, roll):
        self.yaw, self.pitch, self.roll = yaw, pitch, roll

    def angles(self, t):
        """(psi, theta, phi) at time t, rad."""
        return self.yaw.value(t)[0], self.pitch.value(t)[0], self.roll.value(t)[0]

    def reference(self, t):
        """Reference at time t (s)."""
        psi, dpsi, ddpsi = self.yaw.value(t)
        th, dth, ddth = self.pitch.value(t)
        ph, dph, ddph = self.roll.value(t)
        sth, cth = math.sin(th), math.cos(th)
        sph, cph = math.sin(ph), math.cos(ph)
        p = dph - dpsi * sth
        q = dth * cph + dpsi * sph * cth
        r = -dth * sph + dpsi * cph * cth
        dp = ddph - ddpsi * sth - dpsi * dth * cth
        dq = (ddth * cph - dth * dph * sph + ddpsi * sph * cth + dpsi * dph * cph * cth
              - dpsi * dth * sph * sth)
        dr = (-ddth * sph - dth * dph * cph + ddpsi * cph * cth - dpsi * dph * sph * cth
              - dpsi * dth * cph * sth)
        return Reference(Q.from_euler_321(psi, th, ph), np.array([p, q, r]),
                         np.array([dp, dq, dr]))


def section6_path():
    """The paper's section-6 path: [psi, theta, phi] = [sin 0.1257t, cos 0.0785t, -sin 0.1047t]."""
    half_pi = 0.5 * math.pi
    return EulerHarmonic321(Harmonic(1.0, 0.1257), Harmonic(1.0, 0.0785, half_pi),
                            Harmonic(-1.0, 0.1047))


def section7_path():
    """The section-7 path [cos 0.1257t, cos 0.0785t, -cos 0.1047t] rad (docs/model.md,
    section Parameters).
    """
    half_pi = 0.5 * math.pi
    return EulerHarmonic321(Harmonic(1.0, 0.1257, half_pi), Harmonic(1.0, 0.0785, half_pi),
                            Harmonic(-1.0, 0.1047, half_pi))


def quintic(tau):
    """Minimum-jerk profile p(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its two derivatives."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    return (t3 * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


class EigenAxisSlew:
    """Rest-to-rest eigen-axis slew from q_start to q_end over [t_start, t_start + duration].

    ``q_d(t) = q_e(theta(t)) (x) q_start`` with e, Theta the axis and angle of
    ``q_end (x) q_start^-1`` (shortest way) and ``theta = Theta p((t - t_start)/duration)``;
    hence ``omega_d = theta_dot e`` and ``omega_dot_d = theta_ddot e`` (desired-frame axes).
    """

    name = 'eigen_axis_slew'

    def __init__(self, q_start, q_end, t_start_s, duration_s):
        self.q0 = Q.normalize(np.asarray(q_start, dtype=float))
        q1 = Q.normalize(np.asarray(q_end, dtype=float))
        rel = Q.qmul(q1, Q.conj(self.q0))
        if rel[0] < 0.0:
            rel = -rel
        sin_half = float(np.linalg.norm(rel[1:]))
        self.angle = 2.0 * math.atan2(sin_half, float(rel[0]))
        self.axis = rel[1:] / sin_half if sin_half > 1e-15 else np.array([1.0, 0.0, 0.0])
        self.t_start = float(t_start_s)
        self.duration = float(duration_s)

    def reference(self, t):
        """Reference at time t (s)."""
        p, dp, ddp = quintic((t - self.t_start) / self.duration)
        theta = self.angle * p
        rate = self.angle * dp / self.duration
        acc = self.angle * ddp / (self.duration * self.duration)
        return Reference(Q.qmul(Q.axis_angle(self.axis, theta), self.q0), rate * self.axis,
                         acc * self.axis)
