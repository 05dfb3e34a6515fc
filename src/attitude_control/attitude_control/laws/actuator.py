"""Motor-model inversion: the body torque a law wants -> armature voltage (corrected Eq. 35).

The wheel torque is ``u = -T_body`` (erratum E9: Eq. 33 defines u as the torque on the *wheel*).
With ``u = c_e e_a - c_d Omega`` (L_a = 0; docs/model.md, section Motor dynamics)::

    e_a = (T_m / (K_G J_w)) [ (J_w / T_m) Omega - T_body ]

then clipped to +-e_max. ``damping='absolute'`` uses Omega + omega as the paper's Eq. 31 does.
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .sliding_law import clip, motor_voltage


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
    def coefficients(self):
        """(T_m / (K_G J_w) in V/(N m), J_w / T_m in N m s/rad), each a 3-tuple of floats."""
        J_w = np.asarray(self.J_w, dtype=float)
        T_m = np.asarray(self.T_m, dtype=float)
        volts_per_Nm = T_m / (np.asarray(self.K_G, dtype=float) * J_w)
        return (tuple(np.broadcast_to(volts_per_Nm, 3).tolist()),
                tuple(np.broadcast_to(J_w / T_m, 3).tolist()))

    def voltage(self, T_body, Omega, omega):
        """Unclipped voltages (V) that make the wheels apply T_body (N m) to the body
        (:func:`.sliding_law.motor_voltage`).
        """
        volts_per_Nm, c_d = self.coefficients
        return np.array(motor_voltage(_floats(T_body), _floats(Omega), _floats(omega),
                                      volts_per_Nm, c_d, self.damping == 'absolute'))

    def clip(self, e_a):
        """(clipped voltages, boolean mask of the clipped channels) (:func:`.sliding_law.clip`)."""
        clipped, saturated = clip(_floats(e_a), float(self.e_max))
        return np.array(clipped), np.array(saturated)


def _floats(v):
    return tuple(np.asarray(v, dtype=float).tolist())
