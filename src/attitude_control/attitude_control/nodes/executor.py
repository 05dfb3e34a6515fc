"""A lean single-threaded executor for the hot loops of this suite (controller, plant, monitor).

Why by hand: with rclpy's SingleThreadedExecutor one ``spin_once`` of the controller node costs
about 0.2-0.3 ms even when nothing is ready, measured here: the wait set is rebuilt in Python
from every entity of the node -- four subscriptions, but also ten services (the six parameter
services, type description, arm/reset/restart) and twelve QoS-event handlers -- and
rmw_fastrtps's wait attaches and detaches each of them (about 0.1 ms per call for ~30
entities). Each ready callback is also wrapped in a Task whose handler re-triggers the
executor's guard condition, i.e. one more pass. The controller handles three messages per
control period, so that was most of its time. rclpy's EventsExecutor (rclpy.experimental)
would avoid it, but it hangs in the PyPI build of rclpy 7.1.6 even in a minimal script.

``LeanExecutor`` splits the entities in two tiers:

* hot -- subscriptions, timers, guard conditions: waited on in every ``spin_once`` with one
  reused wait set, and run directly (each subscription drained of every queued message);
* cold -- services and waitables (the QoS-event handlers): polled with a zero-timeout wait
  every ``cold_period_s`` (20 ms by default; the hot wait never blocks past the next poll;
  a poll due less than ``cold_guard_s``, 1 ms, before a timer waits until that timer ran), so
  a parameter or arm request is answered within that time instead of within a microsecond.

Callbacks must be plain functions (every callback of this suite is). Whatever it does not
handle -- pending tasks or futures (``spin_until_future_complete``, ``create_task``) and nodes
with service clients -- goes to the standard SingleThreadedExecutor path, so it is a drop-in
replacement. It uses the rclpy 7.1 (Jazzy) internals the standard executor is built on
(``_rclpy.WaitSet`` and the entity handles); test/graph/test_executor.py runs it on a real
graph.
"""
from contextlib import ExitStack
import time

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities

WITH_INFO = Subscription.CallbackType.WithMessageInfo


