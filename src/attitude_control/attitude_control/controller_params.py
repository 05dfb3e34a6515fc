"""The controller's parameters (names, defaults, descriptions, ranges) and the runtime they
build, free of ROS: the controller node declares :data:`PARAMETERS` and the bag replay harness
builds the same :class:`~attitude_control.runtime.ControllerRuntime` from a bag's recorded
parameters."""
from .laws import make_controller
from .params import controller_config, trajectory
from .runtime import ControllerRuntime, RuntimeConfig
from .validation import ConfigError, Section

POSITIVE = (1e-12, 1e12)


# name: (default, description, floating range or None). Section-6 values (config/params).
PARAMETERS = {
    'control_rate_hz': (100.0, 'control rate, Hz', (0.1, 2000.0)),
    'input_timeout_s': (0.1, 'inputs older than this give 0 V and a fault, s', (1e-4, 60.0)),
    'wheel_speed_limit_rad_s': (1100.0, 'a faster wheel gives 0 V and a fault, rad/s',
                                (1.0, 1e5)),
    'auto_arm': (False, 'arm once at start-up when valid inputs arrive (simulation, batch runs)',
                 None),
    'quaternion_norm_tolerance': (1e-3, 'accepted | |q| - 1 | of imu/data orientation',
                                  (1e-9, 0.5)),
    'imu_frame_ids': (['imu_link', 'base_link'], 'accepted frame_id values of imu/data', None),
    'telemetry_decimation': (1, 'publish the reference and the telemetry every N-th period '
                             '(wheels/voltage_cmd goes out every period)', None),
    'timer_lead_s': (0.0003, 'steady clock: the control timer wakes this early and busy-waits '
                     'to its deadline (command period jitter below the OS wake-up latency); '
                     'costs lead / period of one core; 0: off, s', (0.0, 0.01)),
    'realtime_priority': (0, 'SCHED_FIFO priority (1-98) of the node thread that runs the '
                          'control step; 0: normal scheduling. Needs CAP_SYS_NICE or an rtprio '
                          'limit (limits.conf); if refused: a warning, normal scheduling', None),
    'keep_all_outputs': (False, 'lockstep runs: publish wheels/voltage_cmd, the reference and '
                         'the telemetry reliable keep-all, so a reader that falls behind holds '
                         'the loop back instead of losing a period; false: keep last 10 (a '
                         'slow reader loses samples, the loop never waits for it)', None),
    'controller.type': ('adaptive_sliding', 'law: smc, smc_disturbance, adaptive_sliding, pd',
                        None),
    'controller.lambda_per_s': (1.0, 'sliding-surface slope lambda (q_A = [-lambda,0,0,0]), 1/s',
                                POSITIVE),
    'controller.K_N_m_s_per_rad': ([4.0, 4.0, 4.0], 'diagonal of K, N m s/rad', None),
    'controller.P_N_m': ([0.5, 0.5, 0.5], 'diagonal of P, N m', None),
    'controller.phi_rad_s': (0.02, 'boundary layer of sat(s/phi), rad/s', POSITIVE),
    'controller.switching': ('sat', 'sat (boundary layer) or sgn', None),
    'controller.equivalent_acceleration': ('exact', 'exact closed form or paper (Eq. 24)', None),
    'controller.J_hat0_kg_m2': ([0.4, -0.0016, 0.0174, -0.0016, 3.3033, 0.0088, 0.0174, 0.0088,
                                 3.3687], 'initial total-inertia estimate, row-major 3x3, kg m^2',
                                None),
    'controller.J_w_kg_m2': ([0.00172] * 3, 'rotor axial inertias (model of the law), kg m^2',
                             None),
    'controller.T_m_s': ([5.9935] * 3, 'motor time constants, s', None),
    'controller.K_G_rad_per_s_V': ([28.053] * 3, 'motor gains, rad/(s V)', None),
    'controller.e_max_V': (40.0, 'voltage limit, V', POSITIVE),
    'controller.damping': ('relative', 'motor damping on the relative (or absolute) speed', None),
    'controller.Gamma_gain': (3.0e5, 'inertia adaptation gain gamma', POSITIVE),
    'controller.Gamma_weights': ([1.0, 0.01, 0.01, 1.0, 0.01, 1.0],
                                 'Gamma = gain * diag(weights) for [J11 J12 J13 J22 J23 J33]',
                                 None),
    'controller.Gamma1_per_s': ([20.0] * 3, 'disturbance adaptation gain diagonal', None),
    'controller.s_gate_rad_s': (0.1, 'adapt only while max|s_i| <= s_gate, rad/s', POSITIVE),
    'controller.freeze_on_saturation': (True, 'no adaptation while a voltage is clipped', None),
    'controller.min_diag_fraction': (0.01, 'projection floor of diag(J_hat_b) / initial guess',
                                     (1e-9, 0.999999)),
    'controller.disturbance_estimation': (True, 'adaptive_sliding: estimate tau_hat too', None),
    'controller.decorrelated_regressor': (False, 'adapt with the regressor of the previous '
                                          'period (removes the noise-variance bias)', None),
    'controller.K_p_N_m': ([8.0] * 3, 'PD: proportional gains, N m', None),
    'controller.K_d_N_m_s_per_rad': ([8.0] * 3, 'PD: derivative gains, N m s/rad', None),
    'trajectory.type': ('section6', 'hold, section6, section7, eigen_axis_slew', None),
    'trajectory.attitude_euler_321_deg': ([0.0, 0.0, 0.0], 'hold: [yaw, pitch, roll], deg', None),
    'trajectory.start_euler_321_deg': ([0.0, 0.0, 0.0], 'slew start [yaw, pitch, roll], deg',
                                       None),
    'trajectory.end_euler_321_deg': ([30.0, 0.0, 0.0], 'slew end [yaw, pitch, roll], deg', None),
    'trajectory.t_start_s': (0.0, 'slew start time, s', (0.0, 1e9)),
    'trajectory.duration_s': (20.0, 'slew duration, s', POSITIVE),
}
READ_ONLY = {'control_rate_hz', 'imu_frame_ids', 'realtime_priority', 'keep_all_outputs'}


