"""A lean single-threaded executor for the hot loops of this suite (controller, plant, monitor).

Why by hand: rclpy's SingleThreadedExecutor rebuilds its wait set in Python on every
``spin_once``, even when nothing is ready, from every entity of the node -- for the controller
four subscriptions, but also ten services (the six parameter services, type description,
arm/reset/restart) and twelve QoS-event handlers -- and the rmw attaches and detaches each of
them on every wait. Each ready callback is also wrapped in a Task whose handler re-triggers the
executor's guard condition, i.e. one more pass. The controller handles three messages per
control period, so that was most of its time (bench/bench_graph.py runs both executors).
rclpy's EventsExecutor (rclpy.experimental) would avoid it, but it hangs in the PyPI build of
rclpy 7.1.6 even in a minimal script.

``LeanExecutor`` splits the entities in two tiers:

* hot -- subscriptions, timers, guard conditions: waited on in every ``spin_once`` with one
  reused wait set, and run directly (each subscription drained of every queued message);
* cold -- services and waitables (the QoS-event handlers): polled with a zero-timeout wait
  once ``cold_period_s`` (20 ms by default) has passed: right after the next hot callbacks,
  when the node has the most slack before its next input or timer, or one more cold period
  later if nothing happens; never less than ``cold_guard_s`` (1 ms) before a timer. A
  parameter or arm request is answered within one to two cold periods instead of at once.

A steady-clock timer marked with :func:`fire_on_time` is not waited on: the executor wakes a
lead time before its deadline and busy-waits the rest, so the OS's wake-up latency does not
reach the callback (the controller's control timer, parameter ``timer_lead_s``).

Callbacks must be plain functions (every callback of this suite is); callback groups are not
consulted (one thread runs every callback anyway). Whatever it does not handle -- pending
tasks or futures (``spin_until_future_complete``, ``create_task``) and nodes with service
clients -- goes to the standard SingleThreadedExecutor path, so it is a drop-in replacement.

Version guard: the lean path reads rclpy internals the standard executor is built on
(``_rclpy.WaitSet``, the entity handles, Node's private entity lists, Executor's private
state: :data:`RCLPY_API`, :data:`EXECUTOR_INTERNALS`, :data:`NODE_INTERNALS`), which any rclpy
release may change. It runs only on an rclpy listed in :data:`TESTED_RCLPY` (the installed
distributions that hold the imported ``rclpy`` package, read with importlib.metadata) that has
every one of those names (:func:`lean_executor_supported`). Otherwise
``testbed_common.nodes.runner.make_executor`` returns rclpy's SingleThreadedExecutor, and a
LeanExecutor built anyway sends every spin down the standard path, each after one warning on
stderr that says why. A release joins :data:`TESTED_RCLPY` once
src/testbed_common/test/test_executor_parity.py (the same node set under both executors: the
same callbacks, in the same order) and src/testbed_common/test/test_executor.py pass on it.
"""
import functools
import importlib.metadata
from pathlib import Path
import time
import weakref

import rclpy
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities, Waitable

from testbed_common import library_guard

