"""Replay regression: the fixture bags in test/data (made by tools/make_fixture_bags.py from the
simulated graph, noise off) fed through the controller core reproduce the recorded commands,
and a changed gain does not. Deterministic: no DDS, no timing.
"""
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from testbed_bringup.bags.reader import open_bag
from testbed_bringup.bags.replay import bag_parameters, replay, ReplayError

DATA = Path(__file__).resolve().parent / 'data'
FIXTURES = {'smc_fig1_bag': 'smc', 'adaptive_fig6_bag': 'adaptive_sliding'}


@pytest.mark.parametrize('name', sorted(FIXTURES))
def test_fixture_is_small_and_carries_its_controller(name):
    path = DATA / name
    assert sum(f.stat().st_size for f in path.iterdir()) < 1_000_000
    with open_bag(path) as bag:
        params = bag_parameters(bag)
        assert params['controller.type'] == FIXTURES[name]
        assert bag.custom_data['testbed.time_mode'] == 'lockstep'
        assert bag.topics['/wheels/voltage_cmd'].count >= 800


@pytest.mark.parametrize('name', sorted(FIXTURES))
def test_fixture_commands_are_reproduced_within_1e_9_volt(name):
    with open_bag(DATA / name) as bag:
        res = replay(bag, tolerance_V=1e-9)
    assert res.ok, res.summary()
    assert res.compared >= 800 and res.max_abs_diff_V <= 1e-9
    assert not res.rejected
    # the recorded run is not trivial: the voltages move and saturate
    assert np.ptp(res.recorded, axis=0).min() > 1.0
    assert np.abs(res.recorded).max() == pytest.approx(40.0)


def _scaled(v, f):
    return [x * f for x in v] if isinstance(v, list) else v * f


@pytest.mark.parametrize('name,param,factor', [
    ('smc_fig1_bag', 'controller.lambda_per_s', 1.01),           # 1 % on lambda
    ('smc_fig1_bag', 'controller.K_N_m_s_per_rad', 1.01),        # 1 % on K
    ('adaptive_fig6_bag', 'controller.K_N_m_s_per_rad', 1.01),
    ('adaptive_fig6_bag', 'controller.phi_rad_s', 1.05),         # the boundary layer
])
def test_a_changed_gain_fails_the_replay(name, param, factor):
    with open_bag(DATA / name) as bag:
        value = _scaled(bag_parameters(bag)[param], factor)
        res = replay(bag, overrides={param: value})
    assert not res.ok
    assert res.first_diff_index >= 0 and res.max_abs_diff_V > 1e-6


def test_wrong_parameter_name_and_missing_parameters_are_clear_errors(tmp_path):
    with open_bag(DATA / 'smc_fig1_bag') as bag:
        with pytest.raises(Exception,
                           match='controller.lamda: unknown parameter of attitude_controller'):
            replay(bag, overrides={'controller.lamda': 1.0})
        bag.custom_data = {}
        with pytest.raises(ReplayError, match='no recorded controller parameters'):
            replay(bag)


def test_replay_command_exit_codes():
    cmd = [sys.executable, '-m', 'testbed_bringup.replay_cli', str(DATA / 'smc_fig1_bag')]
    ok = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and 'reproduced' in ok.stdout, ok.stdout + ok.stderr
    bad = subprocess.run(cmd + ['-p', 'controller.lambda_per_s:=1.01'], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 1 and 'NOT reproduced' in bad.stdout
    err = subprocess.run(cmd[:-1] + [str(DATA / 'nope')], capture_output=True, text=True,
                         timeout=60)
    assert err.returncode == 2 and 'no such file' in err.stderr


def test_pairing_ignores_what_the_recorder_saw_of_re_sends():
    from testbed_bringup.bags.replay import _Pairing
    sat, a, b = [40.0, -40.0, -40.0], [1.0, 2.0, 3.0], [1.5, 2.5, 3.5]
    # the node: step 0 (saturated), a re-send of it, steps 1 and 2; 0 V on shutdown; the
    # command of step 2 logged just before its inputs
    p = _Pairing(1e-9)
    p.computed(0.0, sat)
    p.recorded(sat)
    p.recorded(sat)                 # the re-send: no step waiting, equal to the last command
    p.computed(0.01, a)
    p.recorded(a)
    p.recorded(b)                   # logged before step 2's inputs: waits for it
    p.computed(0.02, b)
    p.recorded([0.0, 0.0, 0.0])     # shutdown
    res = p.result({}, 0.0)
    assert res.ok and res.compared == 3 and res.repeats == 1 and res.trailing_zero == 1
    # a wrong command is a difference, not a re-send
    p = _Pairing(1e-9)
    p.computed(0.0, a)
    p.recorded([1.0, 2.0, 3.1])
    res = p.result({}, 0.0)
    assert not res.ok and res.first_diff_index == 0 and abs(res.max_abs_diff_V - 0.1) < 1e-12
    # a step the bag has no command for
    p = _Pairing(1e-9)
    p.computed(0.0, a)
    assert not p.result({}, 0.0).ok


def test_pairing_counts_re_sends_in_a_saturated_start():
    from testbed_bringup.bags.replay import _Pairing
    sat, a = [40.0, -40.0, -40.0], [1.0, 2.0, 3.0]
    p = _Pairing(1e-9)
    for k, c in enumerate((sat, sat, sat, a)):
        p.computed(0.01 * k, c)
    for r in (sat, sat, sat, sat, sat, a, [0.0] * 3, [0.0] * 3):   # 2 re-sends, 2 shutdown
        p.recorded(r)
    res = p.result({}, 0.0)
    assert res.ok and res.compared == 4 and res.repeats == 2 and res.trailing_zero == 2
    p = _Pairing(1e-9)                                  # an e-stop's 0 V between steps
    p.estop()
    for c in (a, [0.0] * 3):
        p.computed(0.0, c)
    for r in (a, [0.0] * 3, [0.0] * 3):
        p.recorded(r)
    res = p.result({}, 0.0)
    assert res.ok and res.compared == 2


def test_parameter_file_reads_flat_as_rcl_does(tmp_path):
    from testbed_common.validation import ConfigError
    from testbed_bringup.node_parameters_from_scenario import read_params_file, write_params_file
    path = tmp_path / 'c.yaml'
    path.write_text('attitude_controller:\n  ros__parameters:\n    control_rate_hz: 100.0\n'
                    '    controller:\n      type: smc\n      K_N_m_s_per_rad: [8.0, 8.0, 8.0]\n')
    assert read_params_file(path, 'attitude_controller') == {
        'control_rate_hz': 100.0, 'controller.type': 'smc',
        'controller.K_N_m_s_per_rad': [8.0, 8.0, 8.0]}
    flat = {'a.b.c': 1, 'a.d': 'x', 'e': [1.0]}
    assert read_params_file(write_params_file(tmp_path / 'w.yaml', 'n', flat), 'n') == flat
    (tmp_path / 'wild.yaml').write_text("'/**':\n  ros__parameters:\n    use_sim_time: true\n")
    assert read_params_file(tmp_path / 'wild.yaml', 'anything') == {'use_sim_time': True}
    with pytest.raises(ConfigError, match='c.yaml: no ros__parameters section for sim_plant'):
        read_params_file(path, 'sim_plant')
