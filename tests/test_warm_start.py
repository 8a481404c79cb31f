"""``ris-uav train --init-from`` (warm start) and ``ris-uav evaluate`` of an imperfect-CSI setting.

Tiny runs (T = 60 s, a few hundred steps): seconds, not minutes.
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
from agents.cli import main
from agents.policy import read_record

pytestmark = pytest.mark.slow  # every test here trains or warm-starts a PPO run (init_model): the slow tier
SMALL_PPO = ["--timesteps", "256", "--params", "n_steps=128", "batch_size=64"]


def train(out: Path, *extra: str) -> int:
    argv = ["train", "--algo", "ppo", "--n-envs", "2", "--env-kwargs", f"T={T_SMALL}", "--out", str(out)]
    return main([*argv, "--eval-freq", "200", "--eval-episodes", "2", "--no-progress", *extra])


@pytest.fixture(scope="module")
def init_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "init"
    assert train(out, *SMALL_PPO) == 0
    return out / "model.zip"


def _weights(path: Path) -> dict[str, np.ndarray]:
    from stable_baselines3 import PPO

    return {k: v.numpy() for k, v in PPO.load(path, device="cpu").policy.state_dict().items()}


def test_warm_start_begins_at_the_init_policy_and_records_it(init_model: Path, tmp_path: Path) -> None:
    # Learning rate 0: every update is a no-op, so the run's final policy is its initial one.
    out = tmp_path / "frozen"
    assert (
        train(out, *SMALL_PPO[:3], "n_steps=128", "batch_size=64", "learning_rate=0.0", "--init-from", str(init_model))
        == 0
    )
    before, after = _weights(init_model), _weights(out / "model.zip")
    assert before.keys() == after.keys()
    for key in before:
        np.testing.assert_array_equal(before[key], after[key], err_msg=key)
    # The observation statistics carry on from the init model's (its count, a few more steps).
    init_stats, run_stats = read_record(init_model), read_record(out / "model.zip")
    assert run_stats["count"] == pytest.approx(init_stats["count"] + 256 + 2, rel=0.05)
    for name in ("config.json", "run.json"):
        recorded = json.loads((out / name).read_text())["init_from"]
        assert recorded["path"] == str(init_model)
        assert recorded["metadata"]["algo"] == "ppo"
        assert len(recorded["sha256"]) == 64


def test_init_log_std_replaces_the_init_models(init_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "narrow"
    frozen = [*SMALL_PPO, "learning_rate=0.0", "--init-from", str(init_model), "--init-log-std", "-5"]
    assert train(out, *frozen) == 0
    after = _weights(out / "model.zip")
    np.testing.assert_array_equal(after["log_std"], np.full_like(after["log_std"], -5.0))
    assert json.loads((out / "run.json").read_text())["init_from"]["log_std"] == -5.0
    assert train(tmp_path / "alone", *SMALL_PPO, "--init-log-std", "-5") == 2


def test_warm_started_run_trains(init_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "tuned"
    assert train(out, *SMALL_PPO, "--init-from", str(init_model)) == 0
    assert (out / "best_model.zip").is_file()
    assert json.loads((out / "run.json").read_text())["timesteps"] >= 256
    changed = [k for k, v in _weights(init_model).items() if not np.array_equal(v, _weights(out / "model.zip")[k])]
    assert changed, "training with a positive learning rate changed no weight"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--init-from", "no/such.zip"], "no such file"),
        (["--params", "policy_kwargs={'net_arch': [8]}"], "another policy shape"),
    ],
)
def test_warm_start_errors_are_one_line(
    init_model: Path, tmp_path: Path, extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [*extra, "--init-from", str(init_model)] if extra[0] == "--params" else extra
    assert train(tmp_path / "bad", *SMALL_PPO[:1], "256", *argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err, err


def test_csi_policy_flies_the_csi_envs_trajectory(init_model: Path) -> None:
    """The evaluation's policy under imperfect CSI flies what it would fly in the CSI env."""
    from agents.evaluate import EstimatePolicy
    from baselines.compare import PolicyMethod, compare
    from ris_uav_env.phases import draw_flight, make_phase_model
    from ris_uav_env.scenario import Scenario

    policy = load_policy(init_model)
    model = make_phase_model(csi_error=0.1)
    sc = Scenario(T=T_SMALL)
    seed = 20000
    env = gym.make("RisUav-v0", T=T_SMALL, csi_error=0.1)
    obs, _ = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, done, _, info = env.step(policy.predict(obs)[0])
    channel, state = draw_flight(sc, seed, model)
    method = EstimatePolicy(PolicyMethod(policy, "p", env_kwargs={"T": T_SMALL}), "p", model.name)
    result = compare(sc, channel, [method], theta=state)["p"]
    np.testing.assert_array_equal(result.trajectory, info["trajectory"])
    assert result.average_rate == pytest.approx(info["average_rate"], rel=1e-9)


def test_variants_agent_on_a_csi_variant(init_model: Path, tmp_path: Path) -> None:
    argv = ["evaluate", "--model", str(init_model), "--model", str(init_model), "--name", "a", "--name", "b"]
    argv += ["--env", "RisUav-v0", "--env-kwargs", f'{{"csi_error": 0.1, "T": {T_SMALL}}}', "--episodes", "2"]
    assert main([*argv, "--json", str(tmp_path / "agent-csi0.1.json")]) == 0
    record = json.loads((tmp_path / "agent-csi0.1.json").read_text())
    assert record["best_sca"] == ["SCA on the estimate"]
    assert record["summary"]["a"] == record["summary"]["b"] | {
        "wall_time_s_mean": record["summary"]["a"]["wall_time_s_mean"]
    }
    assert record["summary"]["SCA on the estimate"]["ratio_to_best_sca_mean"] == 1.0
    assert record["bound_holds"]
