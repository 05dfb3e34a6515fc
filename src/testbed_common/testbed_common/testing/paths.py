"""The configuration folders the tests read.

The node and tool code finds them with :func:`testbed_common.config_files.config_dir` (the
checkout this module belongs to, else the install tree of ``testbed_bringup``). A test runs
in one more setting: ``colcon test`` on the lab PC runs each package's tests in its source
folder with only that package's dependencies installed, and testbed_common imported from the
install tree. So the tests look, after ``$TESTBED_CONFIG_DIR`` and the checkout of this module,
in the checkout that holds the working directory, and only then in the install tree.
"""
import os
import pathlib

from testbed_common import config_files


def _config():
    if os.environ.get('TESTBED_CONFIG_DIR'):
        return pathlib.Path(os.environ['TESTBED_CONFIG_DIR'])
    root = config_files.source_root() or config_files.checkout_above(pathlib.Path.cwd())
    if root is not None:
        return root / 'config'
    return pathlib.Path(config_files.config_dir())


#: The checkout's root, or None in an install tree without one (tests of docs and tools need
#: it).
REPO = config_files.source_root() or config_files.checkout_above(pathlib.Path.cwd())
#: The configuration folder.
CONFIG = _config()
#: The simulated paper scenarios (``config/scenarios``).
SCENARIOS = CONFIG / 'scenarios'
