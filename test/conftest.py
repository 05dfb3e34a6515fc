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
"""
import os
import pathlib
import sys
import uuid

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
sys.path.insert(0, str(REPO / 'test'))     # shared helpers (ros_helpers.py)

#: Modules (relative to test/) whose tests start nodes and talk over DDS.
DDS_MODULES = ('graph/', 'hil/test_emulated_', 'drivers/test_sabertooth_node.py',
               'drivers/test_sensor_link_node.py', 'estimation/test_estimator_node.py',
               'sim_node/test_plant_node.py')
#: Whole simulated runs without a graph (minutes of simulated time each): marked ``slow``, so
#: ``make test-quick`` leaves them to ``make test``.
SLOW_TESTS = ('scenarios/test_paper_scenarios.py', 'estimation/test_mekf.py',
              'estimation/test_bad_input.py',
              'core/test_law_kernel.py::test_closed_loop_estimates_after_many_steps')
#: The longest tests, started first so that no worker is left with one at the end.
LONG_FIRST = ('hil/test_emulated_loop.py', 'graph/test_closed_loop.py',
              'packaging/test_colcon_install.py', 'hil/test_emulated_faults.py',
              'graph/test_bag_round_trip.py', 'graph/test_bag_evaluate.py')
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
    """Mark the DDS tests ``ros``; put the longest modules first (stable order otherwise)."""
    import pytest
    for item in items:
        rel = _relative(item)
        if rel.startswith(DDS_MODULES):
            item.add_marker(pytest.mark.ros)
        if f'{rel}::{item.name}'.startswith(SLOW_TESTS):
            item.add_marker(pytest.mark.slow)

    def rank(item):
        rel = _relative(item)
        return next((i for i, p in enumerate(LONG_FIRST) if rel.startswith(p)), len(LONG_FIRST))
    items.sort(key=rank)            # sort is stable: file order within each rank
