"""Motor-model inversion: the body torque a law wants -> armature voltage (corrected Eq. 35).

The wheel torque is ``u = -T_body`` (erratum E9: Eq. 33 defines u as the torque on the *wheel*).
With ``u = c_e e_a - c_d Omega`` (L_a = 0, DERIVATION.md section 2)::

    e_a = (T_m / (K_G J_w)) [ (J_w / T_m) Omega - T_body ]

then clipped to +-e_max. ``damping='absolute'`` uses Omega + omega as the paper's Eq. 31 does.
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class ActuatorModel:
    """The controller's model of the wheels and motors (SI units).

    Attributes:
        J_w: axial rotor inertias, kg m^2.
        T_m: motor time constants, s.
        K_G: motor gains, rad/(s V).
        e_max: voltage limit, V.
        damping: 'relative' or 'absolute' (see module docstring).
    """

    J_w: np.ndarray
    T_m: np.ndarray
    K_G: np.ndarray
    e_max: float
    damping: str = 'relative'

    @cached_property
    def _coefficients(self):
        J_w = np.asarray(self.J_w, dtype=float)
        T_m = np.asarray(self.T_m, dtype=float)
        return T_m / (np.asarray(self.K_G, dtype=float) * J_w), J_w / T_m

    @cached_property
    def _coefficient_floats(self):
        volts_per_Nm, c_d = self._coefficients
        return (np.broadcast_to(volts_per_Nm, 3).tolist(), np.broadcast_to(c_d, 3).tolist(),
                float(self.e_max), self.damping == 'absolute')

    def voltage_floats(self, T_body, Omega, omega):
        """:meth:`voltage` on 3-tuples of Python floats; returns a 3-tuple."""
        (k0, k1, k2), (c0, c1, c2), _, absolute = self._coefficient_floats
        W0, W1, W2 = Omega
        if absolute:
            W0, W1, W2 = W0 + omega[0], W1 + omega[1], W2 + omega[2]
        return (k0 * (c0 * W0 - T_body[0]), k1 * (c1 * W1 - T_body[1]),
                k2 * (c2 * W2 - T_body[2]))

    def clip_floats(self, e_a):
        """:meth:`clip` of a 3-tuple of floats: (clipped tuple, tuple of bools)."""
        e_max = self._coefficient_floats[2]
        lo = -e_max
        c = (min(max(e_a[0], lo), e_max), min(max(e_a[1], lo), e_max),
             min(max(e_a[2], lo), e_max))
        return c, (c[0] != e_a[0], c[1] != e_a[1], c[2] != e_a[2])

    def voltage(self, T_body, Omega, omega):
        """Unclipped voltages (V) that make the wheels apply T_body (N m) to the body."""
        volts_per_Nm, c_d = self._coefficients
        W = Omega + omega if self.damping == 'absolute' else Omega
        return volts_per_Nm * (c_d * W - T_body)

    def clip(self, e_a):
        """(clipped voltages, boolean mask of the clipped channels)."""
        clipped = np.minimum(np.maximum(e_a, -self.e_max), self.e_max)
        return clipped, clipped != e_a
