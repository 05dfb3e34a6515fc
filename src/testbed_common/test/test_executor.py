"""LeanExecutor (testbed_common/nodes/executor.py) on a real rclpy graph (Fast DDS).

A node spun by the LeanExecutor in a thread, talked to by a second node on rclpy's own
executor in the test thread, in a private context: every message arrives once and in order,
timers fire (at most once per period, a precise one never before its deadline), its services
(its own and the parameter services) answer, a node with a client
falls back to the standard path and still completes its future, and a context shutdown ends
the spin. Without a graph: the version guard (a LeanExecutor only on a tested rclpy, else
rclpy's executor after one warning), with the installed version and internals replaced.

Timers are checked on their own deadlines, not on a rate, so a slow or busy machine cannot fail
them; the rates and the jitter are measured by bench/bench_graph.py.
"""
import threading
import time

import pytest

from testbed_common import library_guard
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.srv import GetParameters
from std_msgs.msg import Int64
from std_srvs.srv import Trigger

from testbed_common.nodes import executor as lean_executor
from testbed_common.nodes.executor import (fire_on_time, lean_executor_supported, LeanExecutor,
                                           NODE_INTERNALS, TESTED_RCLPY)
from testbed_common.nodes.runner import make_executor
from testbed_common.testing.paths import REPO

RELIABLE = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


def timer_call(clock, timer):
    """At a call of ``timer``: (now, lo, hi), ns on ``clock`` (the timer's clock type), where
    the deadline this call set for the next one lies in [lo, hi]. rcl only tells the time left
    until it, read here between two clock readings, so the bracket holds however the thread is
    scheduled (a preemption in between only widens it).
    """
    now = clock.now().nanoseconds
    left = timer.time_until_next_call()
    after = clock.now().nanoseconds
    return now, now + left, after + left


def deadline_problems(calls, period_ns):
    """What is wrong with the ``timer_call`` records of consecutive calls: a call before the
    deadline the previous call set, or two calls for one period (rcl moves the deadline on by
    whole periods at each call, skipping missed ones, so consecutive deadlines are at least one
    period apart). Both are bounds from the timer's own deadlines: a slow machine, which only
    delays calls and skips periods, cannot produce either.
    """
    early = [(now, lo) for (_, lo, _), (now, _, _) in zip(calls, calls[1:]) if now < lo]
    twice = [(lo, hi) for (_, lo, _), (_, _, hi) in zip(calls, calls[1:])
             if hi - lo < period_ns]
    return early, twice


