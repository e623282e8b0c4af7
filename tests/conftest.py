import os
import shutil

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None, max_examples=40,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.hookimpl(trylast=True)  # after ``-m``/``-k`` have deselected
def pytest_collection_modifyitems(session, config, items):
    """Start the one-minute cold-compile probe now, if its test is selected: it compiles on the second core."""
    import tempfile

    from tests.nrt_probe import NRT_PROBE_KEY
    from tests.physics.test_lanes import start_nrt_probe

    if any(item.name == "test_a_caller_compiled_without_nrt_compiles_the_batch_step" for item in items):
        cache = tempfile.mkdtemp(prefix="ddhls-nrt-probe-")
        probe = start_nrt_probe(cache)
        config.stash[NRT_PROBE_KEY] = probe
        config.add_cleanup(lambda: shutil.rmtree(cache, ignore_errors=True))
        config.add_cleanup(probe.kill)  # a session that ends before the test leaves no compiler running
