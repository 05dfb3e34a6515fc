"""Shared pytest set-up.

Every test run gets its own ROS 2 domain and localhost-only discovery, set before any test
imports rclpy, so nodes started here (in process or as child processes, which inherit the
environment) never see another run's graph. Under pytest-xdist (``make test`` runs two
workers) each worker has a domain of its own: the run's base domain plus the worker's index.
With ``TESTBED_KEEP_DOMAIN`` set, the caller's ``ROS_DOMAIN_ID`` is kept (plus the worker's
index under xdist).

Tests that start nodes over DDS are marked ``ros`` here, by module (:data:`DDS_MODULES`), so
``make test-quick`` (``-m "not ros and not slow"``) runs the cores, protocols and validation
without a graph.

Real-time graphs run alone (:data:`REALTIME_MODULES`, :class:`MachineShare`): while a module
of the emulated hardware on pseudo-terminals runs, the other worker runs no graph and no whole
run. A lockstep graph takes every free CPU cycle by design, and the kernel's pty workers, which
carry the serial bytes and run with normal scheduling, then starve: seen under two busy loops,
the emulated Fig. 6 loop tracked to 5-7 deg instead of 0.13 deg, and a killed driver's last
bytes reached the emulated Sabertooth 1.1-2.4 s late. Two busy loops alone leave it at 0.13 deg.
``TESTBED_SHARE_LOG=FILE`` appends one line per locking module: worker, kind, when it asked,
got and released the lock, the module (to see the schedule of a run).
"""
import fcntl
import os
import pathlib
import sys
import tempfile
import uuid

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
sys.path.insert(0, str(REPO / 'test'))     # shared helpers (ros_helpers.py)

#: Modules (relative to test/) whose tests start nodes and talk over DDS.
DDS_MODULES = ('graph/', 'hil/test_emulated_', 'drivers/test_sabertooth_node.py',
               'drivers/test_sensor_link_node.py', 'estimation/test_estimator_node.py',
               'sim_node/test_plant_node.py', 'estimation/test_estimator_input_bounds.py',
               'drivers/test_driver_schemas.py', 'faults/test_shutdown.py',
               'faults/test_plant_safety.py', 'faults/test_controller_faults.py',
               'faults/test_sabertooth_safety.py', 'faults/test_param_files.py',
               'faults/test_runtime_parameters.py', 'faults/test_launch_isolation.py')
#: Whole simulated runs without a graph (minutes of simulated time each): marked ``slow``, so
#: ``make test-quick`` leaves them to ``make test``.
SLOW_TESTS = ('scenarios/test_paper_scenarios.py', 'estimation/test_mekf.py',
              'estimation/test_bad_input.py',
              'core/test_law_kernel.py::test_closed_loop_estimates_after_many_steps')
#: The longest modules first, longest first (their seconds on an idle 2-core machine in
#: brackets), so that no worker is left with one at the end.
LONG_FIRST = ('hil/test_emulated_loop.py',          # (105)
              'graph/test_closed_loop.py',          # (87-132)
              'graph/test_bag_evaluate.py',         # (73-94)
              'estimation/test_mekf.py',            # (46-53)
              'packaging/test_colcon_install.py',   # (37-54)
              'graph/test_controller_node.py',      # (32-34)
              'scenarios/test_paper_scenarios.py',  # (18-27)
              'core/test_law_kernel.py',            # (14-22)
              'graph/test_bag_round_trip.py',       # (16-20)
              'hil/test_emulated_faults.py')        # (13)
#: Modules that run a real-time graph: under xdist, exclusive of every module of HEAVY_MODULES.
REALTIME_MODULES = ('hil/test_emulated_',)
#: Graphs paced by the wall clock that use little CPU: they may run beside a real-time module.
PACED_MODULES = ('drivers/test_sabertooth_node.py', 'drivers/test_sensor_link_node.py',
                 'graph/test_executor.py', 'graph/test_conversions.py',
                 'estimation/test_estimator_node.py', 'graph/test_controller_node.py',
                 'faults/test_controller_faults.py', 'faults/test_plant_safety.py',
                 'faults/test_sabertooth_safety.py', 'faults/test_runtime_parameters.py',
                 'faults/test_shutdown.py')
#: Modules that load the machine (lockstep graphs, whole runs, builds, lint): they share it
#: with each other, not with a real-time module.
HEAVY_MODULES = (DDS_MODULES + tuple(t.split('::')[0] for t in SLOW_TESTS)
                 + ('packaging/', 'test_lint.py'))
WORKERS = 2            # domains reserved per run: workers gw0, gw1 (make test: -n 2)
RUNS = 48              # runs slots: domains 1..96 (Linux: ids up to 101 stay clear of the
#                        ephemeral ports; 97..101 are left for runs that set their own)


def run_domain(run_id, worker_index):
    """ROS_DOMAIN_ID of one worker of one test run: distinct for the workers of a run, spread
    over RUNS slots between runs (two runs at once share a domain with probability 1/RUNS)."""
    return 1 + WORKERS * (run_id % RUNS) + worker_index % WORKERS


def _set_domain():
    worker = os.environ.get('PYTEST_XDIST_WORKER')            # 'gw0', 'gw1', ...
    if worker:
        run_id = uuid.UUID(os.environ['PYTEST_XDIST_TESTRUNUID']).int
        index = int(worker[2:])
        if index >= WORKERS:
            raise RuntimeError(f'at most {WORKERS} xdist workers (each needs a ROS domain)')
    else:
        run_id, index = os.getpid(), 0
    os.environ['ROS_DOMAIN_ID'] = str(run_domain(run_id, index))


