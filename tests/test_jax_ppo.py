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
        (["--seeds", "1", "1"], "--seeds 1 1: a seed named twice"),
        (["--seed", "2", "--seeds", "3"], "--seed and --seeds: give one"),
        (["--seeds", "-1"], "training seeds must lie in"),
        (["--cpu-devices", "0"], "--cpu-devices 0: must be >= 1"),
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


TINY = {**SMALL, "n_envs": 4, "n_minibatches": 2, "total_timesteps": 800}
"""Two updates of four 100-slot rollouts: seeds vmapped together against the same seeds in other lists."""


def test_the_default_prng_mixes_a_batch_of_keys_and_the_seeds_prng_does_not() -> None:
    """Why ``fit_seeds`` keys its runs with ``SEEDS_PRNG_IMPL``: under ``vmap`` a key's draws are its
    own with threefry, but depend on the other keys of the batch with ``PRNG_IMPL``."""
    import jax
    import jax.numpy as jnp

    def row_1(impl: str, seeds: list[int]) -> np.ndarray:
        keys = jax.vmap(lambda s: jax.random.key(s, impl=impl))(jnp.asarray(seeds, dtype=jnp.uint32))
        return np.asarray(jax.vmap(lambda k: jax.random.uniform(k, (3,)))(keys)[1])

    assert not np.array_equal(row_1(jax_ppo.PRNG_IMPL, [3, 4]), row_1(jax_ppo.PRNG_IMPL, [5, 4]))
    np.testing.assert_array_equal(row_1(jax_ppo.SEEDS_PRNG_IMPL, [3, 4]), row_1(jax_ppo.SEEDS_PRNG_IMPL, [5, 4]))


def _trainer() -> Any:
    from ris_uav_env import functional

    env, params = functional.make("RisUav-v0", **ENV_KWARGS)
    return jax_ppo.make_train(env, params, jax_ppo.config_from(TINY))


@pytest.mark.slow
def test_a_run_trained_with_other_seeds_is_a_function_of_its_own_seed() -> None:
    """``fit_seeds`` vmaps the run over its seeds: seed 4's weights and metrics are the same beside
    seed 3 as beside seed 5 and alone (1e-5 relative: batched float32 kernels may round apart), and
    seeds 3 and 4 differ."""
    trainer = _trainer()
    together = trainer.fit_seeds([SEED, SEED + 1])
    for other in (trainer.fit_seeds([SEED + 2, SEED + 1])[1], trainer.fit_seeds([SEED + 1])[0]):
        np.testing.assert_allclose(np.asarray(other[0].params), np.asarray(together[1][0].params), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(
            np.asarray(other[1]["loss"]), np.asarray(together[1][1]["loss"]), rtol=1e-4, atol=1e-6
        )
    assert not np.allclose(np.asarray(together[0][0].params), np.asarray(together[1][0].params))


@pytest.mark.slow
def test_train_seeds_split_over_two_cpu_devices_write_a_run_each(tmp_path: Path) -> None:
    """``ris-uav train --backend jax --seeds 3 4 5 --cpu-devices 2`` (a fresh process, so that XLA makes
    the two host devices): one program on both devices, the seed list padded to four; a run folder
    per seed holding that seed's policy (``fit_seeds`` on this process's one device, 1e-5 relative)."""
    import subprocess
    import sys

    out = tmp_path / "seeds"
    params = [f"{k}={v!r}" for k, v in TINY.items() if k not in ("n_envs", "total_timesteps")]
    argv = [sys.executable, "-m", "agents.cli", "train", "--algo", "ppo", "--backend", "jax"]
    argv += ["--env-kwargs", "T=100.0", "--seeds", "3", "4", "5", "--cpu-devices", "2", "--n-envs", "4"]
    argv += ["--timesteps", str(TINY["total_timesteps"]), "--eval-episodes", "1", "--out", str(out), "--params"]
    subprocess.run([*argv, *params], check=True, capture_output=True, cwd=Path(__file__).resolve().parents[1])
    assert sorted(p.name for p in out.iterdir()) == ["seed3", "seed4", "seed5"]
    trainer = _trainer()
    runs = trainer.fit_seeds([3, 4, 5])
    for seed, (runner, _) in zip((3, 4, 5), runs, strict=True):
        run = json.loads((out / f"seed{seed}" / "run.json").read_text())
        assert run["seeds_in_program"] == [3, 4, 5]
        assert len(run["jax"]["devices"]) == 2
        assert json.loads((out / f"seed{seed}" / "config.json").read_text())["seed"] == seed
        zipped = read_model(out / f"seed{seed}" / "model.zip")
        arrays = jax_ppo.policy_arrays(runner, trainer.unravel, trainer.config)
        np.testing.assert_allclose(
            zipped.state_dict["action_net.weight"].numpy().T, arrays["pi_w2"], rtol=1e-5, atol=1e-6
        )


def test_an_sb3_run_refuses_the_jax_only_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for extra in (["--seeds", "1", "2"], ["--cpu-devices", "2"]):
        assert main(["train", "--algo", "ppo", "--out", str(tmp_path / "r"), *extra]) == 2
        assert "with --backend jax only" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