#: rclpy releases the lean path was written against and passed the parity test on, per
#: installed distribution holding the imported ``rclpy`` package: name -> versions. The PyPI
#: wheel ``ros-rclpy`` 7.1.6 (requirements.txt) carries Jazzy's rclpy 7.1.5 source, which also
#: registers itself as distribution ``rclpy`` 7.1.5, as a ROS install of that release does. Every
#: such distribution found must be listed with its version (so a newer wheel is refused even if
#: it still carries a listed ``rclpy`` release).
TESTED_RCLPY = {'ros-rclpy': ('7.1.6',), 'rclpy': ('7.1.5',)}
#: Executor state the lean path reads (private attributes of rclpy's Executor).
EXECUTOR_INTERNALS = ('_context', '_guard', '_sigint_gc', '_tasks', '_is_shutdown')
#: Node entity lists the lean path reads (private attributes of rclpy's Node, but waitables).
NODE_INTERNALS = ('_subscriptions', '_timers', '_guards', '_services', '_clients', 'waitables')
#: The classes and class attributes the lean path calls: (label, class, names).
RCLPY_API = (
    ('_rclpy.WaitSet', getattr(_rclpy, 'WaitSet', None),
     ('clear_entities', 'add_subscription', 'add_timer', 'add_guard_condition', 'add_service',
      'wait', 'get_ready_entities')),
    ('_rclpy.Subscription', getattr(_rclpy, 'Subscription', None), ('take_message',)),
    ('_rclpy.Timer', getattr(_rclpy, 'Timer', None), ('is_timer_ready', 'call_timer')),
    ('_rclpy.Service', getattr(_rclpy, 'Service', None), ('service_take_request',)),
    ('Subscription', Subscription, ('handle', 'callback', 'CallbackType')),
    ('Subscription.CallbackType', getattr(Subscription, 'CallbackType', None),
     ('WithMessageInfo',)),
    ('Timer', Timer, ('handle', 'time_until_next_call')),
    ('Service', Service, ('handle', 'send_response')),
    ('GuardCondition', GuardCondition, ('handle',)),
    ('Waitable', Waitable, ('__enter__', '__exit__', 'add_to_wait_set', 'is_ready', 'take_data',
                            'execute', 'get_num_entities')),
    ('NumberOfEntities', NumberOfEntities,
     ('num_subscriptions', 'num_guard_conditions', 'num_timers', 'num_services', 'num_events')),
    ('Context', Context, ('handle', 'ok')),
)

WITH_INFO = getattr(getattr(Subscription, 'CallbackType', None), 'WithMessageInfo', None)


@functools.cache
def rclpy_distributions():
    """(name, version) of each installed distribution that holds the imported ``rclpy``
    package: those named in :data:`TESTED_RCLPY` if any is, else every one that provides a
    top-level ``rclpy`` (only read to say which it is). A distribution holds the package if its
    ``rclpy/__init__.py`` is the file imported.
    """
    imported = Path(rclpy.__file__).resolve()

    def holders(names):
        found = [(name, library_guard.holding_version(name, 'rclpy/__init__.py', imported))
                 for name in dict.fromkeys(names)]
        return [(name, version) for name, version in found if version is not None]
    return holders(TESTED_RCLPY) or holders(
        importlib.metadata.packages_distributions().get('rclpy', ()))


def missing_internals(executor=None, nodes=()):
    """The names the lean path needs that are not there, as 'owner.name' strings: of
    :data:`RCLPY_API`, and of :data:`EXECUTOR_INTERNALS` on ``executor`` and
    :data:`NODE_INTERNALS` on each of ``nodes`` when given.
    """
    missing = [f'{label}.{name}' for label, owner, names in RCLPY_API for name in names
               if owner is None or not hasattr(owner, name)]
    if executor is not None:
        missing += [f'{type(executor).__name__}.{name}' for name in EXECUTOR_INTERNALS
                    if not hasattr(executor, name)]
    for node in nodes:
        missing += [f'{type(node).__name__}.{name}' for name in NODE_INTERNALS
                    if not hasattr(node, name)]
    return missing


def lean_executor_supported(executor=None, nodes=()):
    """The version guard: (True, '') if the lean path may run on the installed rclpy, else
    (False, why). It may if every distribution holding the imported rclpy
    (:func:`rclpy_distributions`) is listed in :data:`TESTED_RCLPY` with its version and every
    name of :func:`missing_internals` (for ``executor`` and ``nodes`` when given) is there.
    """
    found = rclpy_distributions()
    tested = ', '.join(f'{name} {v}' for name, versions in TESTED_RCLPY.items()
                       for v in versions)
    if not found:
        return False, (f'the version of the rclpy imported from {Path(rclpy.__file__).parent} '
                       f'is unknown (no installed distribution holds it); LeanExecutor is '
                       f'tested with {tested}')
    untested = [f'{name} {version}' for name, version in found
                if version not in TESTED_RCLPY.get(name, ())]
    if untested:
        return False, (f'rclpy is {", ".join(untested)}; LeanExecutor is tested with {tested} '
                       f'only (it reads rclpy internals)')
    missing = missing_internals(executor, nodes)
    if missing:
        return False, (f'rclpy ({", ".join(f"{n} {v}" for n, v in found)}) lacks what '
                       f'LeanExecutor reads: {", ".join(missing)}')
    return True, ''


