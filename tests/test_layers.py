"""Layers point down: ``agents -> baselines -> ris_uav_env``, checked in fresh interpreters
whose import system refuses the layers above (a meta-path hook that raises on them)."""

import ast
import graphlib
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

BLOCKER = """
import sys

class Blocker:
    def __init__(self, blocked):
        self.blocked = blocked

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.blocked:
            raise ImportError("layer violation: " + name + " imported")
        return None

sys.meta_path.insert(0, Blocker(BLOCKED))
"""

CORE_EPISODES = """
import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import registry

import ris_uav_env
from ris_uav_env import average_rate, draw_flight, Scenario

ids = sorted(i for i in registry if i.startswith("RisUav"))
assert {"RisUav-v0", "RisUavRandom-v0"} <= set(ids), ids
for env_id in ids:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, done, truncated, info = env.step(env.action_space.sample())
    # R-bar of eq. (8), or the objective of a multi-user variant (min or sum of the R-bar_k).
    assert info["objective" if "objective" in info else "average_rate"] > 0
    envs = gym.make_vec(env_id, num_envs=2)
    envs.reset(seed=0)
    envs.step(envs.action_space.sample())
sc = Scenario(T=60)
channel, theta = draw_flight(sc, 0, "random")
assert average_rate(sc, channel, np.linspace(sc.q_0, sc.q_F, sc.N), "random", theta) > 0
import ris_uav_env.bench, ris_uav_env.energy, ris_uav_env.records, ris_uav_env.rendering, ris_uav_env.seeds
print("episodes", len(ids))
"""

BASELINES_RUN = """
import numpy as np

import baselines
from baselines import bounds, compare, composition, energy, feasibility, heuristic, mobility, multiuser, npb
from baselines.energy import figures, scores, timing
from baselines.mobility import sweep
import baselines.mobility.timing
from baselines.multiuser import report
from baselines import reproduce, scaling, sca, settings
from ris_uav_env import Scenario, draw_flight

for env_id in ("RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0"):
    assert settings.setting_of(env_id).baselines({}, {}), env_id

sc = Scenario(T=60)
results, bound = compare.compare_seed(sc, 0, compare.paper_methods())
assert all(r.average_rate <= bound for r in results.values())
users = np.array(((0.0, 70.0), (100.0, -50.0)))
flight = multiuser.Flight(sc, users, multiuser.draw(0, sc, users))
assert multiuser.hover_heuristic(flight).min_rate <= multiuser.upper_bound(flight)
print("baselines ok")
"""


def _run(blocked: set[str], code: str) -> str:
    script = f"BLOCKED = {sorted(blocked)!r}\n" + BLOCKER + textwrap.dedent(code)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_the_blocker_blocks():
    with pytest.raises(AssertionError, match="layer violation"):
        _run({"agents"}, "import agents")


def test_core_runs_every_registered_env_without_baselines_or_agents():
    assert "episodes" in _run({"baselines", "agents"}, CORE_EPISODES)


def test_baselines_run_without_agents():
    assert "baselines ok" in _run({"agents"}, BASELINES_RUN)


def test_no_module_imports_a_layer_above_it():
    """Every module, read statically (lazy imports inside functions count too)."""
    root = Path(__file__).resolve().parents[1]
    banned = {"ris_uav_env": {"baselines", "agents"}, "baselines": {"agents"}}
    offences = []
    for package, above in banned.items():
        for path in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module]
                else:
                    continue
                offences += [f"{path.relative_to(root)}: {n}" for n in names if n.split(".")[0] in above]
    assert not offences, offences


def test_no_agents_module_or_command_is_named_after_a_setting():
    """One pipeline above the envs (issue 22): the settings' own files are in ``baselines``
    (``variants.py``, and the packages ``multiuser/``, ``energy/``, ``mobility/``, whose command
    modules are the generic commands' families); ``agents`` and the commands are generic."""
    from pathlib import Path

    from agents.cli import COMMANDS

    words = ("multiuser", "variant", "generalist", "random", "energy", "bits", "csi", "mobility", "moving")
    root = Path(__file__).resolve().parents[1]
    named = [p.name for p in (root / "agents").glob("*.py") if any(w in p.stem for w in words)]
    named += [c for c in COMMANDS if any(w in c for w in words)]
    assert not named, named
    own = {"variants", "multiuser", "energy", "mobility"}
    outside = [
        str(p.relative_to(root))
        for p in (root / "baselines").rglob("*.py")
        if any(w in part for part in p.relative_to(root / "baselines").with_suffix("").parts[-1:] for w in words)
        and p.with_suffix("").name not in own
    ]
    assert not outside, outside


