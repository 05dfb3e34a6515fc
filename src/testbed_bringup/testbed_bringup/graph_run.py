"""Run a scenario on the ROS 2 graph: the simulated plant and the controller as separate
processes over DDS in lockstep, observed by a monitor node in this process that computes the
same metrics as the in-process runner (:mod:`.metrics`) from the ground truth and the reference.
"""
from dataclasses import dataclass
import math
import os
import sys
import tempfile
import time

import numpy as np

from attitude_control import quaternion as Q
from attitude_control.error_kinematics import euler_errors_321
from .graph import config_dir
from .graph_params import controller_params, plant_params, write_params_file
from .metrics import MetricsAccumulator
from .processes import NodeProcess
from .recorder import DecimatingRecorder
from .runner import CHANNELS, RunResult


class GraphError(RuntimeError):
    """The graph did not run to the end (a node died, or no progress)."""


@dataclass
class _Tick:
    q: np.ndarray = None
    omega: np.ndarray = None
    q_d: np.ndarray = None
    e_a: np.ndarray = None
    Omega: np.ndarray = None
    s: np.ndarray = None


class Monitor:
    """Subscribes to ground truth, reference, voltages and wheel states; joins them by stamp."""

    def __init__(self, node, scenario, record=True):
        from nav_msgs.msg import Odometry
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        from attitude_control.nodes import topics
        from attitude_control.nodes.conversions import reference_fields, stamp_to_s
        self._stamp = stamp_to_s
        self._wheel_names = topics.WHEEL_NAMES
        self._ref_fields = reference_fields
        deep_rel = QoSProfile(depth=2000, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE)
        deep_be = QoSProfile(depth=2000, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
        self.sc = scenario
        self.required = _REQUIRED + (('s',) if record else ())   # plots show |s| too
        self.period = scenario.simulation.period_s
        self.metrics = MetricsAccumulator(scenario.simulation.transient_s, scenario.plant.e_max)
        self.rec = DecimatingRecorder(CHANNELS) if record else None
        self.pending = {}
        self.seen = {}
        self.skipped = 0
        self.wheels_lost = 0
        self.next_k = 0
        self.t_latest = -1.0
        self.wall_first = self.wall_last = None     # perf_counter at the first, last truth
        self.J_hat = np.full(6, np.nan)
        self.tau_hat = np.full(3, np.nan)
        node.create_subscription(Odometry, topics.GROUND_TRUTH, self.on_truth, deep_rel)
        self._sub_ref = node.create_subscription(MultiDOFJointTrajectory, topics.REFERENCE,
                                                 self.on_ref, deep_rel)
        self._sub_volt = node.create_subscription(Vector3Stamped, topics.VOLTAGE_TELEMETRY,
                                                  self._vector_into('e_a'), deep_rel)
        node.create_subscription(JointState, topics.WHEELS_STATE, self.on_wheels, deep_be)
        if record:      # only the plots need these
            node.create_subscription(Vector3Stamped, topics.SLIDING, self._vector_into('s'),
                                     deep_rel)
            node.create_subscription(Float64MultiArray, topics.INERTIA_ESTIMATE, self.on_J,
                                     deep_rel)
            node.create_subscription(Vector3Stamped, topics.DISTURBANCE_ESTIMATE, self.on_tau,
                                     deep_rel)

    def controller_matched(self):
        """The controller's reference and voltage publishers are matched to this monitor."""
        return self._sub_ref.get_publisher_count() >= 1 and \
            self._sub_volt.get_publisher_count() >= 1

    def _tick(self, stamp, field):
        k = int(round(self._stamp(stamp) / self.period))
        self.seen[field] = max(self.seen.get(field, -1), k)
        if k < self.next_k:
            return None
        return self.pending.setdefault(k, _Tick())

    def on_truth(self, msg):
        self.wall_last = time.perf_counter()
        if self.wall_first is None:
            self.wall_first = self.wall_last
        tick = self._tick(msg.header.stamp, 'q')
        if tick is not None:
            o, w = msg.pose.pose.orientation, msg.twist.twist.angular
            tick.q = Q.from_xyzw(o.x, o.y, o.z, o.w)
            tick.omega = np.array([w.x, w.y, w.z])
            self.t_latest = max(self.t_latest, self._stamp(msg.header.stamp))
            self._flush()

    def on_ref(self, msg):
        tick = self._tick(msg.header.stamp, 'q_d')
        if tick is not None:
            tick.q_d = self._ref_fields(msg)[1]
            self._flush()

    def _vector_into(self, field):
        """Callback storing a Vector3Stamped's vector as ``field`` of its period's tick."""
        def on_vector(msg):
            tick = self._tick(msg.header.stamp, field)
            if tick is not None:
                v = msg.vector
                setattr(tick, field, np.array([v.x, v.y, v.z]))
                self._flush()
        return on_vector

    def on_wheels(self, msg):
        tick = self._tick(msg.header.stamp, 'Omega')
        if tick is not None:
            index = {n: i for i, n in enumerate(msg.name)}
            tick.Omega = np.array([msg.velocity[index[n]] for n in self._wheel_names])
            self._flush()

    def on_J(self, msg):
        self.J_hat = np.array(msg.data)

    def on_tau(self, msg):
        v = msg.vector
        self.tau_hat = np.array([v.x, v.y, v.z])

    def _flush(self):
        """Feed complete ticks to the metrics, in order.

        Each topic arrives in stamp order, so a tick still missing a field once that topic has
        delivered a later stamp will never complete (a best-effort sample was lost): it is
        skipped and counted.
        """
        while True:
            tick = self.pending.get(self.next_k)
            if tick is None:
                return
            missing = [f for f in self.required if getattr(tick, f) is None]
            if missing:
                if all(self.seen.get(f, -1) > self.next_k for f in missing):
                    del self.pending[self.next_k]
                    self.skipped += 1
                    self.next_k += 1
                    continue
                return
            del self.pending[self.next_k]
            t = self.next_k * self.period
            self.next_k += 1
            err = euler_errors_321(tick.q, tick.q_d)
            angle = Q.error_angle(Q.qmul(tick.q, Q.conj(tick.q_d)))
            Omega = tick.Omega if tick.Omega is not None else np.full(3, np.nan)
            self.metrics.add(t, err, angle, tick.e_a, Omega)
            if tick.Omega is None:
                self.wheels_lost += 1
            if self.rec is not None:
                self.rec.add(t=t, q=tick.q, q_d=tick.q_d, euler_err=err, omega=tick.omega,
                             Omega=Omega, e_a=tick.e_a,
                             s=tick.s if tick.s is not None else np.full(3, np.nan),
                             J_hat=self.J_hat, tau_hat=self.tau_hat, tau_d=np.full(3, np.nan),
                             error_angle=angle)


_REQUIRED = ('q', 'q_d', 'e_a')    # wheels/state is best effort: a lost one leaves Omega NaN


def run_graph(scenario, workdir=None, noise=False, seed=0, record=True, progress=True,
              stall_timeout_s=60.0, controller_overrides=None, plant_overrides=None,
              estimator=False, imu_rate_hz=200.0, bag_path=None):
    """Run ``scenario`` on the graph (lockstep); returns a :class:`~.runner.RunResult`.

    ``noise`` turns on the GY-80 model (noise, bias, quantisation) and encoder quantisation in
    the plant node. ``estimator`` runs the attitude estimator on the plant's raw IMU topics
    (sampled at ``imu_rate_hz``) instead of the plant's truth-based imu/data. Node logs go to
    ``workdir`` (a temporary folder by default). ``bag_path`` records the graph's topics into a
    rosbag2 (MCAP) bag there (:mod:`.bag`).
    """
    import rclpy
    from attitude_control.nodes import topics
    from attitude_control.nodes.executor import LeanExecutor
    from attitude_control.nodes.runner import make_executor
    workdir = workdir or tempfile.mkdtemp(prefix='testbed_graph_')
    os.makedirs(workdir, exist_ok=True)
    cparams = controller_params(scenario)
    cparams.update(controller_overrides or {})
    pparams = plant_params(scenario, noise=noise, seed=seed)
    # the monitor (and a recorder) must not miss t0: the plant waits for their subscriptions
    pparams['lockstep.wait_for_subscribers'] = topics.GROUND_TRUTH
    if estimator:
        pparams['sensors.publish_imu_data'] = False
        pparams['sensors.imu_rate_hz'] = float(imu_rate_hz)
        m = int(round(imu_rate_hz / scenario.simulation.control_rate_hz))   # samples/period
        pparams['substeps'] = m * math.ceil(scenario.simulation.substeps / m)
    pparams.update(plant_overrides or {})
    cfile = write_params_file(os.path.join(workdir, 'controller.yaml'), 'attitude_controller',
                              cparams)
    pfile = write_params_file(os.path.join(workdir, 'sim_plant.yaml'), 'sim_plant', pparams)
    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node('testbed_monitor')
    executor = make_executor()
    batched = isinstance(executor, LeanExecutor)     # it drains every subscription per spin
    executor.add_node(node)
    monitor = Monitor(node, scenario, record=record)
    recorder = None
    if bag_path is not None:
        from .bag import BagRecorder
        recorder = BagRecorder(node, bag_path)
    procs = []
    duration = scenario.simulation.duration_s
    t_wall0 = time.perf_counter()
    try:
        if estimator:
            procs.append(NodeProcess('attitude_control', 'estimator',
                                     [os.path.join(config_dir(), 'estimator.yaml')],
                                     params={'use_sim_time': 'true'},
                                     log_path=os.path.join(workdir, 'estimator.log')))
        procs.append(NodeProcess('attitude_control', 'controller', [cfile],
                                 params={'use_sim_time': 'true'},
                                 log_path=os.path.join(workdir, 'controller.log')))
        # the controller first: the monitor's readers of its topics must be matched before the
        # plant publishes t0 (the plant itself waits for the monitor's ground-truth reader)
        deadline = time.monotonic() + stall_timeout_s
        while not monitor.controller_matched():
            executor.spin_once(timeout_sec=0.05)
            for p in procs:
                if not p.alive():
                    raise GraphError(f'the {p.name} node exited (code {p.proc.returncode}):\n'
                                     f'{p.log_tail()}')
            if time.monotonic() > deadline:
                raise GraphError(f'the controller did not appear on the graph (logs in {workdir})')
        procs.append(NodeProcess('sim_plant', 'plant', [pfile],
                                 log_path=os.path.join(workdir, 'plant.log')))
        last_progress, last_t, last_change = 0.0, -1.0, time.monotonic()
        while monitor.next_k <= scenario.simulation.n_steps:
            if batched:
                # The monitor's readers are deep (2000 samples): it wakes every 5 ms and drains
                # them rather than once per message; on 2 cores that leaves the CPU to the plant
                # and the controller, whose loop it is.
                time.sleep(0.005)
                executor.spin_once(timeout_sec=0.0)
            else:      # rclpy's executor runs one callback per spin_once
                executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if monitor.t_latest > last_t:
                last_t, last_change = monitor.t_latest, now
            for p in procs:
                if not p.alive():
                    raise GraphError(f'the {p.name} node exited (code {p.proc.returncode}):\n'
                                     f'{p.log_tail()}')
            if now - last_change > stall_timeout_s:
                raise GraphError(f'no progress for {stall_timeout_s:g} s at t = '
                                 f'{monitor.t_latest:.2f} s (logs in {workdir})')
            if progress and monitor.t_latest >= last_progress + 10.0:
                last_progress = 10.0 * math.floor(monitor.t_latest / 10.0)
                rtf = monitor.t_latest / max(time.perf_counter() - t_wall0, 1e-9)
                print(f'[graph] t = {monitor.t_latest:5.1f} s of {duration:g} s, '
                      f'{rtf:.1f}x real time', file=sys.stderr, flush=True)
        for _ in range(20):                       # the last ticks' messages
            executor.spin_once(timeout_sec=0.01)
    finally:
        codes = {p.name: p.stop() for p in procs}
        if recorder is not None:
            for _ in range(50):                   # what is still in flight
                executor.spin_once(timeout_sec=0.01)
            recorder.close()
        executor.remove_node(node)
        node.destroy_node()
    wall = time.perf_counter() - t_wall0
    result = RunResult(scenario.name, monitor.metrics.result(),
                       monitor.rec.arrays() if monitor.rec else {}, wall,
                       monitor.metrics.n)
    result.metrics['graph'] = {'exit_codes': codes, 'periods_joined': monitor.metrics.n,
                               'periods_lost': monitor.skipped,
                               'wheel_states_lost': monitor.wheels_lost,
                               'noise': bool(noise), 'estimator': bool(estimator),
                               'loop_wall_s': (monitor.wall_last - monitor.wall_first
                                               if monitor.wall_first is not None else None),
                               'workdir': workdir}
    return result
