"""RMS tracking error of AACA, AACA+CC and residual models on the validation set (no suite case).

The validation references of ``agents/validation.py`` are 1.5 s long, which leaves 1 s after the
0.5 s settling window. Here they run for 3 s, so the RMS covers 2.5 s. Model selection between
training configurations uses this, never the suites.

Run: python docs/examples/validation_rms.py [MODEL_DIR ...]
"""

import sys

import numpy as np

from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.agents.validation import VALIDATION_CASES
from ddhls_gym.baselines.aaca import AACAController, AACAGains
from ddhls_gym.studies.evaluate import run_case


def validation_rms(make, env_id="ddhls_gym/DDHLS-v1", env_kwargs=None) -> np.ndarray:
    """RMS [nm] of a fresh controller from ``make()`` on each validation case."""
    return np.array([run_case(make(), reference={**ref, "duration_s": 3.0}, plant=plant, env_id=env_id,
                              env_kwargs=env_kwargs).metrics["rms_error_nm"]
                     for _, ref, plant, _ in VALIDATION_CASES[:4]])


print("cases:", ", ".join(case[0] for case in VALIDATION_CASES[:4]))
print("AACA    ", validation_rms(AACAController).round(3))
print("AACA+CC ", validation_rms(lambda: AACAController(gains=AACAGains(cogging_compensation=True))).round(3))
for path in sys.argv[1:]:
    policy = ResidualPolicy.load(path)
    print(path, validation_rms(lambda policy=policy: policy, "ddhls_gym/DDHLSResidual-v1", policy.env_kwargs).round(3))
