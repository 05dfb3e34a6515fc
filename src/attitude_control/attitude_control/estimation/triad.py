"""TRIAD attitude determination (Black 1964; Shuster and Oh 1981) in the paper's convention.

Given two non-parallel vectors measured in body axes (``b1`` primary, ``b2`` secondary) and the
same two vectors in lab axes (``r1``, ``r2``), TRIAD builds the orthonormal triads
``t1 = v1/|v1|, t2 = (v1 x v2)/|v1 x v2|, t3 = t1 x t2`` in both frames and returns the attitude
matrix ``A = [t1b t2b t3b] [t1r t2r t3r]^T`` that maps lab components to body components
(``A r1 = b1`` exactly, ``A r2`` along ``b2`` up to the component normal to ``b1``). The primary
vector is the one trusted most (the accelerometer's gravity direction here).
"""
import math

import numpy as np

from testbed_common import quaternion as qa

MIN_SIN_ANGLE = 0.05  # |sin| of the angle between the two vectors below which TRIAD is refused


def _triad_frame(v1, v2):
    n1 = float(np.linalg.norm(v1))
    t1 = v1 / n1
    c = np.cross(t1, v2 / float(np.linalg.norm(v2)))
    nc = float(np.linalg.norm(c))
    if not nc > MIN_SIN_ANGLE:
        return None
    t2 = c / nc
    return np.column_stack((t1, t2, np.cross(t1, t2)))


def triad_matrix(b1, b2, r1, r2):
    """Attitude matrix A (lab -> body) from body vectors b1, b2 and lab vectors r1, r2.

    Returns None when either pair is (nearly) parallel, zero or not finite.
    """
    vecs = [np.asarray(v, dtype=float).reshape(3) for v in (b1, b2, r1, r2)]
    for v in vecs:
        n = float(np.linalg.norm(v))
        if not (math.isfinite(n) and n > 0.0):
            return None
    mb = _triad_frame(vecs[0], vecs[1])
    mr = _triad_frame(vecs[2], vecs[3])
    if mb is None or mr is None:
        return None
    return mb @ mr.T


def matrix_to_quaternion(A):
    """Paper quaternion (scalar first, w >= 0) of an attitude matrix A (lab -> body).

    Uses scipy on R = A^T (active body -> lab), via :func:`quaternion.from_rotation`.
    """
    from scipy.spatial.transform import Rotation
    return qa.from_rotation(Rotation.from_matrix(np.asarray(A).T))


def triad(b1, b2, r1, r2):
    """Paper quaternion q with A(q) r1 = b1 (TRIAD), or None if the geometry is degenerate."""
    A = triad_matrix(b1, b2, r1, r2)
    return None if A is None else matrix_to_quaternion(A)
