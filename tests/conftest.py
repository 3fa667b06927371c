import os

import numpy as np
import pytest
import warp as wp

os.environ.setdefault("MPLBACKEND", "Agg")
wp.config.quiet = True


@pytest.fixture(scope="session")
def device():
    """Tests run on the CPU device (CI has no GPU)."""
    return wp.get_device("cpu")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
