"""The plant node's parameters, described once (:data:`SCHEMA`), and the configuration they
build (pure, no rclpy).

The node (:mod:`sim_plant.nodes.plant_node`) declares :data:`SCHEMA` with
testbed_common.nodes.parameters (descriptors, parameter-file and ``-p`` checks at start naming
file, key and rule, run-time guard) and hands the values to :func:`load`, which builds the
:class:`~sim_plant.plant_config.SimConfig`; a scenario file's plant sections take their
defaults and rules from the same entries (testbed_bringup.scenario_config). The parameter table
of docs/interfaces.md is generated from it (tools/interface_tables.py).

Defaults are the paper's section-6 plant and the Fig. 6 conditions (also in
``config/sim_plant.yaml``), except the initial attitude, which is the identity unless
``initial.q_wxyz`` or ``initial.euler_321_deg`` is given. Run-time settable:
``command_timeout_s`` (from the next period); everything else is read-only.
"""
from testbed_common.parameters import Param, Schema
from testbed_common.parameters.kinds import (boolean as B, double as D, double_array as V,
                                             integer as Int, pitch_within_90 as _euler,
                                             spd_3x3 as _spd9, unit_quaternion as _unit)
from testbed_common.parameters.sections import read
from testbed_common.validation import ConfigError, Section
from .disturbances import G0
from .dynamics import DAMPING_MODES
from .plant_config import (disturbance_torque, initial_state, node_terms,
                           PAPER_TORQUE_AMPLITUDE_NM, PAPER_TORQUE_FREQUENCY_RAD_S,
                           PAPER_TORQUE_PHASE_RAD, PAPER_TORQUE_SIGNS, physical_plant, SimConfig)

SOURCE = 'ROS parameters'
TIME_MODES = ('lockstep', 'realtime')
SECTION6_J_KG_M2 = [0.4, -0.0016, 0.0174,
                    -0.0016, 3.3033, 0.0088,
                    0.0174, 0.0088, 3.3687]


