"""PPO in JAX (``agents.jax_ppo``, ``ris-uav train --backend jax``): a short run learns, is a function
of its seed, and its policy flies the NumPy env; bad input is one line and exit status 2."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("jax")
pytest.importorskip("optax")

from agents import jax_ppo
from agents.cli import main
from agents.policy import load_policy, read_model
from ris_uav_env.seeds import validation_seeds

jax_ppo.limit_threads(1)

ENV_KWARGS = {"T": 100.0}
"""A 100-slot flight (1000 m at up to 25 m per slot, 60 slots to spare): episodes end often in a
short run, and the slots to spare are worth flying towards the user."""
SMALL = {
    "n_envs": 8,
    "n_steps": 100,
    "n_epochs": 10,
    "n_minibatches": 4,
    "hidden": (32, 32),
    "anneal_lr": False,
    "learning_rate": 1e-3,
}
STEPS = 32_000
SEED = 3


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One ``ris-uav train --backend jax`` run of the small configuration."""
    out = tmp_path_factory.mktemp("jax-ppo") / "run"
    params = [f"{k}={v!r}" for k, v in SMALL.items() if k != "n_envs"]
    argv = ["train", "--algo", "ppo", "--backend", "jax", "--env-kwargs", "T=100.0", "--seed", str(SEED)]
    argv += ["--timesteps", str(STEPS), "--n-envs", str(SMALL["n_envs"]), "--eval-episodes", "3", "--out", str(out)]
    assert main([*argv, "--params", *params]) == 0
    return out


def fly(policy: Any, seeds: list[int]) -> float:
    """Mean R-bar of ``policy`` on the NumPy env's draws ``seeds``."""
    return float(np.mean(jax_ppo.validation_rates(policy, "RisUav-v0", ENV_KWARGS, seeds)))


@pytest.mark.slow
def test_the_run_folder_holds_a_policy_that_flies_the_numpy_env(cli_run: Path) -> None:
    assert sorted(p.name for p in cli_run.iterdir()) == ["config.json", "evaluations.json", "model.zip", "run.json"]
    # The one model format of both backends: read as an SB3 model zip is.
    policy = load_policy(cli_run / "model.zip")
    assert policy.metadata["backend"] == "jax" and policy.model_zip.algo == "ppo"
    assert policy.metadata["env_kwargs"] == ENV_KWARGS and policy.metadata["num_timesteps"] == STEPS
    evaluations = json.loads((cli_run / "evaluations.json").read_text())
    assert evaluations["seeds"] == validation_seeds(3)
    # The recorded score is the NumPy env's R-bar of the saved policy.
    assert np.mean(evaluations["average_rate"][0]) == pytest.approx(fly(policy, validation_seeds(3)), rel=1e-9)
    run = json.loads((cli_run / "run.json").read_text())
    assert run["wall_time_s"] > 0 and "--backend jax" in run["command"]
    action, _ = policy.predict(np.zeros((5, 6), np.float32))
    assert action.shape == (5, 2) and np.all(np.abs(action) <= 1.0)


@pytest.mark.slow
def test_ris_uav_evaluate_scores_a_jax_trained_policy(cli_run: Path, tmp_path: Path) -> None:
    """Issue 32: ``evaluate`` answered "no ris_uav_normalisation.json inside" a JAX run's policy."""
    record_path = tmp_path / "evaluation.json"
    argv = ["evaluate", "--model", str(cli_run / "model.zip"), "--name", "JAX PPO", "--episodes", "2"]
    assert main([*argv, "--plot-draws", "0", "--no-progress", "--json", str(record_path)]) == 0
    record = json.loads(record_path.read_text())
    assert record["env_id"] == "RisUav-v0" and record["env_kwargs"] == ENV_KWARGS
    flown = record["average_rate"]["JAX PPO"]
    assert flown == pytest.approx(
        jax_ppo.validation_rates(load_policy(cli_run / "model.zip"), "RisUav-v0", ENV_KWARGS, record["seeds"]), rel=1e-9
    )


