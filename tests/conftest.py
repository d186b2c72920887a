import os

import numpy as np
import pytest


def pytest_report_header(config):
    return f"npml test seed: {os.environ.get('NPML_TEST_SEED', '0')}"


@pytest.fixture
def global_random_seed():
    """Seed for tests that must pass for any seed (set NPML_TEST_SEED to vary it)."""
    return int(os.environ.get("NPML_TEST_SEED", "0"))


@pytest.fixture
def rng(global_random_seed):
    return np.random.default_rng(global_random_seed)
