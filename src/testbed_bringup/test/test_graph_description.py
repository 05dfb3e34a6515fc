"""The one description of the testbed graph (testbed_bringup.graph): what it holds for each
plant, the namespace and remaps, the refusals, the drivers' parameters read from their files,
and that the venv processes and the scenario runs start exactly what it describes (no process
is started here: processes.NodeProcess is replaced by a recorder).
"""
import os
import pathlib

import pytest
import yaml

from testbed_bringup import graph, launcher, processes
from testbed_bringup.graph import (driver_parameters, driver_voltage_limit, graph_nodes,
                                   launch_node_arguments, PLANTS)
from testbed_common.config_files import config_dir  # noqa: I100

#: The folder the graph description takes its files from (the checkout's config/ in the
#: virtual environment, the install tree's under colcon test).
CONFIG = pathlib.Path(config_dir())

NODES = {'sim': {'sim_plant', 'attitude_controller'},
         'hardware': {'sabertooth_driver', 'sensor_link_driver', 'estimator',
                      'attitude_controller'},
         'emulated': {'emulated_hardware', 'sabertooth_driver', 'sensor_link_driver',
                      'estimator', 'attitude_controller'}}


def _section(path, key):
    """The ``ros__parameters`` of section ``key`` of a YAML file, read with plain yaml."""
    return yaml.safe_load(open(path, encoding='utf-8'))[key]['ros__parameters']


def _by_name(specs):
    return {s.name: s for s in specs}


# --- what the description holds ------------------------------------------------------------
@pytest.mark.parametrize('plant', PLANTS)
def test_each_plant_has_its_nodes_with_existing_files(plant):
    specs = graph_nodes(plant)
    assert {s.name for s in specs} == NODES[plant]
    assert len(specs) == len(NODES[plant])
    for s in specs:
        assert s.params_files and all(os.path.isfile(f) for f in s.params_files), s
        assert s.namespace == '' and s.remaps == [] and s.ros_args() == []
        assert s.fqn == f'/{s.name}'


def test_sim_graph_lockstep_and_estimator():
    specs = _by_name(graph_nodes('sim', estimator=True, time_mode='lockstep'))
    assert set(specs) == NODES['sim'] | {'estimator'}
    ctl, est, plant = specs['attitude_controller'], specs['estimator'], specs['sim_plant']
    assert ctl.use_sim_time and est.use_sim_time and not plant.use_sim_time
    assert ctl.overrides() == {'use_sim_time': True, 'auto_arm': True, 'keep_all_outputs': True}
    assert est.overrides() == {'use_sim_time': True, 'keep_all_outputs': True}
    assert plant.overrides() == {'time_mode': 'lockstep', 'sensors.publish_imu_data': False}
    realtime = _by_name(graph_nodes('sim'))
    assert realtime['attitude_controller'].params['keep_all_outputs'] is False
    assert realtime['sim_plant'].params == {'time_mode': 'realtime',
                                            'sensors.publish_imu_data': True}


def test_hardware_controller_e_max_is_the_sabertooth_limit_of_its_files():
    limit = _section(CONFIG / 'sabertooth.yaml', '/**/sabertooth_driver')['voltage_limit_v']
    ctl = _by_name(graph_nodes('hardware'))['attitude_controller']
    assert ctl.params['controller.e_max_V'] == float(limit)
    emulated = _section(CONFIG / 'emulated_hardware.yaml',
                        '/**/sabertooth_driver')['voltage_limit_v']
    assert emulated != limit            # else the next line could not tell the files apart
    ctl = _by_name(graph_nodes('emulated'))['attitude_controller']
    assert ctl.params['controller.e_max_V'] == float(emulated)


def test_emulated_hardware_reads_the_drivers_files_in_their_order():
    specs = _by_name(graph_nodes('emulated'))
    files = specs['emulated_hardware'].params['driver_params_files']
    for name in ('sabertooth_driver', 'sensor_link_driver'):
        own = specs[name].params_files
        assert set(own) <= set(files)
        assert driver_parameters(files, name) == driver_parameters(own, name)
    assert files[-1] == str(CONFIG / 'emulated_hardware.yaml')


