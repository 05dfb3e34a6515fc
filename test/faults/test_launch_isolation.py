"""Network isolation of a launched graph, and the SROS2 policy (docs/safety.md, "Network
exposure").

* ``testbed-launch`` and ``launch/testbed.launch.py`` give their node processes
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when the caller's environment does not set it;
  a value the environment sets is kept, and ``discovery:=`` overrides both: the pure function
  (``processes.discovery_range``), the launch file's action (against stand-ins of the launch
  packages, which the venv does not have), and ``testbed-launch plant:=sim`` itself, started
  with the variable removed from its environment: the environment of each node process it
  started, read from /proc/<pid>/environ once the launcher has reported the process started
  (Popen returns after the exec), has LOCALHOST. Nothing here waits for a time.
* config/sros2/policy.xml grants each node exactly what it uses: the nodes are built in this
  process (not spun) and their publishers, subscriptions and services, read from the local
  graph, equal the policy's grants; only the controller may publish wheels/voltage_cmd and
  only the operator estop.
"""
import ast
import importlib.util
import os
import pathlib
import queue
import signal
import subprocess
import sys
import threading
import time
import types
import xml.etree.ElementTree as ET

import pytest

from testbed_bringup import processes
from testbed_bringup.graph import graph_nodes, PLANTS
from testbed_bringup.processes import DISCOVERY_VARIABLE, discovery_range, node_environment

REPO = pathlib.Path(__file__).resolve().parents[2]
LAUNCH_FILE = REPO / 'src' / 'testbed_bringup' / 'launch' / 'testbed.launch.py'
POLICY = REPO / 'config' / 'sros2' / 'policy.xml'
START_S = 120.0          # the launcher's start lines on a loaded 2-core machine
EXIT_S = 60.0
NODES = ('attitude_controller', 'estimator', 'sim_plant', 'sabertooth_driver',
         'sensor_link_driver')


# --- the discovery range -------------------------------------------------------------------
def test_unset_means_localhost():
    value, why = discovery_range('auto', {})
    assert value == 'LOCALHOST' and 'default' in why
    assert discovery_range('', {DISCOVERY_VARIABLE: ' '})[0] == 'LOCALHOST'


def test_the_environment_is_kept_under_auto():
    value, why = discovery_range('auto', {DISCOVERY_VARIABLE: 'SUBNET'})
    assert value == 'SUBNET' and 'environment' in why


@pytest.mark.parametrize('choice, value', [('localhost', 'LOCALHOST'), ('subnet', 'SUBNET'),
                                           ('system_default', 'SYSTEM_DEFAULT'),
                                           ('SUBNET', 'SUBNET')])
def test_the_argument_wins_over_the_environment(choice, value):
    assert discovery_range(choice, {DISCOVERY_VARIABLE: 'LOCALHOST'})[0] == value
    assert discovery_range(choice, {})[0] == value


def test_a_bad_choice_is_refused():
    with pytest.raises(ValueError, match='discovery'):
        discovery_range('lan', {})


def test_node_environment_is_a_copy():
    caller = {'ROS_DOMAIN_ID': '7'}
    env, value, _ = node_environment('auto', caller)
    assert env == {'ROS_DOMAIN_ID': '7', DISCOVERY_VARIABLE: 'LOCALHOST'}
    assert caller == {'ROS_DOMAIN_ID': '7'} and value == 'LOCALHOST'


def test_launcher_refuses_a_bad_discovery_argument(capsys):
    from testbed_bringup import launcher
    assert launcher.main(['plant:=sim', 'discovery:=everywhere']) == 2
    assert 'discovery' in capsys.readouterr().err


# --- the ros2 launch file, against stand-ins of launch and launch_ros ----------------------
class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


