"""Quick DDS discovery for the processes this package starts (config/fastdds_discovery.xml).

Fast DDS reads a default participant profile from the file named by
``FASTRTPS_DEFAULT_PROFILES_FILE``; the suite's profile makes participants announce themselves
every 0.25 s, so a node that joins a running graph is found within a few hundred milliseconds
instead of at the next 3 s announcement (the XML file says why). A profile the
user has set is left alone, and other RMW implementations ignore the variable.
"""
import os

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PROFILE_NAME = 'fastdds_discovery.xml'


def use_quick_discovery(environ=None, config=None):
    """Point ``environ`` (default ``os.environ``) at the suite's profile unless a profile is
    set already; returns the profile file in effect (None: none, or the user's own).
    ``config``: the configuration folder (default :func:`~.config_files.config_dir`).
    """
    environ = os.environ if environ is None else environ
    if any(environ.get(v) for v in PROFILE_VARIABLES):
        return None
    if config is None:
        from .config_files import config_dir
        config = config_dir()
    path = os.path.join(config, PROFILE_NAME)
    if not os.path.isfile(path):
        return None
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return path
