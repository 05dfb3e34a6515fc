"""The dependency rules of the suite, checked on the real import graph.

* pure cores import no rclpy and no ROS message package (only ``nodes`` modules may);
* the plant never depends on a control law: importing every sim_plant core module loads no
  ``attitude_control.laws`` module;
* layers: testbed_common imports no other suite package; attitude_control, sim_plant and
  testbed_drivers import only testbed_common (no module of theirs, nodes included, imports
  another of the three); testbed_bringup composes them all. Checked on the source (every
  import statement, also inside functions) and on what importing each module loads.
"""
import ast
import os
import pathlib
import subprocess
import sys

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / 'src'
PACKAGES = ('attitude_control', 'sim_plant', 'testbed_drivers', 'testbed_bringup',
            'testbed_common')
ROS = ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'diagnostic_msgs',
       'std_srvs', 'trajectory_msgs', 'rosgraph_msgs', 'builtin_interfaces', 'launch',
       'launch_ros', 'rcl_interfaces')


def modules(package):
    root = SRC / package / package
    for path in sorted(root.rglob('*.py')):
        yield path, '.'.join((package,) + path.relative_to(root).with_suffix('').parts)


def imported(path, modname):
    tree = ast.parse(path.read_text(), str(path))
    pkg_parts = modname.split('.')[:-1] if path.name != '__init__.py' else modname.split('.')
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[:len(pkg_parts) - node.level + 1]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            # 'from pkg import mod' imports pkg.mod when mod is a module
            out.update(f'{name}.{a.name}' for a in node.names)
    return out


#: ROS modules outside a ``nodes`` folder (the graph-test support of testbed_common.testing).
ADAPTERS = {'testbed_common.testing.ros_helpers'}


def is_node_module(modname):
    parts = modname.split('.')
    return 'nodes' in parts or modname in ADAPTERS


@pytest.mark.parametrize('package', PACKAGES[:3] + ('testbed_common',))
def test_cores_do_not_import_ros(package):
    bad = []
    for path, mod in modules(package):
        if is_node_module(mod):
            continue
        for name in imported(path, mod):
            if name.split('.')[0] in ROS:
                bad.append(f'{mod} imports {name}')
    assert not bad, bad


def test_bag_tools_are_pure():
    # testbed_bringup.bags (reader, writer, replay, evaluator) and the joiner run anywhere: a
    # bag is read, replayed and evaluated without rclpy or a ROS message package
    bad = []
    for path, mod in modules('testbed_bringup'):
        if not (mod.startswith('testbed_bringup.bags') or mod == 'testbed_bringup.period_join'):
            continue
        for name in imported(path, mod):
            if name.split('.')[0] in ROS:
                bad.append(f'{mod} imports {name}')
    assert not bad, bad
    code = ('import sys, testbed_bringup.bags.replay, testbed_bringup.bags.evaluate, '
            'testbed_bringup.bags.writer; print(sorted(m for m in sys.modules if m in '
            + repr(ROS) + '))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == '[]', out


#: The suite packages each package may import (besides itself).
ALLOWED = {
    'testbed_common': set(),
    'attitude_control': {'testbed_common'},
    'testbed_drivers': {'testbed_common'},
    'sim_plant': {'testbed_common'},
    'testbed_bringup': {'testbed_common', 'attitude_control', 'sim_plant', 'testbed_drivers'},
}


def test_package_layers():
    bad = []
    for package, ok in ALLOWED.items():
        for path, mod in modules(package):
            for name in imported(path, mod):
                top = name.split('.')[0]
                if top in PACKAGES and top != package and top not in ok:
                    bad.append(f'{mod} imports {name}')
    assert not bad, bad


@pytest.mark.parametrize('package', ['sim_plant', 'testbed_drivers'])
def test_importing_plant_or_drivers_loads_no_attitude_control(package):
    # every module, nodes included: what Python really loads, not only what the source says
    mods = [mod for _, mod in modules(package)]
    code = ('import importlib, sys\n'
            f'for m in {mods!r}:\n    importlib.import_module(m)\n'
            'print(sorted(m for m in sys.modules if m.startswith("attitude_control")))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, env=dict(os.environ)).stdout
    assert out.strip().splitlines()[-1] == '[]', out


def test_the_layer_check_sees_a_violation(tmp_path):
    # the checker itself: an import of attitude_control from a drivers module is reported
    f = tmp_path / 'x.py'
    f.write_text('def f():\n    from attitude_control.laws import base\n')
    assert 'attitude_control.laws.base' in imported(f, 'testbed_drivers.x')
