"""rl-zoo3 hyperparameter files generated from the project's training configurations.

``python -m rl_zoo3.train --conf-file FILE`` reads a YAML file keyed by environment ID whose entry
holds ``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs`` (Python source), ``normalize``,
``env_kwargs``, the algorithm's constructor arguments and a few zoo keys (``noise_type``,
``noise_std``, ``callback``). :func:`zoo_hyperparams` maps a :class:`~ddhls_gym.agents.config.TrainConfig`
(``agents/configs/<algo>.yaml``, the single source of the settings) onto that entry, and
:func:`render_zoo_file` writes it with comments saying what the zoo runs differently from
``ddhls-gym train``. The generated files ship in ``agents/configs/zoo/<algo>.yml``; the tests check
that they equal what this module generates.

The two residual-learning departures from sb3's defaults (:mod:`ddhls_gym.agents.algorithms`) have
no zoo key; the zoo's extension points carry them instead:

- the zero-initialised last layer: the policy classes :class:`ResidualPPOPolicy`,
  :class:`ResidualSACPolicy` and :class:`ResidualTD3Policy` (sb3's ``MlpPolicy`` of each algorithm
  with :func:`~ddhls_gym.agents.algorithms.zero_last_layer` applied when the networks are built),
  named by their import path under ``policy``;
- SAC and TD3 without a uniform random warm-up: the zoo constructs sb3's ``SAC``/``TD3``, and the
  callback :class:`PolicyWarmup` (under ``callback``) makes the model a
  :class:`~ddhls_gym.agents.algorithms.ResidualSAC`/:class:`~ddhls_gym.agents.algorithms.ResidualTD3`
  before its first step.

Run: ``python -m ddhls_gym.agents.zoo`` rewrites the shipped files; ``--check`` only compares them;
``--path ppo`` prints where the installed PPO file is (for ``--conf-file``);
``--config agents/configs/ppo_cc.yaml --out ppo_cc.yml`` converts any project configuration.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import textwrap
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy

from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES, ResidualSAC, ResidualTD3, zero_last_layer
from ddhls_gym.agents.config import ALGOS, TrainConfig, load_config
from ddhls_gym.atomic import write_text

__all__ = ["N_TIMESTEPS", "POLICIES", "PolicyWarmup", "ResidualPPOPolicy", "ResidualSACPolicy", "ResidualTD3Policy",
           "check_zoo_files", "main", "render_zoo_file", "write_zoo_files", "zoo_config_path",
           "zoo_eval_env_kwargs", "zoo_hyperparams", "zoo_train_command"]

_MODULE = "ddhls_gym.agents.zoo"  # the import path the zoo resolves (this module's __name__ is __main__ under -m)

#: The training budget written as ``n_timesteps``: the step counts of the shipped policies
#: (docs/benchmark.md, "Reproducing the shipped policies"); TD3, which ships no policy, gets SAC's.
N_TIMESTEPS: dict[str, int] = {"ppo": 400_000, "sac": 100_000, "td3": 100_000}

#: The zoo's ``policy`` per algorithm: the import paths of this module's policy classes.
POLICIES: dict[str, str] = {"ppo": f"{_MODULE}.ResidualPPOPolicy", "sac": f"{_MODULE}.ResidualSACPolicy",
                            "td3": f"{_MODULE}.ResidualTD3Policy"}

_WARMUP = f"{_MODULE}.PolicyWarmup"
#: Project activation names -> the ``torch.nn`` classes the zoo evaluates ``policy_kwargs`` with (``nn.<name>``).
_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU"}


class ResidualPPOPolicy(ActorCriticPolicy):
    """PPO's ``MlpPolicy`` with the action layer zero-initialised (the untrained policy outputs a zero residual)."""

    def _build(self, lr_schedule: Any) -> None:
        """Build the networks (sb3's orthogonal initialisation), then zero ``action_net``."""
        super()._build(lr_schedule)
        zero_last_layer(SimpleNamespace(policy=self), "ppo")