if 'TESTBED_KEEP_DOMAIN' not in os.environ:
    _set_domain()
elif os.environ.get('PYTEST_XDIST_WORKER'):      # the caller's domain, one more per worker
    os.environ['ROS_DOMAIN_ID'] = str(int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
                                      + int(os.environ['PYTEST_XDIST_WORKER'][2:]))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# participants announce themselves every 0.25 s (config/fastdds_discovery.xml), as in the main
# job: a node started by a test is found in well under a second, not at the next 3 s announcement
from testbed_bringup.dds_discovery import use_quick_discovery  # noqa: E402
use_quick_discovery()
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')


def _relative(item):
    return pathlib.Path(str(item.fspath)).resolve().relative_to(REPO / 'test').as_posix()


def pytest_collection_modifyitems(config, items):
    """Mark the DDS tests ``ros`` and the whole runs ``slow``; order the modules for two
    workers (``make test`` keeps this order: ``--no-loadscope-reorder``). xdist hands each
    worker two modules at the start, then one whenever it needs one: the real-time modules
    come first, each followed by a paced or light one, so one worker runs them back to back
    while the other runs the paced and light modules (a heavy one would wait for them:
    :class:`MachineShare`);
    then the heavy modules, the longest first, so that no worker is left with one at the end.
    """
    for item in items:
        rel = _relative(item)
        if rel.startswith(DDS_MODULES):
            item.add_marker(pytest.mark.ros)
        if f'{rel}::{item.name}'.startswith(SLOW_TESTS):
            item.add_marker(pytest.mark.slow)
    modules = list(dict.fromkeys(_relative(item) for item in items))

    def long_rank(rel):
        return next((i for i, p in enumerate(LONG_FIRST) if rel.startswith(p)), len(LONG_FIRST))
    realtime = sorted((m for m in modules if _module_kind(m) == 'exclusive'), key=long_rank)
    beside = (sorted((m for m in modules if _module_kind(m) == 'paced'), key=long_rank)
              + [m for m in modules if _module_kind(m) is None])
    heavy = sorted((m for m in modules if _module_kind(m) == 'shared'), key=long_rank)
    order = []
    for i, m in enumerate(realtime):
        order += [m] + beside[i:i + 1]
    order += beside[len(realtime):] + heavy
    rank = {m: i for i, m in enumerate(order)}
    items.sort(key=lambda item: rank[_relative(item)])      # stable: file order within


class MachineShare:
    """A readers-writer lock between the xdist workers of one run (flock on two files in a
    directory of the run): :meth:`exclusive` for a real-time module, :meth:`shared` for a heavy
    one. A waiting exclusive holder takes the gate first, so no new shared holder gets past it
    (no starvation of the real-time modules)."""

    def __init__(self, directory):
        os.makedirs(directory, exist_ok=True)
        self._gate = open(os.path.join(directory, 'gate'), 'a+')
        self._share = open(os.path.join(directory, 'share'), 'a+')

    def exclusive(self):
        fcntl.flock(self._gate, fcntl.LOCK_EX)
        fcntl.flock(self._share, fcntl.LOCK_EX)

    def shared(self):
        fcntl.flock(self._gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(self._share, fcntl.LOCK_SH)
        finally:
            fcntl.flock(self._gate, fcntl.LOCK_UN)

    def release(self):
        fcntl.flock(self._share, fcntl.LOCK_UN)
        fcntl.flock(self._gate, fcntl.LOCK_UN)


_share = None


def _machine_share():
    global _share
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID')
    if run and _share is None:
        _share = MachineShare(os.path.join(tempfile.gettempdir(), f'testbed_pytest_{run}'))
    return _share


def _module_kind(rel):
    """'exclusive' (real-time), 'shared' (heavy), 'paced' or None (light: a core or a protocol)
    """
    if rel.startswith(REALTIME_MODULES):
        return 'exclusive'
    if rel.startswith(PACED_MODULES):
        return 'paced'
    return 'shared' if rel.startswith(HEAVY_MODULES) else None


@pytest.fixture(scope='module', autouse=True)
def _share_the_machine(request):
    """Real-time modules alone, heavy ones together (module docstring); nothing without xdist."""
    share = _machine_share()
    kind = _module_kind(pathlib.Path(str(request.fspath)).resolve()
                        .relative_to(REPO / 'test').as_posix())
    if share is None or kind not in ('exclusive', 'shared'):
        yield
        return
    import time
    t0 = time.time()
    getattr(share, kind)()
    t1 = time.time()
    try:
        yield
    finally:
        share.release()
        if os.environ.get('TESTBED_SHARE_LOG'):
            with open(os.environ['TESTBED_SHARE_LOG'], 'a') as f:
                f.write(f"{os.environ.get('PYTEST_XDIST_WORKER')} {kind} {t0:.1f} {t1:.1f} "
                        f'{time.time():.1f} {request.fspath}\n')


def pytest_sessionfinish(session):
    """A worker removes the run's lock files (the other's open ones stay valid until closed)."""
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID')
    if run:
        import shutil
        shutil.rmtree(os.path.join(tempfile.gettempdir(), f'testbed_pytest_{run}'),
                      ignore_errors=True)
