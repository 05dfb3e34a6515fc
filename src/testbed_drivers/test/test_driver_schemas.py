"""The two drivers' parameter schemas: one default per parameter, the config files, the broken
files of test/faults/params, and every parameter's run-time behaviour on the real rclpy nodes.

* pure: the Sabertooth dataclass's defaults are the schema's, the serial port has no back-off
  defaults of its own (each core passes its schema's values), config/*.yaml set no default
  other than the schema's and pass the schema with ``/**/`` sections (in any namespace),
  a multi-node file passes and a section naming the node in another namespace does not,
  every broken file is refused naming its file, key and rule (the same checks as the node's,
  without a process);
* in-process rclpy nodes (no DDS traffic needed): every read-only parameter is refused by
  ``set_parameters`` (loop over the schema), every settable one takes effect with a valid
  value (checked on what the node then does) and is refused with its rule otherwise;
* node processes: ``-r __ns:=/tb2 --params-file config/<driver>.yaml`` gives the namespaced
  node the file's values (read back through its parameter service), and a run-time set over
  that service obeys the same rules.
"""
import dataclasses
import inspect
import math
import os
import pathlib
import re
import time

import pytest
import yaml

from testbed_common.testing.ros_helpers import NodeProcess, Probe, wait_until
from testbed_common.parameters.files import file_sections, gather, node_values, parse_ros_args
from testbed_common.parameters.schema import ParamError
from testbed_drivers.sabertooth import parameters as sp
from testbed_drivers.sabertooth.config import BENCH, SabertoothConfig
from testbed_common.validation import ConfigError
from testbed_drivers.sabertooth.bus import SabertoothDriverCore
from testbed_drivers.sensor_link import parameters as lp
from testbed_drivers.sensor_link.core import RUNTIME as LINK_RUNTIME, SensorLinkCore
from testbed_drivers.serial_port import SerialPort
from testbed_common.testing.paths import CONFIG  # noqa: I100

NODE_CONFIG = {'sabertooth_driver': CONFIG / 'sabertooth.yaml',
               'sensor_link_driver': CONFIG / 'sensor_link.yaml'}
SCHEMAS = {'sabertooth_driver': sp.SCHEMA, 'sensor_link_driver': lp.SCHEMA}
MODULES = {'sabertooth_driver': 'testbed_drivers.nodes.sabertooth_driver',
           'sensor_link_driver': 'testbed_drivers.nodes.sensor_link_driver'}
FAULTS = pathlib.Path(__file__).resolve().parent / 'broken_params'
HEADER = re.compile(r'^# refused: key=(\S+) rule=(.+)$')
STARTUP_S = 30.0


# ------------------------------------------------------------------ one default per parameter
def test_sabertooth_dataclass_defaults_are_the_schemas():
    fields = {f.name: f for f in dataclasses.fields(SabertoothConfig)}
    assert set(fields) | set(sp.NODE_ONLY) == set(sp.SCHEMA.params)
    cfg = SabertoothConfig()
    for name in fields:
        p = sp.SCHEMA[name]
        expected = BENCH[name] if p.required else p.default
        assert getattr(cfg, name) == expected, name
    assert set(BENCH) == {n for n, p in sp.SCHEMA if p.required}
    assert cfg.reconnect_max_s == 2.0
    # the bench values of the required ones are the lab's file
    file_values = node_values([NODE_CONFIG['sabertooth_driver']], '/sabertooth_driver')
    assert {n: file_values[n] for n in BENCH} == BENCH


