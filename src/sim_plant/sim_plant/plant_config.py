"""The simulated plant's typed configuration (pure): the physical testbed, its initial state and
its disturbance torque, built from checked values, and the plant node's run settings
(:class:`SimConfig`).

The values are named as the plant node's parameters (names, defaults, units and rules:
:data:`sim_plant.plant_schema.SCHEMA`) and each is already within its rule, whether it came from
the node's parameter files (:func:`sim_plant.plant_schema.load`) or from a scenario file (whose
sections testbed_bringup.scenario_config maps onto the same names). What is checked here are
the combinations no single rule covers: J - diag(J_w) positive definite, at most one initial
attitude. Every error names the source and the parameter.
"""
from dataclasses import dataclass
from fractions import Fraction
import math

import numpy as np

from testbed_common import quaternion as Q
from testbed_common.validation import check_inertia_vs_wheels, ConfigError
from .disturbances import (ConstantTorque, GravityOffsetTorque, HarmonicTorque, NoTorque,
                           SumOfTorques)
from .dynamics import PlantParams, PlantState

#: The paper's section-6 disturbance [0.03 cos 0.03t, 0.03 sin 0.03t, -0.03 cos 0.03t] N m, the
#: plant node's default and a scenario's ``paper_harmonic`` term (:func:`paper_harmonic`):
#: amplitude a N m on the axes with signs (1, 1, -1), frequency rad/s, phases rad.
PAPER_TORQUE_AMPLITUDE_NM = 0.03
PAPER_TORQUE_FREQUENCY_RAD_S = 0.03
PAPER_TORQUE_SIGNS = (1.0, 1.0, -1.0)
PAPER_TORQUE_PHASE_RAD = (0.0, -0.5 * math.pi, 0.0)
#: The kinds of disturbance term (:func:`disturbance_torque`).
TERM_TYPES = ('harmonic', 'constant', 'gravity_offset')


def _fail(source):
    def fail(name, rule):
        raise ConfigError(f'{source}: {name}: {rule}')
    return fail


def _vector(values, name):
    return np.array(values[name], dtype=float)


def physical_plant(values, source):
    """:class:`~sim_plant.dynamics.PlantParams` of the checked ``plant.*`` values (J_kg_m2 as 9
    numbers row-major, J_w_kg_m2, T_m_s, K_G_rad_per_s_V, e_max_V, damping); ConfigError naming
    ``plant.J_kg_m2`` if the wheels outweigh the body.
    """
    J = _vector(values, 'plant.J_kg_m2').reshape(3, 3)
    J_w = _vector(values, 'plant.J_w_kg_m2')
    check_inertia_vs_wheels(J, J_w, lambda rule: _fail(source)('plant.J_kg_m2', rule))
    return PlantParams(J=J, J_w=J_w, T_m=_vector(values, 'plant.T_m_s'),
                       K_G=_vector(values, 'plant.K_G_rad_per_s_V'),
                       e_max=float(values['plant.e_max_V']), damping=values['plant.damping'])


def initial_state(values, source):
    """:class:`~sim_plant.dynamics.PlantState` of the checked ``initial.*`` values: the attitude
    from ``initial.q_wxyz`` (normalized) or ``initial.euler_321_deg`` (3-2-1, deg; neither: the
    identity), the body rate ``initial.omega_rad_s`` and the wheel speeds
    ``initial.Omega_rad_s`` (rad/s).
    """
    q_wxyz, euler = values.get('initial.q_wxyz'), values.get('initial.euler_321_deg')
    if q_wxyz is not None and euler is not None:
        _fail(source)('initial.q_wxyz',
                      'give either initial.q_wxyz or initial.euler_321_deg, not both')
    if q_wxyz is not None:
        q = np.array(q_wxyz, dtype=float)
        q = q / float(np.linalg.norm(q))
    elif euler is not None:
        q = Q.from_euler_321(*(math.radians(float(a)) for a in euler))
    else:
        q = Q.IDENTITY.copy()
    return PlantState(q=q, omega=_vector(values, 'initial.omega_rad_s'),
                      Omega=_vector(values, 'initial.Omega_rad_s'))


def paper_harmonic(amplitude_Nm, frequency_rad_s):
    """The harmonic term of the paper's torque shape (:data:`PAPER_TORQUE_SIGNS`,
    :data:`PAPER_TORQUE_PHASE_RAD`) with amplitude ``amplitude_Nm`` (N m) and frequency
    ``frequency_rad_s`` (rad/s).
    """
    return {'type': 'harmonic',
            'amplitude_Nm': [s * float(amplitude_Nm) for s in PAPER_TORQUE_SIGNS],
            'frequency_rad_s': float(frequency_rad_s),
            'phase_rad': list(PAPER_TORQUE_PHASE_RAD)}


