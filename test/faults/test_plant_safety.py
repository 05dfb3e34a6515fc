"""The plant's share of the safety contract: the e-stop latch and one writer on
wheels/voltage_cmd.

Pure part: :class:`sim_plant.plant_runtime.SimRuntime` driven with steady times chosen by the
test (latch, the 1 s hold rule of the reset, the writer conflict in both time modes, a fixed
diagnostics key set). Graph part: the real plant node (realtime) in a child process and a probe
node here: a transient-local true reaches the late-joining plant, a volatile publisher's true
latches it, a false does not clear it, ``~/reset_estop`` is refused while a source repeats true
and succeeds after; a second publisher on wheels/voltage_cmd gives diagnostics ERROR and 0 V
(the plant's own ``applied_V``), and commands apply again once it is gone. Every wait is for
an event, with a generous deadline.
"""
import pathlib
import threading
import time

import pytest
import yaml

from sim_plant import plant_schema
from sim_plant.plant_runtime import (ERROR, ESTOP_HOLD_S, MULTIPLE_WRITERS_TEXT, OK, SimRuntime,
                                     ZERO_V)
from testbed_bringup.node_parameters_from_scenario import flat_parameters

REPO = pathlib.Path(__file__).resolve().parents[2]
YAML = REPO / 'config' / 'sim_plant.yaml'
V5 = (5.0, 5.0, 5.0)


def ideal(**over):
    """The yaml's configuration, noise and quantisation off (``a__b`` for ``a.b``)."""
    values = flat_parameters(yaml.safe_load(YAML.read_text())['/**/sim_plant']['ros__parameters'])
    values.update({'sensors.noise': False, 'sensors.encoder_quantisation': False})
    values.update({k.replace('__', '.'): v for k, v in over.items()})
    return plant_schema.load(values)


def started_lockstep():
    rt = SimRuntime(ideal())
    rt.set_command_publishers(1)
    assert rt.lockstep_poll(0.0, True) is None
    assert rt.lockstep_poll(rt.cfg.start_grace_s, True).k == 0
    return rt


# ---------------------------------------------------------------------- e-stop latch (pure)
def test_true_latches_false_is_recorded_only_and_reset_needs_the_hold():
    rt = started_lockstep()
    assert rt.command(list(V5), 0.0).snapshot.e_applied_V == V5
    assert rt.set_estop(True, 10.0) is True            # latched now
    assert rt.set_estop(True, 10.2) is False           # already latched
    assert rt.command(list(V5), 0.0).snapshot.e_applied_V == ZERO_V
    assert rt.set_estop(False, 10.3) is False          # released, still latched
    assert rt.estop and rt.command(list(V5), 0.0).snapshot.e_applied_V == ZERO_V
    level, text, values = rt.status(0.0)
    assert (text, level) == ('e-stop', 1)
    assert values['estop'] == 'latched' and values['estop_input'] == 'released'
    assert (values['estop_true_received'], values['estop_false_ignored']) == (2, 1)
    ok, msg = rt.reset_estop(10.2 + 0.9)               # 0.9 s after the last true
    assert not ok and 'refused' in msg and 'still active' in msg and rt.estop
    ok, msg = rt.reset_estop(10.2 + ESTOP_HOLD_S + 0.05)
    assert ok and 'cleared' in msg and not rt.estop
    assert rt.status(0.0)[2]['estop'] == 'clear'
    assert rt.command(list(V5), 0.0).snapshot.e_applied_V == V5
    assert rt.reset_estop(20.0) == (True, 'e-stop was not active')
    steps = rt.k
    assert steps == 4


def test_reset_is_refused_while_a_source_repeats_true():
    rt = started_lockstep()
    answers = []
    for i in range(8):                                   # a true every 0.4 s, 0 .. 2.8 s
        rt.set_estop(True, 0.4 * i)
        answers.append(rt.reset_estop(0.4 * i + 0.2)[0])
    assert answers == [False] * 8 and rt.estop
    assert rt.reset_estop(2.8 + 0.7)[0] is False
    assert rt.reset_estop(2.8 + 1.1)[0] is True and not rt.estop


