"""Every test run in a ROS 2 domain of its own, with localhost-only discovery.

Importing this module (each package's ``conftest.py`` and the checkout's root
``conftest.py`` do, before any test imports rclpy) sets ``ROS_DOMAIN_ID`` and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in this process's environment, so nodes started
by the tests (in process or as child processes, which inherit the environment) never see
another run's graph. Under pytest-xdist (``make test`` runs two workers) each worker has a
domain of its own: the run's base domain plus the worker's index. With
``TESTBED_KEEP_DOMAIN`` set, the caller's ``ROS_DOMAIN_ID`` is kept (plus the worker's index
under xdist). A module is imported once per process, so this runs once per test process.
"""
import os
import uuid

WORKERS = 2            # domains reserved per run: workers gw0, gw1 (make test: -n 2)
RUNS = 48              # run slots: domains 1..96 (Linux: ids up to 101 stay clear of the
#                        ephemeral ports; 97..101 are left for runs that set their own)


def run_domain(run_id, worker_index):
    """ROS_DOMAIN_ID of one worker of one test run: distinct for the workers of a run, spread
    over RUNS slots between runs (two runs at once share a domain with probability 1/RUNS).
    """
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


def isolate():
    """Set the domain and the discovery range (module docstring)."""
    if 'TESTBED_KEEP_DOMAIN' not in os.environ:
        _set_domain()
    elif os.environ.get('PYTEST_XDIST_WORKER'):      # the caller's domain, one more per worker
        os.environ['ROS_DOMAIN_ID'] = str(int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
                                          + int(os.environ['PYTEST_XDIST_WORKER'][2:]))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # participants announce themselves every 0.25 s (config/fastdds_discovery.xml), as in the
    # main job: a node started by a test is found in well under a second, not at the next 3 s
    # announcement
    from testbed_common.dds_discovery import use_quick_discovery
    from testbed_common.testing.paths import CONFIG
    use_quick_discovery(config=str(CONFIG))
    os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')


isolate()