#: name -> Param, in declaration order.
SCHEMA = Schema('sim_plant', {
    # --- physical plant (docs/model.md)
    'plant.J_kg_m2': V(SECTION6_J_KG_M2, 'total (locked-rotor) inertia of body and rotors, 3x3 '
                       'row-major', 'kg m^2', n=9, check=_spd9,
                       check_text='symmetric positive definite; J - diag(J_w) positive '
                       'definite'),
    'plant.J_w_kg_m2': V([0.00172] * 3, 'axial rotor inertias of the x, y, z wheels', 'kg m^2',
                         gt=0.0),
    'plant.T_m_s': V([5.9935] * 3, 'motor time constants (Eq. 29)', 's', gt=0.0),
    'plant.K_G_rad_per_s_V': V([28.053] * 3, 'motor gains (Eq. 29)', 'rad/(s V)', gt=0.0),
    'plant.e_max_V': D(40.0, 'voltage limit of the drivers: commands are clipped to +-e_max '
                       '(at most 40 V, the largest any supported driver applies)', 'V',
                       gt=0.0, le=40.0),
    'plant.damping': Param('string', 'relative', "back-EMF on the rotor speed 'relative' to "
                           "the body or 'absolute' (paper Eq. 31)", choices=DAMPING_MODES),
    # --- initial state
    'initial.q_wxyz': V(None, 'initial attitude quaternion [w, x, y, z] (paper convention, A(q) '
                        'lab -> body); not together with euler_321_deg', n=4, check=_unit,
                        check_text='unit norm'),
    'initial.euler_321_deg': V(None, 'initial attitude [yaw, pitch, roll] (3-2-1); neither '
                               'given: identity', 'deg', check=_euler,
                               check_text='pitch in [-90, 90]'),
    'initial.omega_rad_s': V([0.0] * 3, 'initial body rate, body axes', 'rad/s'),
    'initial.Omega_rad_s': V([0.0] * 3, 'initial wheel speeds relative to the body', 'rad/s'),
    # --- disturbances (body axes); all terms add up
    'disturbance.harmonic.amplitude_Nm': V([s * PAPER_TORQUE_AMPLITUDE_NM
                                            for s in PAPER_TORQUE_SIGNS],
                                           'harmonic torque a_i cos(w t + phase_i): amplitudes '
                                           '(all 0: none); default the paper Fig. 6 torque',
                                           'N m'),
    'disturbance.harmonic.frequency_rad_s': D(PAPER_TORQUE_FREQUENCY_RAD_S, 'harmonic torque '
                                              'frequency w', 'rad/s', ge=0.0, le=1e6),
    'disturbance.harmonic.phase_rad': V(list(PAPER_TORQUE_PHASE_RAD), 'harmonic torque phases '
                                        '(default: 0.03 cos, 0.03 sin, -0.03 cos)', 'rad'),
    'disturbance.constant_Nm': V([0.0] * 3, 'constant torque, body axes', 'N m'),
    'disturbance.cm_offset.mass_kg': D(0.0, 'mass for the gravity torque of a centre-of-mass '
                                       'offset (0: none)', 'kg', ge=0.0, le=1e6),
    'disturbance.cm_offset.r_cm_m': V([0.0] * 3, 'centre-of-mass offset from the rotation '
                                      'centre, body axes', 'm'),
    'disturbance.cm_offset.g_m_s2': D(G0, 'gravity for the centre-of-mass torque (> 0 with an '
                                      'offset)', 'm/s^2', ge=0.0, le=100.0),
    # --- simulation
    'control_rate_hz': D(100.0, 'control rate: one plant step (zero-order hold of the voltages) '
                         'per period', 'Hz', ge=0.001, le=100000.0),
    'substeps': Int(5, 'RK4 sub-steps per control period', ge=1, le=100000),
    'time_mode': Param('string', 'lockstep', "'lockstep': one period per received command "
                       "(deterministic); 'realtime': steady-clock timer at control_rate_hz",
                       choices=TIME_MODES),
    'command_timeout_s': D(0.1, 'realtime mode: 0 V once the last command is older than this '
                           '(wall clock), like the Sabertooth serial timeout', 's', ge=0.001,
                           le=3600.0, settable=True),
    'duration_s': D(0.0, 'simulated time after which the plant stops stepping and reports '
                    'finished (0: forever)', 's', ge=0.0, le=1e9),
    'publish_clock': B(True, 'publish /clock with the simulated time'),
    'diagnostics_period_s': D(1.0, 'period of /diagnostics (wall clock)', 's', ge=0.05,
                              le=60.0),
    'lockstep.start_grace_s': D(0.3, 'lockstep: wall time between graph ready (command '
                                'publisher and sensor subscriber seen) and the t0 state', 's',
                                ge=0.0, le=60.0),
    'lockstep.resend_period_s': D(0.5, 'lockstep: the t0 state is re-published at this wall '
                                  'period until the first command arrives', 's', ge=0.01,
                                  le=60.0),
    'lockstep.wait_for_subscribers': Param('string', '', 'comma-separated topics that must also '
                                           'have a subscriber before t0 goes out (e.g. a '
                                           'monitor or a recorder that must not miss it); in '
                                           'realtime mode too, where the clock then starts '
                                           'once they do'),
    # --- sensors
    'sensors.noise': B(True, 'GY-80 errors on (bias, drift, noise); false: ideal sensors '
                       '(quantisation of the IMU registers remains)'),
    'sensors.seed': Int(0, 'seed of every random quantity of the sensors', ge=0,
                        le=2 ** 31 - 1),
    'sensors.imu_rate_hz': D(0.0, 'rate of imu/data_raw: an integer multiple m of '
                             'control_rate_hz (0: = control_rate_hz); m > 1 integrates each '
                             'period in m pieces', 'Hz', ge=0.0, le=1e6),
    'sensors.encoder_counts_per_rev': Int(4096, 'encoder counts per wheel revolution (after x4 '
                                          'decoding)', ge=1, le=2 ** 31 - 1),
    'sensors.encoder_quantisation': B(True, 'wheels/state from the encoder model (whole counts, '
                                      'speed from count differences); false: exact wheel '
                                      'angle and speed'),
    'sensors.encoder_spike_probability': D(0.0, 'probability per reading of a torn encoder read '
                                           '(spike)', ge=0.0, le=1.0),
    'sensors.publish_imu_data': B(True, 'publish imu/data from the truth (for runs without an '
                                  'estimator)'),
    'sensors.imu_data_orientation_noise_rad': D(0.0, 'standard deviation of a random rotation '
                                                '(body axes) added to the imu/data orientation',
                                                'rad', ge=0.0, le=1.0),
    'sensors.mag_wheel_coupling_scale': D(0.0, 'scale of the magnetometer field of the wheel '
                                          'motors (1: the illustrative coupling of the sensor '
                                          'model, 12 V on a wheel adds half the Earth field; 0: '
                                          'magnetometer clear of the motors)', ge=0.0,
                                          le=100.0),
})