class ResidualSACPolicy(SACPolicy):
    """SAC's ``MlpPolicy`` with the mean layer zero-initialised and a state-independent initial σ.

    Parameters
    ----------
    *args, **kwargs
        Those of sb3's ``SACPolicy``.
    log_std_init : float, optional
        Initial ``log σ`` of every action dimension: the ``log_std`` layer starts with zero weights
        and this bias, as ``ddhls-gym train`` sets it (sb3 itself reads ``log_std_init`` only with
        gSDE). ``None`` keeps sb3's initialisation of that layer.
    """

    def __init__(self, *args: Any, log_std_init: float | None = None, **kwargs: Any) -> None:
        self._initial_log_std = log_std_init  # read by _build, which sb3's __init__ calls
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        """Build actor and critics, then zero the actor's mean layer and set its ``log_std`` layer."""
        super()._build(lr_schedule)
        zero_last_layer(SimpleNamespace(actor=self.actor), "sac", self._initial_log_std)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["log_std_init"] = self._initial_log_std
        return data


class ResidualTD3Policy(TD3Policy):
    """TD3's ``MlpPolicy`` with the actor's last layer zero-initialised (and the target actor equal to it)."""

    def _build(self, lr_schedule: Any) -> None:
        """Build actor, target actor and critics, then zero the actor's last layer and copy it to the target."""
        super()._build(lr_schedule)
        zero_last_layer(SimpleNamespace(actor=self.actor, actor_target=self.actor_target), "td3")


class PolicyWarmup(BaseCallback):
    """SAC/TD3 warm-up actions from the policy, not uniform draws, as in ``ddhls-gym train``.

    At the start of training an sb3 ``SAC`` or ``TD3`` model's class becomes the project's subclass
    (:class:`~ddhls_gym.agents.algorithms.ResidualSAC`, :class:`~ddhls_gym.agents.algorithms.ResidualTD3`),
    whose one override makes the policy act until ``learning_starts`` too. Neither subclass adds state, so a
    model saved afterwards loads with ``SAC.load``/``TD3.load``. Other algorithms are left as they are.
    """

    def _on_training_start(self) -> None:
        from stable_baselines3 import SAC, TD3

        residual = {SAC: ResidualSAC, TD3: ResidualTD3}.get(type(self.model))
        if residual is not None:
            self.model.__class__ = residual

    def _on_step(self) -> bool:
        return True


def _policy_kwargs_source(policy_kwargs: dict[str, Any]) -> str:
    """``policy_kwargs`` as the Python expression the zoo evaluates (``nn`` is ``torch.nn`` there)."""
    parts = [f"{key}=nn.{_ACTIVATIONS[value]}" if key == "activation_fn" else f"{key}={value!r}"
             for key, value in policy_kwargs.items()]
    return f"dict({', '.join(parts)})"


def zoo_hyperparams(config: TrainConfig, n_timesteps: int | None = None) -> dict[str, Any]:
    """The rl-zoo3 hyperparameters (the entry under the env ID) of a project configuration.

    Parameters
    ----------
    config : TrainConfig
        A validated project configuration (:func:`~ddhls_gym.agents.config.load_config`).
    n_timesteps : int, optional
        The training budget; default :data:`N_TIMESTEPS` of the algorithm (``-n`` on the zoo's
        command line overrides it).

    Returns
    -------
    dict
        ``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs``, ``normalize``, ``env_kwargs``, the
        config's ``hyperparams`` unchanged, TD3's ``noise_type``/``noise_std`` and, for SAC and TD3,
        ``callback``.
    """
    out: dict[str, Any] = {
        "n_envs": config.n_envs,
        "n_timesteps": int(N_TIMESTEPS[config.algo] if n_timesteps is None else n_timesteps),
        "policy": POLICIES[config.algo],
    }
    if config.policy_kwargs:
        out["policy_kwargs"] = _policy_kwargs_source(config.policy_kwargs)
    out["normalize"] = dict(config.normalize) or True
    out["env_kwargs"] = config.env_kwargs_resolved()
    out.update(config.hyperparams)
    if config.algo == "td3":
        out["noise_type"] = "normal"
        out["noise_std"] = config.action_noise_std
    if config.algo in ("sac", "td3"):
        out["callback"] = _WARMUP
    return out


