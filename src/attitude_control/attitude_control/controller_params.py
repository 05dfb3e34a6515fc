"""The controller node's parameters, described once (:data:`SCHEMA`), and the runtime they
build, free of ROS.

The node declares :data:`SCHEMA` (testbed_common.nodes.parameters: descriptors, parameter-file
checks, run-time guard); the bag replay harness builds the same
:class:`~attitude_control.runtime.ControllerRuntime` from a bag's recorded parameters; the
parameter table of docs/interfaces.md is generated from it (tools/interface_tables.py).

Required (no default): the law, the controller's model of the wheels (J_w, T_m, K_G), its
voltage limit, the initial inertia estimate and the trajectory: a missing one must not be
replaced silently by a value that suits another testbed. Run-time settable: the gains, the
adaptation gains and gates, the limits of the supervisor and of input plausibility, the
telemetry decimation; the change takes effect at the next control period, all parameters of
one set request together (:func:`run_time_change`). Everything else is read-only.
"""
import numpy as np

from testbed_common.parameters import Param, ParamError, REQUIRED, Schema
from .input_checks import Bounds
from .laws import make_controller
from .params import controller_config, trajectory, TRAJECTORY_TYPES
from .runtime import ControllerRuntime, RuntimeConfig
from .validation import check_spd, ConfigError, Section

#: The largest voltage any supported driver applies, V: the paper's simulated drivers (40 V);
#: a Sabertooth 2x32 on its largest battery (33.6 V) stays below.
E_MAX_SUPPORTED_V = 40.0
GRAPH_TRAJECTORIES = ('hold', 'section6', 'section7', 'eigen_axis_slew')
SECTION6_J_KG_M2 = [0.4, -0.0016, 0.0174, -0.0016, 3.3033, 0.0088, 0.0174, 0.0088, 3.3687]


def _spd9(v):
    """'' if the 9 numbers (row-major) are a symmetric positive definite 3x3 matrix."""
    problems = []
    check_spd(np.array(v, dtype=float).reshape(3, 3), problems.append)
    return problems[0] if problems else ''


def _euler(v):
    return '' if -90.0 <= v[1] <= 90.0 else f'pitch (element [1]) must be in [-90, 90], got {v[1]}'


def D(default, description, unit='', **kw):
    """A double."""
    return Param('double', default, description, unit, **kw)


def V(default, description, unit='', n=3, **kw):
    """A double array of n elements."""
    return Param('double_array', default, description, unit, length=n, **kw)


def S(default, description, choices, **kw):
    """A string out of ``choices``."""
    return Param('string', default, description, choices=tuple(choices), **kw)


def B(default, description, **kw):
    """A bool."""
    return Param('bool', default, description, **kw)


RUN = {'settable': True}