def warn_once(text):
    """``text`` as one ``[WARN] [executor]`` line on stderr, once per process."""
    library_guard.warn_once('executor', text)


class LeanExecutor(SingleThreadedExecutor):
    """SingleThreadedExecutor with a direct, two-tier fast path for ``spin_once``.

    ``fallback_reason``: '' while the lean path runs; else why the version guard
    (:func:`lean_executor_supported`, checked at construction and for each added node) sends
    every spin down rclpy's standard path.
    """

    def __init__(self, *, context=None, cold_period_s=0.02, cold_guard_s=0.001):
        super().__init__(context=context)
        self.fallback_reason = ''
        self._refuse_if_unsupported()
        self.cold_period_s = float(cold_period_s)
        self.cold_guard_s = float(cold_guard_s)     # no cold poll this close before a timer
        self._next_cold = 0.0
        self._wait_sets = {}            # entity counts -> a reusable _rclpy.WaitSet
        self._hot_key = self._hot = None
        self._cold_key = self._cold = None
        self._busy = False              # the last hot spin ran callbacks

    def _refuse_if_unsupported(self, nodes=()):
        supported, why = lean_executor_supported(self, nodes)
        if not supported:
            self.fallback_reason = why
            warn_once(f"LeanExecutor runs rclpy's standard spin path: {why}")

    def add_node(self, node):
        """Add ``node`` (rclpy's ``add_node``); a node without the entity lists the lean path
        reads (:data:`NODE_INTERNALS`) sends every later spin down the standard path.
        """
        added = super().add_node(node)
        if not self.fallback_reason:
            self._refuse_if_unsupported([node])
        return added

    def spin_once(self, timeout_sec=None):
        """Wait up to ``timeout_sec`` (None: forever) and run every callback that is ready.

        May return earlier than ``timeout_sec`` (at the next cold poll); ``rclpy.spin`` loops.
        """
        if self.fallback_reason:
            return super().spin_once(timeout_sec)
        nodes = self.get_nodes()
        if self._tasks or any(node._clients for node in nodes):
            return super().spin_once(timeout_sec)
        if self._is_shutdown:
            return None
        now = time.monotonic()
        # The cold tier is due every cold_period_s; it is polled right after hot callbacks ran
        # (the node then has the most slack before its next input or timer) or, if nothing
        # happens, once it is a whole cold period overdue.
        overdue = now >= self._next_cold + self.cold_period_s
        if now >= self._next_cold and (self._busy or overdue):
            soon = self._timer_due_within(nodes, self.cold_guard_s)
            if soon is None:
                self._next_cold = now + self.cold_period_s
                self._spin_cold(nodes)
            elif overdue:   # a timer is due: run it first, poll the cold tier right after
                self._next_cold = now + soon + 1e-4 - self.cold_period_s
        limit = max(0.0, self._next_cold + self.cold_period_s - time.monotonic())
        if timeout_sec is None or timeout_sec < 0 or timeout_sec > limit:
            timeout_sec = limit
        self._busy = self._spin_hot(nodes, timeout_sec)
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
        subs, timers, guards, precise = self._hot_entities(nodes)
        if precise:                      # wake ``lead_s`` before the first precise timer
            wake = _first_wake(precise)
            if wake is not None:
                timeout_sec = min(timeout_sec, max(0.0, wake))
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
                return False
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
        fired = False
        for tmr, lead_s in precise:
            fired = _fire_on_time(tmr, lead_s) or fired
        return bool(timers_ready or subs_ready or guards_ready or fired)

    def _hot_entities(self, nodes):
        """(subscriptions, timers, guard conditions, precise (timer, lead_s) pairs) of
        ``nodes``, rebuilt only when a node's entity lists changed (the common case is the same
        lists on every spin). Precise timers (:func:`fire_on_time`) are not in the wait set:
        this executor wakes for them itself.
        """
        key = tuple((tuple(n._subscriptions), tuple(n._timers), tuple(n._guards))
                    for n in nodes)
        if key != self._hot_key:
            self._hot_key = key
            all_timers = [t for k in key for t in k[1]]
            precise = tuple((t, _PRECISE[t]) for t in all_timers if t in _PRECISE)
            self._hot = (tuple(s for k in key for s in k[0]),
                         tuple(t for t in all_timers if t not in _PRECISE),
                         tuple(g for k in key for g in k[2]), precise)
        return self._hot

    def _spin_cold(self, nodes):
        services, waitables, count = self._cold_entities(nodes)
        if not services and not waitables:
            return
        held = []
        try:
            self._context.handle.__enter__()
            held.append(self._context.handle)
            services = _held(services, held)
            live = []
            for w in waitables:          # a waitable is its own context manager
                try:
                    w.__enter__()
                except InvalidHandle:
                    continue
                held.append(w)
                live.append(w)
            if len(live) < len(waitables):   # one went away: count what is left
                count = _count(live, len(services))
            ws = self._wait_set(count.num_subscriptions, count.num_guard_conditions,
                                count.num_timers, count.num_services, count.num_events)
            for srv in services:
                ws.add_service(srv.handle)
            for w in live:
                w.add_to_wait_set(ws)
            if not self._wait(ws, 0.0):
                return
            services_ready = ws.get_ready_entities('service')
            ready_waitables = [w for w in live if w.is_ready(ws)]
        finally:
            for h in reversed(held):
                h.__exit__(None, None, None)
        for srv in services:
            if srv.handle.pointer in services_ready:
                _serve(srv)
        for w in ready_waitables:
            _run_waitable(w)

    def _cold_entities(self, nodes):
        """(services, waitables, their NumberOfEntities), rebuilt only when a node's lists
        changed (counting the waitables in Python is a large part of a cold poll).
        """
        key = tuple((tuple(n._services), tuple(n.waitables)) for n in nodes)
        if key != self._cold_key:
            self._cold_key = key
            services = tuple(srv for k in key for srv in k[0])
            waitables = tuple(w for k in key for w in k[1])
            self._cold = (services, waitables, _count(waitables, len(services)))
        return self._cold


