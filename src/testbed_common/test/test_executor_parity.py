"""LeanExecutor against rclpy's SingleThreadedExecutor: the same node set, the same callbacks.

One scenario, run three times, each in a private context: the node under test is spun by
rclpy's SingleThreadedExecutor (the reference), by a LeanExecutor on its lean path, and by a
LeanExecutor whose version guard refused the installed rclpy (its standard path). The node has
a publisher, three subscriptions (one with message info, one whose QoS-event handler reports an
incompatible publisher), two timers of different periods, a guard condition, its own service
and the parameter services; a peer node on rclpy's executor publishes, calls the services and
gets and sets a parameter. Both are spun in turn in the test thread.

Time is simulated (``use_sim_time``; the peer publishes /clock in 10 ms steps and waits at each
step until the timers due have run), so each timer's calls are a known list of simulated times
whatever the wall clock does. What each run recorded -- per subscription the messages in order,
per timer the simulated times of its calls, the guard condition's calls, the QoS event, the
service and parameter answers -- must equal the other runs' and the expected values computed
here. Nothing is asserted on durations (a wall-clock bound only ends a run that hangs).
"""
import time

import pytest

from testbed_common import library_guard
import rclpy
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Int64
from std_srvs.srv import Trigger

from testbed_common.nodes import executor as lean_executor
from testbed_common.nodes.executor import LeanExecutor

RELIABLE = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
NS = '/parity'
N_IN = 200                      # Int64 messages on in (each echoed on out)
INFO_EVERY = 4                  # one Float64 on in_info per 4 of them
GUARD_ROUNDS = 3
STEP_NS = 10_000_000            # simulated time step, ns
STEPS = 20
PERIODS_NS = {'timer_a': 20_000_000, 'timer_b': 50_000_000}
HANG_S = 60.0                   # a run that waits longer than this for one event has hung
KINDS = ('rclpy', 'lean', 'lean_refused')


class CountingLean(LeanExecutor):
    """LeanExecutor that counts the spins it sent down rclpy's standard path."""

    standard_spins = 0

    def _spin_once_impl(self, *args, **kwargs):
        self.standard_spins += 1
        return super()._spin_once_impl(*args, **kwargs)


class Under:
    """The node under test; ``events`` records every callback's argument that matters."""

    def __init__(self, ctx):
        self.node = node = rclpy.create_node(
            'under', namespace=NS, context=ctx,
            parameter_overrides=[Parameter('use_sim_time', value=True)])
        node.declare_parameter('gain', 1.5)
        node.add_on_set_parameters_callback(self.on_set_parameters)
        self.events = {'in': [], 'in_info': [], 'timer_a': [], 'timer_b': [], 'guard': [],
                       'incompatible_qos': []}
        self.out = node.create_publisher(Int64, 'out', RELIABLE)
        self.sub_in = node.create_subscription(Int64, 'in', self.on_in, RELIABLE)
        self.sub_info = node.create_subscription(Float64, 'in_info', self.on_info, RELIABLE)
        node.create_subscription(
            Int64, 'mismatch', lambda msg: None, RELIABLE,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=self.on_incompatible))
        for name, period_ns in PERIODS_NS.items():
            node.create_timer(period_ns * 1e-9, lambda name=name: self.on_timer(name))
        self.guard = node.create_guard_condition(self.on_guard)
        node.create_service(Trigger, '~/report', self.on_report)

    def on_in(self, msg):
        self.events['in'].append(msg.data)
        self.out.publish(Int64(data=msg.data + 1000))

    def on_info(self, msg, info):
        self.events['in_info'].append((msg.data, info['source_timestamp'] > 0))

    def on_incompatible(self, event):
        self.events['incompatible_qos'].append(event.last_policy_kind)

    def on_timer(self, name):
        self.events[name].append(self.node.get_clock().now().nanoseconds)

    def on_guard(self):
        self.events['guard'].append(len(self.events['guard']))

    def on_report(self, request, response):
        ev = self.events
        response.success = True
        response.message = f'{len(ev["in"])} in, {len(ev["in_info"])} in_info, ' \
                           f'{len(ev["guard"])} guard'
        return response

    def on_set_parameters(self, params):
        for p in params:
            if p.name == 'gain' and p.value < 0:
                return SetParametersResult(successful=False, reason='gain must be >= 0')
        return SetParametersResult(successful=True)


