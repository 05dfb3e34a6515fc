"""The testbed graph, described once: which nodes, with which parameter files, overrides,
namespace and remaps. Pure data (no rclpy, no launch): every way of starting the graph reads
this description,

* the ROS launch file (launch/testbed.launch.py, ``ros2 launch`` on the lab PC) turns each
  :class:`NodeSpec` into a ``launch_ros`` Node action (:func:`launch_node_arguments`);
* the venv launcher ``testbed-launch`` and the graph runner (:mod:`.run_on_graph`, scenario
  runs in lockstep) start each one as a process (:func:`.processes.start_node`); a scenario
  run passes its per-run parameter files and overrides into :func:`graph_nodes` instead of
  building a node list of its own.

``plant``:

* ``sim`` - the simulated plant and the controller on simulated time (``/clock`` from the plant);
  ``estimator=True`` runs the estimator on the plant's raw IMU topics instead of the plant's
  ``imu/data``;
* ``hardware`` - the Sabertooth and sensor-link drivers, the estimator and the controller on the
  steady clock (arm with ``controller/arm`` once the platform is ready);
* ``emulated`` - the hardware drivers against serial-level emulators of the Sabertooth and the
  sensor microcontroller fed by the simulated plant (hardware-in-the-loop without hardware).

``namespace`` holds a second testbed: every node is pushed into it (its relative topics and
private services with it) and ``/clock``, the one absolute per-testbed topic, is remapped to
``/<namespace>/clock`` (:func:`namespace_remaps`); ``/diagnostics`` stays shared, as the ROS
diagnostics tools expect. The configuration files name their nodes ``/**/name``, so they apply
in any namespace.

The drivers' parameters that other nodes depend on (the Sabertooth ``voltage_limit_v`` the
controller's ``controller.e_max_V`` must equal; the wheel map, sensor ranges and baud rates the
emulated hardware is wired with) are read from the drivers' parameter files by one function,
:func:`driver_parameters`, which the description and the emulated_hardware node both call.
"""
from dataclasses import dataclass, field
import os
import re

from testbed_common.config_files import config_dir

PLANTS = ('sim', 'hardware', 'emulated')
TIME_MODES = ('realtime', 'lockstep')
#: driver node name -> the module holding its parameter schema (:func:`driver_parameters`)
DRIVER_SCHEMAS = {'sabertooth_driver': 'testbed_drivers.sabertooth.parameters',
                  'sensor_link_driver': 'testbed_drivers.sensor_link.parameters'}
SABERTOOTH_NODE = 'sabertooth_driver'
SENSOR_LINK_NODE = 'sensor_link_driver'
FLAG_VALUES = {'true': True, '1': True, 'false': False, '0': False}
_NAME_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*$')


@dataclass
class NodeSpec:
    """One node of the graph.

    Attributes:
        package, executable: what runs (``ros2 run package executable``).
        name: the node name.
        params_files: parameter files, in ``--params-file`` order (later files win).
        params: parameter overrides ``{flat name: value}``, applied after the files.
        namespace: '' (the root) or a namespace without leading slash (``tb2``).
        remaps: ``[(from, to)]`` topic/service remaps (``-r from:=to``).
        use_sim_time: the node's ROS clock follows ``/clock`` (the simulated plant's);
            False leaves the node on system time (its default).
        env: extra environment variables of the node's process (launch_ros
            ``additional_env``).
    """

    package: str
    executable: str
    name: str
    params_files: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    namespace: str = ''
    remaps: list = field(default_factory=list)
    use_sim_time: bool = False
    env: dict = field(default_factory=dict)

    @property
    def fqn(self):
        """The fully qualified node name (``/tb2/sim_plant``)."""
        return f'/{self.namespace}/{self.name}' if self.namespace else f'/{self.name}'

    def overrides(self):
        """The parameters the node gets after its files: ``use_sim_time`` (when on), then
        :attr:`params`.
        """
        out = {'use_sim_time': True} if self.use_sim_time else {}
        out.update(self.params)
        return out

    def ros_args(self):
        """The naming arguments after ``--ros-args``: the namespace and the remaps."""
        args = ['-r', f'__ns:=/{self.namespace}'] if self.namespace else []
        for source, target in self.remaps:
            args += ['-r', f'{source}:={target}']
        return args


def launch_node_arguments(spec):
    """Keyword arguments of ``launch_ros.actions.Node`` for ``spec`` (the launch file adds
    only ``output``): the same files, overrides, namespace, remaps and environment the venv
    processes get.
    """
    overrides = spec.overrides()
    kwargs = {'package': spec.package, 'executable': spec.executable, 'name': spec.name,
              'namespace': spec.namespace,
              'parameters': [str(f) for f in spec.params_files] + ([overrides] if overrides
                                                                   else []),
              'remappings': [tuple(r) for r in spec.remaps]}
    if spec.env:
        kwargs['additional_env'] = dict(spec.env)
    return kwargs


