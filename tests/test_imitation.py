import json

import gymnasium as gym
import numpy as np
import pytest

from agents import load_policy
from agents.cli import main
from agents.imitation import HoverExpert, expert_action
from agents.wrappers import InstanceScaledReward
from baselines.sca import Lemma1, best_hover_point, hover_modes
from ris_uav_env import RisUavRandomEnv
from ris_uav_env.channel import gains, hover_rate


def test_expert_flies_at_full_speed_and_lands_on_its_target():
    target = np.array([[100.0, 0.0], [10.0, 0.0]])
    a = expert_action(np.zeros(2), np.zeros(2), target, 25.0)
    np.testing.assert_allclose(a, [[1.0, 0.0], [0.4, 0.0]], rtol=1e-6)


def _modes(seed):
    env = RisUavRandomEnv()
    env.reset(seed=seed)
    return env, *hover_modes(env.scenario, Lemma1.beamforming(env.scenario, env.channel))


def test_hover_modes_lie_on_the_user_ris_segment_and_the_first_is_the_best_hover_point():
    for seed in (3, 20072):
        env, points, rates = _modes(seed)
        sc = env.scenario
        w_G, w_R = np.asarray(sc.w_G), np.asarray(sc.w_R)
        t = (points - w_G) @ (w_R - w_G) / np.sum((w_R - w_G) ** 2)
        np.testing.assert_allclose(points, w_G + np.outer(t, w_R - w_G), atol=1e-9)
        assert np.all(np.diff(rates) <= 0)
        A, B = gains(sc, env.channel)
        np.testing.assert_allclose(hover_rate(sc, A, B, (points[:, 0], points[:, 1])), rates, rtol=1e-9)
        best = best_hover_point(sc, Lemma1.beamforming(sc, env.channel))
        assert np.linalg.norm(points[0] - best) <= np.linalg.norm(w_R - w_G) / 2000
        assert hover_rate(sc, A, B, best) >= max(hover_rate(sc, A, B, q) for q in (w_G, w_R)) - 1e-12


def test_expert_commits_to_the_hover_point_it_is_near():
    # Instance 20072: hovering above the user (0.621 bps/Hz) and above the RIS (0.613) are
    # nearly as good, with a dip between them.
    env, points, rates = _modes(20072)
    assert len(rates) == 2
    sc = env.scenario
    np.testing.assert_allclose(points, [sc.w_G, sc.w_R], atol=np.linalg.norm(np.subtract(sc.w_R, sc.w_G)) / 20)
    expert = HoverExpert(3, sc.q_F, sc.D)
    for i in range(3):
        expert.bind(i, env.scenario, env.channel)
    positions = np.array([sc.q_0, points[0] + 1.0, points[1] - 1.0])
    targets = expert.target(positions, np.full(3, sc.N - 1))
    np.testing.assert_array_equal(targets, points[[0, 0, 1]])
    # With no time for any detour it aims at the best point and leaves the turn to the env.
    np.testing.assert_array_equal(expert.target(positions, np.ones(3, dtype=int)), points[[0, 0, 0]])


def test_instance_scaled_reward_divides_by_a_constant_per_flight():
    raw = gym.make("RisUavRandom-v0", T_range=(60, 60))
    scaled = InstanceScaledReward(gym.make("RisUavRandom-v0", T_range=(60, 60)))
    raw.reset(seed=1)
    scaled.reset(seed=1)
    u = raw.unwrapped
    A, B = gains(u.scenario, u.channel)
    ref = max(hover_rate(u.scenario, A, B, p) for p in (u.scenario.w_G, u.scenario.w_R))
    for _ in range(5):
        a = np.array([0.5, -0.2], dtype=np.float32)
        assert scaled.step(a)[1] == pytest.approx(raw.step(a)[1] / ref, rel=1e-12)


@pytest.mark.slow
def test_imitate_cli_trains_a_policy_that_acts_on_raw_observations(tmp_path):
    out = tmp_path / "run"
    args = [
        "imitate",
        "--out",
        str(out),
        "--rounds",
        "2",
        "--steps",
        "40",
        "--n-envs",
        "4",
        "--epochs",
        "1",
        "--net",
        "16",
        "16",
        "--finetune-steps",
        "64",
        "--warmup-steps",
        "64",
    ]
    assert main(args) == 0
    policy = load_policy(out / "model.zip")
    assert policy.metadata["trained_by"] == "dagger+ppo" and policy.metadata["env_id"] == "RisUavRandom-v0"
    env = gym.make("RisUavRandom-v0")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (2,) and env.action_space.contains(action.astype(np.float32))
    assert (out / "run.json").is_file()


