"""A validated scenario -> the ROS parameters of the controller and simulated-plant nodes.

So any scenario file can run on the ROS graph exactly as it runs in process: the main job and
the integration tests write these dicts as ``--params-file`` YAML for each node.
"""
import math

import numpy as np
import yaml

from testbed_common.parameters.files import matches, sections
from testbed_common.parameters.schema import ParamError

from attitude_control import quaternion as Q
from attitude_control.validation import ConfigError

GRAPH_TRAJECTORIES = ('hold', 'section6', 'section7', 'eigen_axis_slew')


def _list(v):
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def _euler_deg(att):
    """[yaw, pitch, roll] in degrees of a scenario attitude mapping."""
    if 'quaternion_wxyz' in att:
        y, p, r = Q.to_euler_321(np.asarray(att['quaternion_wxyz'], dtype=float))
        return [math.degrees(y), math.degrees(p), math.degrees(r)]
    return [float(att.get('yaw_deg', 0.0)), float(att.get('pitch_deg', 0.0)),
            float(att.get('roll_deg', 0.0))]


def controller_params(sc, auto_arm=True):
    """Flat parameter dict of the controller node (``attitude_controller``)."""
    c = sc.controller
    g, a, pd, act = c.gains, c.adaptation, c.pd, c.actuator
    p = {
        'control_rate_hz': float(sc.simulation.control_rate_hz),
        'auto_arm': bool(auto_arm),
        'controller.type': c.type,
        'controller.lambda_per_s': float(g.lam),
        'controller.K_N_m_s_per_rad': _list(g.K),
        'controller.P_N_m': _list(g.P),
        'controller.phi_rad_s': float(g.phi),
        'controller.switching': g.switching,
        'controller.equivalent_acceleration': g.equivalent_acceleration,
        'controller.J_hat0_kg_m2': _list(c.J_hat0),
        'controller.J_w_kg_m2': _list(act.J_w),
        'controller.T_m_s': _list(act.T_m),
        'controller.K_G_rad_per_s_V': _list(act.K_G),
        'controller.e_max_V': float(act.e_max),
        'controller.damping': act.damping,
        'controller.Gamma_gain': 1.0,
        'controller.Gamma_weights': _list(a.Gamma),
        'controller.Gamma1_per_s': _list(a.Gamma1),
        'controller.s_gate_rad_s': float(a.s_gate) if math.isfinite(a.s_gate) else 1e12,
        'controller.freeze_on_saturation': bool(a.freeze_on_saturation),
        'controller.min_diag_fraction': float(a.min_diag_fraction),
        'controller.disturbance_estimation': bool(c.disturbance_estimation),
        'controller.decorrelated_regressor': bool(a.decorrelated_regressor),
        'controller.J_hat_max_kg_m2': float(a.J_hat_max) if math.isfinite(a.J_hat_max)
        else 1e6,
        'controller.K_p_N_m': _list(pd.K_p),
        'controller.K_d_N_m_s_per_rad': _list(pd.K_d),
    }
    t = sc.trajectory_spec
    kind = t.get('type')
    if kind not in GRAPH_TRAJECTORIES:
        raise ConfigError(f'{sc.source}: trajectory.type: {kind!r} is not available on the ROS '
                          f'graph (use one of {", ".join(GRAPH_TRAJECTORIES)})')
    p['trajectory.type'] = kind
    if kind == 'hold':
        p['trajectory.attitude_euler_321_deg'] = _euler_deg(t['attitude'])
    elif kind == 'eigen_axis_slew':
        p['trajectory.start_euler_321_deg'] = _euler_deg(t['start'])
        p['trajectory.end_euler_321_deg'] = _euler_deg(t['end'])
        p['trajectory.t_start_s'] = float(t.get('t_start_s', 0.0))
        p['trajectory.duration_s'] = float(t['duration_s'])
    return p


