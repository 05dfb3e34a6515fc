"""Bad scenario and parameter files: each gives a clear error naming the file, the key and the
rule, and nothing runs.
"""
import textwrap

import pytest

from testbed_common.validation import ConfigError
from testbed_bringup import scenario_cli
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

PARAMS = CONFIG / 'params' / 'section6.yaml'


def write(tmp_path, text, name='bad.yaml'):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).replace('BASE', str(PARAMS)))
    return p


CASES = {
    'inertia_not_symmetric': ("""
        base: BASE
        plant: {J_kg_m2: [[0.4, 0.1, 0], [0, 3.3, 0], [0, 0, 3.4]]}
        """, 'plant.J_kg_m2', 'symmetric'),
    'inertia_not_positive_definite': ("""
        base: BASE
        plant: {J_kg_m2: [[1, 2, 0], [2, 1, 0], [0, 0, 3]]}
        """, 'plant.J_kg_m2', 'positive definite'),
    'wheel_not_smaller_than_body': ("""
        base: BASE
        plant: {J_w_kg_m2: [0.5, 0.00172, 0.00172]}
        """, 'plant.J_kg_m2', 'J_w[0]'),
    'negative_gain': ("""
        base: BASE
        controller: {K_N_m_s_per_rad: [4, -4, 4]}
        """, 'controller.K_N_m_s_per_rad[1]', '> 0'),
    'zero_time_constant': ("""
        base: BASE
        plant: {T_m_s: 0.0}
        """, 'plant.T_m_s[0]', '> 0'),
    'boundary_layer_zero': ("""
        base: BASE
        controller: {phi_rad_s: 0}
        """, 'controller.phi_rad_s', '> 0'),
    'voltage_limit_negative': ("""
        base: BASE
        plant: {e_max_V: -40}
        """, 'plant.e_max_V', '> 0'),
    'unknown_controller': ("""
        base: BASE
        controller: {type: lqr}
        """, 'controller.type', 'unknown value'),
    'unknown_trajectory': ("""
        base: BASE
        trajectory: {type: spiral}
        """, 'trajectory.type', 'unknown value'),
    'unknown_key': ("""
        base: BASE
        controller: {lamda_per_s: 1.0}
        """, 'controller.lamda_per_s', 'unknown key'),
    'wrong_type': ("""
        base: BASE
        simulation: {substeps: five}
        """, 'simulation.substeps', 'integer'),
    'nan': ("""
        base: BASE
        controller: {P_N_m: .nan}
        """, 'controller.P_N_m[0]', 'finite'),
    'inf': ("""
        base: BASE
        plant: {J_kg_m2: [[.inf, 0, 0], [0, 3.3, 0], [0, 0, 3.4]]}
        """, 'plant.J_kg_m2[0][0]', 'finite'),
    'yaml_exponent_trap': ("""
        base: BASE
        controller: {Gamma_gain: 3.0e5}
        """, 'controller.Gamma_gain', 'e+5'),
    'bad_disturbance': ("""
        base: BASE
        disturbance: [{type: magnetic}]
        """, 'disturbance[0].type', 'unknown value'),
    'wrong_inertia_guess': ("""
        base: BASE
        controller: {J_hat0_kg_m2: [1, 0, 0, 0, 1, 0, 0, 0, -1]}
        """, 'controller.J_hat0_kg_m2', 'positive definite'),
    'duplicate_key': ("""
        base: BASE
        controller: {type: smc}
        controller: {type: pd}
        """, 'line 4', 'duplicate'),
    'missing_base': ("""
        base: nowhere.yaml
        """, 'base', 'not found'),
    'transient_too_long': ("""
        base: BASE
        simulation: {duration_s: 10, transient_s: 20}
        """, 'simulation.transient_s', 'shorter'),
    'not_a_unit_quaternion': ("""
        base: BASE
        initial_state: {attitude: {quaternion_wxyz: [1, 1, 0, 0]}}
        """, 'initial_state.attitude.quaternion_wxyz', 'unit'),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_file_names_file_key_and_rule(tmp_path, case):
    text, key, rule = CASES[case]
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert 'bad.yaml' in msg and key in msg and rule in msg, msg


def test_scenario_command_refuses_before_running_anything(tmp_path, capsys):
    good = write(tmp_path, 'base: BASE\nsimulation: {duration_s: 30}\n', 'good.yaml')
    bad = write(tmp_path, 'base: BASE\ncontroller: {phi_rad_s: -1}\n')
    assert scenario_cli.main([str(good), str(bad), '--out', str(tmp_path / 'o')]) == 2
    out, err = capsys.readouterr()
    assert 'controller.phi_rad_s' in err and '[1/' not in err
    assert not (tmp_path / 'o').exists()


def test_user_scenario_runs_the_same_way(tmp_path, capsys):
    own = write(tmp_path, """
        base: BASE
        name: my_slew
        simulation: {duration_s: 30, transient_s: 20}
        initial_state: {attitude: {yaw_deg: 0, pitch_deg: 0, roll_deg: 0}}
        trajectory:
          type: eigen_axis_slew
          start: {yaw_deg: 0}
          end: {yaw_deg: 30, pitch_deg: 10, roll_deg: -5}
          t_start_s: 1.0
          duration_s: 15.0
        controller: {type: adaptive_sliding, inertia_guess_scale: 2.0}
        """, 'mine.yaml')
    assert scenario_cli.main([str(own), '--out', str(tmp_path / 'o'), '--no-plots']) == 0
    assert 'my_slew' in capsys.readouterr().out