@pytest.mark.slow
def test_a_short_run_beats_its_initial_policy_and_is_a_function_of_its_seed(cli_run: Path) -> None:
    """Trained in this process with the CLI run's configuration and seed: the same weights
    (bit for bit), and a policy that flies the validation draws better than its initialisation;
    another seed gives other weights."""
    from ris_uav_env import functional

    config = jax_ppo.config_from({**SMALL, "total_timesteps": STEPS})
    env, params = functional.make("RisUav-v0", **ENV_KWARGS)
    trainer = jax_ppo.make_train(env, params, config)
    runner, metrics = trainer.fit(SEED)
    arrays = jax_ppo.policy_arrays(runner, trainer.unravel, config)
    zipped = read_model(cli_run / "model.zip")
    depth = sum(1 for k in arrays if k.startswith("pi_w"))
    names = [f"mlp_extractor.policy_net.{2 * i}" for i in range(depth - 1)] + ["action_net"]
    for i, name in enumerate(names):
        np.testing.assert_array_equal(zipped.state_dict[f"{name}.weight"].numpy().T, arrays[f"pi_w{i}"], err_msg=name)
        np.testing.assert_array_equal(zipped.state_dict[f"{name}.bias"].numpy(), arrays[f"pi_b{i}"], err_msg=name)
    np.testing.assert_array_equal(zipped.state_dict["log_std"].numpy(), arrays["log_std"])
    for key, name in (("mean", "obs_mean"), ("var", "obs_var")):
        np.testing.assert_array_equal(np.asarray(zipped.record[key], np.float32), arrays[name], err_msg=name)
    # The zip's actor (agents.policy's) flies what the arrays' does, the same products in float32.
    obs = np.random.default_rng(1).normal(size=(16, trainer.n_obs)).astype(np.float32) * 100.0
    np.testing.assert_allclose(
        load_policy(cli_run / "model.zip").predict(obs)[0],
        jax_ppo.NumpyPolicy(arrays, {}).action(obs),
        rtol=1e-6,
        atol=1e-7,
    )

    # The NumPy actor is the JAX one: the clipped mean of the normalised observation.
    import jax.numpy as jnp

    obs = np.random.default_rng(0).normal(size=(16, trainer.n_obs)).astype(np.float32)
    normalised = jax_ppo._normalise(runner.obs_moments, jnp.asarray(obs), jax_ppo.CLIP_OBS)
    mean = jax_ppo._mlp(trainer.unravel(runner.params)["pi"], normalised, jnp.tanh)
    np.testing.assert_allclose(
        jax_ppo.NumpyPolicy(arrays, {}).action(obs), np.clip(np.asarray(mean), -1, 1), rtol=1e-5, atol=1e-6
    )
    # The initial networks, on raw observations (no statistics yet).
    unnormalised = dataclasses.replace(config, norm_obs=False)
    start = runner._replace(params=trainer.initial(SEED))
    initial = jax_ppo.NumpyPolicy(jax_ppo.policy_arrays(start, trainer.unravel, unnormalised), {})
    seeds = validation_seeds(5, first=100)
    before, after = fly(initial, seeds), fly(jax_ppo.NumpyPolicy(arrays, {}), seeds)
    # Measured: 0.23 -> 1.06 bps/Hz on these draws.
    assert after > before + 0.3, (before, after)
    returns = np.asarray(metrics["episode_return"])
    returns = returns[~np.isnan(returns)]
    assert returns[-5:].mean() > returns[:5].mean()
    # Another seed, the same compiled program: other weights.
    other = np.asarray(trainer.fit(SEED + 1)[0].params)
    assert np.all(np.isfinite(other)) and not np.array_equal(other, np.asarray(runner.params))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--params", "n_epochs=0"], "n_epochs = 0: expected an int >= 1"),
        (["--params", "warp=3"], "--params warp: not a JAX PPO setting"),
        (["--params", "learning_rate='fast'"], "--params learning_rate='fast': expected a float"),
        (["--params", "n_minibatches=7"], "n_minibatches = 7 does not divide the rollout"),
        (["--timesteps", "0"], "--timesteps 0: must be >= 1"),
        (["--timesteps", "10"], "less than one rollout"),
        (["--resume"], "--resume: not with --backend jax"),
        (["--eval-freq", "100"], "--eval-freq: not with --backend jax"),
        (["--env", "CartPole-v1"], "not a ris_uav_env id"),
        (["--env-kwargs", "T=-5"], "T"),
        (["--seed", "-1"], "training seeds must lie in"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--backend", "jax", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ris-uav train: error: ") and message in err[0], err
    assert not out.exists()


def test_sac_and_a_used_folder_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--algo", "sac", "--backend", "jax", "--out", str(tmp_path / "r")]) == 2
    assert "--backend jax trains PPO only" in capsys.readouterr().err
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "mine.txt").write_text("keep")
    assert main(["train", "--algo", "ppo", "--backend", "jax", "--out", str(tmp_path / "used")]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "used").iterdir()] == ["mine.txt"]


def test_a_file_that_is_not_a_policy_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "policy.npz"
    np.savez(path, weights=np.zeros(3))
    with pytest.raises(ValueError, match=r"not a policy\.npz of ris-uav train --backend jax"):
        jax_ppo.load_policy(path)
    (tmp_path / "text.npz").write_text("no")
    with pytest.raises(ValueError, match=r"not a policy\.npz"):
        jax_ppo.load_policy(tmp_path / "text.npz")
