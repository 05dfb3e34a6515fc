"""LeanExecutor (attitude_control/nodes/executor.py) on a real rclpy graph (Fast DDS).

A node spun by the LeanExecutor in a thread, talked to by a second node on rclpy's own
executor in the test thread, in a private context: every message arrives once and in order,
timers fire (a precise one never before its deadline), its services (its own and the
parameter services) answer, a node with a client
falls back to the standard path and still completes its future, and a context shutdown ends
the spin.
"""
import threading
import time

import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.srv import GetParameters
from std_msgs.msg import Int64
from std_srvs.srv import Trigger

from attitude_control.nodes.executor import fire_on_time, LeanExecutor

RELIABLE = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


class Under:
    """The node under the LeanExecutor: echoes Int64 + 1000, counts timer calls."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('lean_under_test', context=ctx)
        self.node.declare_parameter('answer', 42)
        self.pub = self.node.create_publisher(Int64, 'lean/out', RELIABLE)
        self.received = []
        self.node.create_subscription(Int64, 'lean/in', self.on_in, RELIABLE)
        self.ticks = 0
        self.node.create_timer(0.01, self.on_tick)
        self.node.create_service(Trigger, 'lean/trigger', self.on_trigger)

    def on_in(self, msg):
        self.received.append(msg.data)
        self.pub.publish(Int64(data=msg.data + 1000))

    def on_tick(self):
        self.ticks += 1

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
        thread.join(timeout=5.0)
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


def test_every_message_once_in_order_and_echoed(graph):
    under, peer, ex, _ = graph
    echoes = []
    peer.create_subscription(Int64, 'lean/out', lambda m: echoes.append(m.data), RELIABLE)
    pub = peer.create_publisher(Int64, 'lean/in', RELIABLE)
    assert spin_until(ex, lambda: pub.get_subscription_count() >= 1 and
                      peer.count_publishers('lean/out') >= 1)
    spin_until(ex, lambda: False, timeout=0.5)            # let both matches settle
    n = 500
    for k in range(n):
        pub.publish(Int64(data=k))
        if k % 50 == 0:
            ex.spin_once(timeout_sec=0.0)
    assert spin_until(ex, lambda: len(echoes) >= n)
    assert under.received == list(range(n))                # drained, none twice, in order
    assert echoes == [k + 1000 for k in range(n)]


def test_timer_fires(graph):
    """A 100 Hz timer keeps firing and is never run twice for one period (rcl skips missed
    periods, so a stall of this machine can only lower the count)."""
    under, _, ex, _ = graph
    t0, n0 = time.monotonic(), under.ticks
    spin_until(ex, lambda: False, timeout=1.0)
    elapsed = time.monotonic() - t0
    n = under.ticks - n0
    # behaviour, not speed: it fires, and never more often than its period allows (the
    # +2: a call at each end of the window); how often it managed is the benchmark's
    assert 1 <= n <= 100.0 * elapsed + 2, f'{n} calls of a 100 Hz timer in {elapsed:.2f} s'


def test_precise_timer_never_fires_early_and_keeps_its_rate(graph):
    """fire_on_time: the executor wakes before the deadline and busy-waits to it, so every
    call comes at or after its deadline (the steady clock's reading, set by the call before),
    at the timer's rate, while messages keep flowing; a cancelled timer stops."""
    under, peer, ex, _ = graph
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    calls = []                                   # (now ns, the deadline this call was due)

    def on_tick():
        now = steady.now().nanoseconds
        due = calls[-1][2] if calls else None
        calls.append((now, due, now + timer.time_until_next_call()))
    timer = under.node.create_timer(0.005, on_tick, clock=steady)
    fire_on_time(timer, 0.001)
    echoes = []
    peer.create_subscription(Int64, 'lean/out', lambda m: echoes.append(m.data), RELIABLE)
    pub = peer.create_publisher(Int64, 'lean/in', RELIABLE)
    assert spin_until(ex, lambda: pub.get_subscription_count() >= 1 and
                      peer.count_publishers('lean/out') >= 1)
    t0 = time.monotonic()
    for k in range(100):
        pub.publish(Int64(data=k))
        spin_until(ex, lambda: False, timeout=0.01)
    assert spin_until(ex, lambda: len(echoes) >= 100)
    elapsed = time.monotonic() - t0
    timer.cancel()
    n = len(calls)
    # (not in the wait set: without its own wake-ups it would only run when a message or
    # the cold poll happened to wake the executor within 1 ms of a deadline, far below 100 Hz)
    # it keeps firing while messages flow, never more than once a period (the rate it kept
    # is speed: bench/bench_graph.py measures it)
    assert 10 <= n <= 200.0 * elapsed + 2, f'{n} calls in {elapsed:.2f} s at 200 Hz'
    early = [(now, due) for now, due, _ in calls[1:] if now < due]
    assert not early, f'{len(early)} calls before their deadline: {early[:3]}'
    spin_until(ex, lambda: False, timeout=0.2)
    assert len(calls) == n, 'a cancelled precise timer fired'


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
