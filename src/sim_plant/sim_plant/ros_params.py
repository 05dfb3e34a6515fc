"""The plant node's ROS parameters: flat names, defaults, descriptions and their validation.

Pure (no rclpy): the node declares every entry of :data:`PARAMETERS`, reads the values into a
``{name: value}`` dict (``None`` for a parameter that is not set) and calls :func:`load`, which
builds the physical objects with the validated builders of :mod:`sim_plant.params`. Every error
is a :class:`~attitude_control.validation.ConfigError` naming the flat ROS parameter, e.g.
``ROS parameters: plant.J_kg_m2: must be symmetric (M = M^T)``.

Defaults are the paper's section-6 plant and the Fig. 6 conditions (also in
``config/sim_plant.yaml``), except the initial attitude, which is the identity unless
``initial.q_wxyz`` or ``initial.euler_321_deg`` is given.
"""
from dataclasses import dataclass
from fractions import Fraction
import math

from attitude_control.validation import ConfigError, Section
from testbed_common.parameters import Param as SchemaParam, Schema
from .dynamics import PlantParams, PlantState
from .params import disturbance, initial_state, plant_params

SOURCE = 'ROS parameters'
TIME_MODES = ('lockstep', 'realtime')
DAMPING_MODES = ('relative', 'absolute')

SECTION6_J_KG_M2 = [0.4, -0.0016, 0.0174,
                    -0.0016, 3.3033, 0.0088,
                    0.0174, 0.0088, 3.3687]


@dataclass(frozen=True)
class Param:
    """One ROS parameter: default (None: not set), kind, description, numeric range."""

    default: object
    kind: str              # 'double', 'integer', 'bool', 'string', 'double_array'
    description: str
    lo: float = None       # inclusive bounds of a scalar (also written into the descriptor)
    hi: float = None
    read_only: bool = True
    constraints: str = ''  # additional_constraints text of the descriptor