def test_serial_port_backoff_comes_from_the_schemas_only():
    # the transport has no default of its own: a second place of the number could drift
    sig = inspect.signature(SerialPort).parameters
    assert sig['backoff_initial_s'].default is inspect.Parameter.empty
    assert sig['backoff_max_s'].default is inspect.Parameter.empty
    # the lab's policy for both lines: 0.2 s doubling up to 2.0 s (config/*.yaml comments)
    for schema, initial, largest in ((sp.SCHEMA, 'reconnect_initial_s', 'reconnect_max_s'),
                                     (lp.SCHEMA, 'reconnect_backoff_initial_s',
                                      'reconnect_backoff_max_s')):
        assert (schema[initial].default, schema[largest].default) == (0.2, 2.0)
    # each core builds its port from its parameters (values unlike the defaults, so a port
    # that fell back to anything else would show)
    core = SabertoothDriverCore(SabertoothConfig(reconnect_initial_s=0.03,
                                                 reconnect_max_s=0.7))
    assert (core.port.backoff_initial_s, core.port.backoff_max_s) == (0.03, 0.7)
    values = lp.SCHEMA.resolve({'port': '/nonexistent/sensors', 'wheel_directions': [1, 1, 1],
                                'reconnect_backoff_initial_s': 0.05,
                                'reconnect_backoff_max_s': 0.9}, {})[0]
    link = SensorLinkCore(values)
    assert (link.port.backoff_initial_s, link.port.backoff_max_s) == (0.05, 0.9)


def test_runtime_sets_agree():
    assert sp.SCHEMA.settable() == list(sp.RUNTIME) == ['command_timeout_s']
    assert lp.SCHEMA.settable() == list(LINK_RUNTIME) == ['hello_timeout_s', 'link_timeout_s',
                                                          'stuck_samples']
    assert not sp.SCHEMA['voltage_limit_v'].settable
    assert {n for n, p in sp.SCHEMA if p.required} == {
        'port', 'wheel_addresses', 'wheel_channels', 'wheel_signs', 'voltage_limit_v'}
    assert {n for n, p in lp.SCHEMA if p.required} == {'port', 'wheel_directions'}


def test_voltage_limit_rule():
    p = sp.SCHEMA['voltage_limit_v']
    assert p.normalize(33.6) == (33.6, '') and p.normalize(0.5) == (0.5, '')
    for bad in (0.0, -1.0, 33.7, 100.0, math.nan):
        assert p.normalize(bad)[1], bad
    assert p.rule() == 'a number > 0 and <= 33.6'


# ------------------------------------------------------------------ the config files
@pytest.mark.parametrize('node', sorted(NODE_CONFIG))
@pytest.mark.parametrize('fqn_ns', ['', '/tb2', '/lab/tb2'])
def test_config_file_passes_in_any_namespace(node, fqn_ns):
    path = str(NODE_CONFIG[node])
    with open(path, encoding='utf-8') as f:
        assert list(yaml.safe_load(f)) == [f'/**/{node}']
    fqn = f'{fqn_ns}/{node}'
    given, origin = gather(SCHEMAS[node], fqn, parse_ros_args(['--ros-args', '--params-file',
                                                              path]))
    values, origin = SCHEMAS[node].resolve(given, origin)
    assert set(origin.values()) == {path}      # the file sets every parameter
    if node == 'sabertooth_driver':
        SabertoothConfig.from_values(values).validate()
    else:
        lp.cross_check(values)


#: Values of config/*.yaml that differ from their schema default on purpose: node -> {name:
#: why}. None today: the files restate the defaults (the lab reads them as documentation)
#: and set the required parameters, which have no default.
DIFFERS_ON_PURPOSE = {'sabertooth_driver': {}, 'sensor_link_driver': {}}


def contradictions(node, path):
    """``{name: (file value, schema default)}`` of every parameter ``path`` sets to something
    other than its schema default (the required ones, which have none, are left out).
    """
    schema = SCHEMAS[node]
    out = {}
    for name, value in node_values([str(path)], f'/{node}').items():
        p = schema[name]
        if p.required:
            continue
        got, why = p.normalize(value)
        assert not why, (path, name, why)
        default = p.normalize(p.default)[0]
        if got != default:
            out[name] = (value, p.default)
    return out


@pytest.mark.parametrize('node', sorted(NODE_CONFIG))
def test_config_file_does_not_contradict_the_schema_defaults(node):
    assert contradictions(node, NODE_CONFIG[node]).keys() == DIFFERS_ON_PURPOSE[node].keys()


def test_a_contradicting_default_is_found(tmp_path):
    # the two numbers the review found apart: the file says 5.0 s, the schema 2.0 s
    f = tmp_path / 'sabertooth.yaml'
    f.write_text('/**/sabertooth_driver:\n  ros__parameters:\n    reconnect_max_s: 5.0\n'
                 '    rate_hz: 100\n    port: /dev/x\n')
    assert contradictions('sabertooth_driver', f) == {'reconnect_max_s': (5.0, 2.0)}


