"""The shells hold no setting-specific branch: settings are parts (``ris_uav_env.parts``,
``ris_uav_env.functional_parts``), each owning its state and its hook, and the shells call every
hook on every setting.

Every branch in the shells' classes (``if``, ``elif``, a conditional expression, ``while``, a
comprehension's ``if``, ``isinstance``) is counted, in the manner of ``tests/test_layers.py``,
and each must be listed in ``ALLOWED`` with the reason it is not about the setting: the
Gymnasium API (reset before step, a flight that is over, the autoreset, rendering), the shape
of a caller's reset options or seed, the last slot of a flight, or the vector env's batching
(flights of one length step in lockstep). A new branch, or one that goes, fails the test until
the list says why.
"""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHELLS = ("ris_uav_env/env.py", "ris_uav_env/vector.py", "ris_uav_env/functional.py")

API = "the Gymnasium API"
OPTIONS = "the shape of the caller's reset options or seed"
LAST = "the last slot of a flight (eq. 1's endpoint and energy convention)"
BATCH = "the vector env's batching: flights of one length step in lockstep"
TRACE = "rebuilding the phase model's bound SNR under JAX (its array arguments)"

ALLOWED: dict[tuple[str, str, str], tuple[int, str]] = {
    # env.py
    ("ris_uav_env/env.py", "reset", "path is not None"): (1, OPTIONS),
    ("ris_uav_env/env.py", "step", "n == 0"): (1, API),
    ("ris_uav_env/env.py", "step", "n > N"): (1, API),
    ("ris_uav_env/env.py", "step", "last"): (2, LAST),
    ("ris_uav_env/env.py", "user_path", "self._n == 0"): (1, API),
    ("ris_uav_env/env.py", "render", "not render_ready(self.render_mode, self._n > 0)"): (1, API),
    # vector.py
    ("ris_uav_env/vector.py", "__init__", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "reset", "isinstance(seed, (int, np.integer))"): (2, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "isinstance(options, (list, tuple))"): (2, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "o is None"): (1, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "options is None"): (1, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "isinstance(value, (list, tuple))"): (1, OPTIONS),
    (
        "ris_uav_env/vector.py",
        "_user_paths",
        "per_env and all((v is None or isinstance(v, np.ndarray) for v in value))",
    ): (1, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "isinstance(v, np.ndarray)"): (1, OPTIONS),
    ("ris_uav_env/vector.py", "_user_paths", "value is None"): (1, OPTIONS),
    ("ris_uav_env/vector.py", "_start", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "_reset_info", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "step", "not self._started"): (1, API),
    ("ris_uav_env/vector.py", "step", "self._pending is not None"): (1, API),
    ("ris_uav_env/vector.py", "step", "self._lockstep"): (2, BATCH),
    ("ris_uav_env/vector.py", "step", "not flown.last"): (1, LAST),
    ("ris_uav_env/vector.py", "step", "active is self._all"): (1, API),
    ("ris_uav_env/vector.py", "step", "clipped is None"): (2, API),
    ("ris_uav_env/vector.py", "step", "not ended"): (1, API),
    ("ris_uav_env/vector.py", "step", "self.autoreset_mode == AutoresetMode.NEXT_STEP"): (1, API),
    ("ris_uav_env/vector.py", "_same_step_reset", "live.any()"): (2, API),
    ("ris_uav_env/vector.py", "_summaries", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "_path_buffer", "sys.getrefcount(buffer) <= 3"): (1, BATCH),
    ("ris_uav_env/vector.py", "_obs", "k is None"): (1, API),
    (
        "ris_uav_env/vector.py",
        "fly",
        "not self._started or self._pending is not None or np.any(self._n != 1)",
    ): (1, API),
    ("ris_uav_env/vector.py", "fly", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "_require_reset", "self._rngs is None"): (1, API),
    ("ris_uav_env/vector.py", "trajectories", "self._lockstep"): (1, BATCH),
    ("ris_uav_env/vector.py", "render", "self.render_mode is None"): (1, API),
    ("ris_uav_env/vector.py", "render", "self._last_rate is None"): (1, API),
    # functional.py
    ("ris_uav_env/functional.py", "__init__", "'render_mode' in kwargs"): (1, API),
    ("ris_uav_env/functional.py", "default_params", "dtype is None"): (1, API),
    ("ris_uav_env/functional.py", "_link", "is_jax(a)"): (1, TRACE),
    ("ris_uav_env/functional.py", "snr_of", "isinstance(probe, Scenario)"): (2, TRACE),
    ("ris_uav_env/functional.py", "snr_of", "value is None"): (1, TRACE),
}

