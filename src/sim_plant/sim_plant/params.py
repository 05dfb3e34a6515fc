"""Validated plant parameters: the physical testbed, its initial state and its disturbances.

Uses the checked-section helper of attitude_control (pure, no control law), so a bad value
names the file, the key and the rule.
"""
import math

from attitude_control.validation import (attitude_from, check_inertia_vs_wheels, DAMPING_MODES,
                                         Section)
from .disturbances import (ConstantTorque, GravityOffsetTorque, HarmonicTorque, NoTorque,
                           SumOfTorques)
from .dynamics import PlantParams, PlantState

DISTURBANCE_TYPES = ('harmonic', 'paper_harmonic', 'constant', 'gravity_offset')


def plant_params(sec):
    """PlantParams of a ``plant`` section (J_kg_m2, J_w_kg_m2, T_m_s, K_G_rad_per_s_V, e_max_V,
    damping)."""
    J = sec.matrix3('J_kg_m2', required=True)
    J_w = sec.vector('J_w_kg_m2', required=True, positive=True)
    check_inertia_vs_wheels(J, J_w, lambda rule: sec.fail('J_kg_m2', rule))
    params = PlantParams(J=J, J_w=J_w,
                         T_m=sec.vector('T_m_s', required=True, positive=True),
                         K_G=sec.vector('K_G_rad_per_s_V', required=True, positive=True),
                         e_max=sec.number('e_max_V', required=True, gt=0.0),
                         damping=sec.string('damping', default='relative',
                                            choices=DAMPING_MODES))
    sec.finish()
    return params


def initial_state(sec):
    """PlantState of an ``initial_state`` section (attitude, omega_rad_s, Omega_rad_s)."""
    q = attitude_from(sec, 'attitude')
    state = PlantState(q=q, omega=sec.vector('omega_rad_s', default=0.0),
                       Omega=sec.vector('Omega_rad_s', default=0.0))
    sec.finish()
    return state


def disturbance(items, source, path='disturbance'):
    """Torque callable of a ``disturbance`` list (empty or None: no torque)."""
    if items is None or items == []:
        return NoTorque()
    if not isinstance(items, list):
        Section({}, source, '').fail(path, 'must be a list of disturbances')
    parts = []
    for i, item in enumerate(items):
        sec = Section(item, source, f'{path}[{i}]')
        kind = sec.string('type', required=True, choices=DISTURBANCE_TYPES)
        if kind == 'paper_harmonic':
            a = sec.number('amplitude_Nm', default=0.03)
            w = sec.number('frequency_rad_s', default=0.03, ge=0.0)
            parts.append(HarmonicTorque((a, a, -a), w, (0.0, -0.5 * math.pi, 0.0)))
        elif kind == 'harmonic':
            parts.append(HarmonicTorque(sec.vector('amplitude_Nm', required=True),
                                        sec.number('frequency_rad_s', required=True, ge=0.0),
                                        sec.vector('phase_rad', default=0.0)))
        elif kind == 'constant':
            parts.append(ConstantTorque(sec.vector('torque_Nm', required=True)))
        else:
            r = sec.vector('r_cm_m', required=True)
            parts.append(GravityOffsetTorque(sec.number('mass_kg', required=True, gt=0.0), r,
                                             sec.number('g_m_s2', default=9.80665, gt=0.0)))
        sec.finish()
    return parts[0] if len(parts) == 1 else SumOfTorques(parts)
