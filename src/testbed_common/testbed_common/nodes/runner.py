"""The Jazzy ``main()`` of every node of this suite, written once.

``run_node(factory, args)``: init, build the node (a bad configuration -> one clear message on
stderr and exit code 2, no traceback), spin until SIGINT or SIGTERM, then call the node's
``shutdown()`` (safe outputs, e.g. 0 V) before ``destroy_node()`` and ``try_shutdown()``.

Signals are the suite's, not rclpy's. rclpy's own handler shuts the context down from its
signal thread the moment a signal arrives, so the node's ``shutdown()`` ran on a dead context
and its 0 V publish failed ("publisher's context is invalid"), and a Ctrl-C during the node's
construction made a create_* call fail with RCLError (a traceback, exit code 1). Here:

* ``rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)``: rclpy installs none;
  the note-only handlers of :mod:`testbed_common.nodes.signals` (installed by the
  console-script entry points of :mod:`.entry` before any heavy import, and again here) only
  note the signal and wake the executor (``executor.wake``: its guard condition);
* after the first SIGINT or SIGTERM every later one does nothing until the process exits, so
  the second SIGINT and the SIGTERM of ``ros2 launch`` cannot cut the safe stop;
* the node spins in slices of :data:`SPIN_SLICE_S` until a signal was noted (Python runs a
  handler only between bytecodes, not while the main thread is blocked in a wait), then,
  with the context still valid: ``node.shutdown()``, ``executor.shutdown()``,
  ``destroy_node()``, ``rclpy.try_shutdown()`` -- bounded by what ``shutdown()`` waits for
  (the controller: its 0 V written and acknowledged by the reliable readers, at most 1 s;
  milliseconds in practice), well under the 5 s after which launch escalates to SIGTERM;
* a signal noted during init or construction skips the spin and goes straight to that
  clean-up: exit code 0 and no traceback at any moment of start-up (during the imports too
  when started by the console script; ``python -m <node module>`` imports the node module
  before any of this runs).

Nothing raises on a signal any more, so no KeyboardInterrupt can surface inside rclpy's
message conversion (pybind11's ``RuntimeError: Unable to convert call argument '0'``, seen
under load in CI; ros/joint_state_publisher#117). A ``shutdown()`` that raises is reported on
stderr in one line (exit code 1): the safe outputs may not have gone out. Every node runs
through it, the drivers of testbed_drivers too (the Sabertooth driver's ``shutdown()`` writes
0 V on every channel, then closes the port).
"""
import ctypes
import gc
import os
import sys

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from testbed_common.validation import ConfigError
from testbed_common.nodes import signals
from .executor import LeanExecutor

CONFIG_ERRORS = (ConfigError, InvalidParameterValueException, InvalidParameterTypeException,
                 ParameterUninitializedException, ValueError, OSError)
#: Longest wait of one executor slice, s: the latest a signal that arrives while the executor
#: waits is noticed (a node with a faster timer, e.g. the controller's control period, wakes
#: sooner anyway). An idle wake-up is cheap at this rate.
SPIN_SLICE_S = 0.05


def note_signals():
    """Install the note-only SIGINT/SIGTERM handlers (:mod:`.signals`; call before rclpy.init);
    returns the event they set, for tools that run their own loop instead of
    :func:`run_node`. After the first signal both are ignored until exit.
    """
    return signals.install()


def tune_process_for_latency():
    """Linux timer slack 1 ns (prctl PR_SET_TIMERSLACK), applied before rclpy.init so the
    threads DDS starts inherit it.

    The default 50 us slack (a kernel setting) delays every timed wait -- a timer's wake-up, a
    wait with a timeout -- by up to 50 us; with 1 ns even an rcl wait that times out at once
    returns sooner. Where prctl does not exist nothing happens.
    """
    try:
        ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)     # PR_SET_TIMERSLACK = 29
    except (OSError, AttributeError):
        pass


def set_realtime_priority(priority):
    """Run the calling thread under SCHED_FIFO at ``priority`` (Linux; 0: leave it alone).

    Threads started before the call (the DDS threads) keep normal scheduling. Returns
    (the scheduling in effect as text, '' or why FIFO was refused); refused without
    CAP_SYS_NICE or an rtprio limit (``/etc/security/limits.conf``), as for ros2_control's
    controller manager.
    """
    if priority <= 0:
        return 'SCHED_OTHER', ''
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:    # PermissionError; no sched_* off Linux
        return 'SCHED_OTHER', f'{type(exc).__name__}: {exc}'
    return f'SCHED_FIFO {priority}', ''


