"""Baseline: the ``ahrs`` package's Madgwick MARG filter behind the MEKF's interface.

``ahrs`` (0.4.0) stores quaternions as Hamilton ``[w, x, y, z]`` of the rotation that takes
sensor-frame vectors to the earth frame (``v_E = q v_S q*``, ``Quaternion.to_DCM()`` is that
body -> earth matrix). Its MARG earth frame has z up (a resting accelerometer reads +z) and x
along the horizontal component of the magnetic field, which is the lab frame the MEKF defines at
start-up. The paper quaternion ``q`` (scalar first, ``A(q)`` lab -> body) and the Hamilton
quaternion of the active body -> lab rotation ``A(q)^T`` are the same four numbers
(``testbed_common.quaternion.to_xyzw``), so the conversion is the identity on the numbers;
:func:`paper_from_ahrs` / :func:`ahrs_from_paper` make that explicit (and fix the sign, w >= 0)
and the tests check it against scipy and ``ahrs``' own DCM.

Madgwick does not estimate the gyro bias; it is initialised here by the same TRIAD as the MEKF,
so both start from the same attitude and differ only in how they filter.
"""
import math

import numpy as np

from testbed_common import quaternion as qa
from attitude_control.estimation.triad import triad


def paper_from_ahrs(q_ahrs):
    """Paper quaternion of an ``ahrs`` (Hamilton, sensor -> earth) quaternion, w >= 0."""
    q = np.asarray(q_ahrs, dtype=float).reshape(4)
    q = qa.normalize(q)
    return q if q[0] >= 0.0 else -q


def ahrs_from_paper(q):
    """``ahrs`` quaternion [w, x, y, z] of a paper quaternion (same numbers, see module doc)."""
    return qa.normalize(np.asarray(q, dtype=float).reshape(4)).copy()


class MadgwickBaseline:
    """``ahrs.filters.Madgwick`` (MARG) with the :class:`MEKF` ``step`` interface."""

    def __init__(self, gain=0.041, gravity_m_s2=9.80665, mag_reference_lab_T=(2.2e-5, 0.0,
                                                                              -4.2e-5)):
        """Madgwick gain beta (rad/s), gravity and the lab field used only by the TRIAD start."""
        from ahrs.filters import Madgwick
        self.gain = float(gain)
        self._f = Madgwick(gain=self.gain, frequency=100.0)
        self._q_ahrs = None
        self._t = None
        self._r_m = np.asarray(mag_reference_lab_T, dtype=float)
        self.rejected = 0

    @property
    def initialised(self):
        """True once TRIAD has given the starting attitude."""
        return self._q_ahrs is not None

    @property
    def valid(self):
        """Same meaning as :attr:`MEKF.valid`."""
        return self.initialised

    @property
    def q(self):
        """Estimated attitude, paper quaternion."""
        return paper_from_ahrs(self._q_ahrs) if self._q_ahrs is not None else qa.IDENTITY.copy()

    def step(self, t_s, gyro_rad_s, accel_m_s2, mag_T=None):
        """Process one sample (the gyro drives the step; accel/mag correct it)."""
        vals = [np.asarray(v, dtype=float) for v in (gyro_rad_s, accel_m_s2)]
        if not (math.isfinite(float(t_s)) and all(np.all(np.isfinite(v)) for v in vals)):
            self.rejected += 1
            return False
        gyro, accel = vals
        if self._q_ahrs is None:
            if mag_T is None:
                return False
            q0 = triad(accel, mag_T, (0.0, 0.0, 1.0), self._r_m)
            if q0 is None:
                return False
            self._q_ahrs = ahrs_from_paper(q0)
            self._t = float(t_s)
            return True
        dt = float(t_s) - self._t
        if dt <= 0.0:
            self.rejected += 1
            return False
        self._t = float(t_s)
        if mag_T is not None and np.all(np.isfinite(mag_T)) and np.linalg.norm(mag_T) > 0.0:
            q = self._f.updateMARG(self._q_ahrs, gyr=gyro, acc=accel,
                                   mag=np.asarray(mag_T, dtype=float), dt=dt)
        else:
            q = self._f.updateIMU(self._q_ahrs, gyr=gyro, acc=accel, dt=dt)
        if np.all(np.isfinite(q)):
            self._q_ahrs = np.asarray(q, dtype=float)
        else:
            self.rejected += 1
        return True
