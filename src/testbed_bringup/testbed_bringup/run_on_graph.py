"""Run a scenario on the ROS 2 graph: the simulated plant and the controller as separate
processes over DDS in lockstep, observed by a monitor node in this process that computes the
same metrics as the in-process runner (:mod:`.metrics`) from the ground truth and the reference.

The nodes are those of the graph description (:func:`.graph.graph_nodes`, ``plant:=sim``, as
``testbed-launch`` starts them): a run only passes its per-run parameter files and overrides
into it (:func:`scenario_graph`).
"""
from dataclasses import dataclass
import math
import os
import sys
import tempfile
import time

from testbed_common.dds_discovery import use_quick_discovery
from testbed_common.validation import ConfigError
from .graph import graph_nodes
from .node_parameters_from_scenario import (controller_params, plant_params,
                                            write_params_file)
from .processes import start_node
from testbed_bringup.run_in_process import RunResult
from testbed_bringup.period_join import FIELD_TOPICS, TickJoiner


class GraphError(RuntimeError):
    """The graph did not run to the end (a node died, or no progress)."""


class Monitor(TickJoiner):
    """Subscribes to ground truth, reference, voltages and wheel states; joins them by stamp."""

    def __init__(self, node, scenario, record=True, lockstep=True):
        from nav_msgs.msg import Odometry
        from geometry_msgs.msg import Vector3Stamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        from testbed_common.nodes import topics
        super().__init__(scenario.simulation.period_s, scenario.simulation.transient_s,
                         scenario.plant.e_max, record)
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.sc = scenario
        self.node = node
        self.lockstep = lockstep
        self.received = {}           # topic -> messages taken (the recorder is checked on it)
        if lockstep:
            # Reliable keep-all readers of reliable keep-all writers (the nodes' lockstep QoS):
            # a monitor that falls behind holds the loop back rather than losing a period, and
            # a period waits for its wheel state too.
            self.required += ('Omega',)
            rel = be = topics.LOCKSTEP_QOS
        else:       # a real-time plant (paced by the wall clock): deep readers, sensors BE
            rel = QoSProfile(depth=2000, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE)
            be = QoSProfile(depth=2000, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.BEST_EFFORT)

        def sub(msg_type, topic, callback, qos=rel):
            self.received[topic] = 0

            def counted(raw):
                self.received[topic] += 1
                callback(raw)
            # raw: the joiner reads the fields it needs from the CDR (tick_join's docstring)
            return node.create_subscription(msg_type, topic, counted, qos, raw=True)
        self._open_truth = lambda: sub(   # the plant's start signal
            Odometry, topics.GROUND_TRUTH, self.on_truth)
        self._sub_truth = None
        self._sub_ref = sub(MultiDOFJointTrajectory, topics.REFERENCE, self.on_ref)
        self._sub_volt = sub(Vector3Stamped, topics.VOLTAGE_TELEMETRY, self.vector_into('e_a'))
        sub(JointState, topics.WHEELS_STATE, self.on_wheels, be)
        if record:      # only the plots need these
            sub(Vector3Stamped, topics.SLIDING, self.vector_into('s'))
            sub(Float64MultiArray, topics.INERTIA_ESTIMATE, self.on_J)
            sub(Vector3Stamped, topics.DISTURBANCE_ESTIMATE, self.on_tau)

    def check_lost(self):
        """Raise GraphError naming the periods the monitor lost, what each lacked, and the QoS
        the topics' publishers offered (a keep-last writer drops what a slow reader has not
        acknowledged).
        """
        if not self.lost or not self.lockstep:      # real time: best-effort sensors may drop
            return
        offered = []
        for field in sorted({f for _, missing in self.lost for f in missing}):
            topic = FIELD_TOPICS.get(field, field).split(' ')[0]
            for info in self.node.get_publishers_info_by_topic(topic):
                q = info.qos_profile
                offered.append(f'{topic} from {info.node_name}: {q.history.name.lower()}'
                               f'{"" if q.history.name == "KEEP_ALL" else f" {q.depth}"}, '
                               f'{q.reliability.name.lower()}')
        raise GraphError(f'the monitor lost {self.skipped} period(s) and the wheel state of '
                         f'{self.wheels_lost}: {self.lost_text()}. Publishers: '
                         f'{"; ".join(offered) or "none left"}. In lockstep every per-period '
                         f'topic must be reliable keep-all (topics.LOCKSTEP_QOS)')

    def open_gate(self):
        """Subscribe to the ground truth. The plant waits for this subscriber before it
        publishes t0 (``lockstep.wait_for_subscribers``), so opening it once the controller's
        topics are matched means no reader of this monitor misses the first period.
        """
        if self._sub_truth is None:
            self._sub_truth = self._open_truth()

    def controller_matched(self):
        """The controller's reference and voltage publishers are matched to this monitor."""
        return self._sub_ref.get_publisher_count() >= 1 and \
            self._sub_volt.get_publisher_count() >= 1


