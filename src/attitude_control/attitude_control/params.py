"""Validated controller and trajectory parameters (pure; shared by the scenario runner and the
controller node).

A YAML file (or the controller node's ROS parameters) goes through
:class:`~attitude_control.validation.Section`, so each error names the file, the key and the rule.
Keys carry their SI unit in the name (``K_N_m_s_per_rad``, ``phi_rad_s``).
"""
import math

import numpy as np

from . import trajectories as T
from .laws.actuator import ActuatorModel
from .laws.adaptation import AdaptationParams
from .laws.pd import PDGains
from .laws.sliding_mode import EQUIVALENT_ACCELERATIONS, SlidingGains, SWITCHING_FUNCTIONS
from .validation import (attitude_from, check_inertia_vs_wheels, check_spd,  # noqa: F401
                         ConfigError, DAMPING_MODES, Section)

CONTROLLER_TYPES = ('smc', 'smc_disturbance', 'adaptive_sliding', 'pd')
TRAJECTORY_TYPES = ('hold', 'section6', 'section7', 'euler_harmonic', 'eigen_axis_slew')


class ControllerConfig:
    """Everything a law needs, checked. Built by :func:`controller_config`."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __repr__(self):
        return f'ControllerConfig({self.type})'


def actuator_model(sec, defaults=None):
    """The controller's model of the wheels: J_w_kg_m2, T_m_s, K_G_rad_per_s_V, e_max_V, damping.

    ``defaults`` (an ActuatorModel, e.g. the plant's true one) fills keys that are absent.
    """
    d = defaults
    J_w = sec.vector('J_w_kg_m2', default=None if d is None else d.J_w, required=d is None,
                     positive=True)
    T_m = sec.vector('T_m_s', default=None if d is None else d.T_m, required=d is None,
                     positive=True)
    K_G = sec.vector('K_G_rad_per_s_V', default=None if d is None else d.K_G,
                     required=d is None, positive=True)
    e_max = sec.number('e_max_V', default=None if d is None else d.e_max, required=d is None,
                       gt=0.0)
    damping = sec.string('damping', default='relative' if d is None else d.damping,
                         choices=DAMPING_MODES)
    return ActuatorModel(J_w=J_w, T_m=T_m, K_G=K_G, e_max=e_max, damping=damping)


def controller_config(sec, period_s, actuator_defaults=None, J_hat0_default=None):
    """Validate a controller section.

    Args:
        sec: :class:`Section` of the controller mapping.
        period_s: control period, s.
        actuator_defaults: ActuatorModel used for keys the section leaves out.
        J_hat0_default: initial inertia estimate if ``J_hat0_kg_m2`` is absent.
    """
    kind = sec.string('type', required=True, choices=CONTROLLER_TYPES)
    act = actuator_model(sec, actuator_defaults)
    J_hat0 = sec.matrix3('J_hat0_kg_m2', default=J_hat0_default, required=J_hat0_default is None)
    check_inertia_vs_wheels(J_hat0, act.J_w, lambda rule: sec.fail('J_hat0_kg_m2', rule))
    lam = sec.number('lambda_per_s', default=1.0, gt=0.0)
    gains = SlidingGains(
        lam=lam,
        K=sec.vector('K_N_m_s_per_rad', default=4.0, positive=True),
        P=sec.vector('P_N_m', default=0.5, positive=True),
        phi=sec.number('phi_rad_s', default=0.02, gt=0.0),
        switching=sec.string('switching', default='sat', choices=SWITCHING_FUNCTIONS),
        equivalent_acceleration=sec.string('equivalent_acceleration', default='exact',
                                           choices=EQUIVALENT_ACCELERATIONS))
    gamma = sec.number('Gamma_gain', default=3.0e5, gt=0.0)
    weights = sec.vector('Gamma_weights', n=6, default=[1.0, 0.01, 0.01, 1.0, 0.01, 1.0],
                         positive=True, scalar_ok=False)
    adaptation = AdaptationParams(
        Gamma=gamma * weights,
        Gamma1=sec.vector('Gamma1_per_s', default=20.0, positive=True),
        s_gate=sec.number('s_gate_rad_s', default=0.1, gt=0.0),
        freeze_on_saturation=sec.boolean('freeze_on_saturation', default=True),
        min_diag_fraction=sec.number('min_diag_fraction', default=0.01, gt=0.0, lt=1.0),
        decorrelated_regressor=sec.boolean('decorrelated_regressor', default=False),
        J_hat_max=sec.number('J_hat_max_kg_m2', gt=0.0) or math.inf)    # absent: no bound
    if adaptation.J_hat_max < float(np.max(np.diag(J_hat0))):
        sec.fail('J_hat_max_kg_m2', f'must be at least the largest diagonal element of '
                 f'J_hat0_kg_m2 ({float(np.max(np.diag(J_hat0))):g}), got '
                 f'{adaptation.J_hat_max:g}')
    pd = PDGains(K_p=sec.vector('K_p_N_m', default=8.0, positive=True),
                 K_d=sec.vector('K_d_N_m_s_per_rad', default=8.0, positive=True), lam=lam)
    disturbance_estimation = sec.boolean('disturbance_estimation', default=True)
    return ControllerConfig(type=kind, actuator=act, J_hat0=J_hat0, gains=gains,
                            adaptation=adaptation, pd=pd, period_s=float(period_s),
                            disturbance_estimation=disturbance_estimation)


def _harmonic(sec, key):
    h = sec.section(key, required=True)
    out = T.Harmonic(amplitude=h.number('amplitude_rad', required=True),
                     frequency=h.number('frequency_rad_s', required=True, ge=0.0),
                     phase=h.number('phase_rad', default=0.0),
                     offset=h.number('offset_rad', default=0.0))
    h.finish()
    return out


def trajectory(sec):
    """Build a trajectory from its section (``type`` and the type's keys)."""
    kind = sec.string('type', required=True, choices=TRAJECTORY_TYPES)
    if kind == 'hold':
        traj = T.Hold(attitude_from(sec, 'attitude'))
    elif kind == 'section6':
        traj = T.section6_path()
    elif kind == 'section7':
        traj = T.section7_path()
    elif kind == 'euler_harmonic':
        traj = T.EulerHarmonic321(_harmonic(sec, 'yaw'), _harmonic(sec, 'pitch'),
                                  _harmonic(sec, 'roll'))
    else:
        traj = T.EigenAxisSlew(attitude_from(sec, 'start'), attitude_from(sec, 'end'),
                               sec.number('t_start_s', default=0.0, ge=0.0),
                               sec.number('duration_s', required=True, gt=0.0))
    sec.finish()
    return traj
