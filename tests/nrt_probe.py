"""The stash key of the cold-compile probe that ``tests/conftest.py`` starts early (``tests/physics/test_lanes.py``)."""

import subprocess

import pytest

NRT_PROBE_KEY = pytest.StashKey[subprocess.Popen]()
