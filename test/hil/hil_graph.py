"""The ``plant:=emulated`` graph for the tests: graph.graph_nodes('emulated') started as
processes (as ``testbed-launch`` does), optional per-node overrides, and a monitor that joins
the ground truth with the controller's reference by time."""
import bisect
import math
import os
import tempfile

import numpy as np

from attitude_control import quaternion as Q
from attitude_control.error_kinematics import euler_errors_321
from testbed_bringup.graph import graph_nodes
from testbed_bringup.graph_params import write_params_file
from attitude_control.nodes.conversions import stamp_to_s as stamp_s
from testbed_bringup.processes import NodeProcess


class EmulatedGraph:
    """The node processes of one emulated graph; logs in ``workdir``."""

    def __init__(self, overrides=None, skip=(), workdir=None, namespace=None):
        self.workdir = workdir or tempfile.mkdtemp(prefix='testbed_hil_')
        # optional namespace (the nodes' parameter files name bare nodes, so it needs
        # namespaced keys there); the tests rely on the private domain of test/conftest.py
        self.namespace = namespace or ''
        self.specs = {s.name: s for s in graph_nodes('emulated') if s.name not in skip}
        for name, params in (overrides or {}).items():
            self.specs[name].params.update(params)
        bridge = self.specs['emulated_hardware'].params
        self.ports = {'sabertooth': bridge['sabertooth_port'],
                      'sensors': bridge['sensors_port']}
        self.procs = {}
        for name in self.specs:
            self.start(name)

    def start(self, name):
        """(Re)start the node ``name``."""
        spec = self.specs[name]
        files = list(spec.params_files)
        if spec.params:
            files.append(write_params_file(os.path.join(self.workdir, f'{name}.overrides.yaml'),
                                           spec.name, spec.params))
        self.procs[name] = NodeProcess(spec.package, spec.executable, files,
                                       ros_args=(['-r', f'__ns:=/{self.namespace}']
                                                 if self.namespace else []),
                                       log_path=os.path.join(self.workdir, f'{name}.log'))
        return self.procs[name]

    def check_alive(self):
        """AssertionError naming a node that exited, with its log tail."""
        for name, p in self.procs.items():
            assert p.alive(), f'{name} exited ({p.proc.returncode}):\n{p.log_tail(40)}'

    def stop(self):
        """Stop every node (SIGINT, then SIGKILL); returns {name: exit code}."""
        return {name: p.stop() for name, p in self.procs.items()}


class TruthSeries:
    """Ground-truth attitudes by stamp, interpolated (normalised lerp) at any instant."""

    def __init__(self):
        self.t = []
        self.q = []

    def add(self, msg):
        """Append an attitude/ground_truth message (stamps increase)."""
        o = msg.pose.pose.orientation
        self.t.append(stamp_s(msg.header.stamp))
        self.q.append(Q.from_xyzw(o.x, o.y, o.z, o.w))

    def at(self, t, max_gap_s=0.02):
        """The true attitude at ``t``, or None if no samples surround it closely enough."""
        i = bisect.bisect_left(self.t, t)
        if i == 0 or i >= len(self.t):
            return None
        t0, t1 = self.t[i - 1], self.t[i]
        if t1 - t0 > max_gap_s:
            return None
        a, b = self.q[i - 1], self.q[i]
        if float(np.dot(a, b)) < 0.0:
            b = -b
        w = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        q = (1.0 - w) * a + w * b
        return q / np.linalg.norm(q)


def euler_errors_deg(q, q_d):
    """3-2-1 Euler-angle errors (roll, pitch, yaw) in degrees."""
    return np.degrees(euler_errors_321(q, q_d))


def rms(values):
    """Root mean square per column."""
    a = np.asarray(values, dtype=float)
    return np.sqrt(np.mean(a * a, axis=0)) if len(a) else np.full(3, math.nan)
