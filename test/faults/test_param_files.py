"""Broken parameter files refuse the start of the real node, naming the file, the key and the
rule (test/faults/params/<node name>/*.yaml).

Each file is a complete parameter file for one node with one mistake; its first line says what
the refusal must name: ``# refused: key=<key> rule=<text>``. The node is started as the lab
starts it (``--ros-args --params-file FILE``); it must exit with code 2 before doing anything,
with no traceback, and its stderr must contain the file's path, the key and the rule text.
"""
import pathlib
import re
import subprocess
import sys

import pytest

from testbed_common.testing.paths import REPO

#: The broken files, one folder per node: the drivers' live with the driver package's tests.
PARAMS_DIRS = (pathlib.Path(__file__).resolve().parent / 'params',
               REPO / 'src' / 'testbed_drivers' / 'test' / 'broken_params')
MODULES = {
    'attitude_controller': 'attitude_control.nodes.controller_node',
    'estimator': 'attitude_control.nodes.estimator_node',
    'sim_plant': 'sim_plant.nodes.plant_node',
    'sabertooth_driver': 'testbed_drivers.nodes.sabertooth_driver',
    'sensor_link_driver': 'testbed_drivers.nodes.sensor_link_driver',
}
HEADER = re.compile(r'# refused: key=(\S+) rule=(.+)$')
STARTUP_S = 120.0
BATCH = 4                 # node processes started at once (they only parse and exit)


def cases():
    out = []
    for node_dir in sorted(d for base in PARAMS_DIRS for d in base.iterdir()):
        for path in sorted(node_dir.glob('*.yaml')):
            m = HEADER.match(path.read_text().splitlines()[0])
            assert m, f'{path}: first line must be "# refused: key=... rule=..."'
            out.append((node_dir.name, path, m.group(1), m.group(2).strip()))
    return out


CASES = cases()


def test_enough_broken_files_for_every_node():
    per_node = {}
    for node, *_ in CASES:
        per_node[node] = per_node.get(node, 0) + 1
    assert set(per_node) == set(MODULES), per_node
    assert sum(per_node.values()) >= 20 and min(per_node.values()) >= 5, per_node


@pytest.fixture(scope='module')
def outcomes():
    """(exit code, stderr) of every case, the node processes started BATCH at a time."""
    results = {}
    for i in range(0, len(CASES), BATCH):
        procs = []
        for node, path, _, _ in CASES[i:i + BATCH]:
            cmd = [sys.executable, '-m', MODULES[node], '--ros-args', '--params-file',
                   str(path)]
            procs.append((path, subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE,
                                                 stderr=subprocess.PIPE, text=True)))
        for path, proc in procs:
            try:
                out, err = proc.communicate(timeout=STARTUP_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
            results[path] = (proc.returncode, out + err)
    return results


@pytest.mark.parametrize('node,path,key,rule', CASES,
                         ids=[f'{c[0]}/{c[1].stem}' for c in CASES])
def test_broken_file_refuses_the_start(outcomes, node, path, key, rule):
    code, text = outcomes[path]
    assert code == 2, f'{path}: exit code {code}\n{text}'
    assert 'Traceback' not in text, text
    refusal = [line for line in text.splitlines() if 'refusing to start' in line
               or 'bad configuration' in line or 'bad parameter' in line
               or 'cannot start' in line]
    assert refusal, text
    line = refusal[-1]
    assert str(path) in line, f'the refusal does not name the file:\n{line}'
    assert key in line, f'the refusal does not name {key!r}:\n{line}'
    assert rule in line, f'the refusal does not give the rule {rule!r}:\n{line}'


SCHEMAS = {'attitude_controller': ('attitude_control.controller_schema', 'SCHEMA'),
           'sim_plant': ('sim_plant.plant_schema', 'SCHEMA'),
           'estimator': ('attitude_control.estimation.estimator_schema', 'SCHEMA')}


@pytest.mark.parametrize('node,config', [('attitude_controller', 'controller.yaml'),
                                         ('sim_plant', 'sim_plant.yaml'),
                                         ('estimator', 'estimator.yaml')])
def test_the_lab_files_apply_in_a_namespace(node, config):
    """config/*.yaml name their nodes /**/<node>: a node in namespace /tb2 gets every value
    of the file (the controller, which has required parameters, would refuse to start
    otherwise; the log of effective parameters names the file as each value's source).
    """
    import importlib
    import yaml
    module, attr = SCHEMAS[node]
    n_params = len(getattr(importlib.import_module(module), attr).params)
    path = pathlib.Path(REPO) / 'config' / config
    proc = subprocess.Popen([sys.executable, '-m', MODULES[node], '--ros-args', '-r',
                             '__ns:=/tb2', '--params-file', str(path)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, block = [], []
    try:
        for line in proc.stdout:          # the log entry: a header, one line per parameter
            lines.append(line)
            if block or 'effective parameters' in line:
                block.append(line)
                if len(block) == n_params + 1:
                    break
    finally:
        proc.terminate()
        proc.communicate(timeout=STARTUP_S)
    assert len(block) == n_params + 1, ''.join(lines)
    from_file = [ln for ln in block if ln.rstrip().endswith(f'({path})')]
    section = yaml.safe_load(path.read_text())[f'/**/{node}']['ros__parameters']
    assert len(from_file) == sum(1 for _ in _leaves(section)), ''.join(block)


def _leaves(d):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v