class Under:
    """The node under the LeanExecutor: echoes Int64 + 1000, records its timer's calls."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('lean_under_test', context=ctx)
        self.node.declare_parameter('answer', 42)
        self.pub = self.node.create_publisher(Int64, 'lean/out', RELIABLE)
        self.received = []
        self.sub = self.node.create_subscription(Int64, 'lean/in', self.on_in, RELIABLE)
        self.calls = []                  # timer_call() of every call of the 100 Hz timer
        self.timer = self.node.create_timer(0.01, self.on_tick)
        self.node.create_service(Trigger, 'lean/trigger', self.on_trigger)

    def on_in(self, msg):
        self.received.append(msg.data)
        self.pub.publish(Int64(data=msg.data + 1000))

    def on_tick(self):
        self.calls.append(timer_call(self.node.get_clock(), self.timer))

    def on_trigger(self, request, response):
        response.success, response.message = True, f'{len(self.received)} received'
        return response


@pytest.fixture
def graph():
    ctx = Context()
    rclpy.init(context=ctx)
    under = Under(ctx)
    lean = LeanExecutor(context=ctx)
    lean.add_node(under.node)
    errors = []

    def spin():
        try:
            while ctx.ok():
                lean.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        except Exception as exc:     # noqa: BLE001 - reported by the test
            errors.append(exc)
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    peer = rclpy.create_node('lean_peer', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(peer)
    try:
        yield under, peer, ex, errors
    finally:
        rclpy.try_shutdown(context=ctx)
        thread.join(timeout=20.0)           # (generous: a loaded machine)
        assert not thread.is_alive(), 'the LeanExecutor spin did not end on shutdown'
        assert not errors, errors
        under.node.destroy_node()
        peer.destroy_node()


def spin_until(ex, predicate, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        ex.spin_once(timeout_sec=0.01)
    return predicate()


def call(ex, client, request, timeout=20.0):
    assert spin_until(ex, lambda: client.service_is_ready(), timeout), 'service not found'
    future = client.call_async(request)
    ex.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done(), 'no response'
    return future.result()


def matched(pub, sub):
    """Both ends of a reliable topic have matched each other (a writer that has matched the
    reader is not enough: the reader drops samples of a writer it has not matched yet).
    """
    return pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1


def test_every_message_once_in_order_and_echoed(graph):
    under, peer, ex, _ = graph
    echoes = []
    echo_sub = peer.create_subscription(Int64, 'lean/out', lambda m: echoes.append(m.data),
                                        RELIABLE)
    pub = peer.create_publisher(Int64, 'lean/in', RELIABLE)
    assert spin_until(ex, lambda: matched(pub, under.sub) and matched(under.pub, echo_sub))
    n = 500
    for k in range(n):
        pub.publish(Int64(data=k))
        if k % 50 == 0:
            ex.spin_once(timeout_sec=0.0)
    assert spin_until(ex, lambda: len(echoes) >= n)
    assert under.received == list(range(n))                # drained, none twice, in order
    assert echoes == [k + 1000 for k in range(n)]


def test_timer_fires(graph):
    """A 100 Hz timer keeps firing and is never run twice for one period, checked on the
    deadlines rcl gives it, not on a rate (a stall of the host only delays calls and skips
    periods; 20 calls are waited for, however long they take).
    """
    under, _, ex, _ = graph
    n0 = len(under.calls)
    assert spin_until(ex, lambda: len(under.calls) >= n0 + 20), f'{len(under.calls)} calls'
    early, twice = deadline_problems(list(under.calls), under.timer.timer_period_ns)
    assert not early, f'{len(early)} calls before their deadline (now, deadline): {early[:3]}'
    assert not twice, f'{len(twice)} periods with two calls (deadline bracket): {twice[:3]}'


def test_precise_timer_never_fires_early_and_keeps_firing(graph):
    """fire_on_time: the executor wakes before the deadline and busy-waits to it, so every
    call comes at or after its deadline, at most once per period, and the timer keeps firing
    while messages keep flowing; a cancelled timer stops. (Its rate and jitter: the benchmark,
    bench/bench_graph.py section 2.)
    """
    under, peer, ex, _ = graph
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    calls = []                                   # timer_call() of every call
    cancel = threading.Event()
    cancelled_after = []                         # len(calls) when the timer cancelled itself

    def on_tick():
        calls.append(timer_call(steady, timer))
        if cancel.is_set() and not cancelled_after:
            # cancelled in its own callback, on the executor's thread: no call can be under
            # way while it happens, so any later call is one the cancelled timer made
            timer.cancel()
            cancelled_after.append(len(calls))
    timer = under.node.create_timer(0.005, on_tick, clock=steady)
    fire_on_time(timer, 0.001)
    echoes = []
    echo_sub = peer.create_subscription(Int64, 'lean/out', lambda m: echoes.append(m.data),
                                        RELIABLE)
    pub = peer.create_publisher(Int64, 'lean/in', RELIABLE)
    assert spin_until(ex, lambda: matched(pub, under.sub) and matched(under.pub, echo_sub))
    t0 = steady.now().nanoseconds
    for k in range(100):                         # >= 1 s: each spin_until lasts >= 10 ms
        pub.publish(Int64(data=k))
        spin_until(ex, lambda: False, timeout=0.01)
    assert spin_until(ex, lambda: len(echoes) >= 100)
    t1 = steady.now().nanoseconds
    # >= 200 deadlines passed while the messages flowed; 20 calls is a tenth of the 200 Hz
    # rate (a test bound ten times below the target; the rate itself is the benchmark's)
    during = [now for now, _, _ in calls if t0 <= now <= t1]
    assert len(during) >= 20, f'{len(during)} calls in {(t1 - t0) * 1e-9:.2f} s at 200 Hz'
    cancel.set()
    assert spin_until(ex, lambda: cancelled_after), 'the precise timer stopped before cancel'
    spin_until(ex, lambda: False, timeout=0.2)   # (if slow, fewer deadlines pass: weaker only)
    assert len(calls) == cancelled_after[0], 'a cancelled precise timer fired'
    early, twice = deadline_problems(calls, timer.timer_period_ns)
    assert not early, f'{len(early)} calls before their deadline (now, deadline): {early[:3]}'
    assert not twice, f'{len(twice)} periods with two calls (deadline bracket): {twice[:3]}'


def test_own_and_parameter_services_answer(graph):
    _, peer, ex, _ = graph
    res = call(ex, peer.create_client(Trigger, 'lean/trigger'), Trigger.Request())
    assert res.success and res.message == '0 received'
    req = GetParameters.Request(names=['answer'])
    res = call(ex, peer.create_client(GetParameters, 'lean_under_test/get_parameters'), req)
    assert [v.integer_value for v in res.values] == [42]


def test_node_with_client_takes_the_standard_path(graph):
    """A client's future is completed by the task machinery the lean path does not run."""
    under, _, _, _ = graph
    ctx = under.node.context
    node = rclpy.create_node('lean_client', context=ctx)
    lean = LeanExecutor(context=ctx)
    lean.add_node(node)
    client = node.create_client(Trigger, 'lean/trigger')
    deadline = time.monotonic() + 20.0
    while not client.service_is_ready() and time.monotonic() < deadline:
        lean.spin_once(timeout_sec=0.05)
    future = client.call_async(Trigger.Request())
    lean.spin_until_future_complete(future, timeout_sec=20.0)
    assert future.done() and future.result().success
    lean.remove_node(node)
    node.destroy_node()


