"""Run a driver node until SIGINT/SIGTERM and stop it safely, whatever signals follow.

This module is light (rclpy is imported inside :func:`run_driver`), so the console-script
entry points of :mod:`.entry` can install its handlers before any heavy import. The signal
handling is testbed_common's (:mod:`testbed_common.nodes.signals`, shared with
attitude_control's runner):

* :func:`record_signals` installs Python handlers for SIGINT and SIGTERM that only note the
  first signal and wake the executor (``executor.wake``: its guard condition); every later
  one does nothing until the process exits (a second Ctrl-C, or the SIGINT and SIGTERM that
  ``ros2 launch`` sends after the terminal's, cannot cut the zero-voltage step);
* ``rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)``: rclpy installs no
  handler of its own, so the context stays valid until the safe stop is done (rclpy's handler
  shut it down at once: a Ctrl-C during construction gave an RCLError traceback);
* the node spins in slices of :data:`SPIN_SLICE_S` (Python runs a handler only between
  bytecodes, not while the main thread is blocked in a wait) until a signal was noted; then
  ``safe_stop(node)`` (the Sabertooth driver: 0 V on every channel, then close the port),
  ``executor.shutdown()``, ``destroy_node()``, ``rclpy.try_shutdown()``;
* a signal noted during imports, init or construction skips what is left of the start-up:
  exit code 0 and no traceback at any moment.

Nothing raises on a signal, so no KeyboardInterrupt can surface inside the message conversion
of ``take_message`` (pybind11's ``RuntimeError: Unable to convert call argument '0'`` while
the context is still ok; seen under load in CI, ros/joint_state_publisher#117).
"""
import importlib
import sys

from testbed_common.nodes import signals

#: Longest wait of one executor slice, s: the latest a signal that arrives while the executor
#: waits is noticed (the Sabertooth driver's 100 Hz stream timer wakes it sooner anyway).
SPIN_SLICE_S = 0.05


def record_signals():
    """Install the note-only SIGINT/SIGTERM handlers (testbed_common.nodes.signals)."""
    signals.install()


def ignore_signals():
    """SIGINT and SIGTERM do nothing from now until the process exits."""
    signals.ignore()


def signalled():
    """True once SIGINT or SIGTERM has arrived (and its handler ran)."""
    return signals.signalled()


def run_main(module, attr='main'):
    """Console-script helper: install the handlers, import ``module`` (the heavy part) and
    return ``module.attr()``, or 0 if a signal arrived during the imports."""
    record_signals()
    mod = importlib.import_module(module)
    record_signals()             # again: in case an import replaced a handler
    if signalled():
        return 0
    return getattr(mod, attr)()


def spin_until_signal(node, executor=None):
    """Spin ``node`` in slices until a signal was noted or the context went away."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    executor = executor or SingleThreadedExecutor()
    executor.add_node(node)
    signals.add_waker(executor.wake)
    try:
        while not signalled() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
    except ExternalShutdownException:
        pass
    finally:
        signals.remove_waker(executor.wake)
    return executor


def run_driver(factory, args=None, *, name, config_errors=(Exception,), config_code=2,
               config_prefix='bad configuration: ', executor=None, safe_stop=None):
    """Run the node built by ``factory()`` until SIGINT or SIGTERM; returns the exit code.

    ``config_errors`` raised by ``factory`` are a bad configuration: one fatal log line
    ``config_prefix + str(error)`` and exit code ``config_code``. ``executor``: a callable
    that makes the executor (default rclpy's SingleThreadedExecutor). ``safe_stop(node)``
    runs first in the clean-up, with the context still valid and every further signal
    ignored; if it raises, the error is reported in one line and the exit code is 1 (safe
    outputs not confirmed). 0 after a signal, whenever it came. An error raised by a
    callback propagates after the clean-up (a bug: its traceback is wanted).
    """
    record_signals()
    if signalled():
        return 0
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: B902 - e.g. an unreadable params file: one line
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        return config_code
    node = ex = None
    code = None
    failed = False
    try:
        if not signalled():
            try:
                node = factory()
            except config_errors as exc:
                rclpy.logging.get_logger(name).fatal(f'{config_prefix}{exc}')
                code = config_code
        if code is None and node is not None and not signalled():
            ex = (executor or SingleThreadedExecutor)()
            spin_until_signal(node, ex)
    finally:
        ignore_signals()            # from here to exit no signal can cut the safe stop
        if node is not None and safe_stop is not None:
            try:
                safe_stop(node)
            except Exception as exc:  # noqa: B902 - reported, then the rest of the clean-up
                failed = True
                print(f'[ERROR] [{name}]: safe stop failed, outputs not confirmed at 0: '
                      f'{type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        if ex is not None:
            ex.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code is not None:
        return code
    return 1 if failed else 0
