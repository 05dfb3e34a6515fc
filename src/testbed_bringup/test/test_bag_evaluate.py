"""The main job records its bag; the evaluator on that bag gives the metrics the main job
printed, and (ideal sensors, where the in-process run is the same run) the scenario command's,
within 1 %.
"""
import json
import subprocess
import sys

import pytest

from testbed_bringup.bags.evaluate import evaluate
from testbed_bringup.bags.reader import open_bag
from testbed_bringup.run_in_process import run_scenario
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

FIG6 = CONFIG / 'scenarios' / 'fig6.yaml'
AXES = ('roll', 'pitch', 'yaw')
KEYS = ('rms_deg', 'rms_after_transient_deg', 'peak_voltage_V', 'saturation_fraction',
        'peak_wheel_speed_rad_s', 'settle_1deg_s')


def main_job(out, *args):
    proc = subprocess.run([sys.executable, '-m', 'testbed_bringup.main_job', '--out', str(out),
                           '--no-plots', *args], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout, json.loads((out / 'results.json').read_text())[0]['metrics']


def within_1_percent(got, want, what):
    for axis in AXES:
        for key in KEYS:
            a, b = got['axes'][axis][key], want['axes'][axis][key]
            if b is None or a is None:
                assert a == b, (what, axis, key)
                continue
            assert a == pytest.approx(b, rel=0.01, abs=1e-9), (what, axis, key, a, b)


@pytest.mark.slow
def test_main_job_records_a_bag_and_the_evaluator_agrees(tmp_path):
    out = tmp_path / 'main'
    stdout, printed = main_job(out)                     # the default: GY-80 noise, Fig. 6
    bag_path = out / 'bag'
    assert f'bag: {bag_path}' in stdout
    with open_bag(bag_path) as bag:
        assert bag.custom_data['testbed.sensors'] == 'gy80'
        res = evaluate(bag, record=False)
    assert res.metrics['bag']['periods_lost'] == 0
    assert res.metrics['periods'] == printed['periods']
    within_1_percent(res.metrics, printed, 'evaluator vs main job')
    # the evaluator's table is the scenario command's table
    ev = subprocess.run([sys.executable, '-m', 'testbed_bringup.evaluate_cli', str(bag_path),
                         '--no-plots', '--out', str(tmp_path / 'ev')], capture_output=True,
                        text=True,  timeout=120)
    assert ev.returncode == 0, ev.stderr
    assert stdout.split('\n')[0] in ev.stdout                       # same header
    roll = next(line for line in ev.stdout.splitlines() if ' roll ' in line)
    assert f'{printed["axes"]["roll"]["rms_after_transient_deg"]:9.4f}' in roll


@pytest.mark.slow
def test_evaluator_on_an_ideal_sensor_run_matches_the_scenario_command(tmp_path):
    out = tmp_path / 'ideal'
    main_job(out, '--scenario', str(FIG6), '--ideal-sensors', '--bag-storage', 'sqlite3')
    with open_bag(out / 'bag') as bag:
        assert bag.storage == 'sqlite3'
        res = evaluate(bag, record=False)
    in_process = run_scenario(load_scenario(FIG6), record=False).metrics
    assert res.metrics['periods'] == in_process['periods']
    within_1_percent(res.metrics, in_process, 'evaluator vs scenario command')
