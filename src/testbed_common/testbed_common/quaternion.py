"""Quaternion algebra exactly as the paper defines it (Props. 1-8, Eqs. 3-9).

Conventions (docs/model.md, section Conventions):

* ``q = [w, x, y, z]`` (scalar first), a numpy array of shape (4,).
* Product (Eq. 4, the Shuster/JPL product, note the *minus* cross term)::

      q1 (x) q2 = [w1 w2 - r1.r2,  w1 r2 + w2 r1 - r1 x r2]

* ``A(q)`` is the attitude matrix mapping inertial (lab) components to body components,
  ``v_B = A(q) v_I``; with this product ``A(q1 (x) q2) = A(q1) A(q2)``.
* Kinematics (Eq. 7): ``q_dot = 1/2 omega_bar (x) q`` with ``omega`` the body rate in body axes.
* ROS / scipy: the same four numbers reordered to ``[x, y, z, w]`` are the Hamilton quaternion
  of the active body -> lab rotation, ``R = A(q)^T``; that is what ``geometry_msgs/Quaternion``
  carries as the orientation of the body in the lab frame (REP-103). See :func:`to_xyzw`.
* Euler angles: 3-2-1 (yaw psi about z, then pitch theta about y, then roll phi about x),
  ``q(psi, theta, phi) = q_x(phi) (x) q_y(theta) (x) q_z(psi)``; equal to scipy's
  ``Rotation.from_euler('ZYX', [psi, theta, phi])``.
"""
import math

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _floats(v):
    """Components as Python floats: arithmetic on numpy scalars is several times slower than on
    floats, and these functions run every control period.
    """
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


def skew(a):
    """Cross-product matrix [a x] of Eq. 2, so that ``skew(a) @ b == a x b``."""
    return np.array([[0.0, -a[2], a[1]],
                     [a[2], 0.0, -a[0]],
                     [-a[1], a[0], 0.0]])


def cross(a, b):
    """a x b for 3-vectors (numpy's np.cross has a large per-call overhead on small vectors)."""
    a0, a1, a2 = _floats(a)
    b0, b1, b2 = _floats(b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def qmul(q1, q2):
    """Paper product q1 (x) q2 (Prop. 2, Eq. 4)."""
    w1, x1, y1, z1 = _floats(q1)
    w2, x2, y2, z2 = _floats(q2)
    # r1 x r2 = (y1 z2 - z1 y2, z1 x2 - x1 z2, x1 y2 - y1 x2), subtracted.
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + w2 * x1 - (y1 * z2 - z1 * y2),
        w1 * y2 + w2 * y1 - (z1 * x2 - x1 * z2),
        w1 * z2 + w2 * z1 - (x1 * y2 - y1 * x2),
    ])


def M(q):
    """Left matrix form [q]_M of Eq. 4: ``q (x) p == M(q) @ p``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z],
                     [x, w, z, -y],
                     [y, -z, w, x],
                     [z, y, -x, w]])


def N(q):
    """Right matrix form [q]_N of Eq. 4: ``p (x) q == N(q) @ p``.

    Erratum E1: the printed (4,4) entry w1 must be w (= w2 of the product).
    """
    w, x, y, z = q
    return np.array([[w, -x, -y, -z],
                     [x, w, -z, y],
                     [y, z, w, -x],
                     [z, -y, x, w]])


def conj(q):
    """Conjugate [w, -r]; for a unit quaternion this is the inverse of Prop. 4 (Eq. 5)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def inv(q):
    """Inverse q^-1 with q (x) q^-1 = i for any non-zero q (Eq. 5 for unit q)."""
    return conj(q) / float(np.dot(q, q))


def vec(v):
    """Quaternion form v_bar = [0, v] of a 3-vector (Prop. 5, Eq. 6)."""
    return np.array([0.0, v[0], v[1], v[2]])


def mat(K):
    """Quaternion form K_bar = blockdiag(1, K) of a 3x3 matrix (Prop. 5, Eq. 6)."""
    out = np.eye(4)
    out[1:, 1:] = K
    return out


def normalize(q):
    """Unit quaternion in the direction of q; raises ValueError for a zero or non-finite q."""
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f'cannot normalise quaternion {q!r}')
    return np.asarray(q, dtype=float) / n


def derivative(q, omega):
    """Kinematics q_dot = 1/2 omega_bar (x) q (Prop. 6, Eq. 7), omega in rad/s, body axes."""
    return 0.5 * qmul(vec(omega), q)


def attitude_matrix(q):
    """A(q): lab -> body components, ``A = (w^2 - r.r) I + 2 r r^T - 2 w [r x]``."""
    w, x, y, z = _floats(q)
    d = w * w - x * x - y * y - z * z
    return np.array([[d + 2.0 * x * x, 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)],
                     [2.0 * (x * y - w * z), d + 2.0 * y * y, 2.0 * (y * z + w * x)],
                     [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), d + 2.0 * z * z]])


def rotate_to_body(q, v_lab):
    """Body components of a vector given in lab components: ``A(q) v``."""
    return attitude_matrix(q) @ v_lab


def axis_angle(axis, angle):
    """Quaternion [cos(a/2), e sin(a/2)] of a rotation by ``angle`` (rad) about unit ``axis``."""
    e = np.asarray(axis, dtype=float)
    e = e / np.linalg.norm(e)
    return np.concatenate(([math.cos(0.5 * angle)], math.sin(0.5 * angle) * e))


def from_euler_321(yaw, pitch, roll):
    """q(psi, theta, phi) = q_x(phi) (x) q_y(theta) (x) q_z(psi), angles in rad."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def to_euler_321(q):
    """(yaw, pitch, roll) in rad of a unit quaternion; pitch in [-pi/2, pi/2]."""
    w, x, y, z = _floats(q)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    s = max(-1.0, min(1.0, 2.0 * (w * y - x * z)))
    pitch = math.asin(s)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw, pitch, roll


def error_angle(dq):
    """Rotation angle (rad) of an error quaternion: 2 atan2(|eps|, |eta|), in [0, pi]."""
    w, x, y, z = _floats(dq)
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


# --- conversions: the one place where the paper's order meets ROS and scipy -----------------

def to_xyzw(q):
    """ROS ``geometry_msgs/Quaternion`` (x, y, z, w) of the body orientation in the lab frame.

    The paper's q (scalar first, A(q) lab -> body) and the Hamilton quaternion of the active
    body -> lab rotation are the same four numbers, so this only reorders them.
    """
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def from_xyzw(x, y, z, w):
    """Inverse of :func:`to_xyzw`."""
    return np.array([w, x, y, z], dtype=float)


def to_rotation(q):
    """scipy ``Rotation`` R = A(q)^T (active body -> lab)."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(list(to_xyzw(q)))


def from_rotation(rotation):
    """Paper quaternion of a scipy ``Rotation`` (active body -> lab), scalar >= 0."""
    x, y, z, w = rotation.as_quat()
    q = from_xyzw(x, y, z, w)
    return q if q[0] >= 0.0 else -q