def _load_launch_file(monkeypatch):
    actions = types.ModuleType('launch.actions')
    for name in ('DeclareLaunchArgument', 'LogInfo', 'OpaqueFunction',
                 'SetEnvironmentVariable'):
        setattr(actions, name, type(name, (_Action,), {}))
    launch = types.ModuleType('launch')
    launch.LaunchDescription = type('LaunchDescription', (_Action,), {})
    launch.actions = actions
    substitutions = types.ModuleType('launch.substitutions')
    substitutions.LaunchConfiguration = _LaunchConfiguration
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = type('Node', (_Action,), {})
    for name, module in (('launch', launch), ('launch.actions', actions),
                         ('launch.substitutions', substitutions), ('launch_ros', launch_ros),
                         ('launch_ros.actions', ros_actions)):
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('testbed_launch_file', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _context(environment, **configs):
    base = {'plant': 'sim', 'estimator': 'false', 'time_mode': 'realtime', 'namespace': '',
            'discovery': 'auto'}
    base.update(configs)
    return types.SimpleNamespace(environment=environment, launch_configurations=base)


def _set_env(actions):
    return [a.args for a in actions if type(a).__name__ == 'SetEnvironmentVariable']


def test_launch_file_sets_localhost_only_when_unset(monkeypatch):
    lf = _load_launch_file(monkeypatch)
    assert _set_env(lf._discovery(_context({}))) == [(DISCOVERY_VARIABLE, 'LOCALHOST')]
    assert _set_env(lf._discovery(_context({DISCOVERY_VARIABLE: 'SUBNET'}))) == []
    assert _set_env(lf._discovery(_context({DISCOVERY_VARIABLE: 'LOCALHOST'},
                                           discovery='subnet'))) == [(DISCOVERY_VARIABLE,
                                                                      'SUBNET')]
    logged = [a.kwargs['msg'] for a in lf._discovery(_context({}))
              if type(a).__name__ == 'LogInfo']
    assert logged and f'{DISCOVERY_VARIABLE}=LOCALHOST' in logged[0]


def test_launch_file_declares_discovery_before_the_nodes(monkeypatch):
    lf = _load_launch_file(monkeypatch)
    entities = lf.generate_launch_description().args[0]
    declared = {a.args[0]: a.kwargs for a in entities
                if type(a).__name__ == 'DeclareLaunchArgument'}
    assert declared['discovery']['default_value'] == 'auto'
    assert set(declared['discovery']['choices']) == {'auto', *processes.DISCOVERY_CHOICES}
    functions = [a.kwargs['function'] for a in entities if type(a).__name__ == 'OpaqueFunction']
    assert functions == [lf._discovery, lf._nodes]


@pytest.mark.parametrize('plant', PLANTS)
def test_launch_file_starts_the_graph_description(monkeypatch, plant):
    lf = _load_launch_file(monkeypatch)
    nodes = lf._nodes(_context({}, plant=plant, estimator='true', namespace='tb2'))
    specs = graph_nodes(plant, estimator=True, namespace='tb2')
    assert [type(n).__name__ for n in nodes] == ['Node'] * len(specs)
    for node, spec in zip(nodes, specs):
        kw = node.kwargs
        assert kw['output'] == 'screen'
        assert (kw['package'], kw['executable'], kw['name']) == (spec.package, spec.executable,
                                                                 spec.name)
        assert kw['namespace'] == 'tb2' and kw['remappings'] == [('/clock', '/tb2/clock')]
        n = len(spec.params_files)
        assert kw['parameters'][:n] == spec.params_files
        assert kw['parameters'][n:] == ([spec.overrides()] if spec.overrides() else [])
    with pytest.raises(ValueError, match='estimator'):
        lf._nodes(_context({}, estimator='maybe'))


def test_launch_file_is_a_loop_over_the_description():
    tree = ast.parse(LAUNCH_FILE.read_text(encoding='utf-8'))
    calls = [n for n in ast.walk(tree)
             if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == 'Node']
    assert len(calls) == 1
    (call,) = calls
    assert not call.args and [k.arg for k in call.keywords] == ['output', None]
    spread = call.keywords[1].value                  # **launch_node_arguments(spec)
    assert isinstance(spread, ast.Call) and spread.func.id == 'launch_node_arguments'
    assert 'graph_nodes' in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    strings = {n.value for n in ast.walk(tree)
               if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    named = {s.name for plant in PLANTS for s in graph_nodes(plant)}
    named |= {s.package for plant in PLANTS for s in graph_nodes(plant)}
    arguments = {n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call)
                 and getattr(n.func, 'id', None) == 'DeclareLaunchArgument'}
    assert 'estimator' in arguments                  # an argument, not a node, here
    found = (strings - arguments) & named
    assert not found, found                          # no node described in the launch file


# --- testbed-launch itself -----------------------------------------------------------------
def _children(pid):
    """The pids whose parent is ``pid`` (from /proc/<pid>/stat)."""
    out = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            stat = pathlib.Path('/proc', entry, 'stat').read_text()
        except OSError:
            continue
        if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
            out.append(int(entry))
    return out


def _environ(pid):
    raw = pathlib.Path('/proc', str(pid), 'environ').read_bytes()
    return dict(item.split('=', 1) for item in raw.decode(errors='replace').split('\0')
                if '=' in item)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)   # a shell's background job ignores it


