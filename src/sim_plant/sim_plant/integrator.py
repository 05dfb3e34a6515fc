"""Fixed-step RK4 with zero-order-hold inputs and sub-steps.

docs/model.md, section Discrete implementation.
"""


def rk4_zoh(rhs, x, e_a, t0, period_s, substeps, disturbance, normalize):
    """Advance the flat state ``x`` by one control period with the voltages ``e_a`` held.

    Args:
        rhs: ``rhs(x, e_a, tau) -> dx`` (lists of floats).
        x: flat state (list of floats); not modified.
        e_a: held voltages for the whole period, V.
        t0: time at the start of the period, s.
        period_s: control period, s.
        substeps: RK4 steps per period (>= 1).
        disturbance: ``disturbance(t, q) -> tau`` evaluated at the RK4 stage times.
        normalize: called on the state after each sub-step (renormalises q).

    Returns:
        The new flat state (a new list).
    """
    h = period_s / substeps
    n = len(x)
    x = list(x)
    for k in range(substeps):
        t = t0 + k * h
        k1 = rhs(x, e_a, disturbance(t, x[0:4]))
        x2 = [x[i] + 0.5 * h * k1[i] for i in range(n)]
        k2 = rhs(x2, e_a, disturbance(t + 0.5 * h, x2[0:4]))
        x3 = [x[i] + 0.5 * h * k2[i] for i in range(n)]
        k3 = rhs(x3, e_a, disturbance(t + 0.5 * h, x3[0:4]))
        x4 = [x[i] + h * k3[i] for i in range(n)]
        k4 = rhs(x4, e_a, disturbance(t + h, x4[0:4]))
        x = [x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]
        normalize(x)
    return x
