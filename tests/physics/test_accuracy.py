"""Integrator accuracy: closed-loop runs against a tight Radau integration, and the convergence order.

The reference integrates the continuous-time model in ``ddhls_gym.physics.reference`` over each held
control interval with ``solve_ivp(method="Radau", rtol=1e-9)``; the controller samples each run's own
state every millisecond (zero-order hold). Thermal nodes are frozen (enormous heat capacity) so both
integrate exactly the same equations; the thermal step is checked separately in ``test_plant.py``.
"""

import numpy as np
import pytest

from ddhls_gym.physics import PlantParams
from ddhls_gym.studies.verify import convergence_orders, frozen_thermal, run_pair


@pytest.mark.parametrize("feed", [pytest.param(100e-9, marks=pytest.mark.slow), 1e-6,
                                  pytest.param(10e-6, marks=pytest.mark.slow)], ids=["100nm_s", "1um_s", "10um_s"])
def test_closed_loop_matches_radau_within_0p1_nm(feed):
    params = frozen_thermal(PlantParams())  # default fidelity: 8 sub-steps per 1 ms
    x_kernel, x_radau = run_pair(params, feed, duration=2.0, rtol=1e-9)
    rms_nm = float(np.sqrt(np.mean((x_kernel - x_radau) ** 2)) * 1e9)
    assert rms_nm < 0.1, f"RMS difference {rms_nm:.4f} nm at {feed} m/s"
    assert np.abs(x_kernel[-1]) > 0.1 * feed  # the table actually moved


def test_convergence_order_is_two():
    """Self-convergence against 128 sub-steps: halving the sub-step divides the error by ≈ 4."""
    errors, orders = convergence_orders(feed=1e-6, duration=0.5, substeps=(2, 4, 8))
    assert all(order > 1.7 for order in orders), (errors, orders)
