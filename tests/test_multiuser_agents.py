"""The generic commands on RisUavMultiUser-v0 end to end: ``imitate`` (the "designs" expert),
PPO training, ``evaluate`` (the "schedule" family)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ris_uav_env  # noqa: F401  (registers the ids)
from agents import load_policy
from agents.cli import main
from agents.imitation import (
    TrackingExpert,
    expert_design,
    hindsight_schedules,
    margin_loss,
    relabel_schedule,
    rollout,
)
from ris_uav_env import seeds as seed_ranges

T = 50
ENV = "RisUavMultiUser-v0"


def test_tracking_expert_flies_the_design_and_returns_its_min_rate() -> None:
    env_kwargs = {"T": T}
    seeds = [5, 6]
    designs = [expert_design(ENV, env_kwargs, s) for s in seeds]
    expert = TrackingExpert(np.stack([d[0] for d in designs]), np.stack([d[1] for d in designs]), 25.0, 4)
    _, labels, flown, _ = rollout(ENV, env_kwargs, seeds, expert, lambda obs, label: label, 0.0, None)
    np.testing.assert_allclose(flown, [d[2] for d in designs], rtol=1e-6)
    assert labels.shape == (len(seeds) * T, 6) and np.all(np.abs(labels) <= 1.0 + 1e-6)


def test_refined_expert_is_at_least_the_heuristic_and_tracked_to_its_min_rate() -> None:
    env_kwargs = {"T": T}
    seeds = [5, 6]
    designs = [expert_design(ENV, env_kwargs, s, refined=True) for s in seeds]
    for seed, design in zip(seeds, designs, strict=True):
        assert design[2] >= expert_design(ENV, env_kwargs, seed)[2] * (1 - 1e-9)
    expert = TrackingExpert(np.stack([d[0] for d in designs]), np.stack([d[1] for d in designs]), 25.0, 4)
    _, _, flown, _ = rollout(ENV, env_kwargs, seeds, expert, lambda obs, label: label, 0.0, None)
    np.testing.assert_allclose(flown, [d[2] for d in designs], rtol=1e-6)


def test_hindsight_labels_repair_the_flown_schedule_and_keep_the_moves() -> None:
    """The expert's own flights are already repaired (its design went through
    ``improve_schedule``); a flight with a spoilt schedule is mended to at least its min rate,
    and the relabelled rows keep their moves and carry a one-hot score of the repaired user."""
    from baselines.multiuser import Flight, draw

    env_kwargs = {"T": T}
    seeds = [5, 6]
    designs = [expert_design(ENV, env_kwargs, s) for s in seeds]
    expert = TrackingExpert(np.stack([d[0] for d in designs]), np.stack([d[1] for d in designs]), 25.0, 4)
    _, labels, _, (q, schedule) = rollout(ENV, env_kwargs, seeds, expert, lambda obs, label: label, 0.0, None)
    np.testing.assert_array_equal(hindsight_schedules(ENV, env_kwargs, seeds, (q, schedule)), schedule)
    spoilt = schedule.copy()
    spoilt[:, : T // 2] = 0
    repaired = hindsight_schedules(ENV, env_kwargs, seeds, (q, spoilt))
    env = gym.make("RisUavMultiUser-v0", T=T).unwrapped
    for i, seed in enumerate(seeds):
        flight = Flight(env.scenario, env.users, draw(seed, env.scenario, env.users))
        assert flight.user_rates(q[i], repaired[i]).min() > flight.user_rates(q[i], spoilt[i]).min()
    relabelled = relabel_schedule(labels, repaired).reshape(T, len(seeds), 6)
    np.testing.assert_array_equal(relabelled[:, :, :2], labels.reshape(T, len(seeds), 6)[:, :, :2])
    np.testing.assert_array_equal(np.argmax(relabelled[:, :, 2:], axis=2), repaired.T)
    assert set(np.unique(relabelled[:, :, 2:])) == {-1.0, 1.0}


def test_margin_loss_is_the_squared_hinge_on_the_served_users_lead() -> None:
    import torch

    label = torch.tensor([[0.0, 0.0, -1.0, 1.0, -1.0, -1.0]] * 3)
    # Leads of the served user (index 1 of the scores): 1.0, 0.2 and, clipped to the Box, -0.5.
    prediction = torch.tensor(
        [[0.3, 0.1, 0.0, 0.5, -0.5, -0.9], [0.0, 0.0, 0.1, 0.3, 0.0, 0.0], [0.0, 0.0, 3.0, 0.5, 0.0, 0.0]]
    )
    loss = margin_loss(0.5, 2.0)(prediction, label)
    assert float(loss) == pytest.approx(2.0 * (0.0 + 0.3**2 + 1.0**2) / 3)


@pytest.fixture(scope="module", params=["ppo", "sac"])
def clone(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp(f"clone-{request.param}")
    argv = ["imitate", "--env", ENV, "--env-kwargs", f"T={T}", "--algo", request.param, "--rounds", "2", "--draws", "3"]
    argv += ["--epochs", "2", "--jobs", "1", "--net", "16", "--noise", "0"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    return out / "model.zip"


@pytest.mark.slow
def test_clone_acts_deterministically_as_sb3_predicts(clone: Path) -> None:
    from agents.evaluate import fly_schedule

    policy = load_policy(clone)
    assert policy.actor is not None and type(policy.model).__name__.lower() == policy.metadata["algo"]
    obs = np.random.default_rng(0).standard_normal((5, *policy.model.observation_space.shape)).astype(np.float32)
    action, _ = policy.predict(obs)
    # The NumPy actor flies PPO's clipped mean and SAC's squashed mean, as SB3's deterministic predict.
    expected, _ = policy.model.predict(policy.normalise(obs), deterministic=True)
    np.testing.assert_allclose(action, expected, atol=1e-5)
    first, _ = fly_schedule(policy, ENV, {"T": T}, [20000, 20001])
    again, _ = fly_schedule(load_policy(clone), ENV, {"T": T}, [20000, 20001])
    np.testing.assert_array_equal(first["objective"], again["objective"])


@pytest.mark.slow
def test_clone_loads_and_evaluates_against_bcd_sca(clone: Path, tmp_path: Path) -> None:
    policy = load_policy(clone)
    assert policy.metadata["env_id"] == "RisUavMultiUser-v0" and policy.metadata["trained_by"] == "dagger"
    out = tmp_path / "evaluation.json"
    argv = ["evaluate", "--model", str(clone), "--name", "BC", "--episodes", "2", "--json", str(out), "--no-progress"]
    assert main(argv) == 0
    record = json.loads(out.read_text())
    assert record["seeds"] == seed_ranges.test_seeds(2)
    summary = record["summary"]
    assert set(summary) == {"BC", "BCD-SCA", "heuristic"}
    assert summary["BCD-SCA"]["ratio_to_bcd_mean"] == pytest.approx(1.0)
    for name, s in summary.items():
        assert s["at_most_bound"], name
    bcd = np.array(record["per_draw"]["BCD-SCA"]["min_rate"])
    assert np.all(bcd >= np.array(record["per_draw"]["heuristic"]["min_rate"]) - 1e-12)
    assert (tmp_path / "trajectories.png").stat().st_size > 0


@pytest.mark.slow
def test_init_from_continues_a_clone_from_its_own_flights(
    clone: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--init-from``: the clone's algo, network and normalisation are kept, and round 0 flies
    the clone itself (not the expert), so that round's flown/expert is the clone's own."""
    from agents.evaluate import fly_schedule
    from agents.policy import read_record

    argv = ["imitate", "--env", ENV, "--init-from", str(clone), "--env-kwargs", f"T={T}", "--rounds", "1"]
    argv += ["--draws", "3", "--seed", "100", "--epochs", "1", "--lr", "1e-4", "--jobs", "1"]
    assert main([*argv, "--out", str(tmp_path / "more"), "--no-progress"]) == 0
    before, after = read_record(clone), read_record(tmp_path / "more" / "model.zip")
    assert after["metadata"]["algo"] == before["metadata"]["algo"]
    assert after["metadata"]["init_from"] == str(clone)
    np.testing.assert_array_equal(after["mean"], before["mean"])
    run = json.loads((tmp_path / "more" / "run.json").read_text())
    expert = [expert_design(ENV, {"T": T}, s)[2] for s in (100, 101, 102)]
    flown, _ = fly_schedule(load_policy(clone), ENV, {"T": T}, [100, 101, 102])
    assert run["rounds"][0]["flown_over_expert"] == pytest.approx(np.mean(flown["objective"] / np.array(expert)))
    capsys.readouterr()
    assert main([*argv[:6], "T=60", *argv[7:], "--out", str(tmp_path / "bad"), "--no-progress"]) == 2
    assert "cloned at T = 50.0 s, not 60 s" in capsys.readouterr().err