def test_emulated_ports_per_namespace():
    root, tb2 = graph.emulated_ports(), graph.emulated_ports(namespace='tb2')
    assert root['sabertooth'] != tb2['sabertooth'] and root['sensors'] != tb2['sensors']
    assert graph.emulated_ports('/x') == {'sabertooth': '/x/sabertooth',
                                          'sensors': '/x/sensors'}


# --- namespace, remaps ---------------------------------------------------------------------
@pytest.mark.parametrize('plant', PLANTS)
def test_namespace_reaches_every_node_with_its_clock(plant):
    for given in ('tb2', '/tb2', '/tb2/'):
        for s in graph_nodes(plant, namespace=given):
            assert s.namespace == 'tb2' and s.fqn == f'/tb2/{s.name}'
            assert s.remaps == [('/clock', '/tb2/clock')]
            assert s.ros_args() == ['-r', '__ns:=/tb2', '-r', '/clock:=/tb2/clock']
    nested = graph_nodes(plant, namespace='lab/tb2')[0]
    assert nested.fqn == f'/lab/tb2/{nested.name}'


def test_namespaced_hardware_reads_namespaced_sections(tmp_path):
    own = tmp_path / 'tb2_sabertooth.yaml'
    own.write_text(yaml.safe_dump({'/tb2/sabertooth_driver': {'ros__parameters': {
        'voltage_limit_v': 7.5}}}))
    files = {'sabertooth_driver': [str(CONFIG / 'sabertooth.yaml'), str(own)]}
    ctl = _by_name(graph_nodes('hardware', namespace='tb2', params_files=files))
    assert ctl['attitude_controller'].params['controller.e_max_V'] == 7.5
    root = _by_name(graph_nodes('hardware', params_files=files))      # /tb2 section skipped
    assert root['attitude_controller'].params['controller.e_max_V'] == float(_section(
        CONFIG / 'sabertooth.yaml', '/**/sabertooth_driver')['voltage_limit_v'])


# --- refusals ------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, word', [
    ({'plant': 'real'}, 'plant'),
    ({'time_mode': 'fast'}, 'time_mode'),
    ({'estimator': 'maybe'}, 'estimator'),
    ({'namespace': '2nd'}, 'namespace'),
    ({'namespace': 'a//b'}, 'namespace'),
    ({'namespace': 'tb 2'}, 'namespace'),
    ({'namespace': '~/tb2'}, 'namespace'),
    ({'overrides': {'controller': {'auto_arm': False}}}, 'overrides'),
    ({'params_files': {'sabertooth_driver': []}}, 'params_files'),      # not in plant:=sim
])
def test_bad_arguments_are_refused_naming_them(kwargs, word):
    with pytest.raises(ValueError, match=word):
        graph_nodes(**kwargs)


@pytest.mark.parametrize('argv, word', [(['estimator:=maybe'], 'estimator'),
                                        (['namespace:=2nd'], 'namespace'),
                                        (['plant:=real'], 'plant'),
                                        (['colour:=red'], 'colour')])
def test_testbed_launch_refuses_bad_arguments(capsys, argv, word):
    assert launcher.main(argv) == 2
    assert word in capsys.readouterr().err


def test_driver_files_that_cannot_share_one_list_are_refused(tmp_path):
    # the Sabertooth driver lists emulated_hardware.yaml first (its sabertooth.yaml wins), the
    # sensor-link driver last: one joined list cannot give both what their own lists do
    emulated, saber = str(CONFIG / 'emulated_hardware.yaml'), str(CONFIG / 'sabertooth.yaml')
    with pytest.raises(ValueError, match='sabertooth_driver'):
        graph_nodes('emulated', params_files={
            'sabertooth_driver': [emulated, saber],
            'sensor_link_driver': [str(CONFIG / 'sensor_link.yaml'), emulated]})