def bag_custom_data(scenario, cparams, noise, seed, time_mode='lockstep'):
    """metadata.yaml custom data of a graph run's bag: the controller's parameters (so the bag
    replays on its own, :mod:`.bags.replay`), the plant's time mode (only a lockstep run
    replays deterministically) and what the evaluator needs.
    """
    import yaml
    return {'testbed.controller_params': yaml.safe_dump(cparams, default_flow_style=None),
            'testbed.time_mode': time_mode,
            'testbed.scenario': scenario.name,
            'testbed.period_s': repr(scenario.simulation.period_s),
            'testbed.transient_s': repr(scenario.simulation.transient_s),
            'testbed.e_max_V': repr(scenario.plant.e_max),
            'testbed.sensors': 'gy80' if noise else 'ideal',
            'testbed.seed': str(seed)}


@dataclass
class ScenarioGraph:
    """The nodes of one scenario run (:func:`scenario_graph`)."""

    nodes: dict                 # node name -> graph.NodeSpec
    controller_params: dict     # what the controller's per-run file holds (the bag's copy)
    time_mode: str              # the plant's: lockstep or realtime

    @property
    def lockstep(self):
        """True when the plant steps on the controller's commands (simulated time)."""
        return self.time_mode == 'lockstep'


def scenario_graph(scenario, workdir, noise=False, seed=0, estimator=False, imu_rate_hz=200.0,
                   controller_overrides=None, plant_overrides=None):
    """The graph description of one run of ``scenario`` (no process started).

    The controller's and the plant's parameters come from the scenario
    (:mod:`.node_parameters_from_scenario`), written as complete per-run files
    ``workdir/controller.yaml`` and ``workdir/sim_plant.yaml`` that replace the nodes'
    configuration files in :func:`.graph.graph_nodes` (``plant:=sim``, the plant's time mode,
    ``estimator``); ``controller_overrides`` and ``plant_overrides`` are in
    the files and are passed as the description's overrides too, so they win over the graph's
    own (``auto_arm``, ``keep_all_outputs``, ``sensors.publish_imu_data``).
    """
    from testbed_common.nodes import topics
    cparams = controller_params(scenario)
    pparams = plant_params(scenario, noise=noise, seed=seed)
    time_mode = dict(pparams, **(plant_overrides or {}))['time_mode']
    cparams['keep_all_outputs'] = time_mode == 'lockstep'   # lockstep: no reader loses a period
    cparams.update(controller_overrides or {})
    # the monitor (and a recorder) must not miss t0: the plant waits for the monitor's
    # ground-truth reader, which the monitor opens last (Monitor.open_gate)
    pparams['lockstep.wait_for_subscribers'] = topics.GROUND_TRUTH
    if estimator:
        pparams['sensors.publish_imu_data'] = False
        pparams['sensors.imu_rate_hz'] = float(imu_rate_hz)
        m = int(round(imu_rate_hz / scenario.simulation.control_rate_hz))   # samples/period
        pparams['substeps'] = m * math.ceil(scenario.simulation.substeps / m)
    pparams.update(plant_overrides or {})
    files = {'attitude_controller': [write_params_file(
                 os.path.join(workdir, 'controller.yaml'), 'attitude_controller', cparams)],
             'sim_plant': [write_params_file(os.path.join(workdir, 'sim_plant.yaml'),
                                             'sim_plant', pparams)]}
    nodes = graph_nodes('sim', estimator, time_mode, params_files=files,
                        overrides={'attitude_controller': dict(controller_overrides or {}),
                                   'sim_plant': dict(plant_overrides or {})})
    return ScenarioGraph({n.name: n for n in nodes}, cparams, time_mode)