def parse_flag(value, name):
    """A launch argument's boolean (``true``/``false``/``1``/``0``, any case); ValueError
    naming the argument otherwise.
    """
    if isinstance(value, bool):
        return value
    key = str(value).strip().lower()
    if key not in FLAG_VALUES:
        raise ValueError(f'{name}:={value!r}: expected true or false')
    return FLAG_VALUES[key]


def check_namespace(namespace):
    """``namespace`` without leading/trailing slash ('' for the root); ValueError naming a
    namespace ROS refuses (tokens of letters, digits and underscores, not starting with a
    digit, separated by single slashes).
    """
    ns = (namespace or '').strip()
    inner = ns.strip('/')
    if inner and not all(_NAME_TOKEN.match(t) for t in inner.split('/')):
        raise ValueError(f'namespace:={namespace!r}: expected names of letters, digits and '
                         f'underscores (not starting with a digit) separated by "/", e.g. tb2')
    return inner


def namespace_remaps(namespace):
    """The remaps every node of a namespaced graph gets: ``/clock`` -> ``/<ns>/clock`` (the
    simulated plant publishes it; rclpy's time source reads it), so two simulated testbeds
    keep their clocks apart. None in the root namespace.
    """
    return [('/clock', f'/{namespace}/clock')] if namespace else []


def graph_nodes(plant='sim', estimator=False, time_mode='realtime', config=None, namespace='',
                params_files=None, overrides=None):
    """The :class:`NodeSpec` list of one testbed graph (module docstring).

    Args:
        plant: ``sim``, ``hardware`` or ``emulated``.
        estimator: ``sim`` only: run the estimator on the plant's raw IMU topics.
        time_mode: ``sim``: ``realtime`` or ``lockstep`` (every per-period topic reliable
            keep-all, so no reader loses a period).
        config: the configuration folder (default :func:`config_dir`).
        namespace: '' or the namespace of the whole graph (``tb2``).
        params_files: ``{node name: [files]}`` that replace the configuration files of those
            nodes (a scenario run's complete per-run files).
        overrides: ``{node name: {flat name: value}}`` applied last, over the graph's own
            overrides.

    ValueError names a bad argument (or a node name the graph does not have).
    """
    if plant not in PLANTS:
        raise ValueError(f'plant:={plant!r}: expected one of {", ".join(PLANTS)}')
    if time_mode not in TIME_MODES:
        raise ValueError(f'time_mode:={time_mode!r}: expected one of {", ".join(TIME_MODES)}')
    estimator = parse_flag(estimator, 'estimator')
    ns = check_namespace(namespace)
    cfg = config or config_dir()
    params_files = dict(params_files or {})
    overrides = dict(overrides or {})

    def node(package, executable, name, *files, **params):
        given = params_files.get(name)
        return NodeSpec(package, executable, name,
                        list(given) if given is not None else
                        [os.path.join(cfg, f) for f in files], params)
    controller = node('attitude_control', 'controller', 'attitude_controller', 'controller.yaml')
    if plant == 'sim':
        lockstep = time_mode == 'lockstep'
        nodes = [node('sim_plant', 'plant', 'sim_plant', 'sim_plant.yaml',
                      **{'time_mode': time_mode, 'sensors.publish_imu_data': not estimator}),
                 controller]
        controller.use_sim_time = True
        controller.params.update(auto_arm=True, keep_all_outputs=lockstep)
        if estimator:
            nodes.append(node('attitude_control', 'estimator', 'estimator', 'estimator.yaml',
                              keep_all_outputs=lockstep))
            nodes[-1].use_sim_time = True
    elif plant == 'hardware':
        nodes = [node('testbed_drivers', 'sabertooth_driver', SABERTOOTH_NODE,
                      'sabertooth.yaml'),
                 node('testbed_drivers', 'sensor_link_driver', SENSOR_LINK_NODE,
                      'sensor_link.yaml'),
                 node('attitude_control', 'estimator', 'estimator', 'estimator.yaml'),
                 controller]
    else:       # emulated: the hardware drivers on the ptys of the emulated hardware
        ports = emulated_ports(namespace=ns)
        emulated = 'emulated_hardware.yaml'
        if 'attitude_controller' not in params_files:
            controller.params_files.append(os.path.join(cfg, emulated))
        saber = node('testbed_drivers', 'sabertooth_driver', SABERTOOTH_NODE,
                     'sabertooth.yaml', emulated, port=ports['sabertooth'])
        link = node('testbed_drivers', 'sensor_link_driver', SENSOR_LINK_NODE,
                    'sensor_link.yaml', emulated, port=ports['sensors'])
        nodes = [node('testbed_bringup', 'emulated_hardware', 'emulated_hardware', emulated,
                      sabertooth_port=ports['sabertooth'], sensors_port=ports['sensors'],
                      driver_params_files=_shared_driver_files([saber, link], ns)),
                 saber, link,
                 node('attitude_control', 'estimator', 'estimator', 'estimator.yaml'),
                 controller]
    names = [n.name for n in nodes]
    for what, given in (('params_files', params_files), ('overrides', overrides)):
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise ValueError(f'{what}: no node {", ".join(map(repr, unknown))} in the '
                             f'plant:={plant} graph (its nodes: {", ".join(names)})')
    if plant != 'sim':
        # the controller's e_max is the limit the wheels really get, or its
        # freeze-on-saturation safeguard never sees the clipping
        saber = nodes[names.index(SABERTOOTH_NODE)]
        controller.params['controller.e_max_V'] = driver_voltage_limit(
            saber.params_files, ns, {**saber.params, **overrides.get(SABERTOOTH_NODE, {})})
    for spec in nodes:
        spec.namespace = ns
        spec.remaps = namespace_remaps(ns)
        spec.params.update(overrides.get(spec.name, {}))
    return nodes


