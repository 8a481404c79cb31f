"""Nothing lost, nothing overwritten, clear errors, state unchanged when an operation fails.

Each test pins one failure that a user met: killed saves, interrupted training, reused run
folders, half-done resets, silent NaN or infinite results, tracebacks instead of messages.
"""

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.cli import COMMANDS, main
from baselines import bounds, sca
from baselines.compare import Method, compare
from ris_uav_env import RisUavRandomEnv, RisUavVectorEnv, Scenario, draw_flight
from ris_uav_env.records import check_writable, fresh_run_dir

PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}


# ----------------------------------------------------------------------------- data loss
SAVER = """
import sys, time
from pathlib import Path
from stable_baselines3 import PPO
import gymnasium as gym
import ris_uav_env
from agents.policy import save_packed
path = Path(sys.argv[1])
model = PPO("MlpPolicy", gym.make("RisUav-v0", T=40), n_steps=64, batch_size=64, device="cpu")
print("ready", flush=True)
while True:
    save_packed(model, path, None, {"algo": "ppo", "env_id": "RisUav-v0", "saved": time.time()})
"""


@pytest.mark.slow
def test_save_packed_killed_at_random_moments_leaves_the_previous_model(tmp_path):
    from agents.policy import load_policy, save_packed

    path = tmp_path / "model.zip"
    save_packed(load_policy(PRETRAINED / "ppo-RisUav-v0.zip").model, path, None, {"algo": "ppo"})
    rng = random.Random(0)
    for _ in range(8):
        saver = subprocess.Popen([sys.executable, "-c", SAVER, str(path)], stdout=subprocess.PIPE, text=True, env=ENV)
        assert saver.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.0, 0.3))
        saver.send_signal(signal.SIGKILL)
        saver.wait(timeout=30)
        assert load_policy(path).metadata["algo"] == "ppo"


def _train(out: Path, *extra: str, timesteps: int = 256) -> list[str]:
    argv = ["--algo", "ppo", "--n-envs", "2", "--env-kwargs", "T=40", "--out", str(out), "--no-progress"]
    argv += ["--timesteps", str(timesteps), "--eval-freq", "100000", "--eval-episodes", "2", *extra]
    return [sys.executable, "-m", "agents.train", *argv]


@pytest.mark.slow
def test_sigint_saves_a_model_that_resume_continues(tmp_path):
    from agents.policy import load_policy
    from agents.train import latest_checkpoint

    out = tmp_path / "run"
    run = subprocess.Popen(
        _train(out, "--log-seconds", "0.5", timesteps=2_000_000), stdout=subprocess.PIPE, text=True, env=ENV
    )
    lines = []
    for line in run.stdout:  # progress lines appear although stdout is a pipe
        lines.append(line)
        if line.startswith("step "):
            break
    run.send_signal(signal.SIGINT)
    rest, _ = run.communicate(timeout=120)
    assert run.returncode == 128 + signal.SIGINT
    last = rest.strip().splitlines()[-1]
    assert last.startswith("ris-uav train: stopped by SIGINT") and "Traceback" not in rest
    steps, checkpoint = latest_checkpoint(out)
    assert load_policy(out / "model.zip").metadata["num_timesteps"] == steps
    assert load_policy(checkpoint).metadata["num_timesteps"] == steps
    resumed = subprocess.run(_train(out, "--resume", timesteps=steps + 512), capture_output=True, text=True, env=ENV)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resuming from {checkpoint}" in resumed.stdout
    assert json.loads((out / "run.json").read_text())["timesteps"] >= steps + 512


@pytest.mark.slow
def test_a_used_run_folder_needs_resume_and_the_same_configuration(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *_train(out)[3:]]) == 0
    before = (out / "model.zip").read_bytes()
    assert main(["train", *_train(out)[3:]]) == 2
    assert "already holds a run; pass --resume" in capsys.readouterr().err
    assert main(["train", *_train(out, "--resume", "--seed", "5")[3:]]) == 2
    assert "seed: 0 there, 5 here" in capsys.readouterr().err
    assert (out / "model.zip").read_bytes() == before


def test_train_rejects_bad_env_kwargs_and_frequencies_before_any_file(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *_train(out, "--checkpoint-freq", "0")[3:]]) == 2
    assert main(["train", "--algo", "ppo", "--env-kwargs", "speed=3", "--out", str(out)]) == 2
    assert "unknown Scenario field(s): speed" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_model_trained_with_random_phases_is_evaluated(tmp_path):
    out = tmp_path / "run"
    assert main(["train", *_train(out, "--env-kwargs", "T=40", "phase_mode='random'")[3:]]) == 0
    record = tmp_path / "evaluation.json"
    assert main(["evaluate", "--model", str(out / "model.zip"), "--episodes", "2", "--json", str(record)]) == 0
    assert json.loads(record.read_text())["env_kwargs"] == {"T": 40, "phase_mode": "random"}


def test_commands_write_to_fresh_folders_and_check_them_first(tmp_path, capsys):
    first, second = fresh_run_dir("x", tmp_path), fresh_run_dir("x", tmp_path)
    first.mkdir(parents=True)
    assert fresh_run_dir("x", tmp_path) not in (first,) and first.parent == second.parent == tmp_path
    with pytest.raises(PermissionError, match="cannot write to /proc/nope"):
        check_writable("/proc/nope")
    began = time.perf_counter()
    assert main(["sca-scaling", "--draws", "1", "--out", "/proc/nope"]) == 2
    assert time.perf_counter() - began < 5 and "cannot write to /proc/nope" in capsys.readouterr().err


