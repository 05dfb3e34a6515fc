"""The controller's typed configuration (pure): the law's (:class:`ControllerConfig`) and the
reference's (:class:`TrajectoryConfig`), built from the controller node's parameter values.

The values are named as the controller node's parameters (names, defaults, units and rules:
:data:`attitude_control.controller_schema.SCHEMA`, ``control_rate_hz``, ``controller.*``,
``trajectory.*``) and each is already within its rule, whether it came from the node's
parameter files, a bag's recorded parameters or a scenario file (whose sections
testbed_bringup.scenario_config maps onto the same names). What is checked here are the
combinations no single rule covers: J_hat0 - diag(J_w) positive definite, J_hat_max at least
the largest diagonal element of J_hat0. Every error names the source and the parameter.
"""
from dataclasses import dataclass
import math

import numpy as np

from testbed_common import quaternion as Q
from testbed_common.validation import check_inertia_vs_wheels, ConfigError
from . import trajectories as T
from .laws.actuator import ActuatorModel
from .laws.adaptation import AdaptationParams
from .laws.pd import PDGains
from .laws.sliding_mode import SlidingGains

TRAJECTORY_TYPES = ('hold', 'section6', 'section7', 'euler_harmonic', 'eigen_axis_slew')
#: The Euler angles of ``euler_harmonic``, 3-2-1 order: one harmonic each.
EULER_AXES = ('yaw', 'pitch', 'roll')
#: The settings of one ``euler_harmonic`` angle (trajectory.<axis>.<setting>).
HARMONIC_SETTINGS = ('amplitude_rad', 'frequency_rad_s', 'phase_rad', 'offset_rad')


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a law needs, checked (:func:`controller_config`).

    Attributes:
        type: the law (laws.factory.CONTROLLER_NAMES).
        actuator: the controller's model of the wheels and motors.
        J_hat0: initial total-inertia estimate, 3x3, kg m^2.
        gains: sliding-surface and reaching-law gains.
        adaptation: gains and safeguards of the estimators.
        pd: gains of the PD baseline.
        period_s: control period, s.
        disturbance_estimation: adaptive_sliding: estimate tau_hat too.
    """

    type: str
    actuator: ActuatorModel
    J_hat0: np.ndarray
    gains: SlidingGains
    adaptation: AdaptationParams
    pd: PDGains
    period_s: float
    disturbance_estimation: bool

    def __repr__(self):
        return f'ControllerConfig({self.type})'


def _vector(values, name):
    return np.array(values[name], dtype=float)


def controller_config(values, source='ROS parameters'):
    """The law's :class:`ControllerConfig` of the checked ``values`` (``control_rate_hz`` and
    ``controller.*``); ConfigError ``'<source>: controller.<name>: <rule>'`` on a combination
    that breaks a rule.
    """
    v = values

    def fail(name, rule):
        raise ConfigError(f'{source}: {name}: {rule}')
    act = ActuatorModel(J_w=_vector(v, 'controller.J_w_kg_m2'), T_m=_vector(v, 'controller.T_m_s'),
                        K_G=_vector(v, 'controller.K_G_rad_per_s_V'),
                        e_max=float(v['controller.e_max_V']), damping=v['controller.damping'])
    J_hat0 = _vector(v, 'controller.J_hat0_kg_m2').reshape(3, 3)
    check_inertia_vs_wheels(J_hat0, act.J_w, lambda rule: fail('controller.J_hat0_kg_m2', rule))
    lam = float(v['controller.lambda_per_s'])
    gains = SlidingGains(lam=lam, K=_vector(v, 'controller.K_N_m_s_per_rad'),
                         P=_vector(v, 'controller.P_N_m'), phi=float(v['controller.phi_rad_s']),
                         switching=v['controller.switching'],
                         equivalent_acceleration=v['controller.equivalent_acceleration'])
    adaptation = AdaptationParams(
        Gamma=float(v['controller.Gamma_gain']) * _vector(v, 'controller.Gamma_weights'),
        Gamma1=_vector(v, 'controller.Gamma1_per_s'), s_gate=float(v['controller.s_gate_rad_s']),
        freeze_on_saturation=v['controller.freeze_on_saturation'],
        min_diag_fraction=float(v['controller.min_diag_fraction']),
        decorrelated_regressor=v['controller.decorrelated_regressor'],
        J_hat_max=float(v['controller.J_hat_max_kg_m2']))
    largest = float(np.max(np.diag(J_hat0)))
    if adaptation.J_hat_max < largest:
        fail('controller.J_hat_max_kg_m2', f'must be at least the largest diagonal element of '
             f'J_hat0_kg_m2 ({largest:g}), got {adaptation.J_hat_max:g}')
    pd = PDGains(K_p=_vector(v, 'controller.K_p_N_m'),
                 K_d=_vector(v, 'controller.K_d_N_m_s_per_rad'), lam=lam)
    return ControllerConfig(type=v['controller.type'], actuator=act, J_hat0=J_hat0, gains=gains,
                            adaptation=adaptation, pd=pd, period_s=1.0 / v['control_rate_hz'],
                            disturbance_estimation=v['controller.disturbance_estimation'])


def _attitude(euler_321_deg):
    return Q.from_euler_321(*(math.radians(float(a)) for a in euler_321_deg))


@dataclass(frozen=True)
class TrajectoryConfig:
    """The reference, checked (:func:`trajectory_config`); :meth:`build` makes it.

    Attributes:
        type: one of :data:`TRAJECTORY_TYPES`.
        attitude_euler_321_deg: hold: the attitude [yaw, pitch, roll], deg.
        start_euler_321_deg: eigen_axis_slew: the start attitude, deg.
        end_euler_321_deg: eigen_axis_slew: the end attitude, deg.
        t_start_s: eigen_axis_slew: the start time, s.
        duration_s: eigen_axis_slew: the duration, s.
        harmonics: euler_harmonic: the yaw, pitch and roll angles (rad, rad/s).
    """

    type: str
    attitude_euler_321_deg: tuple
    start_euler_321_deg: tuple
    end_euler_321_deg: tuple
    t_start_s: float
    duration_s: float
    harmonics: tuple

    def build(self):
        """The trajectory object (:mod:`attitude_control.trajectories`)."""
        if self.type == 'hold':
            return T.Hold(_attitude(self.attitude_euler_321_deg))
        if self.type == 'section6':
            return T.section6_path()
        if self.type == 'section7':
            return T.section7_path()
        if self.type == 'euler_harmonic':
            return T.EulerHarmonic321(*self.harmonics)
        if self.type == 'eigen_axis_slew':
            return T.EigenAxisSlew(_attitude(self.start_euler_321_deg),
                                   _attitude(self.end_euler_321_deg), self.t_start_s,
                                   self.duration_s)
        raise ValueError(f'unknown trajectory {self.type!r}; expected one of '
                         f'{", ".join(TRAJECTORY_TYPES)}')


def trajectory_config(values):
    """The :class:`TrajectoryConfig` of the checked ``trajectory.*`` values."""
    v = values

    def harmonic(axis):
        def get(setting):
            return float(v[f'trajectory.{axis}.{setting}'])
        return T.Harmonic(amplitude=get('amplitude_rad'), frequency=get('frequency_rad_s'),
                          phase=get('phase_rad'), offset=get('offset_rad'))
    return TrajectoryConfig(
        type=v['trajectory.type'],
        attitude_euler_321_deg=tuple(v['trajectory.attitude_euler_321_deg']),
        start_euler_321_deg=tuple(v['trajectory.start_euler_321_deg']),
        end_euler_321_deg=tuple(v['trajectory.end_euler_321_deg']),
        t_start_s=float(v['trajectory.t_start_s']), duration_s=float(v['trajectory.duration_s']),
        harmonics=tuple(harmonic(axis) for axis in EULER_AXES))
