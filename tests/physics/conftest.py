import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _raise_on_float_errors():
    """Silent overflow, division by zero or invalid operations in numpy code become test failures."""
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        yield
