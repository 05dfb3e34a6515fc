"""The ``plant:=emulated`` graph for the tests: graph.graph_nodes('emulated') started as
processes (processes.start_node, as ``testbed-launch`` does), optional per-node overrides (the
description's ``overrides``), and a monitor that joins the ground truth with the controller's
reference by time.

Real-time scheduling: the lab PC runs the control chain with real-time priorities (the
controller's own ``realtime_priority``, SCHED_FIFO 50 for its control thread); a shared test
machine with CPU-bound neighbours would otherwise starve the emulated hardware, the drivers and
the estimator of the CPU for tens of milliseconds at a time, which no real Sabertooth or sensor
board suffers. So, where the OS allows it (root or CAP_SYS_NICE), every thread of every node
process is put under SCHED_FIFO right after the process starts (:data:`REALTIME_PRIORITIES`,
20-40, below the controller's 50; threads the node itself made real-time keep their priority,
threads started later inherit it and are swept up again by :meth:`EmulatedGraph.check_alive`),
as on a lab PC configured for real time. If that is refused, the graph runs with normal
scheduling and a note is printed. Not covered: the kernel moves pty bytes in kworker
threads (normal scheduling), so CPU-bound neighbours still delay the serial data (on a
shared virtual machine even between two SCHED_FIFO ends, by far more than a control period).
Linux's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default)
still leaves the rest of the machine some CPU.
"""
import bisect
import math
import os
import tempfile

import numpy as np

from testbed_common import quaternion as Q
from attitude_control.error_kinematics import euler_errors_321
from testbed_bringup.graph import graph_nodes
from attitude_control.nodes.controller_messages import stamp_to_s as stamp_s
from testbed_bringup.processes import start_node

#: SCHED_FIFO priority of each node process (all its threads): the emulated hardware first (it
#: stands for boards that never stall), then the sensor path, the estimator, the command path;
#: all below the controller's own 50 for its control thread (config/controller.yaml). (A run
#: with every node but the bridge at 38 failed as this ladder did: the order is not proven.)
REALTIME_PRIORITIES = {'emulated_hardware': 40, 'sensor_link_driver': 38, 'estimator': 36,
                       'sabertooth_driver': 34, 'attitude_controller': 30}
#: SCHED_FIFO priority of the test's probe threads (:func:`realtime_probe_threads`)
PROBE_PRIORITY = 10
_RT_POLICIES = (getattr(os, 'SCHED_FIFO', -1), getattr(os, 'SCHED_RR', -1))


class EmulatedGraph:
    """The node processes of one emulated graph; logs in ``workdir``."""

    def __init__(self, overrides=None, skip=(), workdir=None, namespace=None, realtime=True):
        self.workdir = workdir or tempfile.mkdtemp(prefix='testbed_hil_')
        # real-time scheduling of the node processes (module docstring); None once refused
        self.realtime = {} if realtime and hasattr(os, 'sched_setscheduler') else None
        self.realtime_note = ''
        # optional namespace (the graph description's); the tests rely on the private domain
        # of conftest.py
        self.specs = {s.name: s for s in graph_nodes('emulated', namespace=namespace or '',
                                                     overrides=overrides)
                      if s.name not in skip}
        self.namespace = next(iter(self.specs.values())).namespace
        hardware = self.specs['emulated_hardware'].params
        self.ports = {'sabertooth': hardware['sabertooth_port'],
                      'sensors': hardware['sensors_port']}
        self.procs = {}
        for name in self.specs:
            self.start(name)

    def start(self, name):
        """(Re)start the node ``name``."""
        self.procs[name] = start_node(self.specs[name], self.workdir)
        if self.realtime is not None:
            self.realtime[name] = set()
            self._make_realtime(name)
        return self.procs[name]

    def _make_realtime(self, name):
        """SCHED_FIFO for the threads of ``name`` not yet seen (those already real-time, such
        as the controller's control thread, keep their own priority).
        """
        pid, seen = self.procs[name].proc.pid, self.realtime[name]
        try:
            tids = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
        except OSError:
            return                      # exited (check_alive names it) or no /proc
        for tid in tids:
            if tid in seen:
                continue
            try:
                if os.sched_getscheduler(tid) not in _RT_POLICIES:
                    os.sched_setscheduler(tid, os.SCHED_FIFO,
                                          os.sched_param(REALTIME_PRIORITIES.get(name, 20)))
            except (ProcessLookupError, FileNotFoundError):
                continue                # the thread ended meanwhile
            except OSError as exc:      # PermissionError without CAP_SYS_NICE / rtprio
                self.realtime = None
                self.realtime_note = (f'SCHED_FIFO refused ({type(exc).__name__}: {exc}): the '
                                      f'graph runs with normal scheduling')
                print(f'\nnote: {self.realtime_note}')
                return
            seen.add(tid)

    def sweep_realtime(self):
        """Put threads started since the last sweep under SCHED_FIFO (no-op if refused)."""
        for name in list(self.realtime or ()):
            if self.realtime is not None and self.procs[name].alive():
                self._make_realtime(name)

    def check_alive(self):
        """Raise AssertionError naming a node that exited, with its log tail (and sweep the
        threads started since the last call into real-time scheduling).
        """
        for name, p in self.procs.items():
            assert p.alive(), f'{name} exited ({p.proc.returncode}):\n{p.log_tail(40)}'
        self.sweep_realtime()

    def stop(self):
        """Stop every node (SIGINT, then SIGKILL); returns {name: exit code}."""
        return {name: p.stop() for name, p in self.procs.items()}


def realtime_probe_threads(priority=PROBE_PRIORITY, enabled=True):
    """SCHED_FIFO ``priority`` for this process's threads but the main one (the probe's spin
    thread, the DDS threads); returns a callable that puts them back to normal scheduling.

    The probe is the measurement (the lab's recorder): starved by CPU-bound neighbours it
    receives a tenth of the samples and the test measures nothing. Below every node of the
    graph, so it never takes the CPU from the loop. The main thread (which starts the node
    processes, and later tests' processes) keeps normal scheduling. A refusal is ignored;
    ``enabled`` False changes nothing.
    """
    changed = []
    if not enabled or not hasattr(os, 'sched_setscheduler'):
        return lambda: None
    for tid in (int(t) for t in os.listdir(f'/proc/{os.getpid()}/task')):
        if tid == os.getpid():
            continue
        try:
            if os.sched_getscheduler(tid) not in _RT_POLICIES:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                changed.append(tid)
        except OSError:
            continue

    def restore():
        for tid in changed:
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass                    # the thread ended
    return restore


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
