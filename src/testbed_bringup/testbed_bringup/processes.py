"""Start the suite's nodes as separate processes from the virtual environment (no ``ros2``
command needed): ``python -m <module> --ros-args ...`` with the node's parameters file."""
import os
import signal
import subprocess
import sys

#: executable name -> module, for the venv path (the console scripts of each setup.py)
MODULES = {
    ('attitude_control', 'controller'): 'attitude_control.nodes.controller_node',
    ('attitude_control', 'estimator'): 'attitude_control.nodes.estimator_node',
    ('sim_plant', 'plant'): 'sim_plant.nodes.plant_node',
    ('testbed_drivers', 'sabertooth_driver'): 'testbed_drivers.nodes.sabertooth_driver',
    ('testbed_drivers', 'sensor_link_driver'): 'testbed_drivers.nodes.sensor_link_driver',
    ('testbed_bringup', 'emulated_hardware'): 'testbed_bringup.nodes.emulated_hardware',
}


class NodeProcess:
    """One node process; stderr goes to a log file so a failure can be reported."""

    def __init__(self, package, executable, params_files=(), params=None, ros_args=(),
                 log_path=None, env=None):
        cmd = [sys.executable, '-m', MODULES[(package, executable)], '--ros-args']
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