def _euler(v):
    return {'yaw_deg': v[0], 'pitch_deg': v[1], 'roll_deg': v[2]}


def build_runtime(values, source='ROS parameters'):
    """Validated runtime from a flat parameter dict; raises ConfigError naming the parameter."""
    period = 1.0 / values['control_rate_hz']
    csec = {k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('controller.')}
    cfg = controller_config(Section(csec, source, 'controller'), period)
    t = values
    tdict = {'type': t['trajectory.type']}
    if tdict['type'] == 'hold':
        tdict['attitude'] = _euler(t['trajectory.attitude_euler_321_deg'])
    elif tdict['type'] == 'eigen_axis_slew':
        tdict.update(start=_euler(t['trajectory.start_euler_321_deg']),
                     end=_euler(t['trajectory.end_euler_321_deg']),
                     t_start_s=t['trajectory.t_start_s'], duration_s=t['trajectory.duration_s'])
    for key in ('trajectory.attitude_euler_321_deg', 'trajectory.start_euler_321_deg',
                'trajectory.end_euler_321_deg'):
        if len(values[key]) != 3:
            Section({}, source).fail(key, 'must have 3 elements [yaw, pitch, roll]')
    traj = trajectory(Section(tdict, source, 'trajectory'))
    rc = RuntimeConfig(input_timeout_s=values['input_timeout_s'],
                       wheel_speed_limit_rad_s=values['wheel_speed_limit_rad_s'],
                       auto_arm=values['auto_arm'], lam=cfg.gains.lam)
    return ControllerRuntime(make_controller(cfg), traj, rc), cfg


def parameter_values(given, source='parameters'):
    """Every parameter's value: the defaults of :data:`PARAMETERS` updated with ``given``
    (flat names); an unknown name raises ConfigError naming it."""
    unknown = sorted(set(given) - set(PARAMETERS) - {'use_sim_time'})
    if unknown:
        raise ConfigError(f'{source}: unknown controller parameter {unknown[0]!r}')
    values = {name: spec[0] for name, spec in PARAMETERS.items()}
    values.update({k: v for k, v in given.items() if k in PARAMETERS})
    return values
