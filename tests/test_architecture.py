"""Layering: physics and baselines contain no gymnasium, torch or sb3 code and work without them."""

import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
RL_STACK = {"torch", "stable_baselines3"}


@pytest.mark.parametrize("module", ["ddhls_gym.physics", "baselines", "ddhls_gym.simulate", "ddhls_gym.envs"])
def test_module_loads_no_torch_or_sb3(module):
    code = f"import sys, json, {module}; print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert not (set(json.loads(out)) & RL_STACK)


@pytest.mark.parametrize("module", ["ddhls_gym.physics", "baselines", "ddhls_gym.simulate"])
def test_core_layers_work_without_gymnasium(module):
    """With gymnasium made unimportable, the physics core and the baselines still import and step."""
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            f"import {module}\n"
            "from ddhls_gym.physics import Plant\n"
            "p = Plant(); p.reset(); p.step([0.0, 0.0]); print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "ok"


@pytest.mark.parametrize(("folder", "banned"), [
    ("ddhls_gym/physics", ("gymnasium", "torch", "stable_baselines3", "scipy")),
    ("baselines", ("gymnasium", "torch", "stable_baselines3")),
])
def test_sources_do_not_import_banned_packages(folder, banned):
    for path in (ROOT / folder).glob("**/*.py"):
        text = path.read_text(encoding="utf-8")
        for name in banned:
            assert f"import {name}" not in text and f"from {name}" not in text, (path, name)


def test_nothing_imports_the_cli():
    for path in [*ROOT.glob("ddhls_gym/**/*.py"), *ROOT.glob("baselines/**/*.py"), *ROOT.glob("agents/**/*.py")]:
        if path.name == "cli.py":
            continue
        text = path.read_text(encoding="utf-8")
        assert "ddhls_gym.cli" not in text and "from ddhls_gym import cli" not in text, path


def test_only_agents_and_the_cli_touch_torch_sb3_or_agents():
    for path in [*ROOT.glob("ddhls_gym/**/*.py"), *ROOT.glob("baselines/**/*.py")]:
        if path.name == "cli.py":
            continue
        text = path.read_text(encoding="utf-8")
        for name in ("torch", "stable_baselines3", "agents"):
            assert f"import {name}" not in text and f"from {name}" not in text, (path, name)