class LeanExecutor(SingleThreadedExecutor):
    """SingleThreadedExecutor with a direct, two-tier fast path for ``spin_once``."""

    def __init__(self, *, context=None, cold_period_s=0.02, cold_guard_s=0.001):
        super().__init__(context=context)
        self.cold_period_s = float(cold_period_s)
        self.cold_guard_s = float(cold_guard_s)     # no cold poll this close before a timer
        self._next_cold = 0.0
        self._wait_sets = {}            # entity counts -> a reusable _rclpy.WaitSet
        self._hot_key = self._hot = None

    def spin_once(self, timeout_sec=None):
        """Wait up to ``timeout_sec`` (None: forever) and run every callback that is ready.

        May return earlier than ``timeout_sec`` (at the next cold poll); ``rclpy.spin`` loops.
        """
        nodes = self.get_nodes()
        if self._tasks or any(node._clients for node in nodes):
            return super().spin_once(timeout_sec)
        if self._is_shutdown:
            return None
        now = time.monotonic()
        if now >= self._next_cold:
            soon = self._timer_due_within(nodes, self.cold_guard_s)
            if soon is None:
                self._next_cold = now + self.cold_period_s
                self._spin_cold(nodes)
            else:           # a timer is due: run it first, poll the cold tier right after
                self._next_cold = now + soon + 1e-4
        limit = max(0.0, self._next_cold - time.monotonic())
        if timeout_sec is None or timeout_sec < 0 or timeout_sec > limit:
            timeout_sec = limit
        self._spin_hot(nodes, timeout_sec)
        return None

    @staticmethod
    def _timer_due_within(nodes, horizon_s):
        """Seconds until the first timer due within ``horizon_s``, or None."""
        first = None
        for node in nodes:
            for tmr in node._timers:
                try:
                    ns = tmr.time_until_next_call()
                except InvalidHandle:
                    continue
                if ns is not None and ns < horizon_s * 1e9:
                    first = ns if first is None else min(first, ns)
        return None if first is None else max(first, 0) * 1e-9

    def _wait_set(self, n_subs, n_guards, n_timers, n_services, n_events):
        key = (n_subs, n_guards, n_timers, n_services, n_events)
        ws = self._wait_sets.get(key)
        if ws is None:
            ws = _rclpy.WaitSet(n_subs, n_guards, n_timers, 0, n_services, n_events,
                                self._context.handle)
            self._wait_sets[key] = ws
        ws.clear_entities()
        return ws

    def _wait(self, ws, timeout_sec):
        ws.wait(timeout_sec_to_nsec(timeout_sec))
        if self._is_shutdown:
            return False
        if not self._context.ok():
            raise ExternalShutdownException()
        return True

    def _spin_hot(self, nodes, timeout_sec):
        subs, timers, guards = self._hot_entities(nodes)
        own = (self._guard, self._sigint_gc)
        held = []                 # each handle is held for the wait (as rclpy's executor does)
        try:
            self._context.handle.__enter__()
            held.append(self._context.handle)
            subs = _held(subs, held)
            timers = _held(timers, held)
            guards = _held(guards, held)
            ws = self._wait_set(len(subs), len(guards) + 2, len(timers), 0, 0)
            for s in subs:
                ws.add_subscription(s.handle)
            for t in timers:
                ws.add_timer(t.handle)
            for g in guards:
                ws.add_guard_condition(g.handle)
            for g in own:
                ws.add_guard_condition(g.handle)
            if not self._wait(ws, timeout_sec):
                return
            subs_ready = ws.get_ready_entities('subscription')
            timers_ready = ws.get_ready_entities('timer') if timers else ()
            guards_ready = ws.get_ready_entities('guard_condition') if guards else ()
        finally:
            for h in reversed(held):
                h.__exit__(None, None, None)
        if timers_ready:
            for t in timers:
                if t.handle.pointer in timers_ready:
                    _run_timer(t)
        if subs_ready:
            for s in subs:
                if s.handle.pointer in subs_ready:
                    _drain(s)
        for g in guards:
            if g.handle.pointer in guards_ready and g.callback is not None:
                g.callback()

    def _hot_entities(self, nodes):
        """(subscriptions, timers, guard conditions) of ``nodes``, rebuilt only when a node's
        entity lists changed (the common case is the same lists on every spin)."""
        key = tuple((tuple(n._subscriptions), tuple(n._timers), tuple(n._guards))
                    for n in nodes)
        if key != self._hot_key:
            self._hot_key = key
            self._hot = (tuple(s for k in key for s in k[0]), tuple(t for k in key for t in k[1]),
                         tuple(g for k in key for g in k[2]))
        return self._hot

    def _spin_cold(self, nodes):
        services, waitables = [], []
        for node in nodes:
            services += node._services
            waitables += node.waitables
        if not services and not waitables:
            return
        with ExitStack() as stack:
            stack.enter_context(self._context.handle)
            services = _entered(stack, services)
            live = []
            count = NumberOfEntities(0, 0, 0, 0, len(services))
            for w in waitables:
                try:
                    stack.enter_context(w)
                except InvalidHandle:
                    continue
                live.append(w)
                count += w.get_num_entities()
            ws = self._wait_set(count.num_subscriptions, count.num_guard_conditions,
                                count.num_timers, count.num_services, count.num_events)
            for s in services:
                ws.add_service(s.handle)
            for w in live:
                w.add_to_wait_set(ws)
            if not self._wait(ws, 0.0):
                return
            services_ready = ws.get_ready_entities('service')
            ready_waitables = [w for w in live if w.is_ready(ws)]
        for s in services:
            if s.handle.pointer in services_ready:
                _serve(s)
        for w in ready_waitables:
            _run_waitable(w)


def _entered(stack, entities):
    """The entities whose handle is still valid, each held open for the wait."""
    live = []
    for e in entities:
        try:
            stack.enter_context(e.handle)
        except InvalidHandle:
            continue
        live.append(e)
    return live


def _held(entities, held):
    """The entities whose handle is still valid; each handle entered and appended to ``held``
    (the caller exits them). Plain calls: an ExitStack cost ~1.5 us per entity here."""
    live = []
    for e in entities:
        h = e.handle
        try:
            h.__enter__()
        except InvalidHandle:
            continue
        held.append(h)
        live.append(e)
    return live


def _run_timer(tmr):
    try:
        with tmr.handle:
            if not tmr.handle.is_timer_ready():      # a cancelled timer can be reported ready
                return
            tmr.handle.call_timer()
    except InvalidHandle:
        return
    tmr.callback()


def _drain(sub):
    """Take and handle every message queued on ``sub``."""
    while True:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:
            return
        if taken is None:
            return
        if sub._callback_type is WITH_INFO:
            sub.callback(*taken)
        else:
            sub.callback(taken[0])


def _serve(srv):
    try:
        with srv.handle:
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
    except InvalidHandle:
        return
    if header is None:
        return
    response = srv.callback(request, srv.srv_type.Response())
    srv.send_response(response, header)


def _run_waitable(waitable):
    """QoS-event handlers: ``execute`` is a coroutine that does not await; run it to its end."""
    coro = waitable.execute(waitable.take_data())
    try:
        coro.send(None)
    except StopIteration:
        return
    coro.close()
    raise RuntimeError(f'{type(waitable).__name__}.execute awaited; LeanExecutor runs only '
                       'waitables that complete at once')
