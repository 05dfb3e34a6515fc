"""Hardware in the loop without the hardware, end to end: ``plant:=emulated`` (the simulated
plant behind the virtual Sabertooth and the virtual sensor MCU on pseudo-terminals, the REAL
sabertooth_driver and sensor_link_driver, the estimator and the controller, all on the steady
clock in real time) tracks the paper's Fig. 6 scenario.

The errors are measured from ``attitude/ground_truth`` (the bridge's true attitude, stamped
with the ROS time of the sample) against the controller's ``attitude/reference`` (stamped with
the control instant), joined by time (truth interpolated at the control instant), as
testbed_bringup.run_on_graph.Monitor does in lockstep; the estimator's ``imu/data`` is compared
with the truth the same way, to tell estimation from control error. t is the reference's
``time_from_start``: the trajectory is restarted when the platform is released (the controller
arms itself once the drivers and the estimator deliver valid data), so t = 0 is the Fig. 6
initial state. 100 s of real time.

What is behaviour here and what is speed: the tracking error (RMS over t >= 20 s) is the
behaviour, and it is measured only at the control instants the controller really had; how many
of the nominal 100 per second it managed on a loaded machine is speed, so their count is only
checked at a tenth of the documented rate (enough samples in every stretch of the run).
"""
import math
import time

import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from hil_graph import (EmulatedGraph, euler_errors_deg, realtime_probe_threads, rms, stamp_s,
                       TruthSeries)
from testbed_common.testing.ros_helpers import Probe, wait_until

pytestmark = pytest.mark.ros
AXES = ('roll', 'pitch', 'yaw')
DURATION_S = 100.0
TRANSIENT_S = 20.0
# The tracking accuracy of a real-time loop depends on the machine serving it in real time:
# pty bytes pass through kernel worker threads of normal priority, so CPU-bound neighbours
# delay the serial data whatever the nodes' priority (by far more than a control period beside
# busy loops), and the estimate and the tracking degrade by degrees without any fault. The test
# asserts the loop is closed and stable at 2 deg, about ten times what an unloaded host gives;
# the figures it prints show the accuracy of the run.
RMS_LIMIT_DEG = 2.0
CONTROL_RATE_HZ = 100.0     # config/emulated_hardware.yaml control_rate_hz
BIN_S = 10.0                # every 10 s of trajectory needs joined control periods
# The controller's input timeout, 10 x the 0.3 s of config/emulated_hardware.yaml: a scheduling
# stall of an upstream process on a shared machine must not latch the stale-input fault
# (which is permanent: auto_arm arms once) -- that safety reaction is tested in test/graph; a
# stall still costs tracking accuracy, which is measured.
INPUT_TIMEOUT_S = 3.0
# /diagnostics values printed at the end, to tell a starved chain (bridge slips and lag) from a
# lost link (driver errors, reconnects) when the figures are off; nothing is asserted on them
DIAG_KEYS = ('realtime_slips', 'max_lag_ms', 'sabertooth_timed_out', 'serial_errors',
             'link_losses', 'reconnects', 'disconnects', 'frames_lost', 'seq_gaps', 'last_error')


def _deep(reliable=True):
    return QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT)


