"""The closed loop as a ROS 2 graph: the simulated-plant and controller nodes as separate
processes over Fast DDS (isolated domain), lockstep, observed by a monitor node in the test.
"""
import functools

import pytest

from testbed_bringup.run_on_graph import run_graph
from testbed_bringup.run_in_process import run_scenario
from testbed_bringup.scenario_config import load_scenario
from testbed_common.testing.paths import CONFIG  # noqa: I100

SCENARIOS = CONFIG / 'scenarios'
FIG6 = SCENARIOS / 'fig6.yaml'
FIG6_GY80 = SCENARIOS / 'fig6_gy80.yaml'   # the same conditions, tuned for sensor noise
AXES = ('roll', 'pitch', 'yaw')


@functools.lru_cache(maxsize=None)
def graph_metrics(noise):
    res = run_graph(load_scenario(FIG6_GY80 if noise else FIG6), noise=noise, seed=1,
                    record=False, progress=False)
    return res.metrics


@functools.lru_cache(maxsize=None)
def in_process_metrics():
    return run_scenario(load_scenario(FIG6), record=False).metrics


@pytest.mark.slow
def test_lockstep_over_dds_reproduces_the_in_process_run():
    g, p = graph_metrics(False), in_process_metrics()
    assert g['graph']['periods_lost'] == 0
    assert g['periods'] == p['periods']
    for axis in AXES:
        for key in ('rms_deg', 'rms_after_transient_deg'):
            assert abs(g['axes'][axis][key] - p['axes'][axis][key]) <= 0.001, (axis, key)
        assert g['axes'][axis]['peak_voltage_V'] == pytest.approx(
            p['axes'][axis]['peak_voltage_V'], abs=1e-6)
    assert all(code == 0 for code in g['graph']['exit_codes'].values())


@pytest.mark.slow
@pytest.mark.parametrize('axis', AXES)
def test_fig6_with_gy80_noise_and_encoder_quantisation(axis):
    m = graph_metrics(True)
    assert m['finite']
    assert m['axes'][axis]['rms_after_transient_deg'] <= 0.1


@pytest.mark.slow
def test_closed_loop_with_the_estimator_in_it():
    # simulated raw GY-80 -> MEKF estimator node -> controller node, Fig. 6 conditions:
    # RMS <= 0.3 deg per axis for t >= 20 s, better than the paper's hardware adaptive-sliding
    # result (0.42 / 0.33 / 0.31 deg).
    res = run_graph(load_scenario(FIG6_GY80), noise=True, seed=2, record=False, progress=False,
                    estimator=True)
    m = res.metrics
    assert m['finite'] and m['graph']['periods_lost'] == 0
    paper_hardware = {'roll': 0.42, 'pitch': 0.33, 'yaw': 0.31}
    for axis in AXES:
        rms = m['axes'][axis]['rms_after_transient_deg']
        assert rms <= 0.3 and rms < paper_hardware[axis], (axis, rms)
