"""Layering: the physics core and the baselines load no gymnasium, torch or stable-baselines3."""

import json
import subprocess
import sys

import pytest

FORBIDDEN = {"gymnasium", "torch", "stable_baselines3"}


@pytest.mark.parametrize("module", ["ddhls_gym.physics", "baselines", "ddhls_gym.simulate", "ddhls_gym.metrics"])
def test_module_loads_no_rl_stack(module):
    code = f"import sys, json, {module}; print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = set(json.loads(out))
    assert not (loaded & FORBIDDEN), loaded & FORBIDDEN


def test_physics_source_imports_no_scipy():
    """scipy is a verification dependency (numba may load it by itself; our physics code never does)."""
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "ddhls_gym" / "physics"
    for path in root.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "import scipy" not in text and "from scipy" not in text, path


def test_nothing_imports_the_cli():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1]
    for path in [*root.glob("ddhls_gym/**/*.py"), *root.glob("baselines/**/*.py"), *root.glob("agents/**/*.py")]:
        if path.name == "cli.py":
            continue
        text = path.read_text(encoding="utf-8")
        assert "ddhls_gym.cli" not in text and "from ddhls_gym import cli" not in text, path
