"""Fixtures for the estimation tests; puts this folder on sys.path for ``estimation_sim``."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from estimation_sim import simulate  # noqa: E402


@pytest.fixture(scope='session')
def fig6_data():
    """100 s of the Fig. 6 manoeuvre at 200 Hz (mag at its 75 Hz output rate), seed 1."""
    return simulate(rate_Hz=200.0, duration_s=100.0, seed=1)
