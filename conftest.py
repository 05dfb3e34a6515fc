"""The checkout's pytest set-up (``make test``: every package's ``src/<pkg>/test`` and the
cross-package tests of ``test/``).

Every test run gets its own ROS 2 domain and localhost-only discovery
(:mod:`testbed_common.testing.isolation`, imported first; each package's ``conftest.py``
imports it too, so ``colcon test`` runs isolated as well).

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
import tempfile

import pytest

REPO = pathlib.Path(__file__).resolve().parent
import testbed_common.testing.isolation  # noqa: E402,F401 (the run's own ROS domain, first)

T = 'test/'                                  # the cross-package tests
AC, SP, TD, TB, TC = (f'src/{p}/test/' for p in ('attitude_control', 'sim_plant',
                                                 'testbed_drivers', 'testbed_bringup',
                                                 'testbed_common'))
#: Modules (relative to the checkout) whose tests start nodes and talk over DDS.
DDS_MODULES = (TC + 'test_executor.py', AC + 'test_controller_node.py',
               AC + 'estimation/test_estimator_node.py',
               AC + 'estimation/test_estimator_input_bounds.py',
               SP + 'test_plant_node.py',
               TD + 'test_sabertooth_node.py', TD + 'test_sensor_link_node.py',
               TD + 'test_driver_schemas.py',
               TB + 'hil/test_emulated_', TB + 'test_back_pressure.py',
               TB + 'test_bag_evaluate.py', TB + 'test_bag_replay.py',
               TB + 'test_bag_round_trip.py', TB + 'test_closed_loop.py',
               TB + 'test_conversions.py',
               T + 'faults/test_shutdown.py', T + 'faults/test_plant_safety.py',
               T + 'faults/test_controller_faults.py', T + 'faults/test_sabertooth_safety.py',
               T + 'faults/test_param_files.py', T + 'faults/test_runtime_parameters.py',
               T + 'faults/test_launch_isolation.py')
#: Whole simulated runs without a graph (minutes of simulated time each): marked ``slow``, so
#: ``make test-quick`` leaves them to ``make test``.
SLOW_TESTS = (TB + 'test_paper_scenarios.py', AC + 'estimation/test_mekf.py',
              AC + 'estimation/test_bad_input.py',
              AC + 'test_law_kernel.py::test_closed_loop_estimates_after_many_steps')
#: The longest modules first, longest first (their seconds on an idle 2-core machine in
#: brackets), so that no worker is left with one at the end.
LONG_FIRST = (TB + 'hil/test_emulated_loop.py',          # (105)
              TB + 'test_closed_loop.py',                # (87-132)
              TB + 'test_bag_evaluate.py',               # (73-94)
              AC + 'estimation/test_mekf.py',            # (46-53)
              T + 'packaging/test_colcon_install.py',    # (37-54)
              AC + 'test_controller_node.py',            # (32-34)
              TB + 'test_paper_scenarios.py',            # (18-27)
              AC + 'test_law_kernel.py',                 # (14-22)
              TB + 'test_bag_round_trip.py',             # (16-20)
              TB + 'hil/test_emulated_faults.py')        # (13)
#: Modules that run a real-time graph: under xdist, exclusive of every module of HEAVY_MODULES.
REALTIME_MODULES = (TB + 'hil/test_emulated_',)
#: Graphs paced by the wall clock that use little CPU: they may run beside a real-time module.
PACED_MODULES = (TD + 'test_sabertooth_node.py', TD + 'test_sensor_link_node.py',
                 TC + 'test_executor.py', TB + 'test_conversions.py',
                 AC + 'estimation/test_estimator_node.py', AC + 'test_controller_node.py',
                 T + 'faults/test_controller_faults.py', T + 'faults/test_plant_safety.py',
                 T + 'faults/test_sabertooth_safety.py', T + 'faults/test_runtime_parameters.py',
                 T + 'faults/test_shutdown.py')
#: Modules that load the machine (lockstep graphs, whole runs, builds, lint): they share it
#: with each other, not with a real-time module.
HEAVY_MODULES = (DDS_MODULES + tuple(t.split('::')[0] for t in SLOW_TESTS)
                 + (T + 'packaging/', T + 'test_lint.py'))


def _relative(item):
    return pathlib.Path(str(item.fspath)).resolve().relative_to(REPO).as_posix()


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
    (no starvation of the real-time modules).
    """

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
    """'exclusive' (real-time), 'shared' (heavy), 'paced' or None (light: a core, a protocol)."""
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
                        .relative_to(REPO).as_posix())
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