#: name -> Param. Defaults: the paper's section-6 gains; config/controller.yaml is the lab file.
SCHEMA = Schema('attitude_controller', {
    'control_rate_hz': D(100.0, 'control rate', 'Hz', ge=0.1, le=2000.0),
    'input_timeout_s': D(0.1, 'an input older than this (by stamp in simulated time, by '
                         'arrival on the steady clock otherwise) gives 0 V and a fault', 's',
                         ge=1e-4, le=60.0, **RUN),
    'steady_timeout_s': D(1.0, 'simulated time: no accepted input for this long on the steady '
                          'clock (a stopped plant, a stopped /clock) gives 0 V and a fault',
                          's', ge=0.01, le=60.0, **RUN),
    'wheel_speed_limit_rad_s': D(1100.0, 'a faster wheel gives 0 V and a fault', 'rad/s',
                                 ge=1.0, le=1e5, **RUN),
    'auto_arm': B(False, 'arm once at start-up when valid inputs arrive (simulation, batch '
                  'runs)'),
    'quaternion_norm_tolerance': D(1e-3, 'accepted | |q| - 1 | of imu/data orientation', '',
                                   ge=1e-9, le=0.5, **RUN),
    'imu_frame_ids': Param('string_array', ['imu_link', 'base_link'],
                           'accepted frame_id values of imu/data'),
    'limits.omega_max_rad_s': D(Bounds.omega_max_rad_s, 'plausibility: an imu/data body rate '
                                'component beyond this is rejected (fault, 0 V)', 'rad/s',
                                gt=0.0, le=1e4, **RUN),
    'limits.Omega_max_rad_s': D(Bounds.Omega_max_rad_s, 'plausibility: a wheels/state speed '
                                'beyond this is rejected (fault, 0 V); above the no-load speed, '
                                'unlike wheel_speed_limit_rad_s', 'rad/s', gt=0.0, le=1e5,
                                **RUN),
    'limits.stamp_jump_max_s': D(Bounds.stamp_jump_max_s, 'plausibility: an input stamped more '
                                 'than this ahead of the last accepted one of its topic is '
                                 'rejected (fault, 0 V)', 's', gt=0.0, le=3600.0, **RUN),
    'telemetry_decimation': Param('integer', 1, 'publish the reference and the telemetry every '
                                  'N-th period (wheels/voltage_cmd goes out every period)',
                                  ge=1, le=10000, **RUN),
    'timer_lead_s': D(0.0003, 'steady clock: the control timer wakes this early and busy-waits '
                      'to its deadline (command period jitter below the OS wake-up latency); '
                      'costs lead / period of one core; 0: off', 's', ge=0.0, le=0.01),
    'realtime_priority': Param('integer', 0, 'SCHED_FIFO priority of the control thread; 0: '
                               'normal scheduling. Needs CAP_SYS_NICE or an rtprio limit; if '
                               'refused: a warning, normal scheduling', ge=0, le=98),
    'keep_all_outputs': B(False, 'lockstep runs: publish wheels/voltage_cmd, the reference and '
                          'the telemetry reliable keep-all, so a reader that falls behind holds '
                          'the loop back instead of losing a period; false: keep last 10'),
    'controller.type': S(REQUIRED, 'the law', ('smc', 'smc_disturbance', 'adaptive_sliding',
                                               'pd')),
    'controller.lambda_per_s': D(1.0, 'sliding-surface slope lambda (q_A = [-lambda,0,0,0])',
                                 '1/s', gt=0.0, le=1e3, **RUN),
    'controller.K_N_m_s_per_rad': V([4.0] * 3, 'diagonal of K', 'N m s/rad', gt=0.0, le=1e4,
                                    **RUN),
    'controller.P_N_m': V([0.5] * 3, 'diagonal of P', 'N m', gt=0.0, le=1e4, **RUN),
    'controller.phi_rad_s': D(0.02, 'boundary layer of sat(s/phi)', 'rad/s', gt=0.0, le=1e3,
                              **RUN),
    'controller.switching': S('sat', 'sat (boundary layer) or sgn', ('sat', 'sgn')),
    'controller.equivalent_acceleration': S('exact', 'exact closed form or paper (Eq. 24)',
                                            ('exact', 'paper')),
    'controller.J_hat0_kg_m2': V(REQUIRED, 'initial total-inertia estimate, row-major 3x3',
                                 'kg m^2', n=9, check=_spd9,
                                 check_text='symmetric positive definite'),
    'controller.J_hat_max_kg_m2': D(100.0, 'the inertia estimate is kept symmetric with '
                                    'J_hat - diag(J_w) positive definite (an indefinite update '
                                    'is projected onto the nearest such matrix) and every '
                                    'diagonal element at most this (an update beyond it is '
                                    'not applied)', 'kg m^2', gt=0.0, le=1e6),
    'controller.J_w_kg_m2': V(REQUIRED, 'rotor axial inertias (model of the law)', 'kg m^2',
                              gt=0.0, le=10.0),
    'controller.T_m_s': V(REQUIRED, 'motor time constants', 's', gt=0.0, le=1e3),
    'controller.K_G_rad_per_s_V': V(REQUIRED, 'motor gains', 'rad/(s V)', gt=0.0, le=1e4),
    'controller.e_max_V': D(REQUIRED, "voltage limit; the same as the driver's limit (a "
                            'run-time change may only lower it)', 'V', gt=0.0,
                            le=E_MAX_SUPPORTED_V, **RUN),
    'controller.damping': S('relative', 'motor damping on the relative (or absolute) speed',
                            ('relative', 'absolute')),
    'controller.Gamma_gain': D(3.0e5, 'inertia adaptation gain gamma', '', gt=0.0, le=1e12,
                               **RUN),
    'controller.Gamma_weights': V([1.0, 0.01, 0.01, 1.0, 0.01, 1.0], 'Gamma = gain * '
                                  'diag(weights) for [J11 J12 J13 J22 J23 J33]', '', n=6,
                                  gt=0.0, le=1e12, **RUN),
    'controller.Gamma1_per_s': V([20.0] * 3, 'disturbance adaptation gain diagonal', '',
                                 gt=0.0, le=1e9, **RUN),
    'controller.s_gate_rad_s': D(0.1, 'adapt only while max|s_i| <= s_gate', 'rad/s',
                                 gt=0.0, le=1e12, **RUN),
    'controller.freeze_on_saturation': B(True, 'no adaptation while a voltage is clipped',
                                         **RUN),
    'controller.min_diag_fraction': D(0.01, 'projection floor of diag(J_hat_b) / initial '
                                      'guess', '', ge=1e-9, le=0.999999),
    'controller.disturbance_estimation': B(True, 'adaptive_sliding: estimate tau_hat too'),
    'controller.decorrelated_regressor': B(False, 'adapt with the regressor of the previous '
                                           'period (removes the noise-variance bias)'),
    'controller.K_p_N_m': V([8.0] * 3, 'PD: proportional gains', 'N m', gt=0.0, le=1e4, **RUN),
    'controller.K_d_N_m_s_per_rad': V([8.0] * 3, 'PD: derivative gains', 'N m s/rad', gt=0.0,
                                      le=1e4, **RUN),
    'trajectory.type': S(REQUIRED, 'the reference', GRAPH_TRAJECTORIES),
    'trajectory.attitude_euler_321_deg': V([0.0] * 3, 'hold: [yaw, pitch, roll]', 'deg',
                                           check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.start_euler_321_deg': V([0.0] * 3, 'slew start [yaw, pitch, roll]', 'deg',
                                        check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.end_euler_321_deg': V([30.0, 0.0, 0.0], 'slew end [yaw, pitch, roll]', 'deg',
                                      check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.t_start_s': D(0.0, 'slew start time', 's', ge=0.0, le=1e9),
    'trajectory.duration_s': D(20.0, 'slew duration', 's', gt=0.0, le=1e9),
})
assert set(GRAPH_TRAJECTORIES) <= set(TRAJECTORY_TYPES)


def _euler_dict(v):
    return {'yaw_deg': v[0], 'pitch_deg': v[1], 'roll_deg': v[2]}


def bounds_of(values):
    """The input plausibility :class:`~attitude_control.input_checks.Bounds` of ``values``."""
    return Bounds(omega_max_rad_s=values['limits.omega_max_rad_s'],
                  Omega_max_rad_s=values['limits.Omega_max_rad_s'],
                  stamp_jump_max_s=values['limits.stamp_jump_max_s'])


def law_config(values, source='ROS parameters'):
    """The validated law configuration (ConfigError naming the parameter on a combination
    that breaks a rule, e.g. J_hat0 - diag(J_w) not positive definite)."""
    period = 1.0 / values['control_rate_hz']
    csec = {k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('controller.')}
    return controller_config(Section(csec, source, 'controller'), period)


def runtime_config(values, lam):
    """The supervisor's :class:`~attitude_control.runtime.RuntimeConfig` of ``values``."""
    return RuntimeConfig(input_timeout_s=values['input_timeout_s'],
                         wheel_speed_limit_rad_s=values['wheel_speed_limit_rad_s'],
                         auto_arm=values['auto_arm'], lam=lam)


def build_runtime(values, source='ROS parameters'):
    """Validated runtime from a flat parameter dict; raises ConfigError naming the parameter."""
    cfg = law_config(values, source)
    t = values
    tdict = {'type': t['trajectory.type']}
    if tdict['type'] == 'hold':
        tdict['attitude'] = _euler_dict(t['trajectory.attitude_euler_321_deg'])
    elif tdict['type'] == 'eigen_axis_slew':
        tdict.update(start=_euler_dict(t['trajectory.start_euler_321_deg']),
                     end=_euler_dict(t['trajectory.end_euler_321_deg']),
                     t_start_s=t['trajectory.t_start_s'], duration_s=t['trajectory.duration_s'])
    traj = trajectory(Section(tdict, source, 'trajectory'))
    rt = ControllerRuntime(make_controller(cfg), traj, runtime_config(values, cfg.gains.lam))
    return rt, cfg


#: The law parameters each law uses (a run-time change of another law's gain is refused: it
#: would be accepted and ignored).
ADAPTATION = ('controller.Gamma_gain', 'controller.Gamma_weights', 'controller.s_gate_rad_s',
              'controller.freeze_on_saturation')
SLIDING = ('controller.lambda_per_s', 'controller.K_N_m_s_per_rad', 'controller.P_N_m',
           'controller.phi_rad_s')
USED_BY = {
    'smc': SLIDING,
    'smc_disturbance': SLIDING + ('controller.Gamma1_per_s', 'controller.s_gate_rad_s',
                                  'controller.freeze_on_saturation'),
    'adaptive_sliding': SLIDING + ADAPTATION + ('controller.Gamma1_per_s',),
    'pd': ('controller.lambda_per_s', 'controller.K_p_N_m', 'controller.K_d_N_m_s_per_rad'),
}
COMMON = ('controller.e_max_V',)


def unused_by_law(values):
    """The settable law parameters the configured law does not use."""
    law = values['controller.type']
    used = set(USED_BY[law]) | set(COMMON)
    if law == 'adaptive_sliding' and not values['controller.disturbance_estimation']:
        used.discard('controller.Gamma1_per_s')
    return [n for n in SCHEMA.settable() if n.startswith('controller.') and n not in used]


def run_time_change(values, changes, e_max_at_start):
    """Check a run-time change of the settable parameters ``changes`` on top of ``values``.

    Returns ``(new values, new law config)``; raises ConfigError naming the parameter and the
    rule when the combination is refused: a voltage limit above the start value (the
    driver's), or a gain the configured law does not use (it would be accepted and ignored).
    """
    unused = set(unused_by_law(values))
    for name in changes:
        if name in unused:
            raise ConfigError(f'{name}: not used by the {values["controller.type"]} law '
                              f'(a change would have no effect)')
    new = dict(values)
    new.update(changes)
    if new['controller.e_max_V'] > e_max_at_start:
        raise ConfigError(f'controller.e_max_V: may only be lowered at run time (to at most '
                          f'{e_max_at_start:g} V, the limit the drivers were started with), '
                          f'got {new["controller.e_max_V"]:g}')
    return new, law_config(new, 'run-time change')


def parameter_values(given, source='parameters'):
    """Every parameter's value: ``given`` (flat names) checked against :data:`SCHEMA`, with the
    defaults for the rest; ConfigError naming the parameter and the rule (an unknown name, a
    missing required one)."""
    try:
        values, _ = SCHEMA.resolve(given, {name: source for name in given})
    except ParamError as exc:
        raise ConfigError(str(exc)) from None
    return values