# --- the version guard (no graph) ------------------------------------------------------------

def pinned_rclpy():
    """The ros-rclpy version requirements.txt pins (the suite's rclpy)."""
    for line in (REPO / 'requirements.txt').read_text().splitlines():
        name, sep, version = line.split('#')[0].strip().partition('==')
        if sep and name.split('[')[0] == 'ros-rclpy':
            return version
    raise AssertionError('requirements.txt pins no ros-rclpy')


@pytest.fixture
def untested_rclpy(monkeypatch):
    """The installed rclpy looks like a release LeanExecutor was not tested with; the
    warnings already printed are forgotten.
    """
    monkeypatch.setattr(lean_executor, 'rclpy_distributions',
                        lambda: [('ros-rclpy', '7.9.0'), ('rclpy', '7.1.5')])
    monkeypatch.setattr(library_guard, 'WARNED', set())


@pytest.fixture
def context():
    """An initialised rclpy context without nodes (an executor needs one for its guard
    conditions): no graph.
    """
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


class DummyNode:
    """Has every entity list the lean path reads, empty (an executor only stores a node)."""

    def __init__(self, without=()):
        for name in NODE_INTERNALS:
            if name not in without:
                setattr(self, name, [])


@pytest.mark.skipif(REPO is None, reason='no requirements.txt in an install tree')
def test_guard_accepts_the_pinned_rclpy():
    """The rclpy requirements.txt pins is a tested one; installed, the guard lets the lean path
    run (a new pin needs the parity test passed and TESTED_RCLPY extended).
    """
    pin = pinned_rclpy()
    assert pin in TESTED_RCLPY['ros-rclpy']
    if ('ros-rclpy', pin) not in lean_executor.rclpy_distributions():
        pytest.skip(f'ros-rclpy {pin} is not the installed rclpy')
    assert lean_executor_supported() == (True, '')