P = Param
#: name -> :class:`Param`, in declaration order.
PARAMETERS = {
    # --- physical plant (DERIVATION.md section 2, docs/model.md)
    'plant.J_kg_m2': P(SECTION6_J_KG_M2, 'double_array',
                       'Total (locked-rotor) inertia of body and rotors, 3x3 row-major (9 '
                       'numbers), kg m^2', constraints='symmetric positive definite; '
                       'J - diag(J_w) positive definite'),
    'plant.J_w_kg_m2': P([0.00172] * 3, 'double_array',
                         'Axial rotor inertias of the x, y, z wheels, kg m^2',
                         constraints='3 numbers > 0'),
    'plant.T_m_s': P([5.9935] * 3, 'double_array', 'Motor time constants (Eq. 29), s',
                     constraints='3 numbers > 0'),
    'plant.K_G_rad_per_s_V': P([28.053] * 3, 'double_array', 'Motor gains (Eq. 29), rad/(s V)',
                               constraints='3 numbers > 0'),
    'plant.e_max_V': P(40.0, 'double', 'Voltage limit of the drivers: commands are clipped to '
                       '+-e_max, V (at most 40 V, the largest any supported driver applies)',
                       1e-3, 40.0),
    'plant.damping': P('relative', 'string', "Back-EMF on the rotor speed 'relative' to the "
                       "body or 'absolute' (paper Eq. 31)", constraints='relative | absolute'),
    # --- initial state
    'initial.q_wxyz': P(None, 'double_array', 'Initial attitude quaternion [w, x, y, z] (paper '
                        'convention, A(q) lab -> body); not together with euler_321_deg',
                        constraints='4 numbers, unit norm'),
    'initial.euler_321_deg': P(None, 'double_array', 'Initial attitude [yaw, pitch, roll] '
                               '(3-2-1), deg; neither given: identity',
                               constraints='3 numbers, pitch in [-90, 90]'),
    'initial.omega_rad_s': P([0.0] * 3, 'double_array', 'Initial body rate, body axes, rad/s'),
    'initial.Omega_rad_s': P([0.0] * 3, 'double_array',
                             'Initial wheel speeds relative to the body, rad/s'),
    # --- disturbances (body axes); all terms add up
    'disturbance.harmonic.amplitude_Nm': P([0.03, 0.03, -0.03], 'double_array',
                                           'Harmonic torque a_i cos(w t + phase_i): amplitudes '
                                           '(all 0: none), N m; default the paper Fig. 6 torque'),
    'disturbance.harmonic.frequency_rad_s': P(0.03, 'double', 'Harmonic torque frequency w, '
                                              'rad/s', 0.0, 1e6),
    'disturbance.harmonic.phase_rad': P([0.0, -0.5 * math.pi, 0.0], 'double_array',
                                        'Harmonic torque phases, rad (default: 0.03 cos, '
                                        '0.03 sin, -0.03 cos)'),
    'disturbance.constant_Nm': P([0.0] * 3, 'double_array', 'Constant torque, body axes, N m'),
    'disturbance.cm_offset.mass_kg': P(0.0, 'double', 'Mass for the gravity torque of a '
                                       'centre-of-mass offset (0: none), kg', 0.0, 1e6),
    'disturbance.cm_offset.r_cm_m': P([0.0] * 3, 'double_array', 'Centre-of-mass offset from '
                                      'the rotation centre, body axes, m'),
    'disturbance.cm_offset.g_m_s2': P(9.80665, 'double', 'Gravity for the centre-of-mass '
                                      'torque, m/s^2', 0.0, 100.0),
    # --- simulation
    'control_rate_hz': P(100.0, 'double', 'Control rate: one plant step (zero-order hold of '
                         'the voltages) per period, Hz', 0.001, 100000.0),
    'substeps': P(5, 'integer', 'RK4 sub-steps per control period', 1, 100000),
    'time_mode': P('lockstep', 'string', "'lockstep': one period per received command "
                   "(deterministic); 'realtime': steady-clock timer at control_rate_hz",
                   constraints='lockstep | realtime'),
    'command_timeout_s': P(0.1, 'double', 'Realtime mode: 0 V once the last command is older '
                           'than this (wall clock), like the Sabertooth serial timeout, s',
                           0.001, 3600.0, read_only=False),
    'duration_s': P(0.0, 'double', 'Simulated time after which the plant stops stepping and '
                    'reports finished (0: forever), s', 0.0, 1e9),
    'publish_clock': P(True, 'bool', 'Publish /clock with the simulated time'),
    'diagnostics_period_s': P(1.0, 'double', 'Period of /diagnostics (wall clock), s',
                              0.05, 60.0),
    'lockstep.start_grace_s': P(0.3, 'double', 'Lockstep: wall time between graph ready '
                                '(command publisher and sensor subscriber seen) and the t0 '
                                'state, s', 0.0, 60.0),
    'lockstep.resend_period_s': P(0.5, 'double', 'Lockstep: the t0 state is re-published at '
                                  'this wall period until the first command arrives, s',
                                  0.01, 60.0),
    'lockstep.wait_for_subscribers': P('', 'string', 'Comma-separated topics that must also '
                                       'have a subscriber before t0 goes out (e.g. a monitor '
                                       'or a recorder that must not miss it); in realtime '
                                       'mode too, where the clock then starts once they do'),
    # --- sensors
    'sensors.noise': P(True, 'bool', 'GY-80 errors on (bias, drift, noise); false: ideal '
                       'sensors (quantisation of the IMU registers remains)'),
    'sensors.seed': P(0, 'integer', 'Seed of every random quantity of the sensors', 0,
                      2 ** 31 - 1),
    'sensors.imu_rate_hz': P(0.0, 'double', 'Rate of imu/data_raw: an integer multiple m of '
                             'control_rate_hz (0: = control_rate_hz); m > 1 integrates each '
                             'period in m pieces', 0.0, 1e6),
    'sensors.encoder_counts_per_rev': P(4096, 'integer', 'Encoder counts per wheel revolution '
                                        '(after x4 decoding)', 1, 2 ** 31 - 1),
    'sensors.encoder_quantisation': P(True, 'bool', 'wheels/state from the encoder model '
                                      '(whole counts, speed from count differences); false: '
                                      'exact wheel angle and speed'),
    'sensors.encoder_spike_probability': P(0.0, 'double', 'Probability per reading of a torn '
                                           'encoder read (spike)', 0.0, 1.0),
    'sensors.publish_imu_data': P(True, 'bool', 'Publish imu/data from the truth (for runs '
                                  'without an estimator)'),
    'sensors.imu_data_orientation_noise_rad': P(0.0, 'double', 'Standard deviation of a random '
                                                'rotation (body axes) added to the imu/data '
                                                'orientation, rad', 0.0, 1.0),
    'sensors.mag_wheel_coupling_scale': P(0.0, 'double', 'Scale of the magnetometer field of '
                                          'the wheel motors (1: the illustrative coupling of '
                                          'the sensor model, 12 V on a wheel adds half the '
                                          'Earth field; 0: magnetometer clear of the motors)',
                                          0.0, 100.0),
}
del P


