"""The sliding-mode law's per-period computation, compiled with numba.

One call of :func:`sliding_mode_step` does what :meth:`.SlidingModeController._compute_python`
does term by term (tracking error, equivalent acceleration 'exact' or 'paper', the torque of the
law, the motor-model inversion and the clip, the regressor and the estimators' forward-Euler
update with their safeguards), on float64 arrays, and returns every number in one array (layout
``OUT_*`` below). Interpreted Python costs ~15-30 us per period for this; compiled, ~1 us plus
the call (bench/bench_law_kernel.py). numba caches the compiled code on disk (``cache=True``),
so only the first run on a machine pays the compilation (a few seconds).

Bit for bit: the Python path keeps its 3x3 matrix-vector products and ``Y^T s`` in numpy, whose
BLAS (OpenBLAS) evaluates them with fused multiply-adds in a kernel-specific order. The kernel
evaluates the same products in the order of one of the patterns below (``MATVEC_*``), chosen by
:func:`blas_modes`, which probes numpy on this machine once; every other operation is the same
IEEE operation in the same order (numba does not contract to FMA without fastmath). If numpy's
products match none of the patterns, :func:`blas_modes` returns None and the law keeps the
Python path.
"""
import math

import numba
from numba import types
from numba.extending import intrinsic
import numpy as np

try:                                   # llvmlite ships with numba
    from llvmlite import ir
except ImportError:                    # pragma: no cover
    ir = None

#: Output layout of :func:`sliding_mode_step`.
OUT_E_A, OUT_T_BODY, OUT_S, OUT_DQ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 13)
OUT_ANGLE, OUT_SATURATED, OUT_ADAPTING = 13, slice(14, 17), 17
OUT_A_HAT, OUT_TAU_HAT, OUT_J_HAT, OUT_Y = (slice(18, 24), slice(24, 27), slice(27, 36),
                                            slice(36, 54))
N_OUT = 54

#: Layout of the configuration vector (:func:`pack_config`).
C_LAM, C_PHI, C_SGN, C_PAPER = 0, 1, 2, 3
C_JW, C_K, C_P, C_VOLTS, C_CD = (slice(4, 7), slice(7, 10), slice(10, 13), slice(13, 16),
                                 slice(16, 19))
C_EMAX, C_ABSOLUTE, C_HAS_EST, C_ADAPT_J, C_ADAPT_TAU = 19, 20, 21, 22, 23
C_DECORRELATED, C_FREEZE, C_S_GATE, C_DT = 24, 25, 26, 27
C_GAMMA, C_GAMMA1, C_EST_JW, C_FLOOR = slice(28, 34), slice(34, 37), slice(37, 40), slice(40, 43)
C_MODE33, C_MODEYT = 43, 44
N_CONFIG = 45

#: Evaluation orders of a 3x3 (C order) matrix times a 3-vector, row r, vector v.
MATVEC_PLAIN = 0          # (r0 v0 + r1 v1) + r2 v2, no FMA (numpy's own loop, generic BLAS)
MATVEC_FMA_102 = 1        # fma(r2, v2, fma(r0, v0, r1 v1)): OpenBLAS dgemv_t, Haswell+
#: Evaluation orders of Y^T s (Y 3x6 in C order, so Y^T is F order), column j of Y, s.
YT_PLAIN = 0              # (y0 s0 + y1 s1) + y2 s2, no FMA
YT_FMA_BLOCK4 = 1         # rows 0-3: fma(y0, s0, y1 s1) + y2 s2; rows 4, 5:
#                           fma(y2, s2, fma(y1, s1, y0 s0)): OpenBLAS dgemv_n, Haswell+


if ir is not None:
    @intrinsic
    def _fma(typingctx, a, b, c):
        """a b + c with one rounding (llvm.fma.f64)."""
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):
            d = ir.DoubleType()
            fn = builder.module.declare_intrinsic('llvm.fma', [d], ir.FunctionType(d, [d] * 3))
            return builder.call(fn, args)
        return sig, codegen


@numba.njit(cache=True)
def _dot3(r0, r1, r2, v0, v1, v2, mode):
    if mode == MATVEC_FMA_102:
        return _fma(r2, v2, _fma(r0, v0, r1 * v1))
    return r0 * v0 + r1 * v1 + r2 * v2