@pytest.mark.parametrize('found,expect', [
    ([('ros-rclpy', '7.9.0'), ('rclpy', '7.1.5')], 'ros-rclpy 7.9.0'),   # a newer wheel
    ([('rclpy', '7.2.1')], 'rclpy 7.2.1'),                                # a ROS install
    ([('ros-jazzy-rclpy', '7.1.5')], 'ros-jazzy-rclpy 7.1.5'),          # an unknown package
    ([], 'unknown'),                                                     # no metadata
])
def test_guard_refuses_an_untested_rclpy_and_says_why(monkeypatch, found, expect):
    monkeypatch.setattr(lean_executor, 'rclpy_distributions', lambda: found)
    supported, why = lean_executor_supported()
    assert not supported
    assert expect in why and 'tested with ros-rclpy 7.1.6' in why


def test_guard_refuses_what_lacks_an_internal(monkeypatch):
    """A node or an executor without one of the private names the lean path reads, or an rclpy
    class without one of its methods, is refused by name.
    """
    assert lean_executor_supported(nodes=[DummyNode()]) == (True, '')
    supported, why = lean_executor_supported(nodes=[DummyNode(without=['_guards'])])
    assert not supported and 'DummyNode._guards' in why

    class DummyExecutor:
        _context = _guard = _sigint_gc = _is_shutdown = None
    supported, why = lean_executor_supported(DummyExecutor())
    assert not supported and 'DummyExecutor._tasks' in why

    class WaitSetWithoutWait:
        clear_entities = add_subscription = add_timer = add_guard_condition = None
        add_service = get_ready_entities = None
    api = tuple((label, WaitSetWithoutWait if label == '_rclpy.WaitSet' else owner, names)
                for label, owner, names in lean_executor.RCLPY_API)
    monkeypatch.setattr(lean_executor, 'RCLPY_API', api)
    supported, why = lean_executor_supported()
    assert not supported and why.endswith('lacks what LeanExecutor reads: _rclpy.WaitSet.wait')


def test_make_executor_falls_back_to_rclpy_with_one_warning(untested_rclpy, context, capsys):
    executors = [make_executor(context=context) for _ in range(2)]
    assert [type(ex) for ex in executors] == [SingleThreadedExecutor] * 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('[WARN]') and 'ros-rclpy 7.9.0' in err[0]
    assert "rclpy's SingleThreadedExecutor instead" in err[0]
    for ex in executors:
        ex.shutdown()


def test_lean_executor_built_anyway_takes_the_standard_path(untested_rclpy, context, capsys):
    lean = LeanExecutor(context=context)
    assert 'ros-rclpy 7.9.0' in lean.fallback_reason
    LeanExecutor(context=context).shutdown()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and 'standard spin path' in err[0] and '7.9.0' in err[0], err
    lean.shutdown()


def test_lean_executor_refuses_a_node_without_its_entity_lists(context):
    lean = LeanExecutor(context=context)
    assert lean.fallback_reason == ''
    lean.add_node(DummyNode(without=['_timers']))
    assert 'DummyNode._timers' in lean.fallback_reason
    lean.shutdown()


def test_make_executor_on_a_tested_rclpy_and_by_environment(monkeypatch, context):
    monkeypatch.setattr(lean_executor, 'rclpy_distributions', lambda: [('ros-rclpy', '7.1.6')])
    lean = make_executor(context=context)
    assert isinstance(lean, LeanExecutor) and lean.fallback_reason == ''
    monkeypatch.setenv('ATTITUDE_EXECUTOR', 'standard')
    standard = make_executor(context=context)
    assert type(standard) is SingleThreadedExecutor
    monkeypatch.setenv('ATTITUDE_EXECUTOR', 'fast')
    with pytest.raises(ValueError, match='not lean or standard'):
        make_executor(context=context)
    lean.shutdown()
    standard.shutdown()