@pytest.mark.slow
def test_init_from_with_hindsight_labels_and_the_margin(clone: Path, tmp_path: Path) -> None:
    argv = [
        "imitate",
        "--env",
        ENV,
        "--init-from",
        str(clone),
        "--env-kwargs",
        f"T={T}",
        "--rounds",
        "1",
        "--draws",
        "2",
    ]
    argv += ["--seed", "200", "--epochs", "1", "--jobs", "1", "--schedule-labels", "hindsight", "--margin-weight", "1"]
    assert main([*argv, "--out", str(tmp_path / "hindsight"), "--no-progress"]) == 0
    run = json.loads((tmp_path / "hindsight" / "run.json").read_text())
    assert run["schedule_labels"] == "hindsight" and np.isfinite(run["rounds"][0]["loss"])
    assert load_policy(tmp_path / "hindsight" / "model.zip").metadata["init_from"] == str(clone)


@pytest.mark.parametrize("flag", [["--margin-weight", "-1"], ["--margin-weight", "nan"], ["--margin", "inf"]])
def test_bad_margin_is_one_line_and_claims_no_folder(
    flag: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["imitate", "--env", ENV, "--env-kwargs", f"T={T}", *flag, "--out", str(out), "--no-progress"]) == 2
    assert "--margin" in capsys.readouterr().err and not out.exists()