def node_terms(values, source):
    """The disturbance terms of the checked ``disturbance.*`` values (a term whose amplitude,
    torque or offset is all zero, or whose mass is 0, is no term); ConfigError naming
    ``disturbance.cm_offset.g_m_s2`` if a centre-of-mass offset has no gravity.
    """
    terms = []
    amplitude = values['disturbance.harmonic.amplitude_Nm']
    if any(amplitude):
        terms.append({'type': 'harmonic', 'amplitude_Nm': list(amplitude),
                      'frequency_rad_s': values['disturbance.harmonic.frequency_rad_s'],
                      'phase_rad': list(values['disturbance.harmonic.phase_rad'])})
    if any(values['disturbance.constant_Nm']):
        terms.append({'type': 'constant', 'torque_Nm': list(values['disturbance.constant_Nm'])})
    mass, r_cm = values['disturbance.cm_offset.mass_kg'], values['disturbance.cm_offset.r_cm_m']
    if mass > 0.0 and any(r_cm):
        g = values['disturbance.cm_offset.g_m_s2']
        if not g > 0.0:
            _fail(source)('disturbance.cm_offset.g_m_s2', f'must be > 0, got {g}')
        terms.append({'type': 'gravity_offset', 'mass_kg': mass, 'r_cm_m': list(r_cm),
                      'g_m_s2': values['disturbance.cm_offset.g_m_s2']})
    return terms


def disturbance_torque(terms):
    """The torque callable of checked disturbance ``terms`` (body axes, N m), each a mapping:
    ``harmonic`` (amplitude_Nm, frequency_rad_s, phase_rad: a_i cos(w t + phase_i)),
    ``constant`` (torque_Nm) or ``gravity_offset`` (mass_kg, r_cm_m, g_m_s2); no term: none.
    """
    parts = []
    for t in terms:
        if t['type'] == 'harmonic':
            parts.append(HarmonicTorque(t['amplitude_Nm'], t['frequency_rad_s'], t['phase_rad']))
        elif t['type'] == 'constant':
            parts.append(ConstantTorque(t['torque_Nm']))
        elif t['type'] == 'gravity_offset':
            parts.append(GravityOffsetTorque(t['mass_kg'], t['r_cm_m'], t['g_m_s2']))
        else:
            raise ValueError(f'unknown disturbance term {t["type"]!r}; expected one of '
                             f'{", ".join(TERM_TYPES)}')
    if not parts:
        return NoTorque()
    return parts[0] if len(parts) == 1 else SumOfTorques(parts)


@dataclass(frozen=True)
class SimConfig:
    """Everything the plant runtime needs, checked (:func:`sim_plant.plant_schema.load`; each
    field is the parameter of the same name, see :data:`sim_plant.plant_schema.SCHEMA`).

    Attributes:
        plant: the physical testbed.
        initial_state: the state at t0 (copied by whoever steps it).
        disturbance: the torque callable, body axes, N m.
        control_rate_hz: control rate, Hz.
        substeps: RK4 sub-steps per control period.
        time_mode: 'lockstep' or 'realtime'.
        command_timeout_s: realtime: 0 V once the last command is older, s.
        duration_s: simulated time after which the plant stops stepping (0: never), s.
        publish_clock: publish /clock.
        diagnostics_period_s: period of /diagnostics, s.
        start_grace_s: lockstep: wall time from graph ready to the t0 state, s.
        resend_period_s: lockstep: re-publish period of the t0 state, s.
        noise: GY-80 errors on.
        seed: seed of the sensors' random quantities.
        imu_per_period: IMU samples per control period (sensors.imu_rate_hz / control_rate_hz).
        encoder_counts_per_rev: encoder counts per wheel revolution.
        encoder_quantisation: wheels/state from the encoder model.
        encoder_spike_probability: probability of a torn encoder read.
        publish_imu_data: publish imu/data from the truth.
        imu_data_orientation_noise_rad: standard deviation of the imu/data orientation noise,
            rad.
        mag_wheel_coupling_scale: scale of the wheel motors' field at the magnetometer.
        wait_for_subscribers: topics that must have a subscriber before t0.
    """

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
    mag_wheel_coupling_scale: float
    wait_for_subscribers: tuple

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
        at 100 Hz).
        """
        rate = Fraction(self.control_rate_hz)
        num, den = 1_000_000_000 * rate.denominator, rate.numerator * m
        return (2 * k * num + den) // (2 * den)
