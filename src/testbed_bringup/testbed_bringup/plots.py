"""PNG plots of a run, laid out like the paper's Figs. 1-6.

Panels: Euler angles against the desired ones, Euler-angle errors, |s|, voltages, wheel speeds,
the inertia estimate J_hat and the disturbance estimate tau_hat against the true torque.
"""
import math

import numpy as np

from testbed_common import quaternion as Q
from .metrics import AXES


def _euler_deg(qs):
    out = np.array([Q.to_euler_321(q) for q in qs]) if len(qs) else np.zeros((0, 3))
    # columns (yaw, pitch, roll) -> (roll, pitch, yaw) to match the error panels
    return np.degrees(out[:, ::-1])


def plot_run(result, path, title=None, e_max_V=None):
    """Write the figure of a :class:`~testbed_bringup.run_in_process.RunResult` to ``path``
    (PNG).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    h = result.history
    t = h['t'][:, 0]
    fig, axs = plt.subplots(4, 2, figsize=(13, 13), sharex=True)
    colors = ('tab:blue', 'tab:orange', 'tab:green')
    ang, ang_d = _euler_deg(h['q']), _euler_deg(h['q_d'])
    ax = axs[0, 0]
    for i, name in enumerate(AXES):
        ax.plot(t, ang[:, i], color=colors[i], label=name)
        ax.plot(t, ang_d[:, i], color=colors[i], ls='--', lw=0.8)
    ax.set_ylabel('attitude (deg); dashed: desired')
    ax.legend(loc='upper right', fontsize=8)
    ax = axs[0, 1]
    err = np.degrees(h['euler_err'])
    for i, name in enumerate(AXES):
        ax.plot(t, err[:, i], color=colors[i], label=name)
    ax.set_ylabel('Euler-angle error (deg)')
    lim = max(0.2, 1.2 * float(np.max(np.abs(err[t >= min(20.0, t[-1])])))) if len(t) else 1
    ax.set_ylim(-lim, lim)
    ax.legend(loc='upper right', fontsize=8)
    ax = axs[1, 0]
    ax.semilogy(t, np.maximum(np.linalg.norm(h['s'], axis=1), 1e-12), color='k')
    ax.set_ylabel('|s| (rad/s)')
    ax = axs[1, 1]
    ax.plot(t, np.degrees(h['error_angle'][:, 0]), color='k')
    ax.set_yscale('log')
    ax.set_ylabel('error angle (deg)')
    ax = axs[2, 0]
    for i, name in enumerate('xyz'):
        ax.plot(t, h['e_a'][:, i], color=colors[i], label=f'wheel {name}')
    if e_max_V:
        ax.axhline(e_max_V, color='grey', ls=':')
        ax.axhline(-e_max_V, color='grey', ls=':')
    ax.set_ylabel('voltage e_a (V)')
    ax.legend(loc='upper right', fontsize=8)
    ax = axs[2, 1]
    for i, name in enumerate('xyz'):
        ax.plot(t, h['Omega'][:, i], color=colors[i], label=f'wheel {name}')
    ax.set_ylabel('wheel speed Omega (rad/s)')
    ax.legend(loc='upper right', fontsize=8)
    ax = axs[3, 0]
    labels = ('J11', 'J12', 'J13', 'J22', 'J23', 'J33')
    for i, name in enumerate(labels):
        ax.plot(t, h['J_hat'][:, i], label=name)
    ax.set_yscale('symlog', linthresh=1e-2)
    ax.set_ylabel('J_hat (kg m^2)')
    ax.legend(loc='upper right', fontsize=8, ncol=2)
    ax = axs[3, 1]
    for i, name in enumerate('xyz'):
        ax.plot(t, h['tau_hat'][:, i], color=colors[i], label=f'tau_hat {name}')
        ax.plot(t, h['tau_d'][:, i], color=colors[i], ls='--', lw=0.8)
    ax.set_ylabel('tau_hat (N m); dashed: true')
    ax.legend(loc='upper right', fontsize=8)
    for ax in axs[3]:
        ax.set_xlabel('t (s)')
    for ax in axs.flat:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or result.name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def finite_or_none(x):
    """JSON helper: NaN/inf -> None."""
    return x if x is None or math.isfinite(x) else None
