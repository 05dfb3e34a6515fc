"""A scenario gives the nodes on the graph what it uses in process: the parameter files the graph
run writes (testbed_bringup.node_parameters_from_scenario), read back as the nodes read them and
built by the nodes' own pure functions, give the same law, reference, plant, initial state and
disturbance as the in-process run; the euler_harmonic trajectory included.

The references of the euler_harmonic check are computed here from the file's numbers (the
3-2-1 angles offset + a sin(w t + phase) and the body rates of docs/model.md), not taken from
the code under test.
"""
import math

import numpy as np
import pytest
import yaml

from attitude_control.controller_schema import build_runtime, parameter_values
from sim_plant import plant_schema
from testbed_bringup.node_parameters_from_scenario import (controller_params, plant_params,
                                                           read_params_file, write_params_file)
from testbed_bringup.scenario_config import load_scenario
from testbed_common import quaternion as Q
from testbed_common.testing.paths import CONFIG
from testbed_common.validation import ConfigError

SCENARIOS = sorted((CONFIG / 'scenarios').glob('*.yaml'))
TIMES = (0.0, 0.37, 5.0, 12.345, 29.99)
HARMONICS = {'yaw': {'amplitude_rad': 0.2, 'frequency_rad_s': 0.15, 'phase_rad': 0.3,
                     'offset_rad': -0.05},
             'pitch': {'amplitude_rad': 0.1, 'frequency_rad_s': 0.07, 'phase_rad': 1.0},
             'roll': {'amplitude_rad': -0.05, 'frequency_rad_s': 0.2, 'offset_rad': 0.02}}