@pytest.mark.slow
def test_ppo_trains_on_the_multiuser_env(tmp_path: Path) -> None:
    argv = ["train", "--algo", "ppo", "--env", "RisUavMultiUser-v0", "--n-envs", "2", "--env-kwargs", f"T={T}"]
    argv += ["--timesteps", "256", "--params", "n_steps=128", "batch_size=64", "--eval-freq", "200"]
    argv += ["--eval-episodes", "2", "--out", str(tmp_path / "ppo"), "--no-progress"]
    assert main(argv) == 0
    log = json.loads((tmp_path / "ppo" / "evaluations.json").read_text())
    # The return of RisUavMultiUser-v0 is the min rate itself (return_scale 1), in bps/Hz.
    assert all(0.0 <= r < 10.0 for rates in log["average_rate"] for r in rates)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("T", [200, 740])
def test_shipped_policy_reproduces_its_committed_first_draw(T: int, algo: str) -> None:
    from agents.evaluate import fly_schedule

    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "results" / "test-range" / "multiuser" / f"agents-T{T}.json").read_text())
    zip_path = f"agents/pretrained/{algo}-RisUavMultiUser-v0-T{T}.zip"
    name = next(n for n, path in record["models"].items() if path == zip_path)
    policy = load_policy(root / zip_path)
    assert policy.metadata["algo"] == algo
    info, _ = fly_schedule(policy, record["env_id"], record["env_kwargs"], record["seeds"][:1])
    # The evaluation flew 100 draws in one batch: float32 matmuls of another batch size (or
    # another CPU's kernels: LEARNED_REL of tests/test_pinned_results.py) round the actions
    # differently in the last bits.
    assert float(info["objective"][0]) == pytest.approx(record["per_draw"][name]["min_rate"][0], rel=1e-6)
