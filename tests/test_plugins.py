"""A setting from outside the package reaches every command through the ``ris_uav_env.settings``
entry points (``ris_uav_env.plugins``): the tutorial's toy setting (``docs/tutorials/toy_setting.py``)
as an installed package, a module plus a ``*.dist-info`` with its ``entry_points.txt`` on
``sys.path``, run by ``ris-uav bench``, ``train`` (a smoke budget), ``evaluate``, ``compare`` and
``figures`` (a family of its own) in fresh interpreters, with no edit to the package."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TOY_FILE = ROOT / "docs" / "tutorials" / "toy_setting.py"
ENTRY_POINTS = """\
[ris_uav_env.settings]
toy = toy_setting
toy-figures = toy_setting:CAPPED_SUMMARY
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder that is an installed distribution: the toy module and its dist-info."""
    site = tmp_path_factory.mktemp("site")
    shutil.copy(TOY_FILE, site / "toy_setting.py")
    info = site / "toy_setting_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-setting-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    return site


def _ris_uav(site: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)]), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *argv], capture_output=True, text=True, cwd=cwd, env=env, timeout=600
    )


def _ok(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_the_entry_point_is_found_and_an_unknown_id_suggests_it(site: Path, tmp_path: Path) -> None:
    code = "from ris_uav_env.plugins import env_ids; print(env_ids())"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert "ToyPolar-v0" in done.stdout
    refused = _ris_uav(site, tmp_path, "bench", "--env", "ToyPolar-v1", "--quick", "--out", str(tmp_path / "b"))
    assert refused.returncode == 2
    assert refused.stderr.strip() == (
        "ris-uav bench: error: --env ToyPolar-v1: unknown env id (did you mean 'ToyPolar-v0'?); registered: "
        "RisUav-v0, RisUavRandom-v0, RisUavMultiUser-v0, RisUavMultiUserRandom-v0, RisUavMultiUav-v0, ToyPolar-v0"
    )
    assert not (tmp_path / "b").exists()


@pytest.mark.slow
def test_bench_train_evaluate_compare_and_figures_run_a_setting_from_outside(site: Path, tmp_path: Path) -> None:
    bench = ["bench", "--env", "ToyPolar-v0", "--quick", "--sizes", "1", "4", "--ppo-n-envs", "--sca-N"]
    _ok(_ris_uav(site, tmp_path, *bench, "--functional-sizes", "--out", "bench"))
    report = json.loads((tmp_path / "bench" / "bench_quick.json").read_text())
    assert report["settings"]["env_id"] == "ToyPolar-v0" and report["vector"]

    # The user's own hyperparameters, keyed by their id (the package's yml knows only its own).
    table = yaml.safe_load((ROOT / "agents" / "hyperparams" / "ppo.yml").read_text())
    (tmp_path / "toy.yml").write_text(yaml.safe_dump({"ToyPolar-v0": table["RisUav-v0"]}))
    train = ["train", "--algo", "ppo", "--env", "ToyPolar-v0", "--hyperparams", "toy.yml", "--env-kwargs", "T=60"]
    train += ["--timesteps", "256", "--n-envs", "2", "--params", "n_steps=128", "batch_size=64"]
    train += ["--eval-freq", "200", "--eval-episodes", "2", "--checkpoint-freq", "200", "--no-progress"]
    _ok(_ris_uav(site, tmp_path, *train, "--out", "run"))
    assert json.loads((tmp_path / "run" / "config.json").read_text())["env"] == "ToyPolar-v0"

    # The setting is read from the model zip: the toy's "rate" family, HT/PB its reference.
    evaluate = ["evaluate", "--model", "run/model.zip", "--episodes", "2", "--plot-draws", "0", "--no-progress"]
    _ok(_ris_uav(site, tmp_path, *evaluate, "--json", "eval/evaluation.json"))
    record = json.loads((tmp_path / "eval" / "evaluation.json").read_text())
    assert record["env_id"] == "ToyPolar-v0" and set(record["average_rate"]) == {"PPO", "HT/PB"}
    assert all(len(rates) == 2 and min(rates) > 0 for rates in record["average_rate"].values())

    _ok(
        _ris_uav(
            site, tmp_path, "compare", "--env", "ToyPolar-v0", "--env-kwargs", "T=60", "--draws", "2", "--out", "c"
        )
    )
    draws = json.loads((tmp_path / "c" / "instances.json").read_text())
    assert "HT/PB" in json.dumps(draws) and (tmp_path / "c" / "instances.md").is_file()

    # A family from outside: the entry point names the Family object (its module registers it too).
    figures = ["figures", "--env", "ToyPolar-v0", "--evaluation", "eval/evaluation.json", "--out", "figs"]
    _ok(_ris_uav(site, tmp_path, *figures))
    summary = (tmp_path / "figs" / "capped.md").read_text()
    assert "| PPO |" in summary and "| HT/PB |" in summary and "ris-uav figures --env ToyPolar-v0" in summary
