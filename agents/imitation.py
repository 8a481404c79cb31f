"""``ris-uav imitate``: a policy cloned from a hover-point expert by DAgger, for RisUavRandom-v0 or RisUav-v0.

The expert flies at v_max to a hover point and hovers; the env's projection makes it leave
just in time. Its hover points are the local maxima of one slot's rate on the segment
[w_G, w_R] (``baselines.sca.hover_modes``: one, or two when hovering above the user and
above the RIS give similar rates). From each state it picks the maximum with the most rate
left, ``r(p) * (slots left - flight via p to qF)``, so from q0 it goes for the best one
unless another is much nearer, and once it is near a maximum it stays there. That second
part matters for cloning: with a target fixed per instance, the network learned a smooth
blend of the two maxima on instances near the switch and hovered in the dip between them
(0.88 of SCA on one instance). A policy network of SB3's PPO ``MlpPolicy`` is trained to
reproduce the expert's action from the observation alone, by DAgger (Ross et al., 2011):
the states come from rolling out the current policy (the expert, with action noise, in the
first round), and every visited state is labelled with the expert's action there. The
result is saved as a PPO zip with its observation normalisation packed in, so
``agents.load_policy`` and ``ris-uav generalist`` use it like any other.

``--env RisUav-v0`` clones the same expert on the paper geometry (only the channel, hence A
and B of eq. 13, changes between draws), and ``--phase-bits b`` flies it on the b-bit RIS.
The expert's hover points stay those of the continuous rate: the b-bit rate depends on the
whole phase vector, which the observation does not carry, so no policy can aim at its own
maxima; what it can do is hover still where the continuous SCA design hovers. With 1-bit
phases the rate changes within centimetres of that point, and a policy that drifts there
loses much of it (PPO fine-tuned on 1-bit phases drifted metres and kept 0.96 of SCA; README),
while the expert, which lands exactly on its point and stays, keeps the rate of the
continuous design flown with 1-bit phases. The clone is ``ppo-RisUav-v0-bits1.zip``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json
from ris_uav_env.seeds import TRAINING, check_training_seeds

ENV_IDS = ("RisUavRandom-v0", "RisUav-v0")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory, new or empty (default: runs/imitate-<timestamp>/)"
    )
    parser.add_argument("--env", choices=ENV_IDS, default=ENV_IDS[0], help="env to clone for (default: %(default)s)")
    parser.add_argument(
        "--phase-bits", type=int, default=None, help="fly on a b-bit RIS (the env's phase_bits; default: continuous)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of instances and network (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=14, help="DAgger rounds (default: %(default)s)")
    parser.add_argument("--n-envs", type=int, default=64, help="flights rolled out together (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=800, help="vector steps per round (default: %(default)s)")
    parser.add_argument("--epochs", type=int, default=20, help="passes over the data per round (default: %(default)s)")
    parser.add_argument("--noise", type=float, default=0.3, help="action noise std of round 0 (default: %(default)s)")
    parser.add_argument("--net", type=int, nargs="+", default=[64, 64], help="hidden layers (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)")
    parser.add_argument(
        "--from-model", type=Path, help="skip cloning: fine-tune this model of an earlier `ris-uav imitate` run"
    )
    parser.add_argument(
        "--finetune-steps", type=int, default=0, help="PPO env steps after cloning, 0 for none (default: %(default)s)"
    )
    parser.add_argument(
        "--warmup-steps", type=int, default=200_000, help="PPO steps fitting only the value net (default: %(default)s)"
    )


def expert_action(x: NDArray, y: NDArray, target: NDArray, D: float) -> NDArray[np.float32]:
    """Full speed towards ``target``, landing on it: ``(p* - q) / max(|p* - q|, D)``."""
    d = target - np.stack([x, y], axis=1)
    norm = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), D)
    return (d / norm).astype(np.float32)


class HoverExpert:
    """The hover points of K flights' instances and the choice among them from a state.

    ``points`` (K, m, 2) in m and ``rates`` (K, m) in bps/Hz hold each instance's
    ``hover_modes``, padded with zeros where ``valid`` (K, m) is false. ``target`` picks, per flight, the maximum p with
    the largest ``r(p) * (moves_left D - |q - p| - |p - qF|)`` (hover slots times rate,
    transit ignored), or the best maximum when no route through one fits in the time left.
    """

    def __init__(self, num_envs: int, q_F: tuple[float, float], D: float, most: int = 3) -> None:
        self.points = np.zeros((num_envs, most, 2))
        self.rates = np.zeros((num_envs, most))
        self.valid = np.zeros((num_envs, most), dtype=bool)
        self.q_F = np.asarray(q_F, dtype=float)
        self.D = D

    def bind(self, i: int, scenario: Any, channel: Any) -> None:
        """Use this instance and channel for flight i."""
        from baselines.sca import Lemma1, hover_modes

        points, rates = hover_modes(scenario, Lemma1.beamforming(scenario, channel), self.rates.shape[1])
        m = len(rates)
        self.points[i], self.rates[i], self.valid[i] = 0.0, 0.0, False
        self.points[i, :m], self.rates[i, :m], self.valid[i, :m] = points, rates, True

    @classmethod
    def of(cls, vec: Any) -> HoverExpert:
        """The expert of every flight of ``vec`` (a reset ``RisUavRandomVectorEnv``)."""
        expert = cls(vec.num_envs, vec.scenarios.q_F, vec.scenarios.D)
        for i in range(vec.num_envs):
            expert.bind(i, *vec.flight(i))
        return expert

    def act(self, vec: Any) -> NDArray[np.float32]:
        """The expert's actions (K, 2) for the UAVs of ``vec`` where they are now."""
        positions = vec.positions
        targets = self.target(positions, vec.scenarios.N - vec.slots)
        return expert_action(positions[:, 0], positions[:, 1], targets, vec.scenarios.D)

    def target(self, positions: NDArray, moves_left: NDArray) -> NDArray[np.float64]:
        """The hover point (K, 2), m, for UAVs at ``positions`` (K, 2) with ``moves_left`` (K,)."""
        to_p = np.linalg.norm(self.points - positions[:, None, :], axis=2)
        p_to_F = np.linalg.norm(self.points - self.q_F, axis=2)
        hover = moves_left[:, None] * self.D - to_p - p_to_F
        value = np.where(self.valid, self.rates * hover, -np.inf)
        choice = np.where(value.max(axis=1) > 0.0, value.argmax(axis=1), 0)
        return self.points[np.arange(len(choice)), choice]


