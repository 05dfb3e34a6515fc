"""Quick DDS discovery for the processes this package starts (config/fastdds_discovery.xml).

Fast DDS reads a default participant profile from the file named by
``FASTRTPS_DEFAULT_PROFILES_FILE``; the suite's profile makes participants announce themselves
every 0.25 s, so a node that joins a running graph is found within a few hundred milliseconds
instead of at the next 3 s announcement (the XML file says what was measured). A profile the
user has set is left alone, and other RMW implementations ignore the variable.
"""
import os

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PROFILE_NAME = 'fastdds_discovery.xml'


def use_quick_discovery(environ=None):
    """Point ``environ`` (default ``os.environ``) at the suite's profile unless a profile is
    set already; returns the profile file in effect (None: none, or the user's own)."""
    environ = os.environ if environ is None else environ
    if any(environ.get(v) for v in PROFILE_VARIABLES):
        return None
    from .graph import config_dir
    path = os.path.join(config_dir(), PROFILE_NAME)
    if not os.path.isfile(path):
        return None
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return path