@numba.njit(cache=True)
def _matvec(M, v0, v1, v2, mode):
    """M @ v of a 3x3 M as numpy's BLAS evaluates it (``mode``)."""
    return (_dot3(M[0, 0], M[0, 1], M[0, 2], v0, v1, v2, mode),
            _dot3(M[1, 0], M[1, 1], M[1, 2], v0, v1, v2, mode),
            _dot3(M[2, 0], M[2, 1], M[2, 2], v0, v1, v2, mode))


@numba.njit(cache=True)
def _yt_s(Y, s0, s1, s2, mode, out):
    """out[j] = (Y^T s)[j] as numpy's BLAS evaluates it (``mode``)."""
    for j in range(6):
        y0, y1, y2 = Y[0, j], Y[1, j], Y[2, j]
        if mode == YT_FMA_BLOCK4:
            if j < 4:
                out[j] = _fma(y0, s0, y1 * s1) + y2 * s2
            else:
                out[j] = _fma(y2, s2, _fma(y1, s1, y0 * s0))
        else:
            out[j] = y0 * s0 + y1 * s1 + y2 * s2


@numba.njit(cache=True)
def probe_matvec(M, v, mode):
    """M @ v in ``mode`` (for :func:`blas_modes` and the tests)."""
    a, b, c = _matvec(M, v[0], v[1], v[2], mode)
    return np.array([a, b, c])


@numba.njit(cache=True)
def probe_yt_s(Y, s, mode):
    """Y^T s in ``mode`` (for :func:`blas_modes` and the tests)."""
    out = np.empty(6)
    _yt_s(Y, s[0], s[1], s[2], mode, out)
    return out


_MODES = []


def blas_modes():
    """(mode of 3x3 @ v, mode of Y^T s) that reproduce numpy's products on this machine bit
    for bit, or None when no pattern does; probed once on random products."""
    if not _MODES:
        _MODES.append(_probe_modes())
    return _MODES[0]


def warm_up():
    """Probe the BLAS modes and load (or, the first time on a machine, compile) the kernel
    now rather than in the first control period: ~0.2 s from numba's cache, a few seconds
    without. Returns the modes (None: the kernel is not used)."""
    if _WARM:
        return blas_modes()
    modes = blas_modes()
    if modes is not None:
        z3, z4 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        c = np.zeros(N_CONFIG)
        c[C_MODE33], c[C_MODEYT] = modes
        c[C_HAS_EST], c[C_ADAPT_J], c[C_ADAPT_TAU], c[C_S_GATE], c[C_PHI] = 1.0, 1.0, 1.0, 1.0, 1.0
        sliding_mode_step(z4, z3, z3, z4, z3, z3, np.eye(3), z3, np.zeros(6),
                          np.zeros((3, 6)), False, c)
    _WARM.append(True)
    return modes


_WARM = []


def _probe_modes():
    rng = np.random.default_rng(12345)
    n = 64
    mats = [rng.standard_normal((3, 3)) * 10.0 ** rng.integers(-3, 4) for _ in range(n)]
    vecs = [rng.standard_normal(3) * 10.0 ** rng.integers(-3, 4) for _ in range(n)]
    regs = [np.array(rng.standard_normal((3, 6)).tolist()) for _ in range(n)]
    found = []
    for probe, args in ((probe_matvec, list(zip(mats, vecs))),
                        (probe_yt_s, list(zip(regs, vecs)))):
        for mode in (1, 0):
            if all(np.array_equal(probe(A, v, mode), (A.T if A.shape[1] == 6 else A) @ v)
                   for A, v in args):
                found.append(mode)
                break
        else:
            return None
    return tuple(found)


@numba.njit(cache=True)
def _qmul(w1, x1, y1, z1, w2, x2, y2, z2):
    """Paper product, :func:`attitude_control.quaternion.qmul` term by term."""
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + w2 * x1 - (y1 * z2 - z1 * y2),
            w1 * y2 + w2 * y1 - (z1 * x2 - x1 * z2),
            w1 * z2 + w2 * z1 - (x1 * y2 - y1 * x2))


