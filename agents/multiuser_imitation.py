"""``ris-uav imitate-multiuser``: a ``RisUavMultiUser-v0`` policy cloned from optimiser designs by DAgger.

PPO from scratch learns the max-min schedule slowly (the reward of a slot is zero unless it
serves the user that has received least; the README's multi-user results give its figures),
so this command clones designs of ``baselines.multiuser`` instead. The expert of a training
draw is the cyclic hover heuristic with one user order for every draw
(``baselines.multiuser.sweep_order``, west to east: with the heuristic's best order, which
changes from draw to draw, the demonstrations were multimodal and plain behaviour cloning
averaged them into a policy at 0.37 of the heuristic), made a feedback law by tracking: at
slot n, wherever the UAV is, it commands the move towards the design's q[n+1] (scaled back
to one slot's reach) and serves the design's user of slot n. Flown from q0 it reproduces the
design, so its return is the design's min rate (checked). DAgger (Ross et al., 2011): the
first round flies the expert with action noise, every later round the current policy; every
visited state is labelled with the expert's action there (the move, and score +1 for the
served user, -1 for the others), and the actor of SB3's PPO ``MlpPolicy`` (``--algo sac``:
SAC's) is fitted to all labels so far (``agents.imitation.fit_actor``). The result is a PPO
(or SAC) zip with its observation normalisation packed in (``"trained_by": "dagger"``), which
``ris-uav evaluate`` scores like any other; a SAC zip is a network of SAC's shape trained by
DAgger alone, with an untrained critic, not by SAC updates. ``--init-from`` continues DAgger
from such a clone on new draws: its network and normalisation are kept, and every round (the
first too) flies the clone and labels the states it visits.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json
from ris_uav_env.seeds import check_training_seeds

ENV_ID = "RisUavMultiUser-v0"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory, new or empty (default: runs/imitate-multiuser-<ts>/)"
    )
    parser.add_argument(
        "--algo", choices=("ppo", "sac"), default="ppo", help="SB3 policy whose actor is cloned (default: ppo)"
    )
    parser.add_argument("--T", type=float, default=740.0, help="flight time, s (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=6, help="DAgger rounds (default: %(default)s)")
    parser.add_argument("--draws", type=int, default=128, help="training draws per round (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="first training draw and network seed (default: 0)")
    parser.add_argument("--noise", type=float, default=0.3, help="action noise of round 0 (default: %(default)s)")
    parser.add_argument("--epochs", type=int, default=15, help="passes over the data per round (default: %(default)s)")
    parser.add_argument("--net", type=int, nargs="+", default=[256, 256], help="hidden layers (default: 256 256)")
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate of the fit (default: %(default)s)")
    parser.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="continue DAgger from this clone of `imitate-multiuser` (its algo, network and normalisation; "
        "every round, the first included, flies it without noise)",
    )
    parser.add_argument(
        "--expert",
        choices=("heuristic", "refined"),
        default="heuristic",
        help="designs to track: the heuristic in the west-to-east order (default), or those designs refined by "
        "BCD-SCA's binary step (schedule fixed, trajectory by SCA; about 0.4 s a draw at T = 200 s)",
    )
    parser.add_argument(
        "--schedule-labels",
        choices=("design", "hindsight"),
        default="design",
        help="served-user labels of the flights of the policy: the expert design's (default), or, in hindsight, "
        "improve_schedule's greedy repair of the schedule the policy flew, on the trajectory it flew",
    )
    parser.add_argument(
        "--margin-weight",
        type=float,
        default=0.0,
        help="weight of a squared hinge on the served user's score lead over the others' (default: 0, none)",
    )
    parser.add_argument(
        "--margin", type=float, default=0.5, help="score lead the hinge asks of the served user (default: 0.5)"
    )
    parser.add_argument("--jobs", type=int, default=2, help="processes for the expert designs (default: 2)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def expert_design(env_kwargs: dict[str, Any], seed: int, refined: bool = False) -> tuple[NDArray, NDArray, float]:
    """The expert's design on the draw of ``seed``: trajectory (N, 2) m, schedule (N,) and its
    min rate (bps/Hz); the heuristic with ``sweep_order``'s fixed order, refined by BCD-SCA's
    binary step where ``refined`` (``baselines.multiuser.refined_ordered_heuristic``)."""
    import gymnasium as gym

    import ris_uav_env  # noqa: F401  (registers the ids)
    from baselines.multiuser import Flight, draw, ordered_heuristic, refined_ordered_heuristic, sweep_order

    env = gym.make(ENV_ID, **env_kwargs).unwrapped
    flight = Flight(env.scenario, env.users, draw(seed, env.scenario, env.users))
    design = (refined_ordered_heuristic if refined else ordered_heuristic)(flight, sweep_order(env.users))
    return design.trajectory, design.schedule, design.min_rate


class TrackingExpert:
    """The feedback expert of K flights: at slot n, from q, the move towards the design's
    q[n+1] (one slot's reach at most) and the design's served user of slot n."""

    def __init__(self, trajectories: NDArray, schedules: NDArray, D: float, U: int) -> None:
        self.q = trajectories  # (K, N, 2) m
        self.s = schedules  # (K, N)
        self.D = D
        self.U = U

    def act(self, positions: NDArray, n: int) -> NDArray[np.float32]:
        K, N = self.s.shape
        target = self.q[:, min(n, N - 1)]  # q[n+1] of slot n (1-based): index n
        move = (target - positions) / self.D
        norm = np.linalg.norm(move, axis=1, keepdims=True)
        actions = np.full((K, 2 + self.U), -1.0)
        actions[:, :2] = move / np.maximum(norm, 1.0)
        actions[np.arange(K), 2 + self.s[:, n - 1]] = 1.0
        return actions.astype(np.float32)


def rollout(
    env_kwargs: dict[str, Any], seeds: list[int], expert: TrackingExpert, act: Any, noise: float, rng: Any
) -> tuple[NDArray, NDArray, NDArray, tuple[NDArray, NDArray]]:
    """Fly the K draws of ``seeds`` with ``act(obs, expert_actions)`` (plus Gaussian noise of
    std ``noise`` on the moves); the visited observations and the expert's labels there (rows
    n K + i: slot n + 1 of draw i), the min rate of each flight, and the flights (trajectories
    (K, N, 2) m, schedules (K, N))."""
    from ris_uav_env.vector import RisUavVectorEnv

    envs = RisUavVectorEnv(num_envs=len(seeds), variant="multiuser", **env_kwargs)
    obs, _ = envs.reset(seed=list(seeds))
    seen, labels = [], []
    for n in range(1, envs.scenario.N + 1):
        label = expert.act(envs.positions, n)
        seen.append(obs)
        labels.append(label)
        action = np.asarray(act(obs, label), dtype=np.float32).copy()
        if noise > 0:
            action[:, :2] += noise * rng.standard_normal((len(seeds), 2)).astype(np.float32)
        obs, _, terminated, _, info = envs.step(np.clip(action, -1.0, 1.0))
    assert terminated.all()
    flights = (np.asarray(info["trajectory"]), np.asarray(info["schedule"]))
    return np.concatenate(seen), np.concatenate(labels), np.asarray(info["objective"]), flights


def hindsight_schedules(env_kwargs: dict[str, Any], seeds: list[int], flights: tuple[NDArray, NDArray]) -> NDArray:
    """The schedules (K, N) that ``baselines.multiuser.improve_schedule`` makes of the flown
    ones on the flown trajectories: the served users that, in hindsight, balance the max-min
    on the policy's own trajectory. The clones' trajectories are as good as the expert's and
    their schedules lose the rest (``results/multiuser/stages/README.md``), so where the
    schedule is wrong these labels say how to mend it without asking the policy to fly the
    expert's exact timing."""
    import gymnasium as gym

    import ris_uav_env  # noqa: F401  (registers the ids)
    from baselines.multiuser import Flight, draw, improve_schedule

    env = gym.make(ENV_ID, **env_kwargs).unwrapped
    trajectories, schedules = flights
    repaired = np.empty_like(schedules)
    for i, seed in enumerate(seeds):
        flight = Flight(env.scenario, env.users, draw(seed, env.scenario, env.users))
        repaired[i] = improve_schedule(flight.rates(trajectories[i]), schedules[i])
    return repaired