def plant_params(sc, time_mode='lockstep', noise=False, seed=0, duration=True):
    """Flat parameter dict of the simulated-plant node (``sim_plant``)."""
    pl, s0 = sc.plant, sc.initial_state
    p = {
        'plant.J_kg_m2': _list(pl.J),
        'plant.J_w_kg_m2': _list(pl.J_w),
        'plant.T_m_s': _list(pl.T_m),
        'plant.K_G_rad_per_s_V': _list(pl.K_G),
        'plant.e_max_V': float(pl.e_max),
        'plant.damping': pl.damping,
        'initial.q_wxyz': _list(s0.q),
        'initial.omega_rad_s': _list(s0.omega),
        'initial.Omega_rad_s': _list(s0.Omega),
        'control_rate_hz': float(sc.simulation.control_rate_hz),
        'substeps': int(sc.simulation.substeps),
        'time_mode': time_mode,
        'duration_s': float(sc.simulation.duration_s) if duration else 0.0,
        'sensors.noise': bool(noise),
        'sensors.seed': int(seed),
        'sensors.encoder_quantisation': bool(noise),
    }
    harmonic = None
    for i, d in enumerate(sc.disturbance_spec):
        kind = d.get('type')
        if kind in ('paper_harmonic', 'harmonic'):
            if harmonic is not None:
                raise ConfigError(f'{sc.source}: disturbance[{i}]: the plant node takes one '
                                  'harmonic torque')
            if kind == 'paper_harmonic':
                a = float(d.get('amplitude_Nm', 0.03))
                harmonic = ([a, a, -a], float(d.get('frequency_rad_s', 0.03)),
                            [0.0, -0.5 * math.pi, 0.0])
            else:
                harmonic = (_list(np.broadcast_to(d['amplitude_Nm'], 3)),
                            float(d['frequency_rad_s']),
                            _list(np.broadcast_to(d.get('phase_rad', 0.0), 3)))
        elif kind == 'constant':
            p['disturbance.constant_Nm'] = _list(np.broadcast_to(d['torque_Nm'], 3))
        elif kind == 'gravity_offset':
            p['disturbance.cm_offset.mass_kg'] = float(d['mass_kg'])
            p['disturbance.cm_offset.r_cm_m'] = _list(np.broadcast_to(d['r_cm_m'], 3))
    amp, w, ph = harmonic if harmonic else ([0.0, 0.0, 0.0], 0.0, [0.0, 0.0, 0.0])
    p['disturbance.harmonic.amplitude_Nm'] = amp
    p['disturbance.harmonic.frequency_rad_s'] = w
    p['disturbance.harmonic.phase_rad'] = ph
    return p


def write_params_file(path, node_name, params):
    """Write ``{/**/node_name: {ros__parameters: params}}`` (nested at the dots) to ``path``:
    the section matches the node in any namespace (rcl's wildcard), so a namespaced graph
    gets the same parameters."""
    nested = {}
    for key, value in params.items():
        d = nested
        parts = key.split('.')
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = value
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({f'/**/{node_name}': {'ros__parameters': nested}}, f, sort_keys=False)
    return path


def flat_parameters(nested, prefix=''):
    """A nested ``ros__parameters`` mapping -> flat names (``a: {b: 1}`` -> ``a.b``), as rcl
    reads a parameter file; the inverse of the nesting :func:`write_params_file` does."""
    out = {}
    for key, value in nested.items():
        if isinstance(value, dict):
            out.update(flat_parameters(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def read_params_file(path, node_name, namespace=''):
    """Flat parameters a ROS 2 parameter file gives ``node_name`` (in ``namespace``): every
    section that matches it as rcl matches them (``name``, ``/**/name``, ``/**``), later ones
    winning; raises ConfigError naming the file when none does."""
    fqn = f'{namespace.rstrip("/")}/{node_name}' if namespace else f'/{node_name}'
    try:
        found = [values for key, values in sections(str(path)) if matches(key, fqn)]
    except ParamError as exc:
        raise ConfigError(str(exc)) from None
    if not found:
        raise ConfigError(f'{path}: no ros__parameters section for {node_name}')
    out = {}
    for values in found:
        out.update(values)
    return out