@numba.njit(cache=True)
def _omega_dot_eq_paper(q, omega, q_d, omega_d, omega_dot_d, lam):
    """:func:`attitude_control.error_kinematics.omega_dot_eq_paper`, the same operations."""
    dw, dx, dy, dz = _qmul(q[0], q[1], q[2], q[3], q_d[0], -q_d[1], -q_d[2], -q_d[3])
    o0, o1, o2 = omega[0], omega[1], omega[2]
    d0, d1, d2 = omega_d[0], omega_d[1], omega_d[2]
    a0, a1, a2, a3 = _qmul(0.0, o0, o1, o2, dw, dx, dy, dz)
    b0, b1, b2, b3 = _qmul(dw, dx, dy, dz, 0.0, d0, d1, d2)
    p0, p1, p2, p3 = 0.5 * (a0 - b0), 0.5 * (a1 - b1), 0.5 * (a2 - b2), 0.5 * (a3 - b3)
    u0, u1, u2, u3 = _qmul(0.0, o0, o1, o2, p0, p1, p2, p3)
    v0, v1, v2, v3 = _qmul(p0, p1, p2, p3, 0.0, d0, d1, d2)
    x0, x1, x2, x3 = _qmul(dw, dx, dy, dz, 0.0, omega_dot_d[0], omega_dot_d[1], omega_dot_d[2])
    y0, y1, y2, y3 = _qmul(-lam, 0.0, 0.0, 0.0, p0, p1, p2, p3)
    c0, c1, c2, c3 = (-u0 + v0 + x0 + y0, -u1 + v1 + x1 + y1, -u2 + v2 + x2 + y2,
                      -u3 + v3 + x3 + y3)
    _, e0, e1, e2 = _qmul(c0, c1, c2, c3, dw, -dx, -dy, -dz)
    return e0, e1, e2


@numba.njit(cache=True)
def _clamp(v, lo, hi):
    """Python's ``min(max(v, lo), hi)`` (NaN passes through, as there)."""
    m = lo if lo > v else v
    return hi if hi < m else m