def zoo_eval_env_kwargs(config: TrainConfig) -> list[str]:
    """``--eval-env-kwargs`` values (``key:literal``) for the zoo's evaluation env.

    The zoo builds its evaluation env from this flag alone, not from the file's ``env_kwargs``: without it the
    evaluation env would have another observation. The training distribution's keys (``task``, ``episode_s``,
    ``randomize``) are left out, so the zoo evaluates on the env's default episodes.
    """
    def literal(value: Any) -> str:  # the zoo evaluates each value; double quotes read best in a shell line
        return f'"{value}"' if isinstance(value, str) else repr(value)

    return [f"{k}:{literal(v)}" for k, v in config.env_kwargs.items() if k not in ("task", "episode_s", "randomize")]


def zoo_train_command(config: TrainConfig, conf_file: str, seed: int = 0) -> list[str]:
    """The ``rl_zoo3.train`` command line that trains ``config`` from its generated file ``conf_file``.

    Besides the file it carries what the zoo takes only as flags: the validation and checkpoint
    periods (``eval.freq``, ``eval.checkpoint_freq``), the evaluation env's arguments
    (:func:`zoo_eval_env_kwargs`), one torch thread and the CPU device.
    """
    return ["python", "-m", "rl_zoo3.train", "--algo", config.algo, "--env", config.env_id,
            "--gym-packages", "ddhls_gym", "--conf-file", conf_file,
            "--eval-env-kwargs", *zoo_eval_env_kwargs(config),
            "--eval-freq", str(int(config.eval.get("freq", 20000))),
            "--save-freq", str(int(config.eval.get("checkpoint_freq", 50000))),
            "--num-threads", "1", "--device", "cpu", "--seed", str(seed)]


def _notes(config: TrainConfig) -> list[str]:
    """What the generated file runs differently from ``ddhls-gym train``, one paragraph each."""
    notes = [
        "Model selection: ddhls-gym train evaluates on the six validation cases of "
        "ddhls_gym.agents.validation (fixed references, plants and seeds, 1.5 s each); the zoo's EvalCallback "
        "plays --eval-episodes episodes of these env_kwargs (or of --eval-env-kwargs, one setting for "
        "all), so its best_model.zip is chosen on other episodes.",
        "Output: the zoo's run folder (<log-folder>/<algo>/ddhls_gym-DDHLSResidual-v2_<k>/: the model zip, "
        "best_model.zip, rl_model_<steps>_steps.zip, vecnormalize.pkl, config.yml), not the model "
        "directory (metadata.json, policy.pth, normalization.npz) that ddhls-gym evaluate/compare load.",
        "Environments: the zoo steps n_envs single envs in a DummyVecEnv; ddhls-gym train steps them as one "
        "batch (ddhls_gym.agents.vec_env.BatchedVecEnv), with the same numbers and faster.",
        "n_timesteps: ddhls-gym train takes --timesteps; this is the budget of the shipped policies "
        "(docs/benchmark.md). --eval-freq and --save-freq in the command above stand for eval.freq and "
        "eval.checkpoint_freq.",
        f"policy: {POLICIES[config.algo]} is sb3's MlpPolicy with the zero-initialised last layer of "
        "ddhls_gym.agents.algorithms (the zoo has no key for an initialisation); the model zip names this "
        "class, so loading it needs ddhls_gym installed.",
    ]
    if config.algo in ("sac", "td3"):
        notes.append(f"callback: the zoo builds sb3's {config.algo.upper()}; {_WARMUP} turns it into "
                     f"{ALGORITHM_CLASSES[config.algo].__name__} before the first step (policy actions, not "
                     "uniform draws, until learning_starts).")
    if config.name:
        notes.append(f"name: {config.name!r} (the model group of ddhls-gym train) has no zoo equivalent.")
    return notes


def _comment(text: str, width: int = 100) -> list[str]:
    """``text`` as ``#`` comment lines of at most ``width`` characters (continuation lines indented)."""
    return [f"# {line}" for line in textwrap.wrap(text, width - 2, subsequent_indent="  ", break_on_hyphens=False)]


