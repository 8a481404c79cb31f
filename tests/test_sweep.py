"""``ris-uav sweep`` without Ray: the runs one after the other, the table, the curves, the rerun."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents.cli import main

STEPS = 256


def sweep_argv(out: Path, *extra: str) -> list[str]:
    argv = ["sweep", "--algo", "ppo", "--seeds", "0-1", "--params", "learning_rate=3e-4,1e-3", "n_steps=64"]
    argv += ["batch_size=64", "n_epochs=1", "--timesteps", str(STEPS), "--n-envs", "2", "--env-kwargs", "T=60"]
    return [*argv, "--eval-freq", "128", "--eval-episodes", "2", "--checkpoint-freq", "128", "--out", str(out), *extra]


@pytest.mark.slow
def test_local_sweep_writes_one_table_and_skips_finished_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, runs = tmp_path / "sweep", tmp_path / "runs"
    assert main(sweep_argv(out, "--runs", str(runs))) == 0
    # Fresh runs have nothing to resume, and say nothing about it.
    assert "--resume" not in capsys.readouterr().out
    doc = json.loads((out / "sweep.json").read_text())
    assert [r["tag"] for r in doc["configurations"]] == ["learning_rate=0.0003", "learning_rate=0.001"]
    for row in doc["configurations"]:
        assert row["seeds"] == [0, 1]
        assert row["final_timesteps"] == [STEPS, STEPS]
        lo, hi = row["final_ratio_mean"] - row["final_ratio_ci95"], row["final_ratio_mean"] + row["final_ratio_ci95"]
        assert 0 < row["final_ratio_min"] <= row["final_ratio_mean"] <= row["final_ratio_max"] <= 1.0001
        assert lo <= row["final_ratio_min"] and row["final_ratio_max"] <= hi
    assert sorted(p.name for p in runs.iterdir()) == [
        "learning_rate=0.0003-seed0",
        "learning_rate=0.0003-seed1",
        "learning_rate=0.001-seed0",
        "learning_rate=0.001-seed1",
    ]
    # The two seeds of a configuration are different runs.
    curves = doc["curves"]
    assert curves[0]["average_rate"] != curves[1]["average_rate"]
    assert "Command: `" in (out / "sweep.md").read_text()
    assert (out / "learning_curves.png").stat().st_size > 0
    # Rerunning without --resume is refused; with it, it finds every run finished: nothing is trained again.
    before = {p: (p / "model.zip").stat().st_mtime_ns for p in runs.iterdir()}
    assert main(sweep_argv(out, "--runs", str(runs))) == 2
    assert "holds a sweep's results: pass --resume" in capsys.readouterr().err
    assert main(sweep_argv(out, "--runs", str(runs), "--resume")) == 0
    assert {p: (p / "model.zip").stat().st_mtime_ns for p in runs.iterdir()} == before
    for run in runs.iterdir():
        assert len(json.loads((run / "attempts.json").read_text())) == 1


def test_sweep_rejects_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for extra, message in (
        (["--seeds", "4-2"], "--seeds"),
        (["--eval-freq", str(10 * STEPS)], "no evaluation"),
        (["--address", "auto"], "only with --backend ray"),
        (["--hyperparams", str(tmp_path)], "a folder, not a hyperparameter file"),
        (["--env", "RisUav-v9"], "--env RisUav-v9: unknown env id (did you mean 'RisUav-v0'?); registered: "),
    ):
        assert main([*sweep_argv(tmp_path), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ris-uav sweep: error:") and message in err[0]


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("n_steps=0", "--params n_steps=0: must be >= 1"),
        ("learning_rat=1e-4,3e-4", "--params learning_rat: not a parameter of PPO"),
        ("learning_rate=3e-4,'fast'", "--params learning_rate='fast': expected a finite number"),
    ],
)
def test_sweep_checks_every_run_before_training_any(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], params: str, message: str
) -> None:
    out = tmp_path / "sweep"
    argv = ["sweep", "--algo", "ppo", "--seeds", "0-1", "--params", "batch_size=64", params, "--timesteps", str(STEPS)]
    argv += ["--n-envs", "2", "--env-kwargs", "T=60", "--eval-freq", "128", "--eval-episodes", "2", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ris-uav sweep: error:") and message in err[0], err
    assert not out.exists()