def test_realtime_latch_gives_zero_and_a_reset_does_not_resume_the_old_command():
    rt = SimRuntime(ideal(time_mode='realtime', command_timeout_s=10.0))
    rt.set_command_publishers(1)
    rt.realtime_tick(0.0)
    rt.command(list(V5), 0.005)
    assert rt.realtime_tick(0.01).e_applied_V == V5
    rt.set_estop(True, 0.011)
    assert rt.realtime_tick(0.02).e_applied_V == ZERO_V
    rt.command(list(V5), 0.021)                          # commands keep coming: still 0 V
    rt.set_estop(False, 0.022)
    assert rt.realtime_tick(0.03).e_applied_V == ZERO_V
    assert rt.reset_estop(2.0)[0]
    assert rt.realtime_tick(2.01).e_applied_V == ZERO_V  # the held command was forgotten
    rt.command([1.0, 2.0, 3.0], 2.015)
    assert rt.realtime_tick(2.02).e_applied_V == (1.0, 2.0, 3.0)


# ---------------------------------------------------------------------- one writer (pure)
def test_lockstep_does_not_step_on_commands_while_two_writers():
    rt = started_lockstep()
    assert rt.command(list(V5), 0.0).snapshot.e_applied_V == V5
    assert rt.set_command_publishers(2) == 'conflict'
    res = rt.command([7.0, 7.0, 7.0], 0.0)
    assert (res.accepted, res.ignored, res.snapshot) == (False, 'multiple_writers', None)
    assert rt.k == 1 and rt.ignored['multiple_writers'] == 1
    level, text, values = rt.status(0.0)
    assert level == ERROR and 'more than one publisher on wheels/voltage_cmd' in text
    assert values['command_publishers'] == 2 and values['ignored_multiple_writers'] == 1
    assert rt.set_command_publishers(3) is None and rt.status(0.0)[2]['command_publishers'] == 3
    assert rt.set_command_publishers(1) == 'resolved'
    assert rt.command([2.0, 2.0, 2.0], 0.0).snapshot.e_applied_V == (2.0, 2.0, 2.0)
    assert rt.k == 2 and rt.status(0.0)[:2] == (OK, 'stepping')


def test_realtime_applies_zero_while_two_writers():
    rt = SimRuntime(ideal(time_mode='realtime', command_timeout_s=10.0))
    rt.set_command_publishers(1)
    rt.realtime_tick(0.0)
    rt.command(list(V5), 0.005)
    assert rt.realtime_tick(0.01).e_applied_V == V5
    rt.set_command_publishers(2)
    applied = []
    for i in range(5):                                   # fresh commands every period
        rt.command([9.0, 9.0, 9.0], 0.015 + 0.01 * i)
        applied.append(rt.realtime_tick(0.02 + 0.01 * i).e_applied_V)
    assert applied == [ZERO_V] * 5 and rt.state_text() == MULTIPLE_WRITERS_TEXT
    assert rt.status(0.1)[0] == ERROR
    rt.set_command_publishers(1)
    assert rt.realtime_tick(0.08).e_applied_V == ZERO_V   # the rogue's 9 V is not held
    rt.command(list(V5), 0.085)
    assert rt.realtime_tick(0.09).e_applied_V == V5


def test_status_keys_are_fixed_and_small():
    from rclpy.serialization import serialize_message
    from sim_plant.nodes import plant_messages as conv
    for mode in ('lockstep', 'realtime'):
        rt = SimRuntime(ideal(time_mode=mode, duration_s=0.15))
        rt.set_command_publishers(1)
        if mode == 'lockstep':
            rt.lockstep_poll(0.0, True)
            rt.lockstep_poll(1.0, True)
        else:
            rt.realtime_tick(0.0)
        keys, sizes = set(), []

        def record():
            level, text, values = rt.status(1.0)
            keys.add(tuple(values))
            msg = conv.diagnostics('sim_plant: simulated plant', level, text, 'simulated '
                                   'testbed', values, conv.time_msg(0))
            sizes.append(len(serialize_message(msg.status[0])))
        record()
        for junk in (['x' * 5000], [1.0] * 999, [float('nan')] * 3, None, 'abc', [[1.0]],
                     [1e308, -1e308, 0.0], b'\x00\x01', list(V5)):
            rt.command(junk, 1.0)
            if mode == 'realtime':
                rt.realtime_tick(1.0)
            record()
        rt.set_estop(True, 1.0)
        rt.set_estop(False, 1.1)
        record()
        rt.set_command_publishers(5)
        rt.command(list(V5), 1.0)
        record()
        rt.set_command_publishers(1)
        rt.reset_estop(5.0)
        for _ in range(10):
            rt.command(list(V5), 1.0)
            if mode == 'realtime':
                rt.realtime_tick(1.0)
        assert rt.finished
        record()
        assert len(keys) == 1, (mode, keys)
        assert max(sizes) <= 4096, (mode, max(sizes))


