"""docs/ecosystem.md runs as written: every code block, in page order, with the budgets cut down.

The page's fenced blocks are listed in :data:`BLOCKS` (section, language, substitutions); a block
added, removed or moved fails ``test_every_block_of_the_page_is_listed_here``. Each python block runs
with ``exec`` in the namespace of its section, which starts with the block of "The score" (the page
tells the later sections to use its ``suite_score``); each bash block runs with ``bash -euo
pipefail`` and this interpreter's ``bin`` first on ``PATH`` (``python``, ``ddhls-gym``). Every
section runs in its own temporary directory. The substitutions, each of which must occur exactly
once in its block:

- ``model.learn(total_timesteps=400_000)`` (the shipped PPO budget) runs 4 000 steps, which sb3
  rounds up to whole rollouts of the config's ``n_envs × n_steps`` (one rollout and one update);
- the rl-zoo3 training command gets ``-n 4000 --eval-freq 4000 --save-freq 4000 --eval-episodes 1``
  in place of ``--eval-freq 20000 --save-freq 50000``: one rollout and update, one evaluation episode;
- ``rl_zoo3.enjoy`` plays 1 000 steps (one episode) instead of 2 000, ``rl_zoo3.record_video`` 20
  frames instead of 200.

The evaluations run as written (the low-speed suite, seven 3 s cases). Besides running, the tests
check what the page says of the output: the python score equals the CLI's ``summary`` line; the
plain-sb3 recipe trains the weights and statistics of ``ddhls-gym train``'s ``final/`` model; the
exported zoo model acts as the zoo's own; both exported directories pass ``compare``'s evaluation of
a model (its metadata has every key ``compare`` reads); the zero residual's episode metric is AACA's
score of the case. The whole file takes about 45 s of CPU time (the zoo's three commands about half).
"""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "ecosystem.md"

SCORE = "The score"
SB3 = "stable-baselines3 directly"
ZOO = "rl-zoo3"
WRAPPERS = "Gymnasium wrappers"
ELSEWHERE = "A policy trained elsewhere"

#: Every fenced block of the page in order: (section, language, [(old, new), ...]); each ``old`` occurs once.
BLOCKS: list[tuple[str, str, list[tuple[str, str]]]] = [
    (SCORE, "python", []),
    (SB3, "python", [("total_timesteps=400_000", "total_timesteps=4_000")]),
    (SB3, "bash", []),
    (ZOO, "bash", [("--eval-freq 20000 --save-freq 50000",
                    "-n 4000 --eval-freq 4000 --save-freq 4000 --eval-episodes 1")]),
    (ZOO, "python", []),
    (ZOO, "bash", [("-n 2000", "-n 1000")]),
    (ZOO, "bash", [("-n 200 ", "-n 20 ")]),
    (WRAPPERS, "python", []),
    (WRAPPERS, "python", []),
    (ELSEWHERE, "python", []),
]

SUITE_LINE = re.compile(r"low-speed suite(?:, untrained actor)?: mean RMS (\d+\.\d\d) nm")
CLI_SUMMARY = re.compile(r"summary: mean RMS (\d+\.\d\d) nm")


@dataclass
class Block:
    section: str
    language: str
    source: str
    line: int  # where the block starts in the page (1-based), for messages


def _page_blocks() -> list[Block]:
    """Every fenced block with the ``##`` section it sits in; an unclosed fence fails."""
    blocks: list[Block] = []
    section, fence, body, start = "", None, [], 0
    for number, line in enumerate(DOC.read_text(encoding="utf-8").splitlines(), 1):
        if fence is None:
            if line.startswith("## "):
                section = line[3:].strip()
            elif line.startswith("```"):
                fence, body, start = line[3:].strip(), [], number
        elif line.rstrip() == "```":
            blocks.append(Block(section, fence, "\n".join(body) + "\n", start))
            fence = None
        else:
            body.append(line)
    assert fence is None, f"{DOC}:{start}: unclosed code block"
    return blocks


def _substituted(index: int) -> str:
    """Block ``index`` of the page with its substitutions applied (each must occur exactly once)."""
    block = _page_blocks()[index]
    source = block.source
    for old, new in BLOCKS[index][2]:
        count = source.count(old)
        assert count == 1, (f"{DOC}:{block.line}: the substitution of {old!r} matches {count} times (once "
                            f"expected); update BLOCKS in {pathlib.Path(__file__).name}\n{source}")
        source = source.replace(old, new)
    return source


def _indices(section: str, language: str | None = None) -> list[int]:
    return [i for i, (s, lang, _) in enumerate(BLOCKS) if s == section and language in (None, lang)]


def _exec(index: int, namespace: dict) -> None:
    block = _page_blocks()[index]
    exec(compile(_substituted(index), f"{DOC}:{block.line} ({block.section})", "exec"), namespace)


