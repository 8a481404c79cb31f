"""``ris-uav --help`` lists every command without importing any command's module: the run that
``results/cli/help_time.py`` times (its speed is in that record, not in a test)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

from agents.cli import COMMANDS

SCRIPT = Path(__file__).resolve().parents[1] / "results" / "cli" / "help_time.py"


def _script():
    spec = importlib.util.spec_from_file_location("help_time", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_help_lists_every_command_and_imports_no_heavy_module():
    help_time = _script()
    _, text, loaded = help_time.probe()
    for name, (_, help_text) in COMMANDS.items():
        assert name in text and help_text[:40] in text, name
    assert not {"torch", "cvxpy", "stable_baselines3"} & set(loaded), loaded
    assert loaded == [], loaded


def test_help_names_every_registered_id():
    """The ids a fresh interpreter registers (this process's tests register toy ids of their own)."""
    code = "from agents.cli import package_ids; print(' '.join(package_ids()))"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=SCRIPT.parents[2]
    )
    ids = done.stdout.split()
    assert "RisUavMultiUserRandom-v0" in ids and len(ids) >= 4
    _, text, _ = _script().probe()
    assert all(env_id in text for env_id in ids), ids
