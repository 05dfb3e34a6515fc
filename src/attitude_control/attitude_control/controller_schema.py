"""The controller node's parameters, described once (:data:`SCHEMA`), and the runtime they
build, free of ROS.

The node declares :data:`SCHEMA` (testbed_common.nodes.parameters: descriptors, parameter-file
checks, run-time guard); the bag replay harness builds the same
:class:`~attitude_control.controller_runtime.ControllerRuntime` from a bag's recorded
parameters; a scenario file's controller and trajectory sections take their defaults and rules
from the same entries (testbed_bringup.scenario_config), and the typed configuration they build
is :mod:`attitude_control.controller_config`'s; the parameter table of docs/interfaces.md is
generated from it (tools/interface_tables.py).

Required (no default): the law, the controller's model of the wheels (J_w, T_m, K_G), its
voltage limit, the initial inertia estimate and the trajectory: a missing one must not be
replaced silently by a value that suits another testbed. Run-time settable: the gains, the
adaptation gains and gates, the limits of the supervisor and of input plausibility, the
telemetry decimation; the change takes effect at the next control period, all parameters of
one set request together (:func:`run_time_change`). Everything else is read-only.
"""

from testbed_common.parameters import Param, ParamError, REQUIRED, Schema
from testbed_common.parameters.kinds import (boolean as B, double as D, double_array as V,
                                             pitch_within_90 as _euler, spd_3x3 as _spd9,
                                             string as S)
from testbed_common.validation import ConfigError, DAMPING_MODES
from attitude_control.plausibility import Bounds
from .controller_config import (controller_config, EULER_AXES, trajectory_config,
                                TRAJECTORY_TYPES)
from attitude_control.controller_runtime import ControllerRuntime, RuntimeConfig
from .laws import make_controller
from .laws.factory import CONTROLLER_NAMES
from .laws.sliding_mode import EQUIVALENT_ACCELERATIONS, SWITCHING_FUNCTIONS

#: The largest voltage any supported driver applies, V: the paper's simulated drivers (40 V);
#: a Sabertooth 2x32 on its largest battery (33.6 V) stays below.
E_MAX_SUPPORTED_V = 40.0


RUN = {'settable': True}


def _harmonics():
    """The euler_harmonic settings: trajectory.<yaw|pitch|roll>.<setting>."""
    out = {}
    for axis in EULER_AXES:
        out.update({
            f'trajectory.{axis}.amplitude_rad': D(0.0, f'euler_harmonic: {axis} = offset + '
                                                  'amplitude sin(frequency t + phase): '
                                                  'amplitude', 'rad'),
            f'trajectory.{axis}.frequency_rad_s': D(0.0, f'euler_harmonic: {axis} frequency',
                                                    'rad/s', ge=0.0, le=1e6),
            f'trajectory.{axis}.phase_rad': D(0.0, f'euler_harmonic: {axis} phase', 'rad'),
            f'trajectory.{axis}.offset_rad': D(0.0, f'euler_harmonic: {axis} offset', 'rad'),
        })
    return out


#: name -> Param. Defaults: the paper's section-6 gains; config/controller.yaml is the lab file.
SCHEMA = Schema('attitude_controller', {
    'control_rate_hz': D(100.0, 'control rate', 'Hz', ge=0.1, le=2000.0),
    'input_timeout_s': D(RuntimeConfig.input_timeout_s, 'an input older than this (by stamp in '
                         'simulated time, by arrival on the steady clock otherwise) gives 0 V '
                         'and a fault', 's', ge=1e-4, le=60.0, **RUN),
    'steady_timeout_s': D(1.0, 'simulated time: no accepted input for this long on the steady '
                          'clock (a stopped plant, a stopped /clock) gives 0 V and a fault',
                          's', ge=0.01, le=60.0, **RUN),
    'wheel_speed_limit_rad_s': D(RuntimeConfig.wheel_speed_limit_rad_s, 'a faster wheel gives '
                                 '0 V and a fault', 'rad/s', ge=1.0, le=1e5, **RUN),
    'auto_arm': B(RuntimeConfig.auto_arm, 'arm once at start-up when valid inputs arrive '
                  '(simulation, batch runs)'),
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
    'controller.type': S(REQUIRED, 'the law', CONTROLLER_NAMES),
    'controller.lambda_per_s': D(RuntimeConfig.lam, 'sliding-surface slope lambda (q_A = '
                                 '[-lambda,0,0,0])', '1/s', gt=0.0, le=1e3, **RUN),
    'controller.K_N_m_s_per_rad': V([4.0] * 3, 'diagonal of K', 'N m s/rad', gt=0.0, le=1e4,
                                    **RUN),
    'controller.P_N_m': V([0.5] * 3, 'diagonal of P', 'N m', gt=0.0, le=1e4, **RUN),
    'controller.phi_rad_s': D(0.02, 'boundary layer of sat(s/phi)', 'rad/s', gt=0.0, le=1e3,
                              **RUN),
    'controller.switching': S('sat', 'sat (boundary layer) or sgn', SWITCHING_FUNCTIONS),
    'controller.equivalent_acceleration': S('exact', 'exact closed form or paper (Eq. 24)',
                                            EQUIVALENT_ACCELERATIONS),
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
                            DAMPING_MODES),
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
    'trajectory.type': S(REQUIRED, 'the reference', TRAJECTORY_TYPES),
    'trajectory.attitude_euler_321_deg': V([0.0] * 3, 'hold: [yaw, pitch, roll]', 'deg',
                                           check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.start_euler_321_deg': V([0.0] * 3, 'slew start [yaw, pitch, roll]', 'deg',
                                        check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.end_euler_321_deg': V([30.0, 0.0, 0.0], 'slew end [yaw, pitch, roll]', 'deg',
                                      check=_euler, check_text='pitch in [-90, 90]'),
    'trajectory.t_start_s': D(0.0, 'slew start time', 's', ge=0.0, le=1e9),
    'trajectory.duration_s': D(20.0, 'slew duration', 's', gt=0.0, le=1e9),
    **_harmonics(),
})


def bounds_of(values):
    """The input plausibility :class:`~attitude_control.plausibility.Bounds` of ``values``."""
    return Bounds(omega_max_rad_s=values['limits.omega_max_rad_s'],
                  Omega_max_rad_s=values['limits.Omega_max_rad_s'],
                  stamp_jump_max_s=values['limits.stamp_jump_max_s'])


def runtime_config(values, lam):
    """The supervisor's :class:`~attitude_control.controller_runtime.RuntimeConfig` of
    ``values``.
    """
    return RuntimeConfig(input_timeout_s=values['input_timeout_s'],
                         wheel_speed_limit_rad_s=values['wheel_speed_limit_rad_s'],
                         auto_arm=values['auto_arm'], lam=lam)


def build_runtime(values, source='ROS parameters'):
    """Validated runtime from a flat parameter dict; raises ConfigError naming the parameter."""
    cfg = controller_config(values, source)
    traj = trajectory_config(values).build()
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
    return new, controller_config(new, 'run-time change')


def parameter_values(given, source='parameters'):
    """Every parameter's value: ``given`` (flat names) checked against :data:`SCHEMA`, with the
    defaults for the rest; ConfigError naming the parameter and the rule (an unknown name, a
    missing required one).
    """
    try:
        values, _ = SCHEMA.resolve(given, {name: source for name in given})
    except ParamError as exc:
        raise ConfigError(str(exc)) from None
    return values