def relabel_schedule(labels: NDArray, schedules: NDArray) -> NDArray:
    """``labels`` (rows n K + i, as ``rollout``'s) with the scores set to +1 for the user
    ``schedules[i, n]`` serves and -1 for the others."""
    K, N = schedules.shape
    out = labels.reshape(N, K, -1).copy()
    out[:, :, 2:] = -1.0
    out[np.arange(N)[:, None], np.arange(K)[None, :], 2 + schedules.T] = 1.0
    return out.reshape(labels.shape)


def margin_loss(margin: float, weight: float) -> Any:
    """The squared hinge ``weight mean(max(0, margin - (a_s - max_{j != s} a_j))^2)`` on the
    scores a (clipped to the Box, as the env clips them before its argmax) of the labels'
    served user s: the mean squared error weighs a score's error the same whether it flips
    the argmax or not, this term only where the served user does not lead by ``margin``."""
    import torch

    def loss(prediction: Any, label: Any) -> Any:
        scores = torch.clamp(prediction[:, 2:], -1.0, 1.0)
        served = torch.argmax(label[:, 2:], dim=1, keepdim=True)
        lead = scores.gather(1, served).squeeze(1) - scores.scatter(1, served, -2.0).max(dim=1).values
        return weight * torch.mean(torch.relu(margin - lead) ** 2)

    return loss