@numba.njit(cache=True)
def sliding_mode_step(q, omega, Omega, q_d, omega_d, omega_dot_d, J_hat, tau_hat, a_hat,
                      Y_prev, has_Y_prev, c):
    """One period of :class:`.SlidingModeController` (see the module docstring).

    Args:
        q, omega, Omega: measurement (4,), (3,), (3,).
        q_d, omega_d, omega_dot_d: reference (4,), (3,), (3,).
        J_hat (3, 3), tau_hat (3,), a_hat (6,): the current estimates.
        Y_prev (3, 6), has_Y_prev: the previous period's regressor (decorrelated option).
        c: configuration vector (:func:`pack_config`).

    Returns:
        (float64 array (N_OUT,) in the OUT_* layout, bool array (3,) of the clipped channels);
        the new estimates are meaningful only where OUT_ADAPTING is 1 (a_hat, J_hat if inertia
        is adapted, tau_hat if the disturbance is).
    """
    out = np.empty(N_OUT)
    saturated = np.empty(3, np.bool_)
    lam = c[C_LAM]
    mode33 = int(c[C_MODE33])
    # --- tracking error (error_kinematics.tracking_error_floats)
    w1, x1, y1, z1 = q[0], q[1], q[2], q[3]
    w2, x2, y2, z2 = q_d[0], -q_d[1], -q_d[2], -q_d[3]
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + w2 * x1 - (y1 * z2 - z1 * y2)
    y = w1 * y2 + w2 * y1 - (z1 * x2 - x1 * z2)
    z = w1 * z2 + w2 * z1 - (x1 * y2 - y1 * x2)
    sigma = 1.0 if w >= 0.0 else -1.0
    d = w * w - x * x - y * y - z * z
    A = np.empty((3, 3))
    A[0, 0] = d + 2.0 * x * x
    A[0, 1] = 2.0 * (x * y + w * z)
    A[0, 2] = 2.0 * (x * z - w * y)
    A[1, 0] = 2.0 * (x * y - w * z)
    A[1, 1] = d + 2.0 * y * y
    A[1, 2] = 2.0 * (y * z + w * x)
    A[2, 0] = 2.0 * (x * z + w * y)
    A[2, 1] = 2.0 * (y * z - w * x)
    A[2, 2] = d + 2.0 * z * z
    b0, b1, b2 = _matvec(A, omega_d[0], omega_d[1], omega_d[2], mode33)
    o0, o1, o2 = omega[0], omega[1], omega[2]
    e0, e1, e2 = o0 - b0, o1 - b1, o2 - b2
    ls = lam * sigma
    s0, s1, s2 = e0 + ls * x, e1 + ls * y, e2 + ls * z
    if c[C_PAPER] != 0.0:
        q0, q1, q2 = _omega_dot_eq_paper(q, omega, q_d, omega_d, omega_dot_d, lam)
    else:
        a0, a1, a2 = _matvec(A, omega_dot_d[0], omega_dot_d[1], omega_dot_d[2], mode33)
        f0 = a0 - (e1 * b2 - e2 * b1)
        f1 = a1 - (e2 * b0 - e0 * b2)
        f2 = a2 - (e0 * b1 - e1 * b0)
        cc = 0.5 * lam * sigma
        q0 = f0 - cc * (w * e0 - (e1 * z - e2 * y))
        q1 = f1 - cc * (w * e1 - (e2 * x - e0 * z))
        q2 = f2 - cc * (w * e2 - (e0 * y - e1 * x))
    # --- the law (sliding_mode.SlidingModeController._compute_python)
    W0, W1, W2 = Omega[0], Omega[1], Omega[2]
    h0, h1, h2 = _matvec(J_hat, o0, o1, o2, mode33)
    H0, H1, H2 = h0 + c[4] * W0, h1 + c[5] * W1, h2 + c[6] * W2
    Jb = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Jb[i, j] = J_hat[i, j] - (c[4 + i] if i == j else 0.0)
    m0, m1, m2 = _matvec(Jb, q0, q1, q2, mode33)
    if c[C_SGN] != 0.0:
        x0 = 1.0 if s0 >= 0.0 else -1.0
        x1 = 1.0 if s1 >= 0.0 else -1.0
        x2 = 1.0 if s2 >= 0.0 else -1.0
    else:
        phi = c[C_PHI]
        x0 = _clamp(s0 / phi, -1.0, 1.0)
        x1 = _clamp(s1 / phi, -1.0, 1.0)
        x2 = _clamp(s2 / phi, -1.0, 1.0)
    T0 = -(H1 * o2 - H2 * o1) + m0 - c[7] * s0 - c[10] * x0 - tau_hat[0]
    T1 = -(H2 * o0 - H0 * o2) + m1 - c[8] * s1 - c[11] * x1 - tau_hat[1]
    T2 = -(H0 * o1 - H1 * o0) + m2 - c[9] * s2 - c[12] * x2 - tau_hat[2]
    # --- actuator.voltage_floats, clip_floats
    if c[C_ABSOLUTE] != 0.0:
        W0, W1, W2 = W0 + o0, W1 + o1, W2 + o2
    r0 = c[13] * (c[16] * W0 - T0)
    r1 = c[14] * (c[17] * W1 - T1)
    r2 = c[15] * (c[18] * W2 - T2)
    e_max = c[C_EMAX]
    lo = -e_max
    v0, v1, v2 = _clamp(r0, lo, e_max), _clamp(r1, lo, e_max), _clamp(r2, lo, e_max)
    sat0, sat1, sat2 = v0 != r0, v1 != r1, v2 != r2
    out[0], out[1], out[2] = v0, v1, v2
    out[3], out[4], out[5] = T0, T1, T2
    out[6], out[7], out[8] = s0, s1, s2
    out[9], out[10], out[11], out[12] = w, x, y, z
    out[13] = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))
    out[14] = 1.0 if sat0 else 0.0
    out[15] = 1.0 if sat1 else 0.0
    out[16] = 1.0 if sat2 else 0.0
    saturated[0], saturated[1], saturated[2] = sat0, sat1, sat2
    out[17] = 0.0
    if c[C_HAS_EST] == 0.0:
        return out, saturated
    # --- adaptation.regressor, Estimators.update_checked
    Y = out[36:54].reshape((3, 6))
    Y[0, 0], Y[0, 1], Y[0, 2] = -q0, o2 * o0 - q1, -o1 * o0 - q2
    Y[0, 3], Y[0, 4], Y[0, 5] = o2 * o1, o2 * o2 - o1 * o1, -o1 * o2
    Y[1, 0], Y[1, 1], Y[1, 2] = -o2 * o0, -o2 * o1 - q0, o0 * o0 - o2 * o2
    Y[1, 3], Y[1, 4], Y[1, 5] = -q1, o0 * o1 - q2, o0 * o2
    Y[2, 0], Y[2, 1], Y[2, 2] = o1 * o0, o1 * o1 - o0 * o0, o1 * o2 - q0
    Y[2, 3], Y[2, 4], Y[2, 5] = -o0 * o1, -o0 * o2 - q1, -q2
    Yu = Y
    if c[C_DECORRELATED] != 0.0:
        if not has_Y_prev:
            return out, saturated
        Yu = Y_prev
    if c[C_FREEZE] != 0.0 and (sat0 or sat1 or sat2):
        return out, saturated
    g = abs(s0)
    if abs(s1) > g:
        g = abs(s1)
    if abs(s2) > g:
        g = abs(s2)
    if not g <= c[C_S_GATE]:
        return out, saturated
    dt = c[C_DT]
    if c[C_ADAPT_J] != 0.0:
        yts = np.empty(6)
        _yt_s(Yu, s0, s1, s2, int(c[C_MODEYT]), yts)
        a = out[18:24]
        for j in range(6):
            a[j] = a_hat[j] + dt * c[28 + j] * yts[j]
        for axis in range(3):
            i = 0 if axis == 0 else (3 if axis == 1 else 5)
            jw = c[37 + axis]
            floor = c[40 + axis]
            v = a[i] - jw
            a[i] = (floor if floor > v else v) + jw
        J = out[27:36]
        J[0], J[1], J[2] = a[0], a[1], a[2]
        J[3], J[4], J[5] = a[1], a[3], a[4]
        J[6], J[7], J[8] = a[2], a[4], a[5]
    if c[C_ADAPT_TAU] != 0.0:
        out[24] = tau_hat[0] + dt * c[34] * s0
        out[25] = tau_hat[1] + dt * c[35] * s1
        out[26] = tau_hat[2] + dt * c[36] * s2
    out[17] = 1.0
    return out, saturated