@dataclass
class SimConfig:
    """Everything the plant runtime needs, validated."""

    plant: PlantParams
    initial_state: PlantState
    disturbance: object
    control_rate_hz: float
    substeps: int
    time_mode: str
    command_timeout_s: float
    duration_s: float
    publish_clock: bool
    diagnostics_period_s: float
    start_grace_s: float
    resend_period_s: float
    noise: bool
    seed: int
    imu_per_period: int
    encoder_counts_per_rev: int
    encoder_quantisation: bool
    encoder_spike_probability: float
    publish_imu_data: bool
    imu_data_orientation_noise_rad: float
    mag_wheel_coupling_scale: float = 0.0
    wait_for_subscribers: tuple = ()

    @property
    def period_s(self):
        """Control period, s (1 / control_rate_hz, as the scenario runner uses)."""
        return 1.0 / self.control_rate_hz

    @property
    def n_steps(self):
        """Number of control periods to run (0: no limit)."""
        return int(round(self.duration_s * self.control_rate_hz)) if self.duration_s else 0

    def stamp_ns(self, k, m=1):
        """Simulated time of sample k at m samples per period, integer ns (no drift):
        k * 1e9 / (m * control_rate_hz) rounded, in exact integer arithmetic (k * 10_000_000
        at 100 Hz)."""
        rate = Fraction(self.control_rate_hz)
        num, den = 1_000_000_000 * rate.denominator, rate.numerator * m
        return (2 * k * num + den) // (2 * den)


def _schema():
    """The plant's :class:`testbed_common.parameters.Schema`, from :data:`PARAMETERS` (the
    node declares it: descriptors, parameter-file checks, run-time guard)."""
    params = {}
    for name, p in PARAMETERS.items():
        choices = tuple(c.strip() for c in p.constraints.split('|')) \
            if p.kind == 'string' and '|' in p.constraints else ()
        params[name] = SchemaParam(p.kind, p.default, p.description, ge=p.lo, le=p.hi,
                                   choices=choices, settable=not p.read_only,
                                   check_text='' if choices else p.constraints)
    return Schema('sim_plant', params)


def defaults():
    """{name: default} of every parameter."""
    return {name: p.default for name, p in PARAMETERS.items()}


def _sub(values, prefix):
    """{key without prefix: value} of the set parameters under ``prefix``."""
    n = len(prefix)
    return {k[n:]: v for k, v in values.items()
            if k.startswith(prefix) and '.' not in k[n:] and v is not None}


def _checked_scalars(sec, names):
    """Type and range checks of the scalar parameters ``names`` of one section."""
    out = {}
    for key in names:
        p = PARAMETERS[(sec.path + '.' if sec.path else '') + key]
        if p.kind == 'double':
            out[key] = sec.number(key, required=True, ge=p.lo, le=p.hi)
        elif p.kind == 'integer':
            out[key] = sec.integer(key, required=True, ge=p.lo, le=p.hi)
        elif p.kind == 'bool':
            out[key] = sec.boolean(key, required=True)
        elif p.kind == 'string':
            out[key] = sec.string(key, required=True)
    return out


