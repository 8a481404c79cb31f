"""Smoke tests of the agents: training from the CLI, loading on raw observations, evaluation.

The runs are tiny (T = 60 s, a few hundred to two thousand steps) and shared through
module-scoped fixtures, so the file takes seconds, not minutes.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from conftest import T_SMALL

import ris_uav_env  # noqa: F401  (registers RisUav-v0)
from agents import load_policy
from agents.cli import COMMANDS, main
from agents.hyperparams import load_hyperparams
from agents.policy import NumpyActor, read_record
from ris_uav_env import seeds
from ris_uav_env.options import parse_env_kwargs


def train(tmp: Path, algo: str, *extra: str) -> Path:
    out = tmp / algo
    argv = ["train", "--algo", algo, "--n-envs", "2", "--env-kwargs", f"T={T_SMALL}", "--out", str(out)]
    argv += ["--eval-freq", "200", "--eval-episodes", "2", "--checkpoint-freq", "200", "--no-progress", *extra]
    assert main(argv) == 0
    return out


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One PPO rollout: n_steps * n_envs steps.
    runs = tmp_path_factory.mktemp("runs")
    return train(runs, "ppo", "--timesteps", "256", "--params", "n_steps=128", "batch_size=64")


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train(tmp_path_factory.mktemp("runs"), "sac", "--timesteps", "400", "--params", "learning_starts=100")


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_of_every_subcommand(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert "usage: ris-uav" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize("run_name", ["ppo_run", "sac_run"])
def test_training_writes_models_checkpoints_and_evaluations(run_name: str, request: pytest.FixtureRequest) -> None:
    out: Path = request.getfixturevalue(run_name)
    for name in ("model.zip", "best_model.zip", "run.json", "evaluations.json"):
        assert (out / name).is_file(), name
    assert list((out / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((out / "tb").iterdir())
    evaluations = json.loads((out / "evaluations.json").read_text())
    assert evaluations["seeds"] == seeds.validation_seeds(2)
    assert len(evaluations["timesteps"]) >= 1
    assert all(len(r) == 2 and all(0 < x < 20 for x in r) for r in evaluations["average_rate"])
    record = json.loads((out / "run.json").read_text())
    assert record["env_kwargs"] == {"T": T_SMALL} and record["timesteps"] >= 256
    assert record["command"] and record["date_utc"] and record["machine"]["nproc"] >= 1


@pytest.mark.slow
def test_resume_continues_from_the_latest_checkpoint(sac_run: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(sac_run, out)
    before = json.loads((out / "evaluations.json").read_text())
    argv = ["train", "--algo", "sac", "--n-envs", "2", "--env-kwargs", f"T={T_SMALL}", "--out", str(out)]
    argv += ["--timesteps", "800", "--eval-freq", "200", "--eval-episodes", "2", "--no-progress", "--resume"]
    argv += ["--params", "learning_starts=100"]
    assert main(argv) == 0
    after = json.loads((out / "evaluations.json").read_text())
    assert after["timesteps"][: len(before["timesteps"])] == before["timesteps"]
    assert after["timesteps"][-1] >= 800 > before["timesteps"][-1]
    assert json.loads((out / "run.json").read_text())["timesteps"] >= 800


@pytest.mark.parametrize("run_name", ["ppo_run", "sac_run"])
def test_loaded_policy_acts_on_raw_observations(run_name: str, request: pytest.FixtureRequest) -> None:
    out: Path = request.getfixturevalue(run_name)
    policy = load_policy(out / "model.zip")
    env = gym.make("RisUav-v0", T=T_SMALL)
    obs, _ = env.reset(seed=123)
    for _ in range(T_SMALL):
        action, state = policy.predict(obs, deterministic=True)
        assert state is None and action.shape == (2,) and env.action_space.contains(action)
        obs, _, terminated, _, _ = env.step(action)
        if terminated:
            break
    assert terminated
    batch = np.stack([env.observation_space.sample() for _ in range(5)])
    assert policy.predict(batch)[0].shape == (5, 2)


@pytest.mark.parametrize("run_name", ["ppo_run", "sac_run"])
def test_packed_normalisation_matches_vecnormalize(run_name: str, request: pytest.FixtureRequest) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out: Path = request.getfixturevalue(run_name)
    checkpoint = next((out / "checkpoints").glob("rl_model_*0_steps.zip"))
    # Checkpoints are packed too: a run stopped at any point leaves a loadable policy.
    steps = int(checkpoint.name.split("_")[2])
    assert load_policy(checkpoint).metadata["num_timesteps"] == steps
    # A plain SB3 save has no packed record.
    plain = out.parent / f"plain-{run_name}.zip"
    load_policy(out / "model.zip").model.save(plain)
    with pytest.raises(ValueError, match=r"no ris_uav_normalisation\.json"):
        load_policy(plain)
    vec = VecNormalize.load(str(out / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make("RisUav-v0", T=T_SMALL)]))
    policy = load_policy(out / "model.zip")
    obs = np.stack([vec.observation_space.sample() for _ in range(8)]).astype(np.float32)
    np.testing.assert_allclose(policy.normalise(obs), vec.normalize_obs(obs), rtol=1e-5, atol=1e-5)
    assert read_record(out / "model.zip")["metadata"]["algo"] == run_name[:3]


@pytest.mark.parametrize("run_name", ["ppo_run", "sac_run"])
def test_numpy_actor_matches_sb3_predict(run_name: str, request: pytest.FixtureRequest) -> None:
    out: Path = request.getfixturevalue(run_name)
    policy = load_policy(out / "model.zip")
    assert isinstance(policy.actor, NumpyActor)
    obs = np.random.default_rng(0).normal(scale=3.0, size=(64, 6)).astype(np.float32)
    expected, _ = policy.model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.actor(obs), expected, atol=1e-5)
    np.testing.assert_allclose(policy.actor(obs[0]), expected[0], atol=1e-5)


@pytest.mark.slow
def test_evaluate_on_two_draws_writes_valid_json(ppo_run: Path, sac_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "evaluation.json"
    argv = ["evaluate", "--model", str(ppo_run / "model.zip"), "--model", str(sac_run / "model.zip")]
    argv += ["--episodes", "2", "--json", str(out), "--plot", str(tmp_path / "t.png"), "--no-progress"]
    assert main(argv) == 0
    record = json.loads(out.read_text())
    assert record["seeds"] == seeds.test_seeds(2)
    assert record["env_kwargs"] == {"T": T_SMALL}
    assert set(record["summary"]) == {"PPO", "SAC", "JT&PB", "HT/PB"}
    for name, rates in record["average_rate"].items():
        assert len(rates) == 2 and all(np.isfinite(rates)), name
        # No trajectory beats the upper bound.
        assert all(r <= b + 1e-9 for r, b in zip(rates, record["upper_bound"], strict=True)), name
    assert record["summary"]["JT&PB"]["ratio_to_sca_mean"] == pytest.approx(1.0)
    low, high = record["summary"]["PPO"]["ratio_to_sca_ci95"]
    assert low <= record["summary"]["PPO"]["ratio_to_sca_mean"] <= high
    assert (tmp_path / "t.png").stat().st_size > 0
    assert out.with_suffix(".md").read_text().count("|") > 10


def test_hyperparams_parse_the_rl_zoo_strings() -> None:
    for algo in ("ppo", "sac"):
        params = load_hyperparams(algo, "RisUav-v0")
        assert isinstance(params["normalize"], dict) and isinstance(params["policy_kwargs"], dict)
        assert params["normalize"]["gamma"] == params["gamma"]
    with pytest.raises(ValueError, match="no entry"):
        load_hyperparams("ppo", "Pendulum-v1")
    with pytest.raises(ValueError, match="algo"):
        load_hyperparams("dqn", "RisUav-v0")


def test_parse_env_kwargs() -> None:
    assert parse_env_kwargs(["T=100", "phase_mode=random"]) == {"T": 100, "phase_mode": "random"}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_env_kwargs(["T"])