def render_zoo_file(config: TrainConfig, source: str, conf_file: str, n_timesteps: int | None = None) -> str:
    """The text of the rl-zoo3 file of ``config``: a commented header, then the YAML entry under the env ID.

    Parameters
    ----------
    config : TrainConfig
        The project configuration.
    source : str
        How the header names the configuration it was generated from.
    conf_file : str
        How the header's train command names the generated file.
    n_timesteps : int, optional
        See :func:`zoo_hyperparams`.
    """
    entry = zoo_hyperparams(config, n_timesteps)
    header = [f"# rl-zoo3 hyperparameters of {config.algo.upper()} on {config.env_id}, generated from {source}",
              "# by `python -m ddhls_gym.agents.zoo` (tests/agents/test_zoo.py checks the shipped files against it).",
              "#", "# Train with the settings of `ddhls-gym train` (docs/ecosystem.md):", "#"]
    command = zoo_train_command(config, conf_file)
    header += [f"#   {shlex.join(command[:9])} \\", f"#     {shlex.join(command[9:15])} \\",
               f"#     {shlex.join(command[15:])}", "#",
               "# What differs from `ddhls-gym train`:"]
    for note in _notes(config):
        header += _comment(f"- {note}")
    body = yaml.safe_dump({config.env_id: entry}, sort_keys=False, default_flow_style=False, width=120,
                          allow_unicode=True)
    return "\n".join(header) + "\n" + body


def zoo_config_path(algo: str) -> Path:
    """The shipped rl-zoo3 file of ``algo`` (``agents/configs/zoo/<algo>.yml``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r}: must be one of {list(ALGOS)}")
    return Path(str(resources.files("ddhls_gym.agents") / "configs" / "zoo" / f"{algo}.yml"))


def _shipped_text(algo: str) -> str:
    return render_zoo_file(load_config(algo=algo), f"agents/configs/{algo}.yaml", f"agents/configs/zoo/{algo}.yml")


def write_zoo_files(algos: Sequence[str] = ALGOS) -> list[Path]:
    """Write ``agents/configs/zoo/<algo>.yml`` from the shipped project configurations; return the paths."""
    paths = []
    for algo in algos:
        path = zoo_config_path(algo)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, _shipped_text(algo))
        paths.append(path)
    return paths


def check_zoo_files(algos: Sequence[str] = ALGOS) -> list[str]:
    """The algorithms whose shipped rl-zoo3 file is missing or differs from the generator's output."""
    stale = []
    for algo in algos:
        path = zoo_config_path(algo)
        if not path.is_file() or path.read_text(encoding="utf-8") != _shipped_text(algo):
            stale.append(algo)
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``python -m ddhls_gym.agents.zoo``); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare the shipped files with the generator's output; exit 1 when one differs")
    parser.add_argument("--path", choices=ALGOS, help="print the installed path of the shipped file of this algorithm")
    parser.add_argument("--config", help="a project configuration to convert (instead of the shipped ones)")
    parser.add_argument("--out", help="with --config: the file to write (default: standard output)")
    parser.add_argument("--n-timesteps", type=int, help="with --config: n_timesteps (default: the algorithm's budget)")
    args = parser.parse_args(argv)
    if args.path is not None:
        if args.check or args.config or args.out or args.n_timesteps is not None:
            parser.error("--path goes alone")
        print(zoo_config_path(args.path))
        return 0
    if args.config is None:
        if args.out is not None or args.n_timesteps is not None:
            parser.error("--out and --n-timesteps go with --config")
        if args.check:
            stale = check_zoo_files()
            for algo in stale:
                print(f"{zoo_config_path(algo)}: differs from the generator; run python -m ddhls_gym.agents.zoo",
                      file=sys.stderr)
            return 1 if stale else 0
        for path in write_zoo_files():
            print(path)
        return 0
    if args.check:
        parser.error("--check compares the shipped files; it does not go with --config")
    config = load_config(args.config)
    text = render_zoo_file(config, args.config, args.out or "FILE.yml", args.n_timesteps)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_text(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