def run_graph(scenario, workdir=None, noise=False, seed=0, record=True, progress=True,
              stall_timeout_s=60.0, controller_overrides=None, plant_overrides=None,
              estimator=False, imu_rate_hz=200.0, bag_path=None, bag_storage='mcap',
              bag_topics=None):
    """Run ``scenario`` on the graph (lockstep, unless ``plant_overrides`` set the plant's
    ``time_mode`` to realtime); returns a :class:`~.run_in_process.RunResult`.

    ``noise`` turns on the GY-80 model (noise, bias, quantisation) and encoder quantisation in
    the plant node. ``estimator`` runs the attitude estimator on the plant's raw IMU topics
    (sampled at ``imu_rate_hz``) instead of the plant's truth-based imu/data. Node logs go to
    ``workdir`` (a temporary folder by default). ``bag_path`` records the whole topic contract
    (or ``bag_topics``) into a rosbag2 bag there (:class:`~.nodes.bag_recorder.BagRecorder`,
    ``bag_storage`` 'mcap' or 'sqlite3'), with what a replay and an evaluation need in its
    custom data (:func:`bag_custom_data`).
    """
    use_quick_discovery()       # before rclpy.init and the node processes (dds_discovery.py)
    import rclpy
    from testbed_common.nodes import topics
    from testbed_common.nodes.executor import LeanExecutor
    from testbed_common.nodes.runner import make_executor
    workdir = workdir or tempfile.mkdtemp(prefix='testbed_graph_')
    os.makedirs(workdir, exist_ok=True)
    try:
        graph = scenario_graph(scenario, workdir, noise=noise, seed=seed, estimator=estimator,
                               imu_rate_hz=imu_rate_hz,
                               controller_overrides=controller_overrides,
                               plant_overrides=plant_overrides)
    except ValueError as exc:        # a bad override (the time mode, a node name)
        raise ConfigError(str(exc)) from None
    cparams, lockstep, nodes = graph.controller_params, graph.lockstep, graph.nodes
    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node('testbed_monitor')
    executor = make_executor()
    batched = isinstance(executor, LeanExecutor)     # it drains every subscription per spin
    executor.add_node(node)
    monitor = Monitor(node, scenario, record=record, lockstep=lockstep)
    recorder = None
    procs = []
    duration = scenario.simulation.duration_s
    t_wall0 = time.perf_counter()
    try:
        if estimator:
            procs.append(start_node(nodes['estimator'], workdir))
        procs.append(start_node(nodes['attitude_controller'], workdir))
        if not estimator:
            # Started with the controller: both import and discover at once (about 1 s saved).
            # It cannot publish t0 before the monitor's gate below is open.
            procs.append(start_node(nodes['sim_plant'], workdir))
        # the monitor's readers of the controller's topics must be matched before t0
        deadline = time.monotonic() + stall_timeout_s
        while not monitor.controller_matched():
            executor.spin_once(timeout_sec=0.05)
            for p in procs:
                if not p.alive():
                    raise GraphError(f'the {p.name} node exited (code {p.proc.returncode}):\n'
                                     f'{p.log_tail()}')
            if time.monotonic() > deadline:
                raise GraphError(f'the controller did not appear on the graph (logs in {workdir})')
        if bag_path is not None:       # its readers join the monitor's, before the gate opens
            from .nodes.bag_recorder import BagRecorder
            recorder = BagRecorder(node, bag_path, topics=bag_topics, storage=bag_storage,
                                   custom_data=bag_custom_data(scenario, cparams, noise, seed,
                                                               graph.time_mode),
                                   lossless=lockstep)
            # matched to the controller's writers before t0, as the monitor's readers are
            while not recorder.matched([topics.REFERENCE, topics.VOLTAGE_TELEMETRY]):
                executor.spin_once(timeout_sec=0.05)
                if time.monotonic() > deadline:
                    raise GraphError("the recorder did not match the controller's topics "
                                     f'(logs in {workdir})')
        monitor.open_gate()
        if estimator:
            # the estimator and the controller had the monitor's wait to match each other
            procs.append(start_node(nodes['sim_plant'], workdir))
        last_progress, last_t, last_change = 0.0, (-1.0, -1), time.monotonic()
        while monitor.next_k <= scenario.simulation.n_steps:
            if batched:
                # The monitor's readers are deep (2000 samples): it wakes every 5 ms and drains
                # them rather than once per message; on 2 cores that leaves the CPU to the plant
                # and the controller, whose loop it is.
                time.sleep(0.005)
                executor.spin_once(timeout_sec=0.0)
            else:      # rclpy's executor runs one callback per spin_once
                executor.spin_once(timeout_sec=0.05)
            monitor.check_lost()
            now = time.monotonic()
            if (monitor.t_latest, monitor.next_k) > last_t:     # new data, or a tick joined
                last_t, last_change = (monitor.t_latest, monitor.next_k), now
            for p in procs:
                if not p.alive():
                    raise GraphError(f'the {p.name} node exited (code {p.proc.returncode}):\n'
                                     f'{p.log_tail()}')
            if now - last_change > stall_timeout_s:
                raise GraphError(f'no progress for {stall_timeout_s:g} s at t = '
                                 f'{monitor.t_latest:.2f} s; {monitor.waiting_for()} '
                                 f'(logs in {workdir})')
            if progress and monitor.t_latest >= last_progress + 10.0:
                last_progress = 10.0 * math.floor(monitor.t_latest / 10.0)
                rtf = monitor.t_latest / max(time.perf_counter() - t_wall0, 1e-9)
                print(f'[graph] t = {monitor.t_latest:5.1f} s of {duration:g} s, '
                      f'{rtf:.1f}x real time', file=sys.stderr, flush=True)
        for _ in range(20):                       # the last ticks' messages
            executor.spin_once(timeout_sec=0.01)
        monitor.check_lost()
    finally:
        codes = {p.name: p.stop() for p in procs}
        if recorder is not None:
            for _ in range(50):                   # what is still in flight
                executor.spin_once(timeout_sec=0.01)
            recorder.close()
        executor.remove_node(node)
        node.destroy_node()
    if recorder is not None and lockstep:
        # every message the monitor took is in the bag too (the same readers' QoS)
        from .bags.contract import resolve
        got = {t: recorder.counts.get(resolve(t), 0) for t in monitor.received
               if resolve(t) in recorder.topics}
        short = {t: (n, monitor.received[t]) for t, n in got.items()
                 if n < monitor.received[t]}
        if short:
            raise GraphError('the recorder lost messages: ' + '; '.join(
                f'{t}: {got} of the {n} the monitor took' for t, (got, n) in short.items()))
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