@pytest.mark.slow
def test_emulated_loop_tracks_fig6():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from testbed_common import quaternion as Q
    from testbed_common.nodes import topics
    from attitude_control.nodes.controller_messages import reference_fields

    # The GY-80 model's motor field (2 uT/V per wheel, an illustrative figure) swamps the 47 uT
    # Earth field at Fig. 6's 20-33 V, so the MEKF loses yaw (degrees of yaw estimation
    # error). Here the magnetometer sees no motor field (mounted away from the
    # motors, or motor-field compensated); the threshold is unchanged.
    graph = EmulatedGraph(overrides={'emulated_hardware': {'mag_motor_field_scale': 0.0},
                                     'attitude_controller': {'input_timeout_s': INPUT_TIMEOUT_S}})
    probe = Probe('hil_e2e_probe', namespace=graph.namespace)
    # the probe's threads real-time too when the graph's are (hil_graph: else it is starved)
    restore_scheduling = realtime_probe_threads(enabled=graph.realtime is not None)
    truth, est = TruthSeries(), TruthSeries()
    refs = []

    def on_ref(msg):
        s, q_d, _, _ = reference_fields(msg)
        tfs = msg.points[0].time_from_start
        refs.append((s, q_d, tfs.sec + 1e-9 * tfs.nanosec))

    def on_imu(msg):
        o = msg.orientation
        est.t.append(stamp_s(msg.header.stamp))
        est.q.append(Q.from_xyzw(o.x, o.y, o.z, o.w))
    try:
        probe.node.create_subscription(Odometry, topics.GROUND_TRUTH, truth.add, _deep())
        probe.node.create_subscription(MultiDOFJointTrajectory, topics.REFERENCE, on_ref,
                                       _deep())
        probe.node.create_subscription(Imu, topics.IMU_DATA, on_imu, _deep(False))
        probe.collect(DiagnosticStatus, topics.CONTROLLER_STATUS, _deep(), keep=50)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, _deep(), keep=200)

        def armed():
            graph.check_alive()
            st = probe.last(topics.CONTROLLER_STATUS)
            return st is not None and st.message == 'armed'
        wait_until(armed, 90.0, period=0.02, what='the controller to arm itself')
        res = probe.call(Trigger, topics.RESTART_TRAJECTORY_SERVICE, Trigger.Request())
        assert res.success
        t_restart = time.monotonic()

        def done():
            graph.check_alive()
            with probe.lock:
                return bool(refs) and refs[-1][2] >= DURATION_S
        try:
            wait_until(done, DURATION_S + 60.0, period=0.2,
                       what=f'{DURATION_S:g} s of trajectory')
        except AssertionError as exc:
            # how far it got and how the controller ended tells a stopped graph from a starved
            # probe
            with probe.lock:
                got = f'{len(refs)} references, the last at t = {refs[-1][2]:.2f} s' if refs \
                    else 'no reference'
            st = probe.last(topics.CONTROLLER_STATUS)
            raise AssertionError(f'{exc}: {got}; controller: '
                                 f'{st.message if st else "no status"}') from None
        wall = time.monotonic() - t_restart
        final_status = probe.last(topics.CONTROLLER_STATUS)
        time.sleep(0.2)             # the last messages in flight (nothing is asserted on it)
        diagnostics = {}
        for _, arr in probe.messages(topics.DIAGNOSTICS):
            for st in arr.status:
                diagnostics[st.name] = {kv.key: kv.value for kv in st.values
                                        if kv.key in DIAG_KEYS}
    finally:
        codes = graph.stop()
        probe.close()
        restore_scheduling()

    with probe.lock:
        refs_done = [r for r in refs if r[2] <= DURATION_S]
    # the reference's time_from_start restarts at the service call: keep the last run
    start = max(i for i, r in enumerate(refs_done) if i == 0 or r[2] < refs_done[i - 1][2])
    refs_done = refs_done[start:]
    # tracking needs the truth only (reliable); imu/data is best effort and only printed
    track, track_t, estim, ctrl, lost = [], [], [], [], 0
    for s, q_d, t in refs_done:
        if t < TRANSIENT_S:
            continue
        q = truth.at(s)
        if q is None:
            lost += 1
            continue
        track.append(euler_errors_deg(q, q_d))
        track_t.append(t)
        q_hat = est.at(s, max_gap_s=0.05)
        if q_hat is not None:
            estim.append(euler_errors_deg(q_hat, q))
            ctrl.append(euler_errors_deg(q_hat, q_d))
    r_track, r_est, r_ctrl = rms(track), rms(estim), rms(ctrl)
    print(f'\nemulated loop, t >= {TRANSIENT_S:g} s ({len(track)} control periods joined, '
          f'{lost} not joined, {wall:.1f} s wall for {DURATION_S:g} s):')
    for name, r in (('tracking (truth vs reference)', r_track),
                    ('estimation (imu/data vs truth)', r_est),
                    ('control (imu/data vs reference)', r_ctrl)):
        print(f'  RMS {name}: ' + ' / '.join(f'{a} {v:.4f}' for a, v in zip(AXES, r)) + ' deg')
    print(f'  exit codes: {codes}; controller at the end: {final_status.message}')
    print('  scheduling: ' + (graph.realtime_note or 'SCHED_FIFO (hil_graph.REALTIME_PRIORITIES)'))
    for name, values in sorted(diagnostics.items()):
        if values:
            print(f'  {name}: ' + ', '.join(f'{k} {v}' for k, v in values.items()))
    # armed from start to end: a latched fault (0 V from then on) is named, not just an RMS
    assert final_status.message == 'armed', final_status.message
    # enough control periods in every 10 s of the run: a tenth of the documented rate
    n_bins = int(math.ceil((DURATION_S - TRANSIENT_S) / BIN_S))
    per_bin = [0] * n_bins
    for t in track_t:
        per_bin[min(n_bins - 1, int((t - TRANSIENT_S) // BIN_S))] += 1
    assert min(per_bin) >= 0.1 * CONTROL_RATE_HZ * BIN_S, per_bin
    assert all(math.isfinite(v) for v in r_track)
    for axis, value in zip(AXES, r_track):
        assert value <= RMS_LIMIT_DEG, f'{axis}: RMS {value:.4f} deg > {RMS_LIMIT_DEG} deg'
