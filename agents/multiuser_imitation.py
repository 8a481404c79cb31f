"""``ris-uav imitate-multiuser``: a ``RisUavMultiUser-v0`` policy cloned from optimiser designs.

PPO from scratch learns the max-min schedule slowly (the reward of a slot is zero unless it
serves the user that has received least; ``results/multiuser/`` has its learning curve), so
this command clones the designs of a ``baselines.multiuser`` method instead: on every
training draw (seeds ``--seed`` onwards, disjoint from the evaluation seeds) the expert's
trajectory and schedule are flown in the env as actions (the move ``(q[n+1] - q[n]) / D``,
score +1 for the served user and -1 for the others), and the actor of SB3's PPO
``MlpPolicy`` is fitted to those actions from the observations met on the way (behaviour
cloning; ``agents.imitation.fit_actor``). The env's return on each demonstration equals the
expert's min rate (checked), so the demonstrations are the designs. The result is a PPO zip
with its observation normalisation packed in (``"trained_by": "bc"``), which ``ris-uav
evaluate`` scores like any other; ``--finetune-steps`` continues it with PPO on the env's own
(max-min) reward.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.seeds import TRAIN_SEED_LIMIT
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json

ENV_ID = "RisUavMultiUser-v0"
EXPERTS = ("heuristic", "bcd-sca")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory, new or empty (default: runs/imitate-multiuser-<ts>/)"
    )
    parser.add_argument("--T", type=float, default=740.0, help="flight time, s (default: %(default)s)")
    parser.add_argument("--expert", choices=EXPERTS, default="heuristic", help="designs cloned (default: %(default)s)")
    parser.add_argument("--draws", type=int, default=1000, help="training draws (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="first training draw and network seed (default: 0)")
    parser.add_argument("--epochs", type=int, default=30, help="passes over the data (default: %(default)s)")
    parser.add_argument("--net", type=int, nargs="+", default=[256, 256], help="hidden layers (default: 256 256)")
    parser.add_argument("--jobs", type=int, default=2, help="processes for the expert designs (default: 2)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)")
    parser.add_argument(
        "--finetune-steps", type=int, default=0, help="PPO steps on the env's reward after cloning (default: 0)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def design_actions(trajectory: NDArray, schedule: NDArray, D: float, U: int) -> NDArray[np.float32]:
    """The env actions (N, 2 + U) that fly ``trajectory`` (N, 2) m and serve ``schedule`` (N,):
    slot n moves to q[n+1] (the last slot's move is unused) and scores the served user +1."""
    N = len(schedule)
    actions = np.full((N, 2 + U), -1.0, dtype=np.float64)
    moves = np.zeros((N, 2))
    moves[:-1] = np.diff(trajectory, axis=0) / D
    # Feasible moves have |move| <= 1 up to rounding; the env scales |a| > 1 back to the disk.
    actions[:, :2] = np.clip(moves, -1.0, 1.0)
    actions[np.arange(N), 2 + np.asarray(schedule)] = 1.0
    return actions.astype(np.float32)


def demonstration(env_kwargs: dict[str, Any], seed: int, expert: str) -> tuple[NDArray, NDArray, float, float]:
    """The (observation, action) pairs of the expert's design on the draw of ``seed``, its min
    rate and the env's return flying it (equal up to float rounding)."""
    import gymnasium as gym

    from baselines.multiuser import Flight, bcd_sca, hover_heuristic

    env = gym.make(ENV_ID, **env_kwargs).unwrapped
    obs, _ = env.reset(seed=seed)
    flight = Flight(env.scenario, env.users, env.channels)
    design = hover_heuristic(flight) if expert == "heuristic" else bcd_sca(flight)
    actions = design_actions(design.trajectory, design.schedule, env.scenario.D, env.U)
    seen = []
    ret = 0.0
    for a in actions:
        seen.append(obs)
        obs, reward, _, _, _ = env.step(a)
        ret += reward
    return np.array(seen), actions, design.min_rate, ret


def run(args: argparse.Namespace) -> int:
    import torch
    from joblib import Parallel, delayed
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from tqdm import tqdm

    import ris_uav_env  # noqa: F401  (registers the ids)
    from agents.imitation import fit_actor
    from agents.policy import save_packed

    if not (args.draws >= 1 and 0 <= args.seed and args.seed + args.draws <= TRAIN_SEED_LIMIT):
        raise ValueError(f"--seed {args.seed} --draws {args.draws}: training draws must lie in [0, {TRAIN_SEED_LIMIT})")
    for name in ("epochs", "jobs", "threads"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} {getattr(args, name)}: expected >= 1")
    if args.finetune_steps < 0 or min(args.net) < 1:
        raise ValueError("--finetune-steps must be >= 0 and every --net layer >= 1 unit")
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("imitate-multiuser"))
    if any(args.out.iterdir()):
        raise FileExistsError(f"{args.out} is not empty: choose a new --out (nothing is written over a run)")
    env_kwargs = {"T": args.T}
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    start = time.perf_counter()
    seeds = range(args.seed, args.seed + args.draws)
    demos = Parallel(n_jobs=args.jobs)(
        delayed(demonstration)(env_kwargs, s, args.expert)
        for s in tqdm(seeds, desc=f"{args.expert} designs", disable=args.no_progress)
    )
    # float32 actions move the UAV within ~1e-5 m of the design, so the return matches the
    # design's min rate to ~1e-8 relative, not to the last bit.
    gap = max(abs(ret - rate) / max(rate, 1e-12) for _, _, rate, ret in demos)
    if gap > 1e-6:
        raise RuntimeError(f"an expert design flown in the env returned {gap:.2e} (relative) off its min rate")
    X = np.concatenate([d[0] for d in demos])
    Y = np.concatenate([d[1] for d in demos])
    collected = time.perf_counter() - start
    expert_mean = float(np.mean([d[2] for d in demos]))
    print(f"{len(seeds)} designs, {len(X)} states, {collected:.0f} s; expert mean min rate {expert_mean:.4f}")
    # Normalisation statistics from the data, frozen (training=False); the env is used only
    # by the PPO fine-tuning.
    venv = VecNormalize(
        make_vec_env(ENV_ID, n_envs=8, seed=args.seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv),
        norm_reward=True,
        training=False,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        seed=args.seed,
        device="cpu",
        learning_rate=3e-5,
        policy_kwargs={"log_std_init": -2.0, "net_arch": {"pi": list(args.net), "vf": list(args.net)}},
    )
    policy = model.policy
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    loss = fit_actor(policy, venv, torch.optim.Adam(actor, lr=1e-3), X, Y, args.epochs)
    print(f"cloned: loss {loss:.5f}, {time.perf_counter() - start:.0f} s", flush=True)
    if args.finetune_steps > 0:
        from agents.imitation import finetune

        venv.training = True
        finetune(
            model,
            actor,
            argparse.Namespace(warmup_steps=min(args.finetune_steps, 100_000), finetune_steps=args.finetune_steps),
        )
    trained_by = "bc" + ("+ppo" if args.finetune_steps > 0 else "")
    metadata = {"algo": "ppo", "env_id": ENV_ID, "env_kwargs": env_kwargs, "seed": args.seed, "trained_by": trained_by}
    path = save_packed(model, args.out / "model.zip", venv, metadata)
    record = {
        **provenance(),
        "env_kwargs": env_kwargs,
        "expert": args.expert,
        "max_relative_return_gap": gap,
        "draws": [args.seed, args.seed + args.draws - 1],
        "states": len(X),
        "expert_mean_min_rate": expert_mean,
        "loss": loss,
        "collect_wall_time_s": collected,
        "wall_time_s": time.perf_counter() - start,
        "args": {k: str(v) for k, v in vars(args).items()},
    }
    write_json(args.out / "run.json", record)
    print(f"model: {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.multiuser_imitation``: the same as ``ris-uav imitate-multiuser``."""
    from agents.cli import run_standalone

    return run_standalone("imitate-multiuser", argv)


if __name__ == "__main__":
    sys.exit(main())