def load(values, source=SOURCE):
    """Check ``{name: value}`` (missing or None: the default) against :data:`SCHEMA` and build
    the :class:`~sim_plant.plant_config.SimConfig`.

    Raises:
        ConfigError: naming the source, the parameter and the rule, e.g.
            ``ROS parameters: time_mode: unknown value 'fast'; expected one of ...``.
    """
    unknown = sorted(set(values) - set(SCHEMA.params))
    if unknown:
        raise ConfigError(f'{source}: {unknown[0]}: unknown parameter of the plant node')
    sec = Section({k: v for k, v in values.items() if v is not None}, source)
    v = {name: read(sec, name, p) for name, p in SCHEMA}
    params = physical_plant(v, source)
    state = initial_state(v, source)
    torque = disturbance_torque(node_terms(v, source))
    rate = v['control_rate_hz']
    imu_rate = v['sensors.imu_rate_hz'] or rate
    ratio = imu_rate / rate
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * ratio:
        sec.fail('sensors.imu_rate_hz', f'must be an integer multiple of control_rate_hz '
                 f'({rate:g} Hz), got {imu_rate:g} Hz')
    if v['substeps'] % m:
        sec.fail('sensors.imu_rate_hz', f'{imu_rate:g} Hz gives {m} IMU samples per control '
                 f'period; substeps ({v["substeps"]}) must be a multiple of {m}')
    return SimConfig(
        plant=params, initial_state=state, disturbance=torque, control_rate_hz=rate,
        substeps=v['substeps'], time_mode=v['time_mode'],
        command_timeout_s=v['command_timeout_s'], duration_s=v['duration_s'],
        publish_clock=v['publish_clock'], diagnostics_period_s=v['diagnostics_period_s'],
        start_grace_s=v['lockstep.start_grace_s'],
        resend_period_s=v['lockstep.resend_period_s'], noise=v['sensors.noise'],
        seed=v['sensors.seed'], imu_per_period=m,
        encoder_counts_per_rev=v['sensors.encoder_counts_per_rev'],
        encoder_quantisation=v['sensors.encoder_quantisation'],
        encoder_spike_probability=v['sensors.encoder_spike_probability'],
        publish_imu_data=v['sensors.publish_imu_data'],
        imu_data_orientation_noise_rad=v['sensors.imu_data_orientation_noise_rad'],
        mag_wheel_coupling_scale=v['sensors.mag_wheel_coupling_scale'],
        wait_for_subscribers=tuple(t.strip() for t in v['lockstep.wait_for_subscribers']
                                   .split(',') if t.strip()))


__all__ = ['ConfigError', 'load', 'SCHEMA', 'SOURCE', 'TIME_MODES']