SETTING_WORDS = (
    "phase_model",
    "objective",
    "motion",
    "sampler",
    "action_model",
    "observer",
    "population",
    "users",
    "a_max",
    "multi",
    "moving",
    "moved",
    "bounded",
    "slotwise",
    "per_slot",
    "per_joule",
    "schedule",
    "Phases",
    "varying",
    "U ",
)
"""Words of the parts and their old flags: no allowed branch may test one."""


def branches(path: str) -> Counter[tuple[str, str, str]]:
    """The branches of the classes of ``path``: (path, method, test source), counted."""
    found: Counter[tuple[str, str, str]] = Counter()

    def walk(node: ast.AST, function: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else function
            if isinstance(child, (ast.If, ast.IfExp, ast.While)):
                found[(path, name, ast.unparse(child.test))] += 1
            elif isinstance(child, ast.comprehension):
                for test in child.ifs:
                    found[(path, name, ast.unparse(test))] += 1
            elif isinstance(child, ast.Call) and isinstance(child.func, ast.Name) and child.func.id == "isinstance":
                found[(path, name, ast.unparse(child))] += 1
            elif isinstance(child, ast.Match):
                found[(path, name, ast.unparse(child.subject))] += 1
            walk(child, name)

    tree = ast.parse((ROOT / path).read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            walk(node, node.name)
    return found


@pytest.mark.parametrize("path", SHELLS)
def test_every_branch_in_the_shells_is_one_the_list_says_is_not_about_the_setting(path: str) -> None:
    found = branches(path)
    allowed = Counter({key: count for key, (count, _) in ALLOWED.items() if key[0] == path})
    unlisted = {key[1:]: n for key, n in (found - allowed).items()}
    stale = {key[1:]: n for key, n in (allowed - found).items()}
    assert not unlisted, f"{path}: branches not in ALLOWED (settings belong in a part's hook): {unlisted}"
    assert not stale, f"{path}: ALLOWED lists branches that are gone: {stale}"


def test_no_allowed_branch_tests_a_part_or_a_setting_flag() -> None:
    offending = [key for key in ALLOWED if any(word in key[2] for word in SETTING_WORDS)]
    assert not offending, offending


def test_the_counter_sees_a_setting_branch_written_the_old_way(tmp_path: Path) -> None:
    """The counter would catch the flags of old (``if self._multiuser``, ``isinstance`` on a
    phase class), so the list above is not empty by blindness."""
    old = tmp_path / "old.py"
    old.write_text(
        "class Env:\n"
        "    def step(self, a):\n"
        "        if self._multiuser:\n"
        "            pass\n"
        "        x = 1 if self._a_max is not None else 0\n"
        "        return isinstance(self.phase_model, RandomPhases)\n"
    )
    found = branches(str(old))  # an absolute path: ROOT / path is path
    assert sum(found.values()) == 3
    assert any("_multiuser" in key[2] for key in found)
    assert any("Phases" in key[2] for key in found)


def test_the_shells_import_no_phase_model_class() -> None:
    """The functional shell used to test ``isinstance`` on phase classes; the models now draw
    their own functional state (``PhaseModel.functional_state``)."""
    for path in SHELLS:
        tree = ast.parse((ROOT / path).read_text())
        names = {
            alias.name
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module == "ris_uav_env.phases"
            for alias in node.names
        }
        assert not {name for name in names if name.endswith("Phases")}, (path, names)