def test_multi_node_file_and_misdirected_sections(tmp_path):
    f = tmp_path / 'graph.yaml'
    f.write_text('/**/sabertooth_driver:\n  ros__parameters:\n    voltage_limit_v: 33.6\n'
                 'sensor_link_driver:\n  ros__parameters:\n    max_wheel_speed_rad_s: 1150.0\n'
                 'attitude_controller:\n  ros__parameters:\n    auto_arm: true\n')
    # sections of other nodes are skipped, as rcl does
    assert file_sections(str(f), '/tb2/sabertooth_driver') == [
        ('/**/sabertooth_driver', {'voltage_limit_v': 33.6})]
    assert node_values([str(f)], '/sensor_link_driver') == {'max_wheel_speed_rad_s': 1150.0}
    # the bare name is /sensor_link_driver only: in /tb2 that section is misdirected
    with pytest.raises(ParamError, match=r"graph\.yaml: section 'sensor_link_driver' matches "
                                         r'no node: this process runs /tb2/sensor_link_driver'):
        file_sections(str(f), '/tb2/sensor_link_driver')
    # a file with nothing for the node
    with pytest.raises(ParamError, match=r'no section matches /estimator \(sections '
                                         r"'/\*\*/sabertooth_driver'"):
        file_sections(str(f), '/estimator')


# ------------------------------------------------------------------ the broken files
def fault_files():
    out = []
    for node in sorted(SCHEMAS):
        for path in sorted((FAULTS / node).glob('*.yaml')):
            out.append(pytest.param(node, path, id=f'{node}/{path.stem}'))
    return out


def refusal(node, path):
    """The error the node gives at start for parameter file ``path`` (the node's own checks
    in its order: files, rules, cross-parameter rules, each naming the source).
    """
    schema = SCHEMAS[node]
    try:
        given, origin = gather(schema, f'/{node}',
                               parse_ros_args(['--ros-args', '--params-file', path]))
        for name, value in given.items():
            schema.check(name, value, origin[name])
        values, origin = schema.resolve(given, origin)
        try:
            if node == 'sabertooth_driver':
                SabertoothConfig.from_values(values).validate()
            else:
                lp.cross_check(values)
        except (ValueError, ConfigError) as exc:
            raise ParamError(f'{origin[str(exc).split(":")[0]]}: {exc}') from None
    except ParamError as exc:
        return str(exc)
    return None


def test_enough_broken_files():
    for node in SCHEMAS:
        assert len(list((FAULTS / node).glob('*.yaml'))) >= 5, node


@pytest.mark.parametrize('node,path', fault_files())
def test_broken_file_is_refused_naming_file_key_and_rule(node, path):
    with open(path, encoding='utf-8') as f:
        m = HEADER.match(f.readline().rstrip('\n'))
    assert m, f'{path}: the first line must be "# refused: key=<key> rule=<rule text>"'
    key, rule = m.group(1), m.group(2)
    text = refusal(node, str(path))
    assert text is not None, f'{path} was accepted'
    assert str(path) in text and key in text and rule in text, text


# ------------------------------------------------------------------ run time, in process
@pytest.fixture(scope='module')
def rclpy_context():
    import rclpy
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, args=[])
    yield ctx
    rclpy.try_shutdown(context=ctx)


def overrides(node, tmp_path):
    """Parameter overrides giving ``node`` its required parameters (the port: nothing)."""
    from rclpy.parameter import Parameter
    port = str(tmp_path / 'absent')
    given = {'port': port}
    if node == 'sabertooth_driver':
        given.update({k: v for k, v in BENCH.items() if k != 'port'})
    else:
        given['wheel_directions'] = [1, 1, 1]
    return [Parameter(k, value=v) for k, v in given.items()]


def make_node(node, ctx, tmp_path):
    if node == 'sabertooth_driver':
        from testbed_drivers.nodes.sabertooth_driver import SabertoothDriverNode as cls
    else:
        from testbed_drivers.nodes.sensor_link_driver import SensorLinkDriver as cls
    n = cls(context=ctx, parameter_overrides=overrides(node, tmp_path))
    if node == 'sensor_link_driver':      # no reader thread: the tests set the link state
        n.core.stop(5.0)
    return n


