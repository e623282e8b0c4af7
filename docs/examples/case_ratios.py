"""Residual models (or checkpoints) on a few suite cases: each case's RMS relative to the model's base controller.

    python docs/examples/case_ratios.py MODEL_DIR... [--cases CASE...]

For every model directory (a ``best/``, ``final/`` or checkpoint directory of ``ddhls-gym train``), runs the
cases with the model and with its base controller alone (the registered base it records, designed for the
environment version's plant as ``ddhls-gym evaluate`` designs it), evaluation seed 0, and prints the RMS ratios.
A quick look at how a run's checkpoints move against their base; the benchmark's figures come from
``ddhls-gym compare``. Default cases: ``low-speed/1um_s``, ``reversal/sine_1um_0p5hz``, ``micro-step/20nm``.
"""

from __future__ import annotations

import argparse

from ddhls_gym.agents.policy import ResidualPolicy, model_env_version
from ddhls_gym.studies.evaluate import design_plant, env_id_of, evaluate_cases
from ddhls_gym.task.controllers import controller_factory
from ddhls_gym.task.tracks import base_of

CASES = ["low-speed/1um_s", "reversal/sine_1um_0p5hz", "micro-step/20nm"]


def main() -> None:
    """Print each model's RMS ratio to its base on each case."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+")
    parser.add_argument("--cases", nargs="+", default=CASES)
    args = parser.parse_args()
    bases: dict[tuple[str, int], list[float]] = {}
    print("model | " + " | ".join(args.cases))
    for path in args.models:
        version = model_env_version(path)
        env_id = env_id_of(version, residual=True)
        policy = ResidualPolicy.load(path, env_id=env_id)
        key = (base_of(policy.env_kwargs), version)
        if key not in bases:
            runs = evaluate_cases(controller_factory(key[0], design_plant(None, version)), args.cases, [0],
                                  version=version)
            bases[key] = [r.metrics["rms_error_nm"] for r in runs]
        runs = evaluate_cases(controller_factory("residual", model=path, env_id=env_id), args.cases, [0],
                              version=version)
        ratios = [r.metrics["rms_error_nm"] / b for r, b in zip(runs, bases[key], strict=True)]
        print(f"{path} ({key[0]}) | " + " | ".join(f"{q:.3f}" for q in ratios))


if __name__ == "__main__":
    main()
