"""Helpers for tests on a real ROS graph: node processes and an in-test probe node.

Node processes are started with the project's interpreter (so they find the packages and the
ROS wheels) and inherit the run's isolated ROS_DOMAIN_ID (:mod:`.isolation`).
"""
import os
import signal
import subprocess
import sys
import threading
import time

from .paths import CONFIG as _CONFIG

CONFIG = str(_CONFIG)


class NodeProcess:
    """A node started as ``python -m module --ros-args ...`` in its own process."""

    def __init__(self, module, *ros_args, params_file=None, params=None, env=None):
        cmd = [sys.executable, '-m', module, '--ros-args']
        if params_file:
            cmd += ['--params-file', params_file]
        for k, v in (params or {}).items():
            cmd += ['-p', f'{k}:={v}']
        cmd += list(ros_args)
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env or dict(os.environ))
        self._out = None

    def alive(self):
        return self.proc.poll() is None

    def wait(self, timeout=20.0):
        """Wait for exit; returns (code, stdout, stderr)."""
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        self._out = (out, err)
        return self.proc.returncode, out, err

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send a signal and wait; returns (code, stdout, stderr)."""
        if self.alive():
            self.proc.send_signal(sig)
        return self.wait(timeout)


def wait_until(predicate, timeout, period=0.01, what='condition'):
    """Poll ``predicate`` until true or raise AssertionError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def wait_for(predicate, timeout_s, period_s=0.01):
    """Poll ``predicate`` until true or ``timeout_s`` passes; returns its last truth value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


class CollectingProcess:
    """A child process whose stdout and stderr threads collect while it runs (for tests that
    read the log as it happens).
    """

    def __init__(self, cmd, **popen):
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, **popen)
        self.out, self.err = [], []
        self._threads = [threading.Thread(target=self._pump, args=(stream, lines), daemon=True)
                         for stream, lines in ((self.proc.stdout, self.out),
                                               (self.proc.stderr, self.err))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _pump(stream, lines):
        for line in stream:
            lines.append(line)

    @property
    def output(self):
        """Everything the process printed so far (stdout, then stderr)."""
        return ''.join(self.out) + ''.join(self.err)

    def _join(self):
        for t in self._threads:
            t.join(2.0)

    def wait(self, timeout_s):
        """Wait for exit; returns the exit code."""
        rc = self.proc.wait(timeout_s)
        self._join()
        return rc

    def kill(self):
        """SIGKILL (a crash, as far as the node can tell)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def stop(self, timeout_s=15.0):
        """SIGINT (the clean shutdown path of main()), SIGKILL after ``timeout_s``; the exit
        code.
        """
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._join()
        return self.proc.returncode


class OutputNode(CollectingProcess):
    """A node process (``python -m module --ros-args ...``) whose output collects as it runs."""

    def __init__(self, module, *params, params_file=None, ros_args=()):
        cmd = [sys.executable, '-m', module, '--ros-args']
        if params_file:
            cmd += ['--params-file', str(params_file)]
        cmd += list(ros_args)
        for prm in params:
            cmd += ['-p', prm]
        super().__init__(cmd)


class Probe:
    """An rclpy node spun in a background thread, to publish, collect and call services."""

    def __init__(self, name='probe', namespace=None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        if not rclpy.ok():
            rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node(name, namespace=namespace) if namespace else \
            rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.received = {}
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.01)

    def collect(self, msg_type, topic, qos, keep=100000):
        """Subscribe and keep (receive_time, msg) pairs."""
        self.received[topic] = []

        def cb(msg):
            with self.lock:
                lst = self.received[topic]
                lst.append((time.monotonic(), msg))
                if len(lst) > keep:
                    del lst[0]
        self.node.create_subscription(msg_type, topic, cb, qos)

    def messages(self, topic):
        with self.lock:
            return list(self.received.get(topic, []))

    def last(self, topic):
        msgs = self.messages(topic)
        return msgs[-1][1] if msgs else None

    def call(self, srv_type, name, request, timeout=30.0):
        client = self.node.create_client(srv_type, name)
        wait_until(lambda: client.service_is_ready(), timeout, what=f'service {name}')
        fut = client.call_async(request)
        wait_until(lambda: fut.done(), timeout, what=f'response of {name}')
        return fut.result()

    def close(self):
        self._stop = True
        self.thread.join(timeout=5)
        self.executor.remove_node(self.node)
        self.node.destroy_node()


class PeerNode:
    """An rclpy node in a Context of its own, spun by a SingleThreadedExecutor in a daemon thread
    until :meth:`close`.

    For a test that plays the other end of a node under test over a real ROS graph. A subclass
    calls ``super().__init__(name, namespace)``, creates its publishers and subscriptions on
    ``self.node``, then calls :meth:`start`. Threads of its own may wait on ``self.stop_event``
    (set by :meth:`close`); a subclass that starts one joins it in its ``close()`` before
    calling ``super().close()``. The context is private, so neither ``rclpy.init()`` of the
    global context nor another peer is touched; it reads the run's ROS_DOMAIN_ID like any other.
    """

    def __init__(self, name, namespace=None, spin_timeout_s=0.05):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, namespace=namespace or None, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop_event = threading.Event()
        self._spin_timeout_s = spin_timeout_s
        self._spin_thread = None
        self._closed = False

    def start(self):
        """Start spinning (once the subscriptions exist); returns self."""
        if self._spin_thread is None:
            self._spin_thread = threading.Thread(target=self._spin_loop, daemon=True,
                                                 name=f'spin {self.node.get_name()}')
            self._spin_thread.start()
        return self

    def _stopping(self):
        return self.stop_event.is_set() or not self.context.ok()

    def _spin_loop(self):
        while not self._stopping():
            try:
                self.executor.spin_once(timeout_sec=self._spin_timeout_s)
            except Exception:  # noqa: B902 - the context may go away at teardown
                if self._stopping():
                    return
                raise          # a callback's error: let it show (threading.excepthook)

    def close(self, timeout_s=5.0):
        """Stop the spin thread, shut the executor down, destroy the node, shut the context down.

        Safe to call twice and after the context went away.
        """
        self.stop_event.set()
        if self._spin_thread is not None:
            self._spin_thread.join(timeout_s)
        if self._closed:
            return
        self._closed = True
        self.executor.shutdown(timeout_sec=timeout_s)
        try:
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)
