"""Layers point down: ``agents -> baselines -> ris_uav_env``, checked in fresh interpreters
whose import system refuses the layers above (a meta-path hook that raises on them)."""

import subprocess
import sys
import textwrap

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
    import ast
    from pathlib import Path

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