def a_valid_value(p):
    """A value within ``p``'s rule other than its default where one exists."""
    return p.default if not p.required else {'string': '/dev/x'}.get(p.kind, p.default)


@pytest.mark.parametrize('node', sorted(SCHEMAS))
def test_every_read_only_parameter_is_refused(node, rclpy_context, tmp_path):
    from rclpy.parameter import Parameter
    n = make_node(node, rclpy_context, tmp_path)
    try:
        for name, p in SCHEMAS[node]:
            if p.settable:
                continue
            before = n.params.values[name]
            value = before if before is not None else a_valid_value(p)
            [res] = n.set_parameters([Parameter(name, value=value)])
            assert not res.successful and 'read-only' in res.reason, (name, res.reason)
            assert n.params.values[name] == before
    finally:
        n.destroy_node()


def sabertooth_cases():
    """Parameter name -> (valid value, checks that it took effect on the node)."""
    def timeout_effect(n, value):
        n.core.step()                  # staged changes take effect at the next period
        assert n.core.gate.command_timeout_s == value
        assert n.core.cfg.command_timeout_s == value
        assert n.core.status()[2]['command_timeout_s'] == value
        # what it does: a command older than the new timeout is stale
        n.core.gate.accept([1.0, 1.0, 1.0], 0.0)
        n.core.gate.await_fresh = False
        assert n.core.gate.output(value * 0.9)[1] == 'ok'
        assert n.core.gate.output(value * 1.1)[1] == 'command stale'
    return {'command_timeout_s': (0.05, timeout_effect)}


def _diag(n):
    """The status the sensor-link node publishes next (captured, not sent)."""
    out = []

    class Pub:
        def publish(self, msg):
            out.append(msg)
    real, n.pub_diag = n.pub_diag, Pub()
    try:
        n._publish_diagnostics()
    finally:
        n.pub_diag = real
    [st] = out[0].status
    return st.level[0], st.message


def sensor_link_cases():
    from testbed_drivers.sensor_link.core import STREAMING, WAIT_HELLO

    def hello(n, value):
        n.core.state, n.core.opened_at = WAIT_HELLO, time.monotonic() - 1.0
        level, message = _diag(n)
        assert level == 2 and 'no hello frame' in message, message      # 1 s > 0.5 s

    def link(n, value):
        n.core.state, n.core.last_frame_at = STREAMING, time.monotonic() - 1.0
        level, message = _diag(n)
        assert level == 0 and 'no valid frame' not in message, message  # 1 s < 5 s

    def stuck(n, value):
        n.core.state, n.core.last_frame_at = STREAMING, time.monotonic()
        n.core.stuck['gyro'] = [(1, 2, 3), 60]
        level, message = _diag(n)
        assert level == 1 and 'stuck: gyro' in message, message         # 60 >= 50

    def before(n, name):
        """The node's verdict before the change (the other way)."""
        if name == 'hello_timeout_s':
            n.core.state, n.core.opened_at = WAIT_HELLO, time.monotonic() - 1.0
            assert _diag(n)[0] == 1                                      # 1 s < 3 s
        elif name == 'link_timeout_s':
            n.core.state, n.core.last_frame_at = STREAMING, time.monotonic() - 1.0
            assert _diag(n)[0] == 2                                      # 1 s > 0.5 s
        else:
            n.core.state, n.core.last_frame_at = STREAMING, time.monotonic()
            n.core.stuck['gyro'] = [(1, 2, 3), 60]
            assert 'stuck' not in _diag(n)[1]                            # 60 < 200
    return {'hello_timeout_s': (0.5, hello), 'link_timeout_s': (5.0, link),
            'stuck_samples': (50, stuck)}, before


def invalid_values(p):
    """Values that break ``p``'s rule: out of each bound, and of the wrong type."""
    out = ['fast']
    for bound in ('gt', 'ge'):
        if getattr(p, bound) is not None:
            out.append(type(p.default)(getattr(p, bound) - 1))
    for bound in ('lt', 'le'):
        if getattr(p, bound) is not None:
            out.append(type(p.default)(getattr(p, bound) * 2 + 1))
    return out


