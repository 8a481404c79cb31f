"""``ris-uav train --resume`` never unpickles a file of the run folder (``agents.checkpoints``).

A run folder gets a pickle payload (an object whose unpickling creates a marker file) in its
newest checkpoint: in the ``:serialized:`` fields of the zip's ``data``, in its optimiser state,
and as the normalisation statistics (an older version's ``.pkl``, or the ``.json`` replaced by a
pickle). SB3's own ``load`` and ``VecNormalize.load`` run it (checked first, so the tests can
fail); ``--resume`` refuses the checkpoint in one line, and the marker never appears. What it
restores equals what SB3's ``load`` restores from a clean checkpoint.
"""

from __future__ import annotations

import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from test_safe_load import Payload, inject

from agents import checkpoints
from agents.cli import main

PARAMS = ["n_steps=64", "batch_size=64", "n_epochs=1"]


def train_argv(out: Path, *extra: str, timesteps: int = 256) -> list[str]:
    argv = ["train", "--algo", "ppo", "--n-envs", "2", "--env-kwargs", "T=60", "--no-progress", "--out", str(out)]
    argv += ["--eval-freq", "128", "--eval-episodes", "2", "--checkpoint-freq", "128"]
    return [*argv, "--timesteps", str(timesteps), "--params", *PARAMS, *extra]


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of 256 steps: checkpoints at 128 and 256 steps, each a zip and its statistics (JSON)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(train_argv(out)) == 0
    return out


def killed_copy(finished: Path, tmp_path: Path) -> tuple[Path, Path]:
    """(a copy of the run as a kill at 256 steps leaves it, with only its newest checkpoint; that checkpoint's zip)."""
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    (out / "model.zip").unlink()
    for path in (out / "checkpoints").glob("*_128_steps.*"):
        path.unlink()
    return out, out / "checkpoints" / "rl_model_256_steps.zip"


def one_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ris-uav train: error:"), err
    return err[0]


@pytest.fixture
def marker(tmp_path: Path) -> Path:
    return tmp_path / "payload-ran"


def test_sb3_loaders_run_the_payloads(finished: Path, tmp_path: Path, marker: Path) -> None:
    # Without this the refusals below could pass with a dead payload.
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    _, zip_path = killed_copy(finished, tmp_path)
    evil = inject(zip_path, tmp_path / "evil.zip", marker, ())
    with pytest.raises(Exception):  # noqa: B017  (the payload gives a file where SB3 expects a space)
        PPO.load(evil, device="cpu")
    assert marker.exists()
    marker.unlink()
    stats = tmp_path / "vecnormalize.pkl"
    stats.write_bytes(pickle.dumps(Payload(marker)))
    with pytest.raises(Exception):  # noqa: B017
        VecNormalize.load(str(stats), DummyVecEnv([lambda: gym.make("RisUav-v0", T=60)]))
    assert marker.exists()


def _state(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def test_resume_refuses_a_checkpoint_of_pickles_and_runs_none(
    finished: Path, tmp_path: Path, marker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, zip_path = killed_copy(finished, tmp_path)
    # The payload in data's pickled fields and as the optimiser state that a continued run needs.
    evil = inject(zip_path, tmp_path / "evil.zip", marker, ("policy.optimizer.pth",))
    shutil.move(evil, zip_path)
    before = _state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=512)) == 2
    message = one_error(capsys)
    assert "no whole checkpoint" in message and "policy.optimizer.pth is not a weights-only torch file" in message
    assert not marker.exists()
    assert _state(out) == before


def test_resume_never_decodes_the_pickled_fields_of_data(
    finished: Path, tmp_path: Path, marker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Only data's :serialized: fields hold the payload: resume reads none of them, and continues.
    out, zip_path = killed_copy(finished, tmp_path)
    evil = inject(zip_path, tmp_path / "evil.zip", marker, ())
    shutil.move(evil, zip_path)
    assert main(train_argv(out, "--resume", timesteps=384)) == 0
    assert f"resuming from {zip_path} at 256 steps" in capsys.readouterr().out
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["older pkl", "pickle as json"])
def test_resume_refuses_pickled_statistics_and_runs_none(
    kind: str, finished: Path, tmp_path: Path, marker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, _ = killed_copy(finished, tmp_path)
    stats = checkpoints.stats_path(out / "checkpoints", 256)
    payload = pickle.dumps(Payload(marker))
    if kind == "older pkl":
        stats.unlink()
        stats.with_suffix(".pkl").write_bytes(payload)
    else:
        stats.write_bytes(payload)
    before = _state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=512)) == 2
    message = one_error(capsys)
    if kind == "older pkl":
        assert "rl_model_vecnormalize_256_steps.pkl as a pickle" in message
        assert f"convert it with: python -m agents.checkpoints {out}" in message
    else:
        assert "rl_model_vecnormalize_256_steps.json is not JSON" in message
    assert not marker.exists()
    assert _state(out) == before


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"var": -1.0}, "negative variance"),
        ({"mean": float("nan")}, "NaN or infinite"),
        ({"shape": 5}, "obs_rms of shape (5,)"),
    ],
)
def test_resume_refuses_poisoned_statistics(
    change: dict[str, float], message: str, finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    out, _ = killed_copy(finished, tmp_path)
    stats = checkpoints.stats_path(out / "checkpoints", 256)
    record = json.loads(stats.read_text())
    if "shape" in change:
        record["obs_rms"]["mean"] = record["obs_rms"]["var"] = [0.0] * int(change["shape"])
    else:
        for key, value in change.items():
            record["obs_rms"][key][0] = value
    stats.write_text(json.dumps(record))
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=512)) == 2
    assert message in one_error(capsys)


