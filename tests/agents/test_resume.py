"""``train --resume``: a run killed at any moment continues from its last resumable state to the same numbers.

The interrupted run is a real ``ddhls-gym train`` process killed with SIGKILL once it has written a
resumable state; the resumed run must give the weights, the best model and the learning curve of an
uninterrupted run with the same settings, bit for bit. A state that is not signed on this machine is
refused without being unpickled.
"""

import json
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ddhls_gym.agents.config import load_config
from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.agents.train import train
from ddhls_gym.errors import ConfigError

STEPS = 1024


@pytest.fixture(autouse=True)
def _own_key(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("DDHLS_GYM_RESUME_KEY", str(tmp_path_factory.getbasetemp() / "resume.key"))


def _config(tmp_path: Path, algo: str) -> Path:
    data = load_config(algo=algo).to_mapping()
    data["n_envs"] = 2
    if algo == "ppo":
        data["hyperparams"].update({"n_steps": 64, "batch_size": 64, "n_epochs": 2})
    else:
        data["hyperparams"].update({"learning_starts": 64, "batch_size": 32, "buffer_size": 5000})
    data["eval"] = {"freq": 256, "checkpoint_freq": 128}
    path = tmp_path / f"{algo}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _killed_run(tmp_path: Path, algo: str, config: Path, out: Path, after_steps: int) -> int:
    """Start the run in a new process, SIGKILL it once its resumable state has ``after_steps`` steps."""
    import os

    cmd = [sys.executable, "-m", "ddhls_gym.cli", "train", "--algo", algo, "--timesteps", str(STEPS), "--seed", "0",
           "--out", str(out), "--config", str(config), "--quiet"]
    with open(tmp_path / "stderr.txt", "wb") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=dict(os.environ))
    end, steps = time.monotonic() + 300, 0
    while proc.poll() is None and time.monotonic() < end:
        states = list(out.glob(".partial-run.*/resume/state.json"))
        if states:
            steps = json.loads(states[0].read_text())["num_timesteps"]
            if steps >= after_steps:
                break
        time.sleep(0.02)
    if proc.poll() is not None:
        pytest.fail(f"training ended before it was killed: {(tmp_path / 'stderr.txt').read_text()[-500:]}")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return steps


def _same_run(a: Path, b: Path) -> None:
    for d in ("final", "best"):
        wa, wb = ResidualPolicy.load(a / d).weights, ResidualPolicy.load(b / d).weights
        assert wa.keys() == wb.keys() and all(np.array_equal(wa[k], wb[k]) for k in wa), d
    ca, cb = np.load(a / "evaluations.npz"), np.load(b / "evaluations.npz")
    assert np.array_equal(ca["timesteps"], cb["timesteps"]) and np.array_equal(ca["results"], cb["results"])


@pytest.mark.parametrize("algo", ["ppo", pytest.param("sac", marks=pytest.mark.slow)])
def test_a_killed_run_resumes_to_the_numbers_of_an_uninterrupted_one(tmp_path, algo):
    config = _config(tmp_path, algo)
    train(algo, STEPS, 0, tmp_path / "whole", config, progress=False)
    out = tmp_path / "resumed"
    assert _killed_run(tmp_path, algo, config, out, after_steps=384) < STEPS
    assert not (out / "final").exists()  # the killed run published nothing
    train(algo, STEPS, 0, out, config, progress=False, resume=True)
    _same_run(tmp_path / "whole", out)
    assert [p.name for p in out.iterdir() if p.name.startswith(".partial-")] == []


def test_resume_needs_an_interrupted_run_of_the_same_settings(tmp_path):
    config = _config(tmp_path, "ppo")
    with pytest.raises(ConfigError, match="holds no interrupted run of these settings"):
        train("ppo", STEPS, 0, tmp_path / "none", config, progress=False, resume=True)


def test_a_state_not_signed_here_is_refused_unread(tmp_path):
    """A planted state (a live payload, an index copied from a genuine run) is never unpickled."""
    from ddhls_gym.agents.config import load_config as load
    from ddhls_gym.agents.resume import resume_identity

    config = _config(tmp_path, "ppo")
    out = tmp_path / "run"
    stage = out / ".partial-run.planted" / "resume"
    stage.mkdir(parents=True)
    marker = tmp_path / "payload-ran"

    class Payload:
        def __reduce__(self):
            return (Path.touch, (marker,))

    (stage / "state.pkl").write_bytes(pickle.dumps(Payload()))
    identity = resume_identity("ppo", STEPS, 0, load(config, "ppo").to_mapping())
    (stage / "state.json").write_text(json.dumps({**identity, "num_timesteps": 512, "hmac_sha256": "0" * 64}))
    with pytest.raises(ConfigError, match="not signed by this machine's key"):
        train("ppo", STEPS, 0, out, config, progress=False, resume=True)
    assert not marker.exists()
    assert (stage / "state.pkl").exists()  # the refused run removed nothing of it
