"""Layering: every import of every module (module level and inside functions) against one table.

The modules of the installed package are found on disk (``ddhls_gym/``, and ``baselines/`` and
``agents/``, installed as ``ddhls_gym.baselines`` and ``ddhls_gym.agents``), parsed with ``ast``,
and each ``import``/``from ... import`` is checked against :data:`ALLOWED` (which of the project's
layers a layer may import) and :data:`BANNED` (which third-party packages a layer must not import).
A second check finds import cycles between modules. Imports under ``if TYPE_CHECKING:`` never run
and are left out of both checks.
"""

from __future__ import annotations

import ast
import json
import pathlib
import subprocess
import sys
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: (module prefix, layer), most specific first; a module belongs to the layer of its longest prefix.
LAYER_OF: tuple[tuple[str, str], ...] = (
    ("ddhls_gym.errors", "core"),
    ("ddhls_gym.atomic", "core"),
    ("ddhls_gym.workers", "core"),
    ("ddhls_gym.physics", "core"),
    ("ddhls_gym.task", "task"),
    ("ddhls_gym.envs", "envs"),
    ("ddhls_gym.baselines", "baselines"),
    ("ddhls_gym.studies", "procedures"),
    ("ddhls_gym.agents", "agents"),
    ("ddhls_gym.cli", "cli"),
    ("ddhls_gym._moved", "package"),  # earlier module paths, resolved on import
    ("ddhls_gym", "package"),  # the package's __init__: version and environment registration
)

#: The allowed edges: the layers each layer may import (the root package, which only registers the
#: environment IDs, may be imported by every layer).
ALLOWED: dict[str, set[str]] = {
    "core": {"core"},
    "task": {"core", "task"},
    "envs": {"core", "task", "envs"},
    "baselines": {"core", "task", "baselines"},
    "procedures": {"core", "task", "envs", "baselines", "procedures"},
    "agents": {"core", "task", "envs", "procedures", "agents"},  # controllers by name, from the registry
    "cli": {"core", "task", "envs", "baselines", "procedures", "agents", "cli"},
    "package": set(),
}

RL_STACK = {"torch", "stable_baselines3", "sb3_contrib", "rl_zoo3"}
#: Third-party packages a layer must not import.
BANNED: dict[str, set[str]] = {
    "core": {"gymnasium", "scipy", "matplotlib", *RL_STACK},
    "task": {"gymnasium", *RL_STACK},
    "envs": RL_STACK,
    "baselines": {"gymnasium", *RL_STACK},
    "procedures": RL_STACK,
    "agents": set(),
    "cli": set(),
    "package": {"numba", "scipy", "matplotlib", *RL_STACK},
}

SOURCE_ROOTS = {"ddhls_gym": ROOT / "ddhls_gym", "ddhls_gym.baselines": ROOT / "baselines",
                "ddhls_gym.agents": ROOT / "agents"}


def package_modules() -> dict[str, pathlib.Path]:
    """Every module of the installed package: dotted name -> source file."""
    modules = {}
    for prefix, folder in SOURCE_ROOTS.items():
        for path in sorted(folder.glob("**/*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            modules[".".join([prefix, *parts])] = path
    return modules


def layer_of(module: str) -> str:
    """The layer of a dotted module name of the package."""
    for prefix, layer in LAYER_OF:
        if module == prefix or module.startswith(prefix + "."):
            return layer
    raise AssertionError(f"{module}: in no layer of LAYER_OF; add it to the table")


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(module: str, source: str, known: set[str], is_package: bool = False) -> list[tuple[int, str]]:
    """(line, imported module) for every import statement in ``source``, wherever it stands.

    ``from a.b import c`` counts as an import of ``a.b.c`` when that is a module of the package,
    else of ``a.b``; relative imports are resolved against ``module``.
    """
    found = []
    tree = ast.parse(source)
    type_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and _is_type_checking(block.test)
                 for stmt in block.body for n in ast.walk(stmt)}
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_package else module.split(".")[:-1]
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                target = f"{base}.{alias.name}"
                found.append((node.lineno, target if target in known else base))
    return found


def violations(modules: dict[str, pathlib.Path], sources: dict[str, str] | None = None) -> list[str]:
    """Every import in ``modules`` that breaks :data:`ALLOWED` or :data:`BANNED`, as readable lines.

    ``sources`` replaces the text of some modules (to test the checker itself).
    """
    known = set(package_modules())
    bad = []
    for module, path in modules.items():
        source = sources[module] if sources and module in sources else path.read_text(encoding="utf-8")
        layer = layer_of(module)
        for line, target in imports_of(module, source, known, path.name == "__init__.py"):
            top = target.split(".")[0]
            if top == "ddhls_gym":
                if target == "ddhls_gym":
                    continue
                target_layer = layer_of(target)
                if target_layer not in ALLOWED[layer] and target_layer != "package":
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {module} ({layer}) imports {target} ({target_layer})")
            elif top in ("baselines", "agents"):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {module} imports top-level {target!r}; "
                           f"use ddhls_gym.{target}")
            elif top in BANNED[layer]:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {module} ({layer}) imports {top}")
    return bad