def collect(
    vec: Any, act: Any, steps: int, rng: np.random.Generator, noise: float
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Roll out ``act(obs, expert_actions)`` plus Gaussian noise for ``steps`` vector steps;
    return the visited observations and the expert's actions there."""
    # The labelled draws are training draws (ris_uav_env.seeds), disjoint from validation and test.
    first = int(rng.integers(TRAINING.start, TRAINING.stop - vec.num_envs + 1))
    check_training_seeds(first, vec.num_envs)
    obs, _ = vec.reset(seed=first)
    expert = HoverExpert.of(vec)
    observations, labels = [], []
    pending = np.zeros(vec.num_envs, dtype=bool)
    for _ in range(steps):
        label = expert.act(vec)
        live = ~pending  # a sub-env that just finished is reset by this step, whatever the action
        observations.append(obs[live])
        labels.append(label[live])
        action = act(obs, label) + noise * rng.standard_normal(label.shape).astype(np.float32)
        obs, _, terminated, _, _ = vec.step(np.clip(action, -1.0, 1.0))
        for i in np.flatnonzero(pending):
            expert.bind(i, *vec.flight(i))
        pending = terminated
    return np.concatenate(observations), np.concatenate(labels)


def run(args: argparse.Namespace) -> int:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import ris_uav_env  # noqa: F401  (registers the ids)
    from agents.policy import save_packed
    from ris_uav_env.vector import RisUavRandomVectorEnv, RisUavVectorEnv

    if not 1 <= args.n_envs <= len(TRAINING):
        raise ValueError(f"--n-envs {args.n_envs}: expected 1 .. {len(TRAINING)}")
    for name in ("rounds", "steps", "epochs", "threads"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} {getattr(args, name)}: expected >= 1")
    for name in ("finetune_steps", "warmup_steps"):
        if getattr(args, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} {getattr(args, name)}: expected >= 0")
    if min(args.net) < 1:
        raise ValueError(f"--net {' '.join(map(str, args.net))}: every hidden layer needs >= 1 unit")
    if not (np.isfinite(args.noise) and args.noise >= 0):
        raise ValueError(f"--noise {args.noise}: expected a finite value >= 0")
    if args.phase_bits is not None and args.phase_bits < 1:
        raise ValueError(f"--phase-bits {args.phase_bits}: expected >= 1")
    env_kwargs = {} if args.phase_bits is None else {"phase_bits": args.phase_bits}
    if args.from_model is not None:
        check_from_model(args.from_model, args.env)
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("imitate"))
    if any(args.out.iterdir()):
        raise FileExistsError(f"{args.out} is not empty: choose a new --out (nothing is written over a run)")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    vector_env = RisUavRandomVectorEnv if args.env == "RisUavRandom-v0" else RisUavVectorEnv
    vec = vector_env(num_envs=args.n_envs, **env_kwargs)
    from agents.wrappers import InstanceScaledReward

    # The normalisation statistics come from the cloning data and stay frozen (training=False);
    # the env itself is used only by the PPO fine-tuning.
    venv = VecNormalize(
        make_vec_env(
            f"ris_uav_env:{args.env}",
            n_envs=8,
            seed=args.seed + 1,
            env_kwargs=env_kwargs,
            wrapper_class=InstanceScaledReward,
            vec_env_cls=DummyVecEnv,
        ),
        norm_reward=False,
        training=False,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        seed=args.seed,
        device="cpu",
        policy_kwargs={"log_std_init": -1.0, "net_arch": {"pi": list(args.net), "vf": list(args.net)}},
    )
    policy = model.policy
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    optimiser = torch.optim.Adam(actor, lr=1e-3)

    def expert(obs: NDArray, label: NDArray[np.float32]) -> NDArray[np.float32]:
        return label

    def learner(obs: NDArray, label: NDArray[np.float32]) -> NDArray[np.float32]:
        with torch.no_grad():
            z = torch.as_tensor(venv.normalize_obs(obs), dtype=torch.float32)
            return policy.action_net(policy.mlp_extractor.forward_actor(z)).numpy().clip(-1, 1)

    data_obs: list[NDArray] = []
    data_act: list[NDArray] = []
    history: list[dict[str, Any]] = []
    if args.from_model is not None:
        model, actor = load_clone(args.from_model, venv)
        policy = model.policy
    for k in range(0 if args.from_model is not None else args.rounds):
        behaviour, noise = (expert, args.noise) if k == 0 else (learner, 0.0)
        obs_k, act_k = collect(vec, behaviour, args.steps, rng, noise)
        data_obs.append(obs_k)
        data_act.append(act_k)
        X = np.concatenate(data_obs)
        loss_value = fit_actor(policy, venv, optimiser, X, np.concatenate(data_act), args.epochs)
        history.append({"round": k, "samples": len(X), "loss": loss_value, "wall_time_s": time.perf_counter() - start})
        print(f"round {k}: {len(X)} samples, loss {loss_value:.5f}, {time.perf_counter() - start:.0f} s", flush=True)
    if args.finetune_steps > 0:
        finetune(model, actor, args)
        history.append({"finetune_steps": args.finetune_steps, "wall_time_s": time.perf_counter() - start})
    trained_by = "dagger" + ("+ppo" if args.finetune_steps > 0 else "")
    metadata = {
        "algo": "ppo",
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "seed": args.seed,
        "trained_by": trained_by,
    }
    path = save_packed(model, args.out / "model.zip", venv, metadata)
    record = {**provenance(), "seed": args.seed, "rounds": history, "args": {k: str(v) for k, v in vars(args).items()}}
    write_json(args.out / "run.json", record)
    print(f"model: {path}")
    return 0