def write(tmp_path, data, name='scenario.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({'base': str(CONFIG / 'params' / 'section6.yaml'), **data}))
    return path


def controller_on_the_graph(sc, tmp_path):
    """The controller node's runtime and law configuration from the parameter file the graph
    run writes, read back as rcl reads it and checked against the node's schema.
    """
    path = write_params_file(tmp_path / 'controller.yaml', 'attitude_controller',
                             controller_params(sc))
    values = parameter_values(read_params_file(path, 'attitude_controller'), str(path))
    return build_runtime(values, str(path))


def plant_on_the_graph(sc, tmp_path):
    path = write_params_file(tmp_path / 'sim_plant.yaml', 'sim_plant', plant_params(sc))
    return plant_schema.load(read_params_file(path, 'sim_plant'), str(path))


def angles(t):
    """(psi, theta, phi) and their rates at t, from HARMONICS (rad, rad/s)."""
    out = []
    for axis in ('yaw', 'pitch', 'roll'):
        h = HARMONICS[axis]
        a, w = h['amplitude_rad'], h['frequency_rad_s']
        x = w * t + h.get('phase_rad', 0.0)
        out.append((h.get('offset_rad', 0.0) + a * math.sin(x), a * w * math.cos(x)))
    return out


def test_euler_harmonic_runs_on_the_graph_with_the_in_process_reference(tmp_path):
    sc = load_scenario(write(tmp_path, {'simulation': {'duration_s': 30.0},
                                        'trajectory': {'type': 'euler_harmonic', **HARMONICS}}))
    assert controller_params(sc)['trajectory.type'] == 'euler_harmonic'
    rt, _ = controller_on_the_graph(sc, tmp_path)
    for t in TIMES:
        graph, in_process = rt.trajectory.reference(t), sc.trajectory.reference(t)
        for field in ('q_d', 'omega_d', 'omega_dot_d'):
            np.testing.assert_array_equal(getattr(graph, field), getattr(in_process, field))
        (psi, dpsi), (th, dth), (ph, dph) = angles(t)
        q = Q.from_euler_321(psi, th, ph)
        assert np.allclose(graph.q_d, q, atol=1e-15) or np.allclose(graph.q_d, -q, atol=1e-15)
        omega = [dph - dpsi * math.sin(th),
                 dth * math.cos(ph) + dpsi * math.sin(ph) * math.cos(th),
                 -dth * math.sin(ph) + dpsi * math.cos(ph) * math.cos(th)]
        np.testing.assert_allclose(graph.omega_d, omega, rtol=0.0, atol=1e-15)
    assert abs(angles(12.345)[0][0]) > 0.05           # (the path moves: the check can fail)


def _law_fields(cfg):
    a, g, pd, act = cfg.adaptation, cfg.gains, cfg.pd, cfg.actuator
    return {'type': cfg.type, 'period_s': cfg.period_s,
            'disturbance_estimation': cfg.disturbance_estimation, 'J_hat0': cfg.J_hat0.tolist(),
            'J_w': act.J_w.tolist(), 'T_m': act.T_m.tolist(), 'K_G': act.K_G.tolist(),
            'e_max': act.e_max, 'damping': act.damping, 'lam': g.lam, 'K': g.K.tolist(),
            'P': g.P.tolist(), 'phi': g.phi, 'switching': g.switching,
            'equivalent_acceleration': g.equivalent_acceleration, 'Gamma': a.Gamma.tolist(),
            'Gamma1': a.Gamma1.tolist(), 's_gate': a.s_gate,
            'freeze_on_saturation': a.freeze_on_saturation,
            'min_diag_fraction': a.min_diag_fraction,
            'decorrelated_regressor': a.decorrelated_regressor, 'J_hat_max': a.J_hat_max,
            'K_p': pd.K_p.tolist(), 'K_d': pd.K_d.tolist(), 'pd_lam': pd.lam}


@pytest.mark.parametrize('path', SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_gives_the_controller_node_its_law_and_reference(tmp_path, path):
    sc = load_scenario(path)
    rt, cfg = controller_on_the_graph(sc, tmp_path)
    assert _law_fields(cfg) == _law_fields(sc.controller)
    for t in TIMES:
        np.testing.assert_array_equal(rt.trajectory.reference(t).q_d,
                                      sc.trajectory.reference(t).q_d)


def _plant_fields(plant, state):
    return {'J': plant.J.tolist(), 'J_w': plant.J_w.tolist(), 'T_m': plant.T_m.tolist(),
            'K_G': plant.K_G.tolist(), 'e_max': plant.e_max, 'damping': plant.damping,
            'q': state.q.tolist(), 'omega': state.omega.tolist(), 'Omega': state.Omega.tolist()}


@pytest.mark.parametrize('path', SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_gives_the_plant_node_its_testbed(tmp_path, path):
    sc = load_scenario(path)
    cfg = plant_on_the_graph(sc, tmp_path)
    assert _plant_fields(cfg.plant, cfg.initial_state) == _plant_fields(sc.plant,
                                                                        sc.initial_state)
    assert (cfg.control_rate_hz, cfg.substeps, cfg.duration_s) == (
        sc.simulation.control_rate_hz, sc.simulation.substeps, sc.simulation.duration_s)
    for t in TIMES:
        assert cfg.disturbance(t, sc.initial_state.q) == sc.disturbance(t, sc.initial_state.q)


def test_the_paper_torque_on_the_graph(tmp_path):
    cfg = plant_on_the_graph(load_scenario(CONFIG / 'scenarios' / 'fig6.yaml'), tmp_path)
    for t in TIMES:
        w = 0.03 * t
        assert cfg.disturbance(t, None) == pytest.approx(
            (0.03 * math.cos(w), 0.03 * math.sin(w), -0.03 * math.cos(w)), abs=1e-15)


def test_every_disturbance_term_and_a_quaternion_attitude_on_the_graph(tmp_path):
    data = yaml.safe_load((CONFIG / 'params' / 'section6.yaml').read_text())
    data.update(initial_state={'attitude': {'quaternion_wxyz': [0.9, 0.1, -0.3, 0.3]},
                               'omega_rad_s': [0.01, -0.02, 0.005], 'Omega_rad_s': 3.0},
                disturbance=[{'type': 'harmonic', 'amplitude_Nm': [0.01, 0.0, 0.02],
                              'frequency_rad_s': 0.1, 'phase_rad': [0.0, 0.5, 1.0]},
                             {'type': 'constant', 'torque_Nm': [1e-3, -2e-3, 0.0]},
                             {'type': 'gravity_offset', 'mass_kg': 25.0,
                              'r_cm_m': [1e-4, 0.0, 3e-4], 'g_m_s2': 9.81}])
    path = tmp_path / 'own.yaml'
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(path)
    cfg = plant_on_the_graph(sc, tmp_path)
    assert _plant_fields(cfg.plant, cfg.initial_state) == _plant_fields(sc.plant,
                                                                        sc.initial_state)
    q = Q.from_euler_321(-0.4, 0.3, 0.2)
    for t in TIMES:
        tau = cfg.disturbance(t, q)
        assert tau == sc.disturbance(t, q)
    assert tau != cfg.disturbance(0.0, Q.IDENTITY)       # (the terms act: the check can fail)


def test_two_terms_of_one_type_are_refused_for_the_graph_only(tmp_path):
    sc = load_scenario(write(tmp_path, {'disturbance': [
        {'type': 'paper_harmonic'},
        {'type': 'harmonic', 'amplitude_Nm': 0.01, 'frequency_rad_s': 0.2}]}))
    assert sc.disturbance(1.0, None) != (0.0, 0.0, 0.0)            # in process: both terms
    with pytest.raises(ConfigError, match=r'disturbance\[1\]: the plant node takes one '
                                          r'harmonic term'):
        plant_params(sc)