def load(values, source=SOURCE):
    """Validate ``{name: value}`` (missing or None: the default) into a :class:`SimConfig`.

    Raises:
        ConfigError: naming the parameter and the rule, e.g.
            ``ROS parameters: time_mode: unknown value 'fast'; expected one of ...``.
    """
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise ConfigError(f'{source}: {unknown[0]}: unknown parameter of the plant node')
    v = defaults()
    v.update({k: val for k, val in values.items() if val is not None})

    # --- plant: the builder checks J (SPD, symmetric, wheels), vectors, e_max, damping
    psec = Section(_sub(v, 'plant.'), source, 'plant')
    params = plant_params(psec)

    # --- initial state: attitude checked here under the flat names, then the builder
    isec = Section(_sub(v, 'initial.'), source, 'initial')
    if isec.has('q_wxyz') and isec.has('euler_321_deg'):
        isec.fail('q_wxyz', 'give either initial.q_wxyz or initial.euler_321_deg, not both')
    if isec.has('q_wxyz'):
        q = isec.vector('q_wxyz', n=4, scalar_ok=False)
        norm = math.sqrt(float(q @ q))
        if abs(norm - 1.0) > 1e-6:
            isec.fail('q_wxyz', f'must be a unit quaternion (norm {norm:.9g})')
        attitude = {'quaternion_wxyz': [float(x) for x in q]}
    else:
        e = isec.vector('euler_321_deg', default=[0.0, 0.0, 0.0], scalar_ok=False)
        if not -90.0 <= e[1] <= 90.0:
            isec.fail('euler_321_deg[1]', f'pitch must be in [-90, 90] deg, got {e[1]}')
        attitude = {'yaw_deg': float(e[0]), 'pitch_deg': float(e[1]), 'roll_deg': float(e[2])}
    omega = isec.vector('omega_rad_s', scalar_ok=False, required=True)
    Omega = isec.vector('Omega_rad_s', scalar_ok=False, required=True)
    isec.finish()
    state = initial_state(Section({'attitude': attitude, 'omega_rad_s': list(omega),
                                   'Omega_rad_s': list(Omega)}, source, 'initial'))

    # --- disturbances: checked under the flat names, mapped onto the builder's list
    items = []
    hsec = Section(_sub(v, 'disturbance.harmonic.'), source, 'disturbance.harmonic')
    amp = hsec.vector('amplitude_Nm', scalar_ok=False, required=True)
    freq = _checked_scalars(hsec, ['frequency_rad_s'])['frequency_rad_s']
    phase = hsec.vector('phase_rad', scalar_ok=False, required=True)
    hsec.finish()
    if any(amp):
        items.append({'type': 'harmonic', 'amplitude_Nm': list(amp), 'frequency_rad_s': freq,
                      'phase_rad': list(phase)})
    dsec = Section(_sub(v, 'disturbance.'), source, 'disturbance')
    const = dsec.vector('constant_Nm', scalar_ok=False, required=True)
    dsec.finish()
    if any(const):
        items.append({'type': 'constant', 'torque_Nm': list(const)})
    csec = Section(_sub(v, 'disturbance.cm_offset.'), source, 'disturbance.cm_offset')
    c = _checked_scalars(csec, ['mass_kg', 'g_m_s2'])
    r_cm = csec.vector('r_cm_m', scalar_ok=False, required=True)
    csec.finish()
    if c['mass_kg'] > 0.0 and any(r_cm):
        if not c['g_m_s2'] > 0.0:
            csec.fail('g_m_s2', f'must be > 0, got {c["g_m_s2"]}')
        items.append({'type': 'gravity_offset', 'mass_kg': c['mass_kg'], 'r_cm_m': list(r_cm),
                      'g_m_s2': c['g_m_s2']})
    torque = disturbance(items, source)

    # --- simulation and sensors
    top = Section({k: val for k, val in v.items() if '.' not in k}, source, '')
    s = _checked_scalars(top, [k for k in PARAMETERS if '.' not in k])
    top.string('time_mode', choices=TIME_MODES)
    top.finish()
    lsec = Section(_sub(v, 'lockstep.'), source, 'lockstep')
    lk = _checked_scalars(lsec, ['start_grace_s', 'resend_period_s', 'wait_for_subscribers'])
    lsec.finish()
    ssec = Section(_sub(v, 'sensors.'), source, 'sensors')
    sn = _checked_scalars(ssec, [k[len('sensors.'):] for k in PARAMETERS
                                 if k.startswith('sensors.')])
    ssec.finish()
    imu_rate = sn['imu_rate_hz'] or s['control_rate_hz']
    ratio = imu_rate / s['control_rate_hz']
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * ratio:
        ssec.fail('imu_rate_hz', f'must be an integer multiple of control_rate_hz '
                  f'({s["control_rate_hz"]:g} Hz), got {imu_rate:g} Hz')
    if s['substeps'] % m:
        ssec.fail('imu_rate_hz', f'{imu_rate:g} Hz gives {m} IMU samples per control period; '
                  f'substeps ({s["substeps"]}) must be a multiple of {m}')
    return SimConfig(
        plant=params, initial_state=state, disturbance=torque,
        control_rate_hz=s['control_rate_hz'], substeps=s['substeps'],
        time_mode=s['time_mode'], command_timeout_s=s['command_timeout_s'],
        duration_s=s['duration_s'], publish_clock=s['publish_clock'],
        diagnostics_period_s=s['diagnostics_period_s'],
        start_grace_s=lk['start_grace_s'], resend_period_s=lk['resend_period_s'],
        noise=sn['noise'], seed=sn['seed'], imu_per_period=m,
        encoder_counts_per_rev=sn['encoder_counts_per_rev'],
        encoder_quantisation=sn['encoder_quantisation'],
        encoder_spike_probability=sn['encoder_spike_probability'],
        publish_imu_data=sn['publish_imu_data'],
        imu_data_orientation_noise_rad=sn['imu_data_orientation_noise_rad'],
        mag_wheel_coupling_scale=sn['mag_wheel_coupling_scale'],
        wait_for_subscribers=tuple(t.strip() for t in lk['wait_for_subscribers'].split(',')
                                   if t.strip()))


def check_command_timeout(value, source=SOURCE):
    """Validated new value of ``command_timeout_s`` (runtime change), s."""
    p = PARAMETERS['command_timeout_s']
    sec = Section({'command_timeout_s': value}, source)
    return sec.number('command_timeout_s', required=True, ge=p.lo, le=p.hi)


#: The plant node's parameter schema.
SCHEMA = _schema()

__all__ = ['ConfigError', 'PARAMETERS', 'SCHEMA', 'SimConfig', 'TIME_MODES',
           'check_command_timeout', 'defaults', 'load']