# --- overrides and per-run files -----------------------------------------------------------
def test_overrides_win_over_the_graphs_own():
    specs = _by_name(graph_nodes('sim', overrides={'attitude_controller': {'auto_arm': False},
                                                   'sim_plant': {'time_mode': 'lockstep'}}))
    assert specs['attitude_controller'].params['auto_arm'] is False
    assert specs['sim_plant'].params['time_mode'] == 'lockstep'
    hw = _by_name(graph_nodes('hardware',
                              overrides={'sabertooth_driver': {'voltage_limit_v': 6.0}}))
    assert hw['attitude_controller'].params['controller.e_max_V'] == 6.0
    assert hw['sabertooth_driver'].params == {'voltage_limit_v': 6.0}


def test_params_files_replace_the_configuration_files(tmp_path):
    run = str(tmp_path / 'controller.yaml')
    specs = _by_name(graph_nodes('sim', params_files={'attitude_controller': [run]}))
    assert specs['attitude_controller'].params_files == [run]
    assert specs['sim_plant'].params_files == [str(CONFIG / 'sim_plant.yaml')]


# --- the drivers' parameters ---------------------------------------------------------------
def test_driver_parameters_defaults_files_in_order_namespace_overrides(tmp_path):
    from testbed_drivers.sabertooth.parameters import SCHEMA
    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text(yaml.safe_dump({'/**/sabertooth_driver': {'ros__parameters': {
        'voltage_limit_v': 10.0, 'port': '/dev/a'}}}))
    b.write_text(yaml.safe_dump({'/tb2/sabertooth_driver': {'ros__parameters': {
        'voltage_limit_v': 20.0}}, 'other_node': {'ros__parameters': {'voltage_limit_v': 1.0}}}))
    root = driver_parameters([a, b], 'sabertooth_driver')
    assert root['voltage_limit_v'] == 10.0 and root['port'] == '/dev/a'
    assert root['baud'] == SCHEMA.params['baud'].default       # not in the files
    tb2 = driver_parameters([a, b], 'sabertooth_driver', namespace='tb2')
    assert tb2['voltage_limit_v'] == 20.0 and tb2['port'] == '/dev/a'
    assert driver_parameters([b, a], 'sabertooth_driver', 'tb2')['voltage_limit_v'] == 10.0
    assert driver_parameters([a], 'sabertooth_driver', overrides={'baud': 9600})['baud'] == 9600
    assert driver_voltage_limit([a, b], 'tb2') == 20.0
    with pytest.raises(ValueError, match='voltage_limit_v'):
        driver_voltage_limit([b])                  # /tb2 only: the root node gets none
    with pytest.raises(ValueError, match='driver'):
        driver_parameters([a], 'estimator')


# --- the consumers: launch arguments, processes, scenario runs -----------------------------
def test_launch_node_arguments_carry_the_whole_spec():
    ctl = _by_name(graph_nodes('sim', namespace='tb2'))['attitude_controller']
    ctl.env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    kw = launch_node_arguments(ctl)
    assert kw['package'] == 'attitude_control' and kw['executable'] == 'controller'
    assert kw['name'] == 'attitude_controller' and kw['namespace'] == 'tb2'
    assert kw['parameters'] == [str(CONFIG / 'controller.yaml'),
                                {'use_sim_time': True, 'auto_arm': True,
                                 'keep_all_outputs': False}]
    assert kw['remappings'] == [('/clock', '/tb2/clock')]
    assert kw['additional_env'] == {'RCUTILS_COLORIZED_OUTPUT': '0'}
    plant = launch_node_arguments(_by_name(graph_nodes('hardware'))['sabertooth_driver'])
    assert plant['parameters'] == [str(CONFIG / 'sabertooth.yaml')]
    assert 'additional_env' not in plant and plant['namespace'] == ''


