"""Which nodes make up the testbed graph, with which parameter files: one description used by
both the ROS launch file (launch/testbed.launch.py, for ``ros2 launch`` on the lab PC) and the
venv launcher ``testbed-launch`` (same nodes as processes, no ROS install needed).

``plant``:

* ``sim`` - the simulated plant and the controller on simulated time (``/clock`` from the plant);
  ``estimator=True`` runs the estimator on the plant's raw IMU topics instead of the plant's
  ``imu/data``;
* ``hardware`` - the Sabertooth and sensor-link drivers, the estimator and the controller on the
  steady clock (arm with ``controller/arm`` once the platform is ready);
* ``emulated`` - the hardware drivers against serial-level emulators of the Sabertooth and the
  sensor microcontroller fed by the simulated plant (hardware-in-the-loop without hardware).
"""
from dataclasses import dataclass, field
import os

PLANTS = ('sim', 'hardware', 'emulated')
TIME_MODES = ('realtime', 'lockstep')


@dataclass
class NodeSpec:
    """One node: package, executable, node name, parameter files and overrides."""

    package: str
    executable: str
    name: str
    params_files: list = field(default_factory=list)
    params: dict = field(default_factory=dict)


def config_dir():
    """The parameter files: the repository's config/ (venv) or share/testbed_bringup/config."""
    here = os.path.dirname(os.path.abspath(__file__))
    repo_config = os.path.normpath(os.path.join(here, '..', '..', '..', 'config'))
    if os.path.isfile(os.path.join(repo_config, 'controller.yaml')):
        return repo_config
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('testbed_bringup'), 'config')


def graph_nodes(plant='sim', estimator=False, time_mode='realtime', config=None):
    """The NodeSpecs of one testbed graph; ValueError names a bad argument."""
    if plant not in PLANTS:
        raise ValueError(f'plant:={plant!r}: expected one of {", ".join(PLANTS)}')
    if time_mode not in TIME_MODES:
        raise ValueError(f'time_mode:={time_mode!r}: expected one of {", ".join(TIME_MODES)}')
    cfg = config or config_dir()

    def f(name):
        return os.path.join(cfg, name)
    controller = NodeSpec('attitude_control', 'controller', 'attitude_controller',
                          [f('controller.yaml')])
    if plant == 'sim':
        plant_node = NodeSpec('sim_plant', 'plant', 'sim_plant', [f('sim_plant.yaml')],
                              {'time_mode': time_mode,
                               'sensors.publish_imu_data': not estimator})
        # lockstep: every per-period topic reliable keep-all, so no reader loses a period
        lockstep = time_mode == 'lockstep'
        controller.params.update(use_sim_time=True, auto_arm=True, keep_all_outputs=lockstep)
        nodes = [plant_node, controller]
        if estimator:
            nodes.append(NodeSpec('attitude_control', 'estimator', 'estimator',
                                  [f('estimator.yaml')],
                                  {'use_sim_time': True, 'keep_all_outputs': lockstep}))
        return nodes
    if plant == 'hardware':
        controller.params['controller.e_max_V'] = driver_voltage_limit([f('sabertooth.yaml')])
        return [NodeSpec('testbed_drivers', 'sabertooth_driver', 'sabertooth_driver',
                         [f('sabertooth.yaml')]),
                NodeSpec('testbed_drivers', 'sensor_link_driver', 'sensor_link_driver',
                         [f('sensor_link.yaml')]),
                NodeSpec('attitude_control', 'estimator', 'estimator', [f('estimator.yaml')]),
                controller]
    # emulated: the hardware drivers on the ptys of the emulated_hardware bridge
    ports = emulated_ports()
    emulated = f('emulated_hardware.yaml')
    controller.params_files.append(emulated)
    controller.params['controller.e_max_V'] = driver_voltage_limit([f('sabertooth.yaml'),
                                                                    emulated])
    return [NodeSpec('testbed_bringup', 'emulated_hardware', 'emulated_hardware', [emulated],
                     {'sabertooth_port': ports['sabertooth'], 'sensors_port': ports['sensors'],
                      'driver_params_files': [f('sabertooth.yaml'), f('sensor_link.yaml'),
                                              emulated]}),
            NodeSpec('testbed_drivers', 'sabertooth_driver', 'sabertooth_driver',
                     [f('sabertooth.yaml'), emulated], {'port': ports['sabertooth']}),
            NodeSpec('testbed_drivers', 'sensor_link_driver', 'sensor_link_driver',
                     [f('sensor_link.yaml'), emulated], {'port': ports['sensors']}),
            NodeSpec('attitude_control', 'estimator', 'estimator', [f('estimator.yaml')]),
            controller]


def driver_voltage_limit(files):
    """The Sabertooth driver's ``voltage_limit_v`` (V) from its parameter files (the last file
    that sets it wins, as with ``--params-file``): the controller's e_max must be the limit the
    wheels really get, or its freeze-on-saturation safeguard never sees the clipping."""
    from testbed_common.parameters.files import node_values
    limit = node_values(files, '/sabertooth_driver').get('voltage_limit_v')
    if limit is None:
        raise ValueError(f'voltage_limit_v: not set in {", ".join(files)}')
    return float(limit)


def emulated_ports(folder=None):
    """Pty symlinks of ``plant:=emulated``: ``{'sabertooth': path, 'sensors': path}``.

    One folder per launch (``<tmp>/testbed_<ROS_DOMAIN_ID>_<launcher pid>`` unless given), so two
    emulated testbeds never share a port; the emulated_hardware node creates it and removes it
    at exit.
    """
    if folder is None:
        import tempfile
        domain = os.environ.get('ROS_DOMAIN_ID', '0') or '0'
        folder = os.path.join(tempfile.gettempdir(), f'testbed_{domain}_{os.getpid()}')
    return {'sabertooth': os.path.join(folder, 'sabertooth'),
            'sensors': os.path.join(folder, 'sensors')}
