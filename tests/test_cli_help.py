"""``ris-uav --help`` lists every command without importing any command's module: the run that
``results/cli/help_time.py`` times (its speed is in that record, not in a test)."""

from __future__ import annotations

import importlib.util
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
    from agents.cli import package_ids

    help_time = _script()
    _, text, _ = help_time.probe()
    ids = package_ids()
    assert "RisUavMultiUserRandom-v0" in ids
    assert all(env_id in text for env_id in ids), ids