def _bash(index: int, cwd: pathlib.Path, timeout: float = 300) -> str:
    """Run bash block ``index`` in ``cwd``; its standard output (the test fails on a non-zero exit)."""
    env = {**os.environ, "PATH": f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    source = _substituted(index)
    result = subprocess.run(["bash", "-euo", "pipefail", "-c", source], cwd=cwd, env=env, capture_output=True,
                            text=True, timeout=timeout)
    assert result.returncode == 0, (f"{DOC}:{_page_blocks()[index].line}\n{source}\n--- stdout\n"
                                    f"{result.stdout[-3000:]}\n--- stderr\n{result.stderr[-3000:]}")
    return result.stdout


def _section_namespace(capsys) -> dict:
    """A fresh namespace holding the page's ``suite_score`` (the block of "The score")."""
    namespace: dict = {"__name__": "__main__"}
    (score,) = _indices(SCORE)
    _exec(score, namespace)
    assert callable(namespace.get("suite_score"))
    capsys.readouterr()
    return namespace


def _trained_steps(budget: int, n_envs: int, n_steps: int) -> int:
    """The steps PPO's ``learn(budget)`` takes: whole rollouts of ``n_envs × n_steps``."""
    rollout = n_envs * n_steps
    return -(-budget // rollout) * rollout


def _suite_cases(printed: str) -> list[str]:
    return re.findall(r"^(low-speed/\S+) +seed 0: +\d+\.\d\d nm$", printed, flags=re.M)


def _compare_reads(model_dir: pathlib.Path, printed: str) -> None:
    """``ddhls-gym compare``'s evaluation of one model takes the directory (its metadata has what compare reads).

    One case only (the whole report runs AACA, PID and AACA+CC too); its RMS is the one the page printed.
    """
    from ddhls_gym.agents.compare import evaluate_controller

    result = evaluate_controller("residual", str(model_dir), ["low-speed/1um_s"], [0])
    (record,) = result["records"]
    shown = re.search(r"^low-speed/1um_s +seed 0: +(\d+\.\d\d) nm$", printed, flags=re.M)
    assert shown and shown.group(1) == f"{record['rms_error_nm']:.2f}", printed


# --- the page's blocks ------------------------------------------------------------------------------------------


def test_every_block_of_the_page_is_listed_here():
    found = [(b.section, b.language) for b in _page_blocks()]
    assert found == [(s, lang) for s, lang, _ in BLOCKS], (
        f"{DOC}: its code blocks changed; list each in BLOCKS (and run it in a test)\n{found}")


def test_every_substitution_applies():
    for index in range(len(BLOCKS)):
        _substituted(index)  # asserts each substitution matches once


# --- stable-baselines3 directly -----------------------------------------------------------------------------------


def test_plain_sb3_recipe_trains_exports_and_scores_as_ddhls_gym_train(tmp_path, monkeypatch, capsys):
    """The recipe (4 000 steps), the CLI evaluation of its directory, and ``ddhls-gym train``'s final model."""
    import torch

    from ddhls_gym.agents.train import train

    monkeypatch.chdir(tmp_path)
    namespace = _section_namespace(capsys)
    python, bash = _indices(SB3, "python")[0], _indices(SB3, "bash")[0]
    _exec(python, namespace)
    printed = capsys.readouterr().out
    assert len(_suite_cases(printed)) == 7, printed
    score = SUITE_LINE.search(printed)
    assert score, printed
    for name in ("metadata.json", "policy.pth", "normalization.npz"):
        assert (tmp_path / "ppo_residual" / name).is_file(), name
    config = namespace["config"]
    assert namespace["model"].num_timesteps == _trained_steps(4_000, config.n_envs, config.hyperparams["n_steps"])

    cli = _bash(bash, tmp_path)
    assert CLI_SUMMARY.search(cli) and CLI_SUMMARY.search(cli).group(1) == score.group(1), cli

    train("ppo", 4_000, 0, tmp_path / "project", progress=False)
    capsys.readouterr()
    ours = torch.load(tmp_path / "ppo_residual" / "policy.pth", weights_only=True)
    theirs = torch.load(tmp_path / "project" / "final" / "policy.pth", weights_only=True)
    assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)
    a, b = np.load(tmp_path / "ppo_residual" / "normalization.npz"), np.load(tmp_path / "project" / "final" /
                                                                               "normalization.npz")
    assert all(np.array_equal(a[k], b[k]) for k in ("mean", "var", "clip_obs", "epsilon", "norm_obs"))


# --- rl-zoo3 ------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory) -> pathlib.Path:
    """The page's zoo training command (one PPO update) run in a fresh folder."""
    pytest.importorskip("rl_zoo3")
    folder = tmp_path_factory.mktemp("zoo")
    _bash(_indices(ZOO, "bash")[0], folder)
    return folder


@pytest.mark.slow  # an rl-zoo3 training run
def test_zoo_run_exports_and_scores(zoo_run, monkeypatch, capsys):
    import yaml

    from ddhls_gym.agents.zoo import zoo_config_path

    monkeypatch.chdir(zoo_run)
    namespace = _section_namespace(capsys)
    _exec(_indices(ZOO, "python")[0], namespace)
    printed = capsys.readouterr().out
    assert len(_suite_cases(printed)) == 7 and SUITE_LINE.search(printed), printed
    entry = yaml.safe_load(zoo_config_path("ppo").read_text(encoding="utf-8"))["ddhls_gym/DDHLSResidual-v2"]
    assert namespace["model"].num_timesteps == _trained_steps(4_000, entry["n_envs"], entry["n_steps"])
    _compare_reads(zoo_run / "zoo_ppo", printed)
    # the exported directory acts as the zoo's model under its statistics (the actor's activation included)
    from ddhls_gym.agents.policy import ResidualPolicy

    raw = np.random.default_rng(0).normal(size=(16, namespace["stats"].observation_space.shape[0]))
    raw = (raw * np.sqrt(namespace["stats"].obs_rms.var) + namespace["stats"].obs_rms.mean).astype(np.float32)
    expected, _ = namespace["model"].predict(namespace["stats"].normalize_obs(raw), deterministic=True)
    assert np.allclose(ResidualPolicy.load(zoo_run / "zoo_ppo").act_batch(raw), expected, atol=1e-5)


@pytest.mark.slow  # an rl-zoo3 training run
def test_zoo_enjoy_plays_the_run(zoo_run):
    printed = _bash(_indices(ZOO, "bash")[1], zoo_run)
    assert "Episode Length 1000" in printed, printed


@pytest.mark.slow  # encodes a video (about 11 s); the other zoo blocks run in the default set
def test_zoo_record_video_writes_an_mp4(zoo_run):
    _bash(_indices(ZOO, "bash")[2], zoo_run)
    videos = list((zoo_run / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


# --- Gymnasium wrappers -------------------------------------------------------------------------------------------


def test_single_env_wrappers_report_aacas_score_of_the_case(tmp_path, monkeypatch, capsys):
    from ddhls_gym.studies.evaluate import design_plant, evaluate_cases
    from ddhls_gym.task.controllers import controller_factory

    monkeypatch.chdir(tmp_path)
    namespace = _section_namespace(capsys)
    _exec(_indices(WRAPPERS)[0], namespace)
    printed = capsys.readouterr().out
    found = re.fullmatch(r"return -\d+\.\d\d over 3000 steps; RMS error after the settling window (\d+\.\d\d) nm\n",
                         printed)
    assert found, printed
    (run,) = evaluate_cases(controller_factory("aaca", design_plant(None)), ["low-speed/1um_s"], [0])
    assert found.group(1) == f"{run.metrics['rms_error_nm']:.2f}"  # `ddhls-gym evaluate --controller aaca`


def test_vector_env_wrappers_report_episodes_and_metrics(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace = _section_namespace(capsys)
    _exec(_indices(WRAPPERS)[1], namespace)
    printed = capsys.readouterr().out
    assert re.fullmatch(r"8 episodes of the training distribution, mean return -\d+\.\d\d, mean RMS error after "
                        r"the settling window \d+\.\d\d nm\n", printed), printed
    assert len(namespace["rms"]) == 8 and all(r > 0 for r in namespace["rms"])


# --- a policy trained elsewhere -----------------------------------------------------------------------------------


def test_a_policy_from_another_trainer_loads_acts_and_scores(tmp_path, monkeypatch, capsys):
    """The CleanRL-style export (its own assert checks the loaded policy against the torch actor), and the CLI."""
    import json

    from ddhls_gym.cli import main

    monkeypatch.chdir(tmp_path)
    namespace = _section_namespace(capsys)
    _exec(_indices(ELSEWHERE, "python")[0], namespace)
    printed = capsys.readouterr().out
    score = SUITE_LINE.search(printed)
    assert len(_suite_cases(printed)) == 7 and score and "untrained actor" in printed, printed
    meta = json.loads((tmp_path / "cleanrl_actor" / "metadata.json").read_text(encoding="utf-8"))
    assert "actor" in meta and not (tmp_path / "cleanrl_actor" / "model.zip").exists()
    _compare_reads(tmp_path / "cleanrl_actor", printed)
    # the page's `ddhls-gym evaluate` line for the directory, in this process: the same score
    assert main(["evaluate", "--controller", "residual", "--model", "cleanrl_actor", "--suite", "low-speed",
                 "--quiet"]) == 0
    cli = capsys.readouterr().out
    assert CLI_SUMMARY.search(cli) and CLI_SUMMARY.search(cli).group(1) == score.group(1), cli