class _Recorded:
    """Stands in for processes.NodeProcess: keeps what it was asked to start."""

    def __init__(self, package, executable, params_files=(), params=None, ros_args=(),
                 log_path=None, env=None):
        self.args = dict(package=package, executable=executable, files=list(params_files),
                         params=params, ros_args=list(ros_args), log_path=log_path, env=env)


def test_start_node_passes_files_overrides_namespace_and_env(monkeypatch, tmp_path):
    monkeypatch.setattr(processes, 'NodeProcess', _Recorded)
    ctl = _by_name(graph_nodes('sim', namespace='tb2'))['attitude_controller']
    ctl.env['EXTRA'] = 'yes'
    p = processes.start_node(ctl, str(tmp_path), env={'ROS_DOMAIN_ID': '68'})
    a = p.args
    assert (a['package'], a['executable']) == ('attitude_control', 'controller')
    assert a['files'][0] == str(CONFIG / 'controller.yaml') and len(a['files']) == 2
    written = yaml.safe_load(open(a['files'][1], encoding='utf-8'))
    assert written == {'/**/attitude_controller': {'ros__parameters': {
        'use_sim_time': True, 'auto_arm': True, 'keep_all_outputs': False}}}
    assert a['ros_args'] == ['-r', '__ns:=/tb2', '-r', '/clock:=/tb2/clock']
    assert a['env'] == {'ROS_DOMAIN_ID': '68', 'EXTRA': 'yes'}
    assert a['log_path'] == str(tmp_path / 'attitude_controller.log')
    hw = _by_name(graph_nodes('hardware'))['sensor_link_driver']
    assert processes.start_node(hw, str(tmp_path)).args['files'] == [
        str(CONFIG / 'sensor_link.yaml')]                     # no overrides: no extra file


def test_scenario_run_is_the_sim_graph_with_its_per_run_files(tmp_path):
    from testbed_bringup.node_parameters_from_scenario import (controller_params,
                                                               read_params_file)
    from testbed_bringup.run_on_graph import scenario_graph
    from testbed_bringup.scenario_config import load_scenario
    sc = load_scenario(CONFIG / 'scenarios' / 'fig6.yaml')
    g = scenario_graph(sc, str(tmp_path), estimator=True,
                       controller_overrides={'auto_arm': False})
    assert set(g.nodes) == NODES['sim'] | {'estimator'} and g.lockstep
    ctl, plant, est = g.nodes['attitude_controller'], g.nodes['sim_plant'], g.nodes['estimator']
    assert ctl.params_files == [str(tmp_path / 'controller.yaml')]
    assert plant.params_files == [str(tmp_path / 'sim_plant.yaml')]
    assert est.params_files == [str(CONFIG / 'estimator.yaml')]
    want = dict(controller_params(sc), keep_all_outputs=True, auto_arm=False)
    assert read_params_file(tmp_path / 'controller.yaml', 'attitude_controller') == want
    assert ctl.overrides() == {'use_sim_time': True, 'auto_arm': False,
                               'keep_all_outputs': True}
    pfile = read_params_file(tmp_path / 'sim_plant.yaml', 'sim_plant')
    assert pfile['sensors.publish_imu_data'] is False and pfile['time_mode'] == 'lockstep'
    assert plant.overrides()['sensors.publish_imu_data'] is False
    assert est.use_sim_time and est.params['keep_all_outputs'] is True
    live = scenario_graph(sc, str(tmp_path), plant_overrides={'time_mode': 'realtime'})
    assert set(live.nodes) == NODES['sim'] and not live.lockstep
    assert live.nodes['sim_plant'].overrides()['time_mode'] == 'realtime'
    assert live.nodes['attitude_controller'].params['keep_all_outputs'] is False
    with pytest.raises(ValueError, match='time_mode'):
        scenario_graph(sc, str(tmp_path), plant_overrides={'time_mode': 'fast'})
