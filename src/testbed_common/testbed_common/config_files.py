"""Where the suite's parameter and scenario files are: one answer for every node and tool.

:func:`config_dir`: ``$TESTBED_CONFIG_DIR`` if set; else the ``config/`` folder of the source
checkout this module belongs to (the virtual environment holds the packages in editable
mode); else ``share/testbed_bringup/config`` of the install tree (``ros2 run``, ``ros2
launch`` and ``colcon test`` on the lab PC: found through ``AMENT_PREFIX_PATH``).
"""
import os
import pathlib

#: The package that installs the configuration folder (share/<package>/config).
CONFIG_PACKAGE = 'testbed_bringup'


def checkout_above(path):
    """The first of ``path`` and its parents that is a checkout of this suite (it holds
    ``config/controller.yaml``, ``src/`` and ``requirements.txt``), or None.
    """
    path = pathlib.Path(path).resolve()
    for parent in [path, *path.parents]:
        if ((parent / 'config' / 'controller.yaml').is_file() and (parent / 'src').is_dir()
                and (parent / 'requirements.txt').is_file()):
            return parent
    return None


def source_root():
    """The checkout this module belongs to, or None when it runs from an install tree."""
    return checkout_above(pathlib.Path(__file__).parent)


def config_dir():
    """The configuration folder as a string (module docstring); FileNotFoundError naming every
    place it looked.
    """
    env = os.environ.get('TESTBED_CONFIG_DIR')
    if env:
        return env
    root = source_root()
    if root is not None:
        return str(root / 'config')
    looked = [f'no source checkout above {pathlib.Path(__file__).resolve().parent}']
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        cand = pathlib.Path(prefix) / 'share' / CONFIG_PACKAGE / 'config'
        if (cand / 'controller.yaml').is_file():
            return str(cand)
        looked.append(str(cand))
    raise FileNotFoundError('testbed configuration not found (set TESTBED_CONFIG_DIR, or '
                            'source the install tree): ' + '; '.join(looked))