def import_graph(modules: dict[str, pathlib.Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in its source)."""
    known = set(modules)
    return {m: {t for _, t in imports_of(m, p.read_text(encoding="utf-8"), known, p.name == "__init__.py")
                if t in known and t != m}
            for m, p in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_root_holds_only_the_core_helpers_and_the_rooms():
    """The tree shows the layers: each layer is a folder; the root keeps the package's own helpers."""
    root = ROOT / "ddhls_gym"
    modules = sorted(p.stem for p in root.glob("*.py"))
    assert modules == ["__init__", "_moved", "atomic", "errors", "workers"], modules
    assert {p.name for p in root.iterdir() if p.is_dir() and (p / "__init__.py").exists()} == {
        "physics", "task", "envs", "studies", "cli"}


def test_every_module_is_in_a_layer_and_the_table_is_consistent():
    modules = package_modules()
    assert "ddhls_gym.physics.kernel" in modules and "ddhls_gym.baselines.aaca" in modules
    assert "ddhls_gym.agents.train" in modules
    for module in modules:
        layer_of(module)
    assert set(ALLOWED) == set(BANNED) == {layer for _, layer in LAYER_OF}


def test_only_the_cli_may_import_both_baselines_and_agents():
    assert [layer for layer, allowed in ALLOWED.items() if {"baselines", "agents"} <= allowed] == ["cli"]


def test_every_import_follows_the_layer_table():
    assert violations(package_modules()) == []


def test_no_module_imports_one_that_imports_it_back():
    assert cycles(import_graph(package_modules())) == []


@pytest.mark.parametrize(("module", "line"), [
    ("ddhls_gym.envs.residual.base", "def f():\n    from ddhls_gym.baselines.aaca import AACAController\n"),
    ("ddhls_gym.physics.plant", "import gymnasium\n"),
    ("ddhls_gym.baselines.pid", "def f():\n    from ddhls_gym.studies.evaluate import run_case\n"),
    ("ddhls_gym.studies.bench", "def f():\n    import ddhls_gym.agents.train\n"),
    ("ddhls_gym.studies.evaluate", "import torch\n"),
    ("ddhls_gym.agents.train", "from ddhls_gym import cli\n"),
    ("ddhls_gym.baselines.acrfim.fitting", "from .. import aaca\nimport baselines.pid\n"),
])
def test_a_forbidden_import_is_reported(module, line):
    """The checker sees a forbidden edge added anywhere in a module, also inside a function."""
    modules = package_modules()
    source = modules[module].read_text(encoding="utf-8") + "\n" + textwrap.dedent(line)
    found = violations({module: modules[module]}, {module: source})
    if module == "ddhls_gym.baselines.acrfim.fitting":  # the relative import is allowed, the top-level one is not
        assert len(found) == 1 and "top-level 'baselines.pid'" in found[0], found
    else:
        assert len(found) == 1, found


def test_a_cycle_is_reported():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("module", ["ddhls_gym.physics", "ddhls_gym.baselines", "ddhls_gym.studies.simulate",
                                    "ddhls_gym.envs", "ddhls_gym.studies.evaluate", "ddhls_gym.task.controllers"])
def test_module_loads_no_torch_or_sb3(module):
    code = f"import sys, json, {module}; print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert not (set(json.loads(out)) & RL_STACK)


@pytest.mark.parametrize("module", ["ddhls_gym.physics", "ddhls_gym.baselines", "ddhls_gym.studies.simulate",
                                    "ddhls_gym.task.observation", "ddhls_gym.task.controllers"])
def test_core_layers_work_without_gymnasium(module):
    """With gymnasium made unimportable, the physics core and the baselines still import and step."""
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            f"import {module}\n"
            "import numpy as np\n"
            "from ddhls_gym.physics import Plant\n"
            "from ddhls_gym.task.controllers import make_controller\n"
            "from ddhls_gym.task.observation import N_OBS\n"
            "p = Plant(); p.reset(); p.step([0.0, 0.0])\n"
            "for name in ('pid', 'aaca', 'aaca-cc'):\n"
            "    assert make_controller(name).act(np.zeros(N_OBS, np.float32)).shape == (2,)\n"
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "ok"


@pytest.mark.parametrize("old", ["ddhls_gym.evaluate", "ddhls_gym.references", "ddhls_gym.envs.residual_env",
                                 "ddhls_gym.observation", "ddhls_gym.controllers"])
def test_an_earlier_module_path_imports_the_module_at_its_new_place(old):
    import importlib

    from ddhls_gym._moved import MOVED

    module = importlib.import_module(old)
    assert module is importlib.import_module(MOVED[old])
    assert module.__spec__.name == MOVED[old] == module.__name__  # its own identity, not the alias's


def test_every_earlier_module_path_names_an_existing_module():
    from ddhls_gym._moved import MOVED

    modules = package_modules()
    assert all(new in modules and old not in modules for old, new in MOVED.items())