def pack_config(law, modes):
    """Configuration vector of a :class:`.SlidingModeController` as ``compute`` would use it
    now (gains, actuator, estimator parameters); ``modes`` from :func:`blas_modes`."""
    g = law.gains
    c = np.zeros(N_CONFIG)
    c[C_LAM] = g.lam
    c[C_PHI] = g.phi
    c[C_SGN] = g.switching == 'sgn'
    c[C_PAPER] = g.equivalent_acceleration == 'paper'
    (Jw, K, P) = law._vectors
    c[C_JW], c[C_K], c[C_P] = Jw, K, P
    volts_per_Nm, c_d, e_max, absolute = law.actuator._coefficient_floats
    c[C_VOLTS], c[C_CD], c[C_EMAX], c[C_ABSOLUTE] = volts_per_Nm, c_d, e_max, absolute
    est = law.estimators
    if est is not None:
        p = est.params
        Gamma, Gamma1, J_w, floor = est._gains()
        c[C_HAS_EST] = 1.0
        c[C_ADAPT_J] = bool(est.adapt_inertia)
        c[C_ADAPT_TAU] = bool(est.adapt_disturbance)
        c[C_DECORRELATED] = bool(p.decorrelated_regressor)
        c[C_FREEZE] = bool(p.freeze_on_saturation)
        c[C_S_GATE] = p.s_gate
        c[C_DT] = law.period_s
        c[C_GAMMA], c[C_GAMMA1], c[C_EST_JW], c[C_FLOOR] = Gamma, Gamma1, J_w, floor
    c[C_MODE33], c[C_MODEYT] = modes
    return c