def _count(waitables, n_services):
    count = NumberOfEntities(0, 0, 0, 0, n_services)
    for w in waitables:
        count += w.get_num_entities()
    return count


def _held(entities, held):
    """The entities whose handle is still valid; each handle entered and appended to ``held``
    (the caller exits them). Plain calls: an ExitStack costs more per entity.
    """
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


_PRECISE = weakref.WeakKeyDictionary()       # timer -> lead, s (fire_on_time)


def fire_on_time(timer, lead_s):
    """Ask :class:`LeanExecutor` to run ``timer`` (a steady-clock timer) at its deadline: it
    wakes ``lead_s`` early and busy-waits the rest, so the OS's wake-up latency (measured by
    bench/bench_graph.py, section 2) does not reach the callback. Costs ``lead_s`` / period of
    one core; messages arriving in that window wait until the timer ran. Other executors, and
    a LeanExecutor on its standard path, run it as a normal timer.
    """
    if lead_s > 0.0:
        _PRECISE[timer] = float(lead_s)
    else:
        _PRECISE.pop(timer, None)


def _first_wake(precise):
    """Seconds from now until the earliest precise timer's wake-up (deadline - lead), or
    None.
    """
    first = None
    for tmr, lead_s in precise:
        try:
            ns = tmr.time_until_next_call()
        except InvalidHandle:
            continue
        if ns is not None:
            wake = ns * 1e-9 - lead_s
            first = wake if first is None else min(first, wake)
    return first


def _fire_on_time(tmr, lead_s):
    """Busy-wait for ``tmr`` if it is due within ``lead_s``, then run it (True if it ran)."""
    try:
        ns = tmr.time_until_next_call()
        if ns is None or ns > lead_s * 1e9:
            return False
        while ns > 0:
            ns = tmr.time_until_next_call()
            if ns is None:           # cancelled meanwhile
                return False
    except InvalidHandle:
        return False
    _run_timer(tmr)
    return True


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