def test_an_older_trusted_run_converts_and_resumes(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out, _ = killed_copy(finished, tmp_path)
    # As an older ris-uav train left it: VecNormalize's own pickle, no JSON.
    stats = checkpoints.stats_path(out / "checkpoints", 256)
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RisUav-v0", T=60)] * 2))
    checkpoints.load_stats(stats, venv)
    venv.save(str(stats.with_suffix(".pkl")))
    stats.unlink()
    assert main(train_argv(out, "--resume", timesteps=384)) == 2
    assert "convert it with: python -m agents.checkpoints" in one_error(capsys)
    assert checkpoints.main([str(out)]) == 0
    assert stats.is_file()
    assert main(train_argv(out, "--resume", timesteps=384)) == 0
    assert "resuming from" in capsys.readouterr().out


def test_restore_equals_sb3_load_of_a_clean_checkpoint(finished: Path) -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    folder = finished / "checkpoints"
    zip_path = folder / "rl_model_256_steps.zip"
    reference = PPO.load(zip_path, device="cpu")  # the run's own clean checkpoint: trusted here
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RisUav-v0", T=60)] * 2))
    checkpoints.load_stats(checkpoints.stats_path(folder, 256), venv)
    model = PPO(
        "MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu", policy_kwargs=reference.policy_kwargs
    )
    checkpoints.restore(model, zip_path, 256)
    assert model.num_timesteps == reference.num_timesteps == 256
    assert model._n_updates == reference._n_updates
    expected = reference.policy.state_dict()
    assert all(torch.equal(model.policy.state_dict()[k], expected[k]) for k in expected)
    ours, theirs = model.policy.optimizer.state_dict(), reference.policy.optimizer.state_dict()
    assert ours["state"].keys() == theirs["state"].keys()
    for key, entry in theirs["state"].items():
        assert all(torch.equal(ours["state"][key][name], value) for name, value in entry.items())
    saved = json_stats(folder)
    np.testing.assert_array_equal(venv.obs_rms.mean, saved["obs_rms"]["mean"])
    np.testing.assert_array_equal(venv.obs_rms.var, saved["obs_rms"]["var"])


def json_stats(folder: Path) -> dict:
    import json

    return json.loads(checkpoints.stats_path(folder, 256).read_text())


def test_replay_buffer_round_trips_and_refuses_objects_and_wrong_shapes(tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import SAC

    env = gym.make("RisUav-v0", T=60)
    model = SAC("MlpPolicy", env, buffer_size=50, learning_starts=10, device="cpu", seed=0)
    model.learn(30)
    path = tmp_path / "buffer.npz"
    checkpoints.save_buffer(path, model.replay_buffer)
    fresh = SAC("MlpPolicy", env, buffer_size=50, device="cpu", seed=1)
    checkpoints.load_buffer(path, fresh.replay_buffer)
    assert fresh.replay_buffer.pos == model.replay_buffer.pos == 30
    np.testing.assert_array_equal(fresh.replay_buffer.observations, model.replay_buffer.observations)
    # A buffer of another size, and an object array (a pickle) in the file: refused, one line.
    other = SAC("MlpPolicy", env, buffer_size=20, device="cpu", seed=1)
    with pytest.raises(ValueError, match=r"buffer\.npz: position 30 outside this run's buffer of 20"):
        checkpoints.load_buffer(path, other.replay_buffer)
    evil = tmp_path / "evil.npz"
    arrays = {k: getattr(model.replay_buffer, k)[:30] for k in ("observations", "actions")}
    np.savez(evil, header=np.array([Payload(tmp_path / "ran")], dtype=object), **arrays)
    with pytest.raises(ValueError, match=r"evil\.npz: "):
        checkpoints.load_buffer(evil, fresh.replay_buffer)
    assert not (tmp_path / "ran").exists()
    with zipfile.ZipFile(path) as archive:
        assert all(not name.endswith(".pkl") for name in archive.namelist())