@pytest.mark.parametrize('node', sorted(SCHEMAS))
def test_every_settable_parameter_takes_effect_or_is_refused_with_its_rule(
        node, rclpy_context, tmp_path):
    from rclpy.parameter import Parameter
    if node == 'sabertooth_driver':
        cases, before = sabertooth_cases(), None
    else:
        cases, before = sensor_link_cases()
    schema = SCHEMAS[node]
    assert sorted(cases) == sorted(schema.settable())    # a new settable one needs a case
    n = make_node(node, rclpy_context, tmp_path)
    try:
        for name in schema.settable():
            p = schema[name]
            for bad in invalid_values(p):
                [res] = n.set_parameters([Parameter(name, value=bad)])
                assert not res.successful, (name, bad)
                assert name in res.reason and p.rule() in res.reason, res.reason
                assert n.params.values[name] == p.default
            if before is not None:
                before(n, name)
            value, effect = cases[name]
            [res] = n.set_parameters([Parameter(name, value=value)])
            assert res.successful, res.reason
            assert n.params.values[name] == value and n.params.origin[name] == 'set at run time'
            effect(n, value)
    finally:
        n.destroy_node()


def test_sabertooth_core_refuses_a_change_it_cannot_make():
    core_cfg = SabertoothConfig().validate()
    from testbed_drivers.sabertooth.bus import SabertoothDriverCore
    core = SabertoothDriverCore(core_cfg, port=object())
    assert 'cannot change while the driver runs' in core.stage({'voltage_limit_v': 5.0})
    assert core.stage({'command_timeout_s': 0.5}) == ''
    assert core.cfg.command_timeout_s == 0.25          # staged, not yet in effect


# ------------------------------------------------------------------ processes: namespaces
def _get(probe, fqn, names):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    res = probe.call(GetParameters, f'{fqn}/get_parameters', GetParameters.Request(names=names))
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}


def _set(probe, fqn, name, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    [res] = probe.call(SetParameters, f'{fqn}/set_parameters', req).results
    return res


@pytest.mark.ros
@pytest.mark.parametrize('node', sorted(SCHEMAS))
def test_namespaced_node_gets_the_files_values(node, tmp_path):
    ns = f'/tb2_{os.getpid()}'
    port = str(tmp_path / 'absent')
    proc = NodeProcess(MODULES[node], '-r', f'__ns:={ns}', params_file=str(NODE_CONFIG[node]),
                       params={'port': port})
    probe = Probe(f'schema_probe_{node}')
    fqn = f'{ns}/{node}'
    try:
        names = list(SCHEMAS[node].params)
        got = wait_until(lambda: proc.alive() and _try_get(probe, fqn, names), STARTUP_S,
                         period=0.2, what=f'{fqn} parameters')
        expected = node_values([str(NODE_CONFIG[node])], fqn)
        expected['port'] = port
        for name in names:
            want = expected[name]
            assert got[name] == want or (isinstance(want, list) and
                                         list(got[name]) == want), (name, got[name], want)
        # run-time set over the service: read-only refused, settable checked with its rule
        res = _set(probe, fqn, 'port', '/dev/other')
        assert not res.successful and 'read-only' in res.reason
        name = SCHEMAS[node].settable()[0]
        p = SCHEMAS[node][name]
        res = _set(probe, fqn, name, invalid_values(p)[-1])
        assert not res.successful and p.rule() in res.reason, res.reason
        good = {'command_timeout_s': 0.5, 'hello_timeout_s': 10.0}[name]
        assert _set(probe, fqn, name, good).successful
        assert _get(probe, fqn, [name])[name] == good
        assert proc.alive()
    finally:
        probe.close()
        code, out, err = proc.stop()
    assert code == 0, err


def _try_get(probe, fqn, names):
    from rcl_interfaces.srv import GetParameters
    client = probe.node.create_client(GetParameters, f'{fqn}/get_parameters')
    try:
        if not client.wait_for_service(timeout_sec=0.5):
            return None
    finally:
        probe.node.destroy_client(client)
    return _get(probe, fqn, names)
