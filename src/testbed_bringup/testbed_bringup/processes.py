"""Start the suite's nodes as separate processes from the virtual environment (no ``ros2``
command needed): ``python -m <module> --ros-args ...`` with the node's parameters file;
:func:`start_node` starts one node of the graph description (:class:`.graph.NodeSpec`).

Discovery (:func:`discovery_range`, :func:`node_environment`): the launchers (``testbed-launch``
and ``launch/testbed.launch.py``) give their node processes ``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST`` unless the caller's environment sets the variable or the ``discovery:=`` argument
says otherwise, so a graph started on the lab PC is not reachable from the rest of the network
by default (docs/safety.md, "Network exposure").
"""
import os
import signal
import subprocess
import sys

#: rcl's variable for how far automatic discovery reaches (ROS 2 Iron and later).
DISCOVERY_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
#: The launchers' ``discovery:=`` values -> the variable's value; ``auto`` keeps the caller's
#: setting and falls back to :data:`DISCOVERY_DEFAULT`.
DISCOVERY_CHOICES = {'localhost': 'LOCALHOST', 'subnet': 'SUBNET',
                     'system_default': 'SYSTEM_DEFAULT'}
DISCOVERY_AUTO = 'auto'
DISCOVERY_DEFAULT = 'LOCALHOST'


def discovery_range(choice=DISCOVERY_AUTO, environ=None):
    """The ``ROS_AUTOMATIC_DISCOVERY_RANGE`` the node processes get, and why (one line).

    Args:
        choice: the ``discovery:=`` argument: ``auto`` (or '') keeps a value the environment
            sets and otherwise gives LOCALHOST; ``localhost``, ``subnet`` or
            ``system_default`` win over the environment.
        environ: the caller's environment (default ``os.environ``); not changed.

    Returns ``(value, reason)``; ValueError names a choice that is none of these.
    """
    environ = os.environ if environ is None else environ
    key = (choice or DISCOVERY_AUTO).strip().lower()
    if key in DISCOVERY_CHOICES:
        return DISCOVERY_CHOICES[key], f'discovery:={key}'
    if key != DISCOVERY_AUTO:
        raise ValueError(f'discovery:={choice!r}: expected one of {DISCOVERY_AUTO}, '
                         f'{", ".join(DISCOVERY_CHOICES)}')
    given = environ.get(DISCOVERY_VARIABLE, '').strip()
    if given:
        return given, f'{DISCOVERY_VARIABLE} set in the environment'
    return DISCOVERY_DEFAULT, ('default: this computer only; discovery:=subnet reaches '
                               'other machines')


def node_environment(choice=DISCOVERY_AUTO, environ=None):
    """A copy of ``environ`` (default ``os.environ``) for the node processes, with the
    discovery range of :func:`discovery_range`; returns ``(env, value, reason)``.
    """
    env = dict(os.environ if environ is None else environ)
    value, reason = discovery_range(choice, env)
    env[DISCOVERY_VARIABLE] = value
    return env, value, reason


#: executable name -> module, for the venv path (the console scripts of each setup.py)
MODULES = {
    ('attitude_control', 'controller'): 'attitude_control.nodes.controller_node',
    ('attitude_control', 'estimator'): 'attitude_control.nodes.estimator_node',
    ('sim_plant', 'plant'): 'sim_plant.nodes.plant_node',
    ('testbed_drivers', 'sabertooth_driver'): 'testbed_drivers.nodes.sabertooth_driver',
    ('testbed_drivers', 'sensor_link_driver'): 'testbed_drivers.nodes.sensor_link_driver',
    ('testbed_bringup', 'emulated_hardware'): 'testbed_bringup.nodes.emulated_hardware_node',
}


def node_command(package, executable):
    """The command that starts a node: its console script beside this interpreter (the
    virtual environment's bin/: its entry point installs the signal handlers before the heavy
    imports, so a Ctrl-C at any moment of start-up exits cleanly), else ``python -m`` its
    module.
    """
    script = os.path.join(os.path.dirname(sys.executable), executable)
    if os.path.isfile(script) and os.access(script, os.X_OK):
        return [script]
    return [sys.executable, '-m', MODULES[(package, executable)]]


class NodeProcess:
    """One node process; stderr goes to a log file so a failure can be reported."""

    def __init__(self, package, executable, params_files=(), params=None, ros_args=(),
                 log_path=None, env=None):
        cmd = node_command(package, executable) + ['--ros-args']
        for f in params_files:
            cmd += ['--params-file', str(f)]
        for k, v in (params or {}).items():
            cmd += ['-p', f'{k}:={v}']
        cmd += list(ros_args)
        self.name = executable
        self.cmd = cmd
        self.log_path = log_path
        self._log = open(log_path, 'w', encoding='utf-8') if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env or dict(os.environ))

    def alive(self):
        """True while the process runs."""
        return self.proc.poll() is None

    def stop(self, timeout=10.0):
        """SIGINT, wait, SIGKILL if needed; returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._log is not subprocess.DEVNULL:
            self._log.close()
        return self.proc.returncode

    def log_tail(self, n=20):
        """The last lines the process wrote."""
        if not self.log_path or not os.path.exists(self.log_path):
            return ''
        with open(self.log_path, encoding='utf-8', errors='replace') as f:
            return ''.join(f.readlines()[-n:])


def start_node(spec, workdir, env=None):
    """Start the node :class:`~.graph.NodeSpec` ``spec`` as a process; its log is
    ``workdir/<name>.log``.

    Its parameter files in order, then its overrides (:meth:`~.graph.NodeSpec.overrides`)
    written as ``workdir/<name>.overrides.yaml`` (a ``/**/<name>`` section, so it applies in
    the node's namespace), then its namespace and remaps; the environment is ``env`` (default
    ``os.environ``) with the spec's own variables on top. Returns the :class:`NodeProcess`.
    """
    from .node_parameters_from_scenario import write_params_file
    files = [str(f) for f in spec.params_files]
    overrides = spec.overrides()
    if overrides:
        files.append(write_params_file(os.path.join(workdir, f'{spec.name}.overrides.yaml'),
                                       spec.name, overrides))
    proc_env = dict(os.environ if env is None else env)
    proc_env.update({k: str(v) for k, v in spec.env.items()})
    return NodeProcess(spec.package, spec.executable, files, ros_args=spec.ros_args(),
                       log_path=os.path.join(workdir, f'{spec.name}.log'), env=proc_env)