def deterministic_actor(policy: Any) -> tuple[Callable[[Any], Any], list[Any]]:
    """The deterministic action of SB3's PPO or SAC ``policy`` as a differentiable map of
    normalised observations (torch tensors), and the parameters it depends on. PPO: the
    Gaussian mean, unclipped (the env clips it); SAC: its squashed mean ``tanh(mu(latent))``,
    the action ``predict(deterministic=True)`` returns on a Box(-1, 1)."""
    import torch

    if hasattr(policy, "actor"):  # SAC
        actor = policy.actor

        def squashed(z: Any) -> Any:
            return torch.tanh(actor.mu(actor.latent_pi(actor.extract_features(z, actor.features_extractor))))

        return squashed, [*actor.latent_pi.parameters(), *actor.mu.parameters()]

    def mean(z: Any) -> Any:
        return policy.action_net(policy.mlp_extractor.forward_actor(z))

    return mean, [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def fit_actor(
    policy: Any,
    venv: Any,
    optimiser: Any,
    X: NDArray,
    Y: NDArray,
    epochs: int,
    refit_statistics: bool = True,
    extra_loss: Callable[[Any, Any], Any] | None = None,
) -> float:
    """Fit the deterministic action of SB3's PPO or SAC ``policy`` (``deterministic_actor``) to
    the labels ``Y`` at the observations ``X`` (mean squared error, plus ``extra_loss(prediction,
    label)`` where given; minibatches of 1024), with ``venv``'s observation statistics set to
    those of ``X`` first (unless ``refit_statistics`` is false: a network trained before keeps
    the statistics it was trained with); returns the last minibatch's loss."""
    import torch

    forward, _ = deterministic_actor(policy)
    if refit_statistics:
        venv.obs_rms.mean = X.mean(axis=0).astype(np.float64)
        venv.obs_rms.var = X.var(axis=0).astype(np.float64)
        venv.obs_rms.count = float(len(X))
    Xn = torch.as_tensor(venv.normalize_obs(X), dtype=torch.float32)
    Yt = torch.as_tensor(Y, dtype=torch.float32)
    loss_value = 0.0
    for _ in range(epochs):
        order = torch.randperm(len(Xn))
        for batch in order.split(1024):
            prediction = forward(Xn[batch])
            loss = torch.mean((prediction - Yt[batch]) ** 2)
            if extra_loss is not None:
                loss = loss + extra_loss(prediction, Yt[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            loss_value = float(loss.detach())
    return loss_value


def load_clone(path: Path, venv: Any) -> tuple[Any, list[Any]]:
    """The PPO or SAC model at ``path`` (its packed ``algo``) rebuilt on ``venv`` from the zip's
    plain metadata and weights-only members, optimiser states included (``agents.policy.build_model``:
    nothing in the zip is unpickled), with its packed observation statistics installed, and the
    parameters of its deterministic action.

    Raises:
        ValueError: one line, when the zip is refused (``agents.policy.read_model``) or has no
            observation statistics.
    """
    from agents.policy import build_model, read_model

    model_zip = read_model(path, training=True)
    record = model_zip.record
    if not record["norm_obs"]:
        raise ValueError(f"{path}: packed without observation statistics, which a clone always has")
    venv.obs_rms.mean = np.array(record["mean"])
    venv.obs_rms.var = np.array(record["var"])
    venv.obs_rms.count = record["count"]
    model = build_model(model_zip, venv)
    return model, deterministic_actor(model.policy)[1]


def check_from_model(path: Path, env_id: str) -> None:
    """``--from-model`` is a PPO clone of ``ris-uav imitate`` on ``env_id``, read without running
    anything from it; ``ValueError``, one line, otherwise (a foreign or corrupt zip)."""
    from agents.policy import read_model

    if not path.is_file():
        raise ValueError(f"--from-model {path}: no such model file")
    metadata = read_model(path, training=True).record.get("metadata", {})
    if metadata.get("algo") != "ppo" or not str(metadata.get("trained_by", "")).startswith("dagger"):
        raise ValueError(f"--from-model {path}: not a PPO clone of `ris-uav imitate`")
    if metadata.get("env_id") != env_id:
        raise ValueError(f"--from-model {path}: cloned on {metadata.get('env_id')!r}, not --env {env_id}")


def finetune(model: Any, actor: list[Any], args: argparse.Namespace) -> None:
    """PPO from the cloned policy, on instance-scaled rewards (``agents.wrappers``), with the
    cloning's observation statistics frozen: first ``warmup_steps`` that train only the
    value net (the clone has none), then ``finetune_steps`` of full PPO at a small learning
    rate."""
    frozen = [*actor, model.policy.log_std]
    for parameter in frozen:
        parameter.requires_grad_(False)
    model.learn(args.warmup_steps)
    for parameter in frozen:
        parameter.requires_grad_(True)
    model.learning_rate = 3e-5
    model._setup_lr_schedule()
    model.learn(args.finetune_steps, reset_num_timesteps=False)


def main(argv: list[str] | None = None) -> int:
    """The same as ``ris-uav imitate``."""
    from agents.cli import run_standalone

    return run_standalone("imitate", argv)


if __name__ == "__main__":
    sys.exit(main())
