"""The validation set of residual training: references and plants that no benchmark suite holds.

Model selection during training (sb3's ``EvalCallback``) runs on these four episodes, so the suites
stay a held-out test set. ``tests/agents/test_validation.py`` checks that none of them equals a
suite case.
"""

from __future__ import annotations

from typing import Any

__all__ = ["VALIDATION_CASES"]

#: (name, reference mapping, plant overrides, bias speed [rad/s] or None for the env's rule) of each
#: validation episode (1.5 s each). The last two run at bias speeds no suite uses (200 and 480 rpm): on
#: ``DDHLS-v2`` the bias is a task dimension.
VALIDATION_CASES: tuple[tuple[str, dict[str, Any], dict[str, Any] | None, float | None], ...] = (
    ("constant_300nm_s", {"kind": "constant", "velocity_m_s": 300e-9, "duration_s": 1.5, "ramp_s": 0.3}, None,
     None),
    ("sine_2um_0p7hz", {"kind": "sinusoid", "amplitude_m": 2e-6, "frequency_hz": 0.7, "duration_s": 1.5,
                        "ramp_s": 0.3}, None, None),
    ("staircase_30nm", {"kind": "staircase", "step_m": 30e-9, "dwell_s": 0.3, "duration_s": 1.5,
                        "rise_s": 0.05}, None, None),
    ("constant_3um_s_validation_plant", {"kind": "constant", "velocity_m_s": -3e-6, "duration_s": 1.5,
                                         "ramp_s": 0.3},
     {"screw_motor": {"cogging_amplitude_n_m": 0.009}, "nut_motor": {"cogging_amplitude_n_m": 0.009},
      "guide": {"coulomb": 6.4, "static": 8.0}}, None),
    ("constant_700nm_s_200rpm", {"kind": "constant", "velocity_m_s": 700e-9, "duration_s": 1.5, "ramp_s": 0.3},
     None, 21.0),
    ("sine_1um_1p3hz_480rpm", {"kind": "sinusoid", "amplitude_m": 1e-6, "frequency_hz": 1.3, "duration_s": 1.5,
                               "ramp_s": 0.3}, {"screw_motor": {"cogging_amplitude_n_m": 0.0}}, 50.0),
)