@pytest.mark.ros
def test_testbed_launch_gives_its_nodes_localhost_discovery():
    env = dict(os.environ)
    env.pop(DISCOVERY_VARIABLE, None)
    env.pop('ROS_LOCALHOST_ONLY', None)
    cmd = [sys.executable, '-m', 'testbed_bringup.launcher', 'plant:=sim',
           f'namespace:=launch_isolation_{os.getpid()}']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=REPO, preexec_fn=_default_sigint)
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout],
                     daemon=True).start()
    seen, kids = [], []
    try:
        deadline = time.monotonic() + START_S
        while sum(line.startswith('started ') for line in seen) < 2:
            assert proc.poll() is None, ''.join(seen)
            seen.append(lines.get(timeout=max(0.1, deadline - time.monotonic())))
        kids = _children(proc.pid)
        assert len(kids) == 2, (kids, ''.join(seen))       # plant and controller
        for pid in kids:
            child = _environ(pid)
            assert child.get(DISCOVERY_VARIABLE) == 'LOCALHOST', (pid, child.get(
                DISCOVERY_VARIABLE))
            assert child.get('ROS_DOMAIN_ID') == os.environ.get('ROS_DOMAIN_ID')
        assert f'discovery: {DISCOVERY_VARIABLE}=LOCALHOST (default' in ''.join(seen)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)          # the launcher stops its nodes
        try:
            proc.wait(EXIT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for pid in kids:                              # only if the launcher could not
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert proc.returncode == 0, ''.join(seen)


# --- the SROS2 policy ----------------------------------------------------------------------
def _grants():
    """{enclave node: {'publish'|'subscribe'|'reply'|'request': {resolved name}}} of the
    policy (names resolved in the root namespace as SROS2 does: relative -> /name,
    ~/x -> /<node>/x).
    """
    root = ET.parse(POLICY).getroot()
    assert root.tag == 'policy' and root.get('version') == '0.2.0'
    out = {}
    for enclave in root.find('enclaves'):
        path = enclave.get('path')
        assert path.startswith('/testbed/'), path
        (profile,) = enclave.find('profiles')
        node = profile.get('node')
        assert profile.get('ns') == '/'
        grants = out.setdefault(path.rsplit('/', 1)[1], {})
        for group in profile:
            for kind, qualifier in group.attrib.items():
                assert qualifier == 'ALLOW', (path, kind)
                names = grants.setdefault(kind, set())
                for item in group:
                    names.add(_resolve(item.text.strip(), node))
    return out


def _resolve(name, node, ns='/'):
    base = ns.rstrip('/')
    if name.startswith('/'):
        return name
    if name.startswith('~'):
        return f'{base}/{node}{name[1:]}'
    return f'{base}/{name}'


def test_policy_has_one_enclave_per_node_and_the_safety_rules():
    grants = _grants()
    assert set(grants) == set(NODES) | {'operator'}
    writers = {n for n, g in grants.items() if '/wheels/voltage_cmd' in g.get('publish', ())}
    assert writers == {'attitude_controller'}
    assert {n for n, g in grants.items() if '/estop' in g.get('publish', ())} == {'operator'}
    resets = {n for n, g in grants.items() if f'/{n}/reset_estop' in g.get('reply', ())}
    assert resets == {'attitude_controller', 'sim_plant', 'sabertooth_driver'}
    for node in NODES:
        assert {'/rosout', '/parameter_events', '/diagnostics'} <= grants[node]['publish']
        assert f'/{node}/set_parameters' in grants[node]['reply']
        assert 'request' not in grants[node]                 # no node calls a service
        assert f'/{node}/set_parameters' in grants['operator']['request']
    for service in ('/controller/arm', '/attitude_controller/reset_estop',
                    '/sim_plant/reset_estop', '/sabertooth_driver/reset_estop'):
        assert service in grants['operator']['request']


def _node_values(name, files, ns):
    from testbed_common.parameters.files import node_values
    return node_values([str(REPO / 'config' / f) for f in files], f'{ns}/{name}')


@pytest.mark.ros
def test_policy_grants_exactly_what_each_node_uses():
    import rclpy
    from rclpy.parameter import Parameter
    from attitude_control.nodes.controller_node import ControllerNode
    from attitude_control.nodes.estimator_node import EstimatorNode
    from sim_plant.nodes.plant_node import PlantNode
    from testbed_drivers.nodes.sabertooth_driver import SabertoothDriverNode
    from testbed_drivers.nodes.sensor_link_driver import SensorLinkDriver
    ns = f'/policy_check_{os.getpid()}'
    specs = ((ControllerNode, 'attitude_controller', 'controller.yaml', {'use_sim_time': True}),
             (EstimatorNode, 'estimator', 'estimator.yaml', {'use_sim_time': True}),
             (PlantNode, 'sim_plant', 'sim_plant.yaml', {}),
             (SabertoothDriverNode, 'sabertooth_driver', 'sabertooth.yaml',
              {'port': '/nonexistent/sabertooth'}),
             (SensorLinkDriver, 'sensor_link_driver', 'sensor_link.yaml',
              {'port': '/nonexistent/sensor_link'}))
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes, used = [], {}
    try:
        for cls, name, config, extra in specs:
            values = _node_values(name, [config], ns)
            values.update(extra)
            nodes.append(cls(parameter_overrides=[Parameter(k, value=v)
                                                  for k, v in values.items()],
                             namespace=ns, context=context))
        for node in nodes:
            name = node.get_name()

            def strip(names):
                return {n[len(ns):] if n.startswith(ns + '/') else n for n, _types in names}
            used[name] = {
                'publish': strip(node.get_publisher_names_and_types_by_node(name, ns)),
                'subscribe': strip(node.get_subscriber_names_and_types_by_node(name, ns)),
                'reply': strip(node.get_service_names_and_types_by_node(name, ns)),
                'request': strip(node.get_client_names_and_types_by_node(name, ns))}
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
    grants = _grants()
    for name in NODES:
        want = {k: v for k, v in used[name].items() if v}
        assert want == grants[name], name