def run(args: argparse.Namespace) -> int:
    import torch
    from joblib import Parallel, delayed
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from tqdm import tqdm

    import ris_uav_env  # noqa: F401  (registers the ids)
    from agents.imitation import deterministic_actor, fit_actor, load_clone
    from agents.policy import save_packed

    for name in ("rounds", "draws", "epochs", "jobs", "threads"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} {getattr(args, name)}: expected >= 1")
    total = args.rounds * args.draws
    # The expert's labelled draws are training draws: never a validation or test seed.
    check_training_seeds(args.seed, total)
    if min(args.net) < 1 or not (np.isfinite(args.noise) and args.noise >= 0):
        raise ValueError("--noise must be finite and >= 0, and every --net layer >= 1 unit")
    if not (np.isfinite(args.lr) and args.lr > 0):
        raise ValueError(f"--lr {args.lr}: expected a finite learning rate > 0")
    if not (np.isfinite(args.margin_weight) and args.margin_weight >= 0 and np.isfinite(args.margin)):
        raise ValueError("--margin-weight must be finite and >= 0, and --margin finite")
    init = _init_record(args.init_from, args.T) if args.init_from is not None else None
    if init is not None:
        args.algo = init["metadata"]["algo"]
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("imitate-multiuser"))
    if any(args.out.iterdir()):
        raise FileExistsError(f"{args.out} is not empty: choose a new --out (nothing is written over a run)")
    env_kwargs = {"T": args.T}
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    seeds = list(range(args.seed, args.seed + total))
    designs = Parallel(n_jobs=args.jobs)(
        delayed(expert_design)(env_kwargs, s, args.expert == "refined")
        for s in tqdm(seeds, desc="expert designs", disable=args.no_progress)
    )
    expert_rates = np.array([d[2] for d in designs])
    print(f"{total} designs in {time.perf_counter() - start:.0f} s; expert mean min rate {expert_rates.mean():.4f}")
    # Normalisation statistics from the data, frozen (training=False) while cloning.
    venv = VecNormalize(
        make_vec_env(ENV_ID, n_envs=8, seed=args.seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv),
        norm_reward=True,
        training=False,
    )
    net = list(args.net)
    if init is not None:
        model, _ = load_clone(args.init_from, venv)
    elif args.algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            seed=args.seed,
            device="cpu",
            policy_kwargs={"log_std_init": -2.0, "net_arch": {"pi": net, "vf": net}},
        )
    else:
        # SB3's default ReLU hidden layers: with the PPO clone's tanh ones the fit was worse (README).
        model = SAC("MlpPolicy", venv, seed=args.seed, device="cpu", policy_kwargs={"net_arch": {"pi": net, "qf": net}})
    policy = model.policy
    forward, actor = deterministic_actor(policy)
    optimiser = torch.optim.Adam(actor, lr=args.lr)
    # SAC's action tanh(mu) never reaches the labels' +-1 (every score, and axis-aligned moves):
    # the loss is the squared error of the action flown, as for PPO, but against labels pulled
    # in to +-(1 - 1e-3), so that its minimum is finite (mu = +-3.8) and Adam's steps, which
    # do not shrink with tanh's vanishing gradient, do not grow the weights without bound.
    # The error in pre-tanh space would instead weigh a score's error at mu = 3.8 as much as
    # a move's at 0, where it moves the flown action far more.
    bound = None if args.algo == "ppo" else 1.0 - 1e-3
    extra_loss = margin_loss(args.margin, args.margin_weight) if args.margin_weight > 0 else None

    def learner(obs: NDArray, label: NDArray) -> NDArray:
        with torch.no_grad():
            return forward(torch.as_tensor(venv.normalize_obs(obs), dtype=torch.float32)).numpy()

    data_obs: list[NDArray] = []
    data_act: list[NDArray] = []
    history: list[dict[str, Any]] = []
    D = venv.get_attr("scenario")[0].D
    U = len(venv.get_attr("users")[0])
    for k in range(args.rounds):
        rows = slice(k * args.draws, (k + 1) * args.draws)
        chunk = designs[rows]
        expert = TrackingExpert(np.stack([d[0] for d in chunk]), np.stack([d[1] for d in chunk]), D, U)
        from_expert = k == 0 and init is None
        behaviour = (lambda obs, label: label) if from_expert else learner
        obs_k, act_k, flown, flights = rollout(
            env_kwargs, seeds[rows], expert, behaviour, args.noise if from_expert else 0.0, rng
        )
        if args.schedule_labels == "hindsight" and not from_expert:
            act_k = relabel_schedule(act_k, hindsight_schedules(env_kwargs, seeds[rows], flights))
        if from_expert and args.noise == 0:
            gap = float(np.max(np.abs(flown - expert_rates[rows]) / np.maximum(expert_rates[rows], 1e-12)))
            if gap > 1e-6:
                raise RuntimeError(f"the tracking expert flew its designs {gap:.2e} (relative) off their min rate")
        data_obs.append(obs_k)
        data_act.append(act_k)
        labels = np.concatenate(data_act) if bound is None else np.clip(np.concatenate(data_act), -bound, bound)
        loss = fit_actor(
            policy, venv, optimiser, np.concatenate(data_obs), labels, args.epochs, init is None, extra_loss
        )
        ratio = float(np.mean(flown / expert_rates[rows]))
        entry = {"round": k, "samples": sum(len(x) for x in data_obs), "loss": loss, "flown_over_expert": ratio}
        history.append({**entry, "wall_time_s": time.perf_counter() - start})
        print(f"round {k}: {entry}, {time.perf_counter() - start:.0f} s", flush=True)
    metadata = {"algo": args.algo, "env_id": ENV_ID, "env_kwargs": env_kwargs, "seed": args.seed}
    metadata["trained_by"] = "dagger"
    if init is not None:
        metadata["init_from"] = str(args.init_from)
    path = save_packed(model, args.out / "model.zip", venv, metadata)
    record = {
        **provenance(),
        "env_kwargs": env_kwargs,
        "expert": f"{'refined ' if args.expert == 'refined' else ''}heuristic, sweep_order, tracked",
        "schedule_labels": args.schedule_labels,
        "draws": [seeds[0], seeds[-1]],
        "expert_mean_min_rate": float(expert_rates.mean()),
        "rounds": history,
        "wall_time_s": time.perf_counter() - start,
        "args": {k: str(v) for k, v in vars(args).items()},
    }
    write_json(args.out / "run.json", record)
    print(f"model: {path}")
    return 0


def _init_record(path: Path, T: float) -> dict[str, Any]:
    """The packed record of the clone ``--init-from`` continues, checked to be one of this
    command's at flight time ``T``, and the zip readable without unpickling anything
    (``agents.policy.read_model``), before the expert designs take their minutes."""
    from agents.policy import read_model

    if not path.is_file():
        raise ValueError(f"--init-from {path}: no such model file")
    record = read_model(path, training=True).record
    metadata = record.get("metadata", {})
    if metadata.get("env_id") != ENV_ID or metadata.get("trained_by") != "dagger":
        raise ValueError(f"--init-from {path}: not a clone of `ris-uav imitate-multiuser`")
    if metadata.get("env_kwargs", {}).get("T") != T:
        raise ValueError(f"--init-from {path}: cloned at T = {metadata.get('env_kwargs', {}).get('T')} s, not {T:g} s")
    return record


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.multiuser_imitation``: the same as ``ris-uav imitate-multiuser``."""
    from agents.cli import run_standalone

    return run_standalone("imitate-multiuser", argv)


if __name__ == "__main__":
    sys.exit(main())
