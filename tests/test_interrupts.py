"""Killing a command at any point never leaves a truncated or mixed output, nor a surviving worker.

Each command runs as a real ``ddhls-gym`` process (its default workers), is stopped with SIGTERM or
SIGKILL at several moments, and the test checks the process tree (every descendant gone, none orphaned)
and the output: the previous complete result is still there, byte for byte, or the new complete one.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ddhls_gym.atomic import atomic_open

CLI = [sys.executable, "-m", "ddhls_gym.cli"]


def _descendants(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc's children lists)."""
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except FileNotFoundError:
            continue
        for t in tasks:
            try:
                kids = Path(f"/proc/{p}/task/{t}/children").read_text().split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            for k in map(int, kids):
                if k not in found:
                    found.add(k)
                    todo.append(k)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _wait_gone(pids: set[int], timeout: float = 15.0) -> set[int]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        left = {p for p in pids if _alive(p)}
        if not left:
            return set()
        time.sleep(0.1)
    return {p for p in pids if _alive(p)}


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    """The command in a new process, its standard error to ``cwd/stderr.txt`` (read with :func:`_stderr`)."""
    with open(cwd / "stderr.txt", "wb") as err:
        return subprocess.Popen([*CLI, *args], cwd=cwd, stdout=subprocess.DEVNULL, stderr=err)


def _stderr(cwd: Path) -> str:
    return (cwd / "stderr.txt").read_text(errors="replace")


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_stopped_compare_leaves_no_worker_and_the_earlier_result(tmp_path, sig):
    out = tmp_path / "cmp"
    out.mkdir()
    for name in ("results.json", "results.md", "traces.png", "learning_curves.png"):
        (out / name).write_text(f"earlier {name}\n")
    before = _snapshot(out)
    proc = _start(["compare", "--suite", "micro-step", "--out", str(out)], tmp_path)
    workers: set[int] = set()
    end = time.monotonic() + 120
    while len(workers) < 2 and time.monotonic() < end and proc.poll() is None:
        workers |= _descendants(proc.pid)
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.fail(f"compare ended before its workers started: {_stderr(tmp_path)[-800:]}")
    assert len(workers) >= 2, "compare did not start its two default workers"
    time.sleep(1.0)  # the workers are evaluating
    workers |= _descendants(proc.pid)
    proc.send_signal(sig)
    code = proc.wait(timeout=60)
    assert code == (128 + sig if sig == signal.SIGTERM else -sig)
    if sig == signal.SIGTERM:
        assert "stopped by SIGTERM" in _stderr(tmp_path)
    assert _wait_gone(workers) == set(), "orphaned workers survived"
    assert _snapshot(out) == before
    if sig == signal.SIGTERM:  # a clean stop also removes its staging directory
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".partial-")] == []


@pytest.mark.slow  # kills evaluate at three moments
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="sends signals")
def test_evaluate_killed_at_any_moment_keeps_a_complete_json(tmp_path):
    csv = tmp_path / "ref.csv"
    csv.write_text("time_s,position_m\n0,0\n2.0,2e-7\n", encoding="utf-8")
    out = tmp_path / "e.json"
    args = ["evaluate", "--controller", "aaca", "--reference", str(csv), "--quiet", "--json", str(out)]
    assert subprocess.run([*CLI, *args, "--seeds", "0"], cwd=tmp_path, capture_output=True).returncode == 0
    earlier = out.read_bytes()
    new = None
    for delay in (0.5, 2.0, 4.0):
        proc = _start([*args, "--seeds", "0", "1", "2"], tmp_path)
        try:
            proc.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        content = out.read_bytes()
        json.loads(content)  # never truncated
        if content != earlier:
            new = content if new is None else new
            assert content == new  # the new complete result, never a mix
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp") and not p.name.startswith(".")] == []


def test_a_write_killed_midway_leaves_the_previous_file(tmp_path):
    target = tmp_path / "r.json"
    target.write_text('{"complete": true}\n')
    code = ("import os, signal, sys\n"
            "from ddhls_gym.atomic import atomic_open\n"
            "with atomic_open(sys.argv[1]) as fh:\n"
            "    fh.write('{\"half')\n    fh.flush()\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n")
    assert subprocess.run([sys.executable, "-c", code, str(target)]).returncode == -signal.SIGKILL
    assert target.read_text() == '{"complete": true}\n'
    with pytest.raises(KeyboardInterrupt), atomic_open(target) as fh:
        fh.write("partial")
        raise KeyboardInterrupt
    assert target.read_text() == '{"complete": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["r.json"]
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".r.json.")] != []  # the killed writer's scrap
    # …which is hidden and named for its target; the interrupted one removed its own


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="sends signals")
@pytest.mark.parametrize(("sig", "moment"), [(signal.SIGKILL, "start"), (signal.SIGKILL, "checkpoints"),
                                             pytest.param(signal.SIGTERM, "checkpoints", marks=pytest.mark.slow)])
def test_a_stopped_training_keeps_the_previous_run(tmp_path, sig, moment):
    from ddhls_gym.agents.config import load_config

    data = load_config(algo="ppo").to_mapping()
    data["n_envs"] = 2
    data["hyperparams"].update({"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    data["eval"] = {"freq": 128, "checkpoint_freq": 128}
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "run"
    for d in ("best", "final"):
        (out / d).mkdir(parents=True)
        (out / d / "metadata.json").write_text(f'{{"earlier": "{d}"}}\n')
    before = _snapshot(out)
    proc = _start(["train", "--algo", "ppo", "--timesteps", "100000", "--seed", "0", "--out", str(out),
                   "--config", str(config)], tmp_path)
    if moment == "start":
        time.sleep(0.5)
    else:  # the new run is training and has written checkpoints and a best model into its staging directory
        end = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < end and not any(
                (p / "checkpoints").is_dir() and (p / "best").is_dir() for p in out.glob(".partial-run.*")):
            time.sleep(0.1)
    if proc.poll() is not None:
        pytest.fail(f"training ended before the stop: {_stderr(tmp_path)[-500:]}")
    kids = _descendants(proc.pid)
    proc.send_signal(sig)
    code = proc.wait(timeout=60)
    assert code == (128 + sig if sig == signal.SIGTERM else -sig)
    assert _wait_gone(kids) == set()
    kept = {k: v for k, v in _snapshot(out).items() if not k.startswith(".partial-")}
    assert kept == before
    partial = [p for p in out.iterdir() if p.name.startswith(".partial-")]
    if sig == signal.SIGTERM:
        assert "stopped by SIGTERM" in _stderr(tmp_path)
        # what a stopped run leaves is its resumable state (train --resume), nothing else
        assert all((p / "resume" / "state.json").is_file() for p in partial), partial


def test_atomic_open_refuses_what_it_cannot_write(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such directory"), atomic_open(tmp_path / "no" / "x.json"):
        pass
    with pytest.raises(IsADirectoryError), atomic_open(tmp_path):
        pass