class Peer:
    """The node on rclpy's executor that drives the node under test."""

    def __init__(self, ctx):
        self.node = node = rclpy.create_node('peer', namespace=NS, context=ctx)
        self.pub_in = node.create_publisher(Int64, 'in', RELIABLE)
        self.pub_info = node.create_publisher(Float64, 'in_info', RELIABLE)
        self.pub_mismatch = node.create_publisher(Int64, 'mismatch', BEST_EFFORT)
        self.pub_clock = node.create_publisher(Clock, '/clock', RELIABLE)
        self.echoes = []
        self.sub_out = node.create_subscription(Int64, 'out', lambda m: self.echoes.append(m.data),
                                                RELIABLE)
        self.report = node.create_client(Trigger, 'under/report')
        self.set_params = node.create_client(SetParameters, 'under/set_parameters')
        self.get_params = node.create_client(GetParameters, 'under/get_parameters')


def matched(pub, sub):
    """Both ends of a reliable topic have matched each other."""
    return pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1


class Run:
    """The two executors, spun in turn in the calling thread."""

    def __init__(self, under_ex, peer_ex):
        self.under_ex, self.peer_ex = under_ex, peer_ex

    def until(self, predicate, what, on_wait=None):
        deadline = time.monotonic() + HANG_S
        k = 0
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f'hung: no {what} after {HANG_S} s')
            self.under_ex.spin_once(timeout_sec=0.002)
            self.peer_ex.spin_once(timeout_sec=0.0)
            k += 1
            if on_wait is not None and k % 50 == 0:
                on_wait()

    def spins(self, n):
        """``n`` more turns with nothing new to do (what runs now runs twice or uncalled)."""
        for _ in range(n):
            self.under_ex.spin_once(timeout_sec=0.0)
            self.peer_ex.spin_once(timeout_sec=0.0)

    def call(self, client, request):
        self.until(client.service_is_ready, f'service {client.srv_name}')
        future = client.call_async(request)
        self.until(future.done, f'response of {client.srv_name}')
        return future.result()