# ---------------------------------------------------------------- state left half-changed
def _flight(env, steps=5):
    return [env.step(np.array([0.4, 0.3], dtype=np.float32))[0] for _ in range(steps)]


def test_a_failed_random_reset_leaves_the_flight_as_it_was():
    env, twin = RisUavRandomEnv(), RisUavRandomEnv()
    env.reset(seed=3)
    twin.reset(seed=3)
    _flight(env), _flight(twin)
    with pytest.raises(ValueError, match="z_R"):
        env.reset(seed=9, options={"scenario": {"z_R": 100.0}})
    assert env.scenario == twin.scenario
    np.testing.assert_array_equal(_flight(env), _flight(twin))
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])  # the generator was not advanced


def test_a_failed_vector_reset_leaves_every_sub_env_as_it_was():
    vec, twin = (gym.make_vec("RisUavRandom-v0", num_envs=2) for _ in range(2))
    vec.reset(seed=1)
    twin.reset(seed=1)
    with pytest.raises(ValueError, match="z_R"):
        vec.reset(options=[{"scenario": {"T": 100}}, {"scenario": {"z_R": 100.0}}])
    actions = np.full((2, 2), 0.5, dtype=np.float32)
    np.testing.assert_array_equal(vec.step(actions)[0], twin.step(actions)[0])
    paper, paper_twin = RisUavVectorEnv(num_envs=2, T=40), RisUavVectorEnv(num_envs=2, T=40)
    paper.reset(seed=0)
    paper_twin.reset(seed=0)
    with pytest.raises(ValueError, match="seed of sub-env 1 = -1"):
        paper.reset(seed=[7, -1])
    np.testing.assert_array_equal(paper.reset()[0], paper_twin.reset()[0])


# ------------------------------------------------------------------ silent wrong results
@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"P": 1e308}, r"P = 1e\+308 W"),
        ({"alpha": 400.0}, "alpha"),
        ({"kappa": 300.0}, "kappa"),
        ({"sigma2_dBm": -4000.0}, "sigma2_dBm"),
        ({"T": 60.0000001}, "T = 60.0000001 s"),
    ],
)
def test_scenarios_that_would_give_inf_or_nan_raise_naming_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        Scenario(**fields)


class _Teleport(Method):
    name = "teleport"
    phase_mode = "optimal"

    def trajectory(self, scenario, channel):
        return np.tile(scenario.w_G, (scenario.N, 1))


def test_compare_refuses_an_infeasible_trajectory():
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 0)
    with pytest.raises(ValueError, match=r"teleport.*violates constraint"):
        compare(sc, channel, [_Teleport()])


@pytest.mark.parametrize("T", [40, 41, 60])
def test_the_bound_holds_at_every_T_including_the_shortest(T):
    sc = Scenario(T=T)
    for seed in range(3):
        channel, _ = draw_flight(sc, seed)
        result = sca.solve(sc, channel)
        assert result.status == "converged", result.runs[0].stop_reason
        assert result.average_rate <= bounds.upper_bound(sc, channel)


def test_the_bound_refuses_a_tolerance_it_cannot_reach():
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 0)
    with pytest.raises(ValueError, match="rtol = 1e-15"):
        bounds.upper_bound(sc, channel, rtol=1e-15)
    assert bounds.upper_bound(sc, channel, rtol=bounds.MIN_RTOL) > 0


# ------------------------------------------------------------------------ unclear errors
def test_load_policy_names_the_file_it_cannot_read(tmp_path):
    from agents.policy import load_policy

    empty = tmp_path / "empty.zip"
    empty.write_bytes(b"")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes((PRETRAINED / "ppo-RisUav-v0.zip").read_bytes()[:500])
    for path in (empty, corrupt):
        with pytest.raises(ValueError, match=f"{path}: not a model zip"):
            load_policy(path)


def test_a_policy_of_another_env_says_so():
    from agents.policy import load_policy

    generalist = load_policy(PRETRAINED / "ppo-RisUavRandom-v0.zip")
    obs, _ = gym.make("RisUav-v0").reset(seed=0)
    with pytest.raises(ValueError, match=r"trained on RisUavRandom-v0 with observations of shape \(18,\)"):
        generalist.predict(obs)


BAD_VALUES = {
    "train": ["--algo", "ppo", "--eval-episodes", "0"],
    "evaluate": ["--model", "no-such-model.zip"],
    "reproduce": ["--draws", "1"],
    "sca-scaling": ["--draws", "0"],
    "imitate": ["--net", "0"],
    "compare": ["--draws", "1"],
    "figures": ["--sweep", "no-such-sweep.json", "--model", "no-such-model.zip", "--name", "p", "--out", "f"],
    "bench": ["--sizes", "0"],
    "benchmark": ["--quick", "--recipe", "sb3-ppo", "--budget", "0"],
}


def _status(main, argv):
    """The exit status of ``ris-uav ARGV``: what ``main`` returns, or what argparse exits with."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_subcommand_answers_a_bad_argument_with_one_line_and_status_2(command, capsys, tmp_path, monkeypatch):
    assert _status(main, [command, "--no-such-flag"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error:"), err
    if command in BAD_VALUES:
        monkeypatch.chdir(tmp_path)  # anything a command writes despite the error lands here (restored after)
        assert _status(main, [command, *BAD_VALUES[command]]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error:"), err


@pytest.mark.slow
def test_debug_shows_the_traceback():
    script = textwrap.dedent(
        """
        from agents.cli import main
        main(["sca-scaling", "--draws", "0", "--debug"])
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=ENV)
    assert done.returncode == 1 and "Traceback" in done.stderr and "ValueError: --draws 0" in done.stderr