def driver_parameters(files, driver, namespace='', overrides=None):
    """``{flat name: value}`` the driver node ``driver`` (``sabertooth_driver`` or
    ``sensor_link_driver``) runs with: its schema's defaults, then every section of the
    parameter files ``files`` that matches the node in ``namespace`` as rcl matches them
    (``/**/name``, namespaces; later files win, as with ``--params-file``), then
    ``overrides``. The one reader of the drivers' files for the rest of the graph (the
    controller's e_max, the emulated hardware's wiring); no schema check (the driver makes it
    when it starts). ValueError for a driver it does not know.
    """
    import importlib
    from testbed_common.parameters.files import node_values
    if driver not in DRIVER_SCHEMAS:
        raise ValueError(f'driver {driver!r}: expected one of {", ".join(DRIVER_SCHEMAS)}')
    out = importlib.import_module(DRIVER_SCHEMAS[driver]).SCHEMA.defaults()
    ns = check_namespace(namespace)
    out.update(node_values([str(f) for f in files], f'/{ns}/{driver}' if ns else f'/{driver}'))
    out.update(overrides or {})
    return out


def driver_voltage_limit(files, namespace='', overrides=None):
    """The Sabertooth driver's ``voltage_limit_v`` (V) from its parameter files and overrides
    (:func:`driver_parameters`); ValueError when none sets it.
    """
    limit = driver_parameters(files, SABERTOOTH_NODE, namespace, overrides).get(
        'voltage_limit_v')
    if limit is None:
        raise ValueError(f'voltage_limit_v: not set in {", ".join(map(str, files))}')
    return float(limit)


def _shared_driver_files(drivers, namespace):
    """One file list that gives every driver of ``drivers`` what its own list gives it (the
    emulated hardware's ``driver_params_files``): the lists joined, a file kept at its last
    place; ValueError when no such order exists for these lists.
    """
    joined = [str(f) for d in drivers for f in d.params_files]
    shared = [f for i, f in enumerate(joined) if f not in joined[i + 1:]]
    for d in drivers:
        if driver_parameters(shared, d.name, namespace) != driver_parameters(
                d.params_files, d.name, namespace):
            raise ValueError(f'{d.name}: its parameter files {d.params_files} cannot be '
                             f'joined with those of the other drivers ({shared}) without '
                             f'changing what it gets: list the files in one order')
    return shared


def emulated_ports(folder=None, namespace=''):
    """Pty symlinks of ``plant:=emulated``: ``{'sabertooth': path, 'sensors': path}``.

    One folder per launch (``<tmp>/testbed_<ROS_DOMAIN_ID>_<launcher pid>[_<namespace>]``
    unless given), so two emulated testbeds never share a port; the emulated_hardware node
    creates it and removes it at exit.
    """
    if folder is None:
        import tempfile
        domain = os.environ.get('ROS_DOMAIN_ID', '0') or '0'
        ns = check_namespace(namespace).replace('/', '_')
        folder = os.path.join(tempfile.gettempdir(),
                              f'testbed_{domain}_{os.getpid()}' + (f'_{ns}' if ns else ''))
    return {'sabertooth': os.path.join(folder, 'sabertooth'),
            'sensors': os.path.join(folder, 'sensors')}