def freeze_startup_objects():
    """Move everything allocated at start-up out of the garbage collector's view (gc.freeze).

    A node holds ~10^5 long-lived objects after its imports; every full collection walked them
    all, a pause of a large part of a control period every few hundred periods.
    Frozen, a collection only walks what the loop itself allocated since.
    """
    gc.collect()
    gc.freeze()


def make_executor(context=None):
    """The suite's LeanExecutor (nodes/executor.py), or rclpy's SingleThreadedExecutor where
    its version guard refuses the installed rclpy, or with ATTITUDE_EXECUTOR=standard.

    The guard (:func:`.executor.lean_executor_supported`): LeanExecutor reads rclpy internals,
    so it is used only on an rclpy release it was tested with; on any other this prints one
    warning on stderr saying why and returns SingleThreadedExecutor. The switch exists for
    side-by-side benchmarks (bench/bench_graph.py) and for diagnosis. ``context``: the rclpy
    context to spin in (None: the default one).
    """
    from .executor import lean_executor_supported, warn_once
    kind = os.environ.get('ATTITUDE_EXECUTOR', 'lean')
    if kind == 'standard':
        return SingleThreadedExecutor(context=context)
    if kind != 'lean':
        raise ValueError(f'environment ATTITUDE_EXECUTOR: {kind!r} is not lean or standard')
    supported, why = lean_executor_supported()
    if not supported:
        warn_once(f"LeanExecutor not used, rclpy's SingleThreadedExecutor instead: {why}")
        return SingleThreadedExecutor(context=context)
    return LeanExecutor(context=context)


def run_node(factory, args=None, name='node', *, config_errors=()):
    """Run the node built by ``factory()`` until SIGINT or SIGTERM; returns the exit code.

    0 after a signal, whenever it came (module docstring); 2 for a bad configuration (an
    exception of :data:`CONFIG_ERRORS` or of the extra types ``config_errors`` raised by
    ``factory``: one line naming it, no traceback); 1 if the node's ``shutdown()`` raised.
    An error raised by a callback propagates after the clean-up (a bug: its traceback is
    wanted).
    """
    stop = signals.install()
    tune_process_for_latency()
    if stop.is_set():
        return 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: B902 - e.g. an unreadable params file: one line, exit 2
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        return 2
    executor = node = None
    try:
        code, executor, node = _build(factory, name, stop,
                                      CONFIG_ERRORS + tuple(config_errors))
        if code is None:
            _spin(executor, node, stop)
            code = 0
    finally:
        signals.ignore()            # from here to exit no signal can cut the safe stop
        failed = _clean_up(executor, node, name)
        rclpy.try_shutdown()
    return 1 if failed and code == 0 else code


def _build(factory, name, stop, config_errors=CONFIG_ERRORS):
    """(exit code or None to spin, executor, node); checks for a signal between the steps.
    ``config_errors``: what ``factory`` raises for a bad configuration (exit code 2).
    """
    if stop.is_set():
        return 0, None, None
    try:
        executor = make_executor()
    except ValueError as exc:
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        return 2, None, None
    if stop.is_set():
        return 0, executor, None
    try:
        node = factory()
    except config_errors as exc:
        rclpy.logging.get_logger(name).fatal(f'refusing to start: {exc}')
        print(f'{name}: refusing to start: {exc}', file=sys.stderr, flush=True)
        return 2, executor, None
    if stop.is_set():
        return 0, executor, node
    freeze_startup_objects()
    return None, executor, node


def _spin(executor, node, stop):
    """Spin in slices of SPIN_SLICE_S until a signal was noted or the context went away."""
    executor.add_node(node)
    signals.add_waker(executor.wake)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
    except ExternalShutdownException:
        pass
    finally:
        signals.remove_waker(executor.wake)


def _clean_up(executor, node, name):
    """The node's ``shutdown()`` (its safe outputs, context still valid), then the executor and
    the node; True if ``shutdown()`` raised (reported in one line).
    """
    failed = False
    stop_outputs = getattr(node, 'shutdown', None) if node is not None else None
    if stop_outputs is not None:
        try:
            stop_outputs()
        except Exception as exc:  # noqa: B902 - reported, then the rest of the clean-up
            failed = True
            print(f'[ERROR] [{name}]: shutdown() failed, safe outputs not confirmed: '
                  f'{type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
    if executor is not None:
        executor.shutdown(timeout_sec=1.0)
    if node is not None:
        node.destroy_node()
    return failed