# ---------------------------------------------------------------------- the node over DDS
STARTUP_S = 120.0
REACT_S = 30.0
STOP_S = 60.0


def plant_statuses(probe):
    """(level, message, values) of every plant /diagnostics status received, in order."""
    out = []
    for _, arr in probe.messages('/diagnostics'):
        for st in arr.status:
            if 'simulated plant' in st.name:
                out.append((st.level[0], st.message, {kv.key: kv.value for kv in st.values}))
    return out


@pytest.mark.ros
def test_plant_node_estop_latch_reset_and_one_writer():
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Bool, Float64MultiArray
    from std_srvs.srv import Trigger

    from testbed_common.nodes import topics
    from testbed_common.testing.ros_helpers import OutputNode, Probe, wait_until

    probe = Probe('plant_safety_probe')
    node = probe.node
    probe.collect(DiagnosticArray, '/diagnostics', QoSProfile(depth=100))
    cmd = node.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    latched_pub = node.create_publisher(Bool, topics.ESTOP, topics.ESTOP_QOS)
    latched_pub.publish(Bool(data=True))                 # before the plant exists
    mode = {'rogue': None, 'estop_source': None}
    stop = threading.Event()

    def stream():
        """5 V every 20 ms from the one controller; the rogue's 30 V and an active e-stop
        source's true when set.
        """
        while not stop.is_set():
            cmd.publish(Float64MultiArray(data=list(V5)))
            if mode['rogue'] is not None:
                mode['rogue'].publish(Float64MultiArray(data=[30.0, 30.0, 30.0]))
            if mode['estop_source'] is not None:
                mode['estop_source'].publish(Bool(data=True))
            time.sleep(0.02)

    plant = OutputNode('sim_plant.nodes.plant_node', 'sensors.noise:=false',
                       'sensors.encoder_quantisation:=false', 'time_mode:=realtime',
                       'command_timeout_s:=1.0', 'diagnostics_period_s:=0.1',
                       params_file=REPO / 'config' / 'sim_plant.yaml')
    thread = threading.Thread(target=stream, daemon=True)
    thread.start()

    def first_index(pred, since=0, what='status'):
        """Wait for a plant status from index ``since`` on that satisfies ``pred``."""
        def found():
            sts = plant_statuses(probe)
            return next((i for i in range(since, len(sts)) if pred(*sts[i])), None)
        return wait_until(lambda: found() is not None and found() + 1, REACT_S,
                          what=what) - 1

    def reset():
        return probe.call(Trigger, '/sim_plant/reset_estop', Trigger.Request())

    try:
        wait_until(lambda: plant_statuses(probe), STARTUP_S, what=f'plant diagnostics\n'
                   f'{plant.output}')
        # 1. the transient-local true reached the late-joining plant: latched
        i_latch = first_index(lambda lv, m, v: v['estop'] == 'latched', what='latched (TL)')
        latched_pub.publish(Bool(data=False))
        i_false = first_index(lambda lv, m, v: int(v['estop_false_ignored']) >= 1, i_latch,
                              'false counted')
        answers = []
        wait_until(lambda: answers.append(reset()) or answers[-1].success, REACT_S,
                   period=0.3, what='reset after the TL true')
        assert all(not a.success and 'refused' in a.message for a in answers[:-1]), answers
        assert 'cleared' in answers[-1].message, answers[-1]
        i_clear = first_index(lambda lv, m, v: v['estop'] == 'clear', i_false, 'cleared')
        sts = plant_statuses(probe)
        # the false did not clear it: latched and 0 V from the first latched status (+1: its
        # applied_V may be the period before) to the reset
        assert all(v['estop'] == 'latched' and v['applied_V'] == '0 0 0'
                   for _, _, v in sts[i_latch + 1:i_clear]), sts[i_latch:i_clear + 1]
        i_run = first_index(lambda lv, m, v: v['applied_V'] == '5 5 5', i_clear, '5 V again')

        # 2. a volatile publisher (the default of `ros2 topic pub`) latches it
        vol = node.create_publisher(Bool, topics.ESTOP, QoSProfile(depth=10))
        wait_until(lambda: vol.get_subscription_count() >= 1, REACT_S, what='volatile match')
        n_true = int(plant_statuses(probe)[-1][2]['estop_true_received'])
        n_false = int(plant_statuses(probe)[-1][2]['estop_false_ignored'])
        vol.publish(Bool(data=True))
        i_latch = first_index(lambda lv, m, v: v['estop'] == 'latched', i_run, 'latched (vol)')
        assert int(plant_statuses(probe)[i_latch][2]['estop_true_received']) == n_true + 1
        vol.publish(Bool(data=False))
        i_false = first_index(lambda lv, m, v: int(v['estop_false_ignored']) == n_false + 1,
                              i_latch, 'volatile false counted')
        wait_until(lambda: len(plant_statuses(probe)) > i_false + 3, REACT_S,
                   what='3 statuses after the false')
        # an active source (true at 50 Hz): the reset is refused
        mode['estop_source'] = vol
        wait_until(lambda: int(plant_statuses(probe)[-1][2]['estop_true_received'])
                   > n_true + 3, REACT_S, what='the source repeating true')
        refused = [reset(), reset()]
        assert [a.success for a in refused] == [False, False], refused
        assert all('still active' in a.message for a in refused), refused
        mode['estop_source'] = None
        answers = []
        wait_until(lambda: answers.append(reset()) or answers[-1].success, REACT_S,
                   period=0.3, what='reset once the source stopped')
        assert all(not a.success for a in answers[:-1]) and 'cleared' in answers[-1].message
        i_clear = first_index(lambda lv, m, v: v['estop'] == 'clear', i_false, 'cleared')
        sts = plant_statuses(probe)
        assert all(v['estop'] == 'latched' and v['applied_V'] == '0 0 0'
                   and v['estop_input'] in ('true', 'released')
                   for _, _, v in sts[i_latch + 1:i_clear]), sts[i_latch:i_clear + 1]
        assert sts[i_false][2]['estop_input'] == 'released'
        i_run = first_index(lambda lv, m, v: v['applied_V'] == '5 5 5', i_clear, '5 V again')
        again = reset()
        assert (again.success, again.message) == (True, 'e-stop was not active')

        # 3. a second publisher on wheels/voltage_cmd: ERROR, 0 V, until it is gone
        rogue = node.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD,
                                      topics.COMMAND_QOS)
        mode['rogue'] = rogue
        i_err = first_index(lambda lv, m, v: lv == ERROR and v['applied_V'] == '0 0 0'
                            and 'more than one publisher on wheels/voltage_cmd' in m
                            and v['command_publishers'] == '2', i_run, 'writer conflict')
        wait_until(lambda: len(plant_statuses(probe)) > i_err + 3, REACT_S,
                   what='3 statuses in the conflict')
        mode['rogue'] = None
        node.destroy_publisher(rogue)
        i_ok = first_index(lambda lv, m, v: lv != ERROR and v['command_publishers'] == '1'
                           and v['applied_V'] == '5 5 5', i_err, 'recovered')
        sts = plant_statuses(probe)
        conflict = sts[i_err:i_ok]
        # while the rogue existed every status was the ERROR at 0 V (until its removal showed)
        n_conflict = next(i for i, (lv, _, _) in enumerate(conflict + [(OK, '', {})])
                          if lv != ERROR)
        assert n_conflict >= 4, conflict
        assert all(v['applied_V'] == '0 0 0' and v['command_publishers'] == '2'
                   for _, _, v in conflict[:n_conflict]), conflict
        assert int(sts[i_ok][2]['ignored_multiple_writers']) > 0
        assert not any(v['applied_V'] == '30 30 30' for _, _, v in sts), [
            (i, lv, v['applied_V'], v['command_publishers']) for i, (lv, _, v) in
            enumerate(sts) if i >= i_run]
        keys = {tuple(v) for _, _, v in sts}
        assert len(keys) == 1, keys                       # fixed key set throughout
        assert plant.proc.poll() is None, plant.output
    finally:
        stop.set()
        thread.join(2.0)
        rc = plant.stop(STOP_S)
        probe.close()
    assert rc == 0, plant.output
    assert 'e-stop LATCHED' in plant.output and 'more than one publisher' in plant.output
