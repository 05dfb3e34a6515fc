"""The paper's scenarios in process: what each must show (RMS for t >= 20 s)."""
import functools
import json

import pytest

from testbed_bringup import scenario_cli
from testbed_bringup.run_in_process import run_scenario
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

SCENARIOS = CONFIG / 'scenarios'
AXES = ('roll', 'pitch', 'yaw')
PAPER_ADAPTIVE_SIM = {'roll': 0.11, 'pitch': 0.07, 'yaw': 0.08}   # Table 1, simulation row
PAPER_SMC_SIM = {'roll': 0.16, 'pitch': 0.12, 'yaw': 0.12}


@functools.lru_cache(maxsize=None)
def metrics(name):
    return run_scenario(load_scenario(SCENARIOS / f'{name}.yaml'), record=False).metrics


def rms(name, axis):
    return metrics(name)['axes'][axis]['rms_after_transient_deg']


@pytest.mark.parametrize('axis', AXES)
def test_fig1_below_one_degree_by_15_s(axis):
    assert metrics('fig1')['axes'][axis]['settle_1deg_s'] <= 15.0


@pytest.mark.parametrize('axis', AXES)
def test_fig2_smc_with_disturbance_matches_table1(axis):
    assert rms('fig2', axis) <= 0.16


@pytest.mark.parametrize('axis', AXES)
def test_fig6_adaptive_at_least_twice_better_than_the_paper(axis):
    assert rms('fig6', axis) <= 0.05
    assert rms('fig6', axis) <= PAPER_ADAPTIVE_SIM[axis] / 2.0


@pytest.mark.parametrize('axis', AXES)
def test_adaptive_beats_smc_with_unknown_inertia(axis):
    assert rms('fig5', axis) < rms('fig4', axis)
    assert rms('fig6', axis) < rms('fig4', axis)


@pytest.mark.parametrize('axis', AXES)
def test_adaptive_beats_pd_under_disturbance(axis):
    assert rms('fig6', axis) < rms('fig6_pd', axis)
    assert rms('fig6', axis) < rms('fig2_pd', axis)     # even a PD that knows the inertia


@pytest.mark.parametrize('axis', AXES)
def test_disturbance_estimation_improves_smc(axis):
    assert rms('fig3', axis) < rms('fig2', axis)


def test_section7_below_one_degree_within_15_s():
    assert metrics('section7')['settle_error_angle_1deg_s'] <= 15.0


@pytest.mark.parametrize('name', sorted(p.stem for p in SCENARIOS.glob('*.yaml')))
def test_no_run_diverges_or_exceeds_the_voltage_limit(name):
    m = metrics(name)
    sc = load_scenario(SCENARIOS / f'{name}.yaml')
    assert m['finite']
    assert all(m['axes'][a]['peak_voltage_V'] <= sc.plant.e_max for a in AXES)
    assert m['max_error_angle_after_transient_deg'] < 10.0


def test_results_identical_run_to_run():
    sc = load_scenario(SCENARIOS / 'fig6.yaml')
    a, b = run_scenario(sc).metrics, run_scenario(load_scenario(SCENARIOS / 'fig6.yaml')).metrics
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_scenario_command_writes_table_json_and_plots(tmp_path, capsys):
    code = scenario_cli.main([str(SCENARIOS / 'fig1.yaml'), str(SCENARIOS / 'fig6.yaml'),
                              '--out', str(tmp_path)])
    assert code == 0
    out, err = capsys.readouterr()
    assert '[1/2] fig1' in err and '[2/2] fig6' in err          # progress
    assert 'fig6' in out and 'RMS t>=T' in out                   # table
    data = json.loads((tmp_path / 'results.json').read_text())
    assert [r['name'] for r in data] == ['fig1', 'fig6']
    assert data[1]['metrics']['axes']['yaw']['rms_after_transient_deg'] == pytest.approx(
        rms('fig6', 'yaw'), rel=1e-12)
    for name in ('fig1', 'fig6'):
        png = tmp_path / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000