# ------------------------------------------------------------------ the import graph, read statically
PACKAGES = ("ris_uav_env", "baselines", "agents")
EXTRAS = frozenset(
    {"torch", "stable_baselines3", "cvxpy", "clarabel", "scipy", "joblib", "matplotlib", "tqdm", "tensorboard"}
    | {"yaml", "rich", "threadpoolctl", "ray", "jax", "optax", "equinox", "pygame", "moviepy", "PIL", "rliable"}
    | {"pettingzoo"}
)
"""The import names of the optional extras' packages (pyproject.toml): what a function-level import may keep lazy."""
LAZY_MODULES = frozenset(
    {
        "agents.sb3_adapter",
        "baselines.composition",
        "baselines.discrete",
        "baselines.energy",
        "baselines.energy.figures",
        "baselines.energy.scores",
        "baselines.mobility",
        "baselines.multiuser",
        "baselines.practical",
        "baselines.practical_sweep",
        "baselines.sca",
        "ris_uav_env.functional",
    }
)
"""The project's modules imported inside functions, each because its top-level imports load an
extra (cvxpy, torch, jax): every other import of the project is at the top of its module."""


ROOT = Path(__file__).resolve().parents[1]
Imports = list[tuple[int, list[str]]]
"""(line, the names an import statement imports), of each import inside a function."""


def _modules(root: Path = ROOT) -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (root / package).rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(name: str, path: Path) -> tuple[set[str], Imports]:
    """The modules ``name`` imports at its top level, and each function-level import (line, names)."""

    def named(node: ast.Import | ast.ImportFrom) -> list[str]:
        if isinstance(node, ast.Import):
            return [alias.name for alias in node.names]
        base = node.module or ""
        if node.level:
            base = name if path.name == "__init__.py" else name.rpartition(".")[0]
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            base = f"{base}.{node.module}" if node.module else base
        return [base, *(f"{base}.{alias.name}" for alias in node.names)]

    top: set[str] = set()
    inner: Imports = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and getattr(child, "module", None) != "__future__":
                if in_function:
                    inner.append((child.lineno, named(child)))
                else:
                    top.update(named(child))
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(ast.parse(path.read_text()), False)
    return top, inner


def _graph(
    root: Path = ROOT,
) -> tuple[dict[str, set[str]], dict[str, set[str]], dict[str, list[tuple[int, list[str]]]]]:
    """Module -> the project modules it imports (anywhere, function level included; importing
    ``a.b.c`` imports the packages ``a.b`` and ``a`` too), module -> the extras its top level
    loads, and module -> its function-level imports."""
    modules = _modules(root)

    def owner(imported: str) -> str | None:
        while imported and imported not in modules:
            imported = imported.rpartition(".")[0]
        return imported or None

    def with_parents(module: str) -> set[str]:
        parts = module.split(".")
        return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}

    edges: dict[str, set[str]] = {}
    top_edges: dict[str, set[str]] = {}
    extras: dict[str, set[str]] = {}
    inner: dict[str, Imports] = {}
    for name, path in modules.items():
        top, inner[name] = _imports(name, path)
        every = top | {n for _, names in inner[name] for n in names}
        edges[name] = {m for n in every if (m := owner(n)) and m != name}
        top_edges[name] = {p for n in top if (m := owner(n)) for p in with_parents(m)} - {name}
        top_edges[name] |= with_parents(name) - {name}
        extras[name] = {n.split(".")[0] for n in top} & EXTRAS
    loads: dict[str, set[str]] = {}
    for name in modules:
        seen, stack, found = set(), [name], set()
        while stack:
            module = stack.pop()
            if module not in seen:
                seen.add(module)
                found |= extras.get(module, set())
                stack += sorted(top_edges.get(module, set()))
        loads[name] = found
    return edges, loads, inner


def test_the_import_graph_has_no_cycle():
    """Function-level imports count: a cycle of lazy imports is a circle of modules all the same."""
    edges, _, _ = _graph()
    try:
        tuple(graphlib.TopologicalSorter(edges).static_order())
    except graphlib.CycleError as exc:
        pytest.fail(f"import cycle: {' -> '.join(exc.args[1])}")


def test_the_graph_reader_finds_a_cycle_through_a_function_level_import(tmp_path):
    package = tmp_path / "ris_uav_env"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("def f():\n    from ris_uav_env import b\n")
    (package / "b.py").write_text("from . import c\n")
    (package / "c.py").write_text("import ris_uav_env.a\n")
    edges, _, inner = _graph(tmp_path)
    assert edges["ris_uav_env.a"] == {"ris_uav_env", "ris_uav_env.b"} and inner["ris_uav_env.a"][0][0] == 2
    with pytest.raises(graphlib.CycleError):
        tuple(graphlib.TopologicalSorter(edges).static_order())


def test_function_level_imports_only_keep_an_extra_lazy():
    """An import inside a function is of an extra's package, or of one of ``LAZY_MODULES``, whose
    top level loads an extra; and each of ``LAZY_MODULES`` does load one (none is listed in vain)."""
    modules = _modules()
    _, loads, inner = _graph()
    offences = []
    lazily_imported = set()
    for name, imports in inner.items():
        for line, names in imports:
            if names[0].split(".")[0] in EXTRAS:
                continue
            targets = {n for n in names if n in modules}
            if targets & LAZY_MODULES:
                lazily_imported |= targets & LAZY_MODULES
                continue
            offences.append(f"{modules[name].name}:{line}: {names[0]}")
    assert not offences, offences
    assert lazily_imported == LAZY_MODULES, sorted(LAZY_MODULES - lazily_imported)
    assert all(loads[m] for m in LAZY_MODULES), {m: loads[m] for m in LAZY_MODULES if not loads[m]}
