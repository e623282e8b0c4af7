"""Residual models on the validation set: each episode's RMS relative to the model's base controller.

    python docs/examples/validation_ratios.py agents/pretrained/ppo_seed* [more model directories]

For every model directory, runs the six validation episodes (``ddhls_gym.agents.validation``: no
benchmark suite holds them) with the model and with its base controller alone (AACA or AACA+CC,
designed for the episode's plant as ``ddhls-gym evaluate`` designs it), and prints the RMS ratios.
Then, per training configuration (the config's ``name``: ``ppo``, ``sac``, ``ppo_cc``, ...; a
model's folder of runs is added, ``pretrained`` for the shipped ones, so that two sets of runs can be
told apart), the IQM, the
geometric mean, the mean and the worst of all ratios over models × episodes. This is how the residual
configurations are chosen: on the validation set, by the IQM of the ratio to the base, the
benchmark's own statistic (``docs/benchmark.md``). For every pair of configurations it then prints the
difference of their IQMs with a 95 % bootstrap interval over their models. A few seconds per model (4 s for
one, with the base runs).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import stats

from ddhls_gym.agents.validation import VALIDATION_CASES
from ddhls_gym.studies.evaluate import design_plant, env_id_of, run_case
from ddhls_gym.task.controllers import controller_factory, make_controller

RESIDUAL_ENV = env_id_of(2, residual=True)


def base_rms(kind: str) -> np.ndarray:
    """The base controller's RMS [nm] on each validation episode."""
    out = []
    for _, reference, plant, bias in VALIDATION_CASES:
        kwargs = {} if bias is None else {"bias_rad_s": bias}
        run = run_case(make_controller(kind, design_plant(plant)), reference=reference, plant=plant,
                       env_kwargs=kwargs, env_id="ddhls_gym/DDHLS-v2")
        out.append(run.metrics["rms_error_nm"])
    return np.array(out)


def model_ratios(path: Path, bases: dict[str, np.ndarray]) -> tuple[str, np.ndarray]:
    """The model's configuration label and its RMS / base RMS on each validation episode."""
    policy = controller_factory("residual", model=path, env_id=RESIDUAL_ENV)()
    base = "aaca-cc" if policy.env_kwargs.get("aaca_gains", {}).get("cogging_compensation") else "aaca"
    rms = []
    for _, reference, plant, bias in VALIDATION_CASES:
        kwargs = dict(policy.env_kwargs, **({} if bias is None else {"bias_rad_s": bias}))
        rms.append(run_case(policy, reference=reference, plant=plant, env_kwargs=kwargs,
                            env_id=RESIDUAL_ENV).metrics["rms_error_nm"])
    if base not in bases:
        bases[base] = base_rms(base)
    run_dir = path.parent if path.name == "best" else path  # a training output's best/ or a shipped model
    return f"{policy.group} ({run_dir.parent.name})", np.array(rms) / bases[base]


def main(paths: list[str]) -> None:
    """Print each model's ratios, then each configuration's statistics."""
    bases: dict[str, np.ndarray] = {}
    groups: dict[str, list[np.ndarray]] = {}
    print(f"validation episodes: {[name for name, *_ in VALIDATION_CASES]}")
    for path in map(Path, paths):
        label, ratio = model_ratios(path, bases)
        groups.setdefault(label, []).append(ratio)
        print(f"{path!s:45s} {label:28s} RMS / base: {' '.join(f'{q:.2f}' for q in ratio)}")
    print(f"\n{'configuration':28s} {'models':>6s} {'IQM':>6s} {'geo':>6s} {'mean':>6s} {'worst':>6s}")
    for label, ratios in groups.items():
        r = np.concatenate(ratios)
        print(f"{label:28s} {len(ratios):>6d} {stats.trim_mean(r, 0.25):>6.3f} {np.exp(np.log(r).mean()):>6.3f} "
              f"{r.mean():>6.3f} {r.max():>6.2f}")
    labels = list(groups)
    for i, first in enumerate(labels):
        for second in labels[i + 1:]:
            diff = _iqm(np.array(groups[second])) - _iqm(np.array(groups[first]))
            if min(len(groups[first]), len(groups[second])) < 2:  # a bootstrap over models needs two of each
                print(f"IQM({second}) - IQM({first}) = {diff:+.3f} (no interval: fewer than two models)")
                continue
            low, high = iqm_difference_ci(np.array(groups[first]), np.array(groups[second]))
            print(f"IQM({second}) - IQM({first}) = {diff:+.3f}, 95 % CI [{low:+.3f}, {high:+.3f}]")


def _iqm(ratios: np.ndarray) -> float:
    return float(stats.trim_mean(np.ravel(ratios), 0.25))


def iqm_difference_ci(first: np.ndarray, second: np.ndarray) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of IQM(second) − IQM(first), resampling each one's models.

    ``first`` and ``second`` are (models × episodes) ratio arrays; each resample draws models with
    replacement within each configuration (``scipy.stats.bootstrap``, 5 000 resamples, seed 0).
    """
    models = (np.arange(len(first)), np.arange(len(second)))  # resample the models, each a row of ratios
    res = stats.bootstrap(models, lambda a, b: _iqm(second[b]) - _iqm(first[a]), vectorized=False, paired=False,
                          n_resamples=5000, method="percentile", random_state=0)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


if __name__ == "__main__":
    main(sys.argv[1:])