def expected_timer_calls(name, t_ns):
    """Simulated times of the calls of timer ``name`` (created at 0) by simulated time
    ``t_ns``: one per whole period.
    """
    period = PERIODS_NS[name]
    return [k * period for k in range(1, t_ns // period + 1)]


def scenario(under_ex, ctx):
    """Run the scenario with ``under_ex`` spinning the node under test; what was recorded."""
    under, peer = Under(ctx), Peer(ctx)
    peer_ex = SingleThreadedExecutor(context=ctx)
    under_ex.add_node(under.node)
    peer_ex.add_node(peer.node)
    run = Run(under_ex, peer_ex)
    try:
        run.until(lambda: (matched(peer.pub_in, under.sub_in)
                           and matched(peer.pub_info, under.sub_info)
                           and matched(under.out, peer.sub_out)
                           and peer.pub_clock.get_subscription_count() >= 1), 'matching')
        for k in range(N_IN):                           # messages, in order, echoed
            peer.pub_in.publish(Int64(data=k))
            if k % INFO_EVERY == 0:
                peer.pub_info.publish(Float64(data=0.5 * k))
            if k % 25 == 0:
                run.spins(1)
        run.until(lambda: len(peer.echoes) >= N_IN
                  and len(under.events['in_info']) >= N_IN // INFO_EVERY, 'echoes')
        for r in range(GUARD_ROUNDS):                   # the guard condition, once a trigger
            under.guard.trigger()
            run.until(lambda: len(under.events['guard']) > r, 'guard condition call')
            run.spins(5)
        run.until(lambda: under.events['incompatible_qos'], 'incompatible QoS event')
        answers = {'report': run.call(peer.report, Trigger.Request())}
        sets = []
        for value in (2.5, -1.0):
            param = Parameter('gain', value=value).to_parameter_msg()
            req = SetParameters.Request(parameters=[param])
            sets += [(r.successful, r.reason) for r in run.call(peer.set_params, req).results]
        answers['set_parameters'] = sets
        got = run.call(peer.get_params, GetParameters.Request(names=['gain', 'use_sim_time']))
        answers['get_parameters'] = [(v.type, v.double_value, v.bool_value) for v in got.values]
        for step in range(1, STEPS + 1):                # simulated time: the timers
            t_ns = step * STEP_NS
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)
            peer.pub_clock.publish(clock)
            due = {name: len(expected_timer_calls(name, t_ns)) for name in PERIODS_NS}
            run.until(lambda: all(len(under.events[n]) >= due[n] for n in due),
                      f'timer calls due at {t_ns} ns',
                      on_wait=lambda: peer.pub_clock.publish(clock))
            run.spins(10)
        events = dict(under.events, out=list(peer.echoes), **answers)
        # an incompatible publisher may be reported more than once (each time it is matched)
        events['incompatible_qos'] = list(dict.fromkeys(events['incompatible_qos']))
        events['report'] = (events['report'].success, events['report'].message)
        return events
    finally:
        under_ex.shutdown()
        peer_ex.shutdown()
        under.node.destroy_node()
        peer.node.destroy_node()


def run_kind(kind):
    """(events, spins the under-test executor sent down rclpy's standard path or None)."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        if kind == 'rclpy':
            return scenario(SingleThreadedExecutor(context=ctx), ctx), None
        with pytest.MonkeyPatch.context() as mp:
            if kind == 'lean_refused':
                mp.setattr(lean_executor, 'rclpy_distributions',
                           lambda: [('ros-rclpy', '7.9.0')])
                mp.setattr(library_guard, 'WARNED', set())
            ex = CountingLean(context=ctx)
        assert bool(ex.fallback_reason) == (kind == 'lean_refused'), ex.fallback_reason
        events = scenario(ex, ctx)
        return events, ex.standard_spins
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope='module')
def runs():
    return {kind: run_kind(kind) for kind in KINDS}


def expected_events():
    """What every run must record, from the scenario's definition alone."""
    t_end = STEPS * STEP_NS
    return {
        'in': list(range(N_IN)),
        'out': [k + 1000 for k in range(N_IN)],
        'in_info': [(0.5 * k, True) for k in range(0, N_IN, INFO_EVERY)],
        'guard': list(range(GUARD_ROUNDS)),
        'incompatible_qos': [QoSPolicyKind.RELIABILITY],
        'timer_a': expected_timer_calls('timer_a', t_end),
        'timer_b': expected_timer_calls('timer_b', t_end),
        'report': (True, f'{N_IN} in, {N_IN // INFO_EVERY} in_info, {GUARD_ROUNDS} guard'),
        'set_parameters': [(True, ''), (False, 'gain must be >= 0')],
        'get_parameters': [(3, 2.5, False), (1, 0.0, True)],     # PARAMETER_DOUBLE, _BOOL
    }


def test_lean_run_took_the_lean_path_and_refused_run_the_standard_one(runs):
    assert runs['lean'][1] == 0, 'the lean run spun down the standard path'
    assert runs['lean_refused'][1] > 0, 'the refused run never took the standard path'


@pytest.mark.parametrize('kind', KINDS[1:])
def test_lean_executor_records_what_rclpy_executor_records(runs, kind):
    """The same callbacks with the same arguments, in the same order per entity."""
    ref, got = runs['rclpy'][0], runs[kind][0]
    assert got.keys() == ref.keys()
    for key in ref:
        assert got[key] == ref[key], key


@pytest.mark.parametrize('kind', KINDS)
def test_every_run_records_the_expected_events(runs, kind):
    got, want = runs[kind][0], expected_events()
    assert got.keys() == want.keys()
    for key in want:
        assert got[key] == want[key], key