@pytest.mark.slow
def test_imitate_cli_clones_for_the_paper_env_with_1_bit_phases(tmp_path):
    out = tmp_path / "run"
    args = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_bits=1", "--out", str(out), "--rounds", "2"]
    assert main([*args, "--steps", "30", "--n-envs", "3", "--epochs", "1", "--net", "16", "16"]) == 0
    policy = load_policy(out / "model.zip")
    assert policy.metadata["env_id"] == "RisUav-v0" and policy.metadata["env_kwargs"] == {"phase_bits": 1}
    assert policy.metadata["trained_by"] == "dagger"
    env = gym.make("RisUav-v0", **policy.metadata["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--n-envs", "0", "--n-envs"),
        ("--n-envs", "20000", "--n-envs"),
        ("--rounds", "0", "--rounds"),
        ("--env-kwargs", "phase_bits=0", "phase_bits = 0"),
        ("--draws", "3", "--draws does not apply to RisUavRandom-v0"),
    ],
)
def test_imitate_rejects_bad_sizes(tmp_path, flag, value, message, capsys):
    assert main(["imitate", "--out", str(tmp_path / "run"), flag, value]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run").exists()


def test_defaults_are_the_shipped_generalists_training_arguments():
    import argparse
    import json
    from pathlib import Path

    from agents import imitation
    from baselines.settings import family_arguments, family_options

    parser = argparse.ArgumentParser()
    imitation.configure(parser)
    args = family_arguments(parser.parse_args([]), family_options("expert"), "hover", "RisUavRandom-v0")
    defaults = {k: str(v) for k, v in vars(args).items()}
    run_json = Path(__file__).parents[1] / "agents/pretrained/ppo-RisUavRandom-v0.run.json"
    shipped = json.loads(run_json.read_text())["args"]
    # --env and --env-kwargs came later; their defaults (RisUavRandom-v0, none) are that run's env.
    assert (defaults.pop("env"), defaults.pop("env_kwargs")) == ("RisUavRandom-v0", "[]")
    assert {k: v for k, v in shipped.items() if k not in ("out", "command", "_module")} == {
        k: v for k, v in defaults.items() if k != "out"
    }


def test_expert_on_the_paper_geometry_hovers_still_on_its_point_with_1_bit_phases():
    # The 1-bit rate changes within centimetres of the hover point, so the labels must land on it
    # exactly and stay: the expert's flight is the SCA's hover start, q0 -> p -> qF at v_max.
    from baselines.heuristic import hover_trajectory
    from ris_uav_env.vector import RisUavVectorEnv

    vec = RisUavVectorEnv(num_envs=3, phase_bits=1)
    vec.reset(seed=0)
    expert = HoverExpert.of(vec)
    sc = vec.scenario
    points = expert.target(vec.positions, np.full(3, sc.N - 1))
    for _ in range(sc.N):
        _, _, terminated, _, info = vec.step(expert.act(vec))
    assert terminated.all()
    for i in range(3):
        q = info["trajectory"][i]
        hovering = np.flatnonzero(np.linalg.norm(q - points[i], axis=1) <= 1e-6)  # float rounding only
        assert hovering.size > sc.N - 50 and np.all(np.diff(hovering) == 1)  # one still hover, most of the flight
        np.testing.assert_allclose(q, hover_trajectory(sc, points[i]), atol=1e-4)  # float32 actions in transit


def test_practical_setting_clones_the_practical_hover_expert():
    from baselines.settings import family_of, setting_of

    assert family_of(setting_of("RisUav-v0", {"phase_mode": "practical"}), "expert") == "practical hover"
    assert family_of(setting_of("RisUav-v0", {"beta_min": 0.5}), "expert") == "practical hover"


def test_practical_hover_expert_flies_the_matched_scas_practical_hover_start():
    # Flown from q0, the expert is q0 -> best practical hover point -> qF at v_max, the matched
    # SCA's "practical hover" start; its rollouts fly the ideal RIS's phases, whose observations
    # and channels are the practical env's.
    from agents.imitation import PracticalHoverExperts
    from baselines.heuristic import hover_trajectory
    from baselines.practical import best_hover_point
    from ris_uav_env.phases import make_phase_model
    from ris_uav_env.vector import RisUavVectorEnv

    model = make_phase_model("practical")
    ideal, practical = RisUavVectorEnv(num_envs=2, T=60.0), RisUavVectorEnv(num_envs=2, T=60.0, phase_mode="practical")
    obs, _ = ideal.reset(seed=3)
    obs_p, _ = practical.reset(seed=3)
    expert = PracticalHoverExperts(model).of(ideal)
    sc = ideal.scenario
    for i in range(2):
        scenario, channel = practical.flight(i)
        np.testing.assert_allclose(expert.points[i, 0], best_hover_point(scenario, channel, model), rtol=1e-12)
    for _ in range(sc.N):
        np.testing.assert_allclose(obs, obs_p, rtol=1e-12, atol=0)
        action = expert.act(ideal)
        obs, _, terminated, _, info = ideal.step(action)
        obs_p, *_ = practical.step(action)
    assert terminated.all()
    for i in range(2):
        start = hover_trajectory(sc, expert.points[i, 0])  # practical.starts' "practical hover"
        np.testing.assert_allclose(info["trajectory"][i], start, atol=1e-4)  # float32 actions in transit


def test_practical_hover_expert_refuses_an_estimated_channel(tmp_path, capsys):
    args = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical", "csi_error=0.1"]
    assert main([*args, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "csi_error" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_imitate_cli_clones_for_the_practical_ris(tmp_path):
    out = tmp_path / "run"
    args = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical", "--out", str(out)]
    tiny = ["--rounds", "2", "--steps", "30", "--n-envs", "3", "--epochs", "1", "--net", "16", "16"]
    assert main([*args, *tiny, "--expected-draws", "2"]) == 0
    policy = load_policy(out / "model.zip")
    assert policy.metadata["env_kwargs"] == {"phase_mode": "practical"} and policy.metadata["trained_by"] == "dagger"
    record = json.loads((out / "run.json").read_text())
    assert record["expert"] == "PracticalHoverExperts" and record["rollout_env_kwargs"] == {}


def test_expected_hover_table_aims_at_the_largest_kernel_weighted_mean_rate():
    from agents.imitation import ExpectedHoverTable, PracticalHoverExpert, features_of
    from ris_uav_env import Scenario, draw_flight
    from ris_uav_env.phases import make_phase_model, slot_snr

    sc, model = Scenario(), make_phase_model("practical")
    table = ExpectedHoverTable(sc, model, [0, 1, 2], bandwidth=0.05)
    for k in range(3):
        channel, _ = draw_flight(sc, k)
        np.testing.assert_allclose(table.features[k], features_of(sc, channel), rtol=1e-12)
        j = [0, len(table.points) // 2, len(table.points) - 1]
        snr = slot_snr(sc, channel, table.points[j, 0], table.points[j, 1], model)
        np.testing.assert_allclose(table.rates[k, j], np.log2(1 + snr), rtol=1e-12)
    f = table.features.mean(axis=0)
    w = np.exp(-0.5 * np.sum((table.features - f) ** 2, axis=1) / 0.05**2)
    mean = (w[:, None] * table.rates).sum(axis=0) / w.sum()
    np.testing.assert_allclose(table.expected(f), mean, rtol=1e-12)
    np.testing.assert_array_equal(table.target(f), table.points[np.argmax(mean)])
    # A bandwidth far below the draws' spacing in (c_A, c_B): each draw's own best candidate.
    table.bandwidth = 1e-6
    expert = PracticalHoverExpert(3, sc.q_F, sc.D, model, table)
    for k in range(3):
        expert.bind(k, sc, draw_flight(sc, k)[0])
        np.testing.assert_array_equal(expert.points[k, 0], table.points[np.argmax(table.rates[k])])


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [("--expected-draws", "-1", "--expected-draws -1"), ("--bandwidth", "0", "--bandwidth 0")],
)
def test_practical_hover_refuses_bad_table_options(tmp_path, flag, value, message, capsys):
    args = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical", flag, value]
    assert main([*args, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert main(["imitate", "--env", "RisUav-v0", "--out", str(tmp_path / "run"), flag, "1"]) == 2
    assert "does not apply" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
