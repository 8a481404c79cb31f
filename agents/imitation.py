"""``ris-uav imitate``: a policy cloned by DAgger from the expert of its setting (``baselines.settings``).

``--env`` and ``--env-kwargs`` name the setting (``RisUavRandom-v0`` by default); its expert
(``Setting.expert``) is one of two families:

**"hover"** (``RisUavRandom-v0``, ``RisUav-v0`` and its b-bit variant): a hover-point expert.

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
and B of eq. 13, changes between draws), and ``--env-kwargs phase_bits=b`` flies it on the b-bit RIS.
The expert's hover points stay those of the continuous rate: the b-bit rate depends on the
whole phase vector, which the observation does not carry, so no policy can aim at its own
maxima; what it can do is hover still where the continuous SCA design hovers. With 1-bit
phases the rate changes within centimetres of that point, and a policy that drifts there
loses much of it (PPO fine-tuned on 1-bit phases drifted metres and kept 0.96 of SCA; README),
while the expert, which lands exactly on its point and stays, keeps the rate of the
continuous design flown with 1-bit phases. The clone is ``ppo-RisUav-v0-bits1.zip``.

**"practical hover"** (``RisUav-v0`` with ``phase_mode="practical"``, the practical RIS of
``ris_uav_env.practical``): the hover-point expert with one hover point per draw, the best of one slot's
rate under the practical phases (``baselines.practical.best_hover_point``, a 2-D grid: with the amplitude
beta(theta) it need not lie on [w_G, w_R]). Flown from q0 it is the matched SCA's "practical hover" start.
The point depends on the whole channel (the phases of h_RG's NLoS part move the practical rate's peaks by
metres), of which the observation carries |h_tilde| and the mean |h_RG,i| only (c_A, c_B), so no policy of
the observation can aim at it. ``--expected-draws K`` gives the expert the target that one can: the hover
point of largest *expected* rate given (c_A, c_B) (``ExpectedHoverTable``: one slot's practical rate at a
grid of candidate points on K training draws, averaged with Gaussian weights of bandwidth ``--bandwidth``
in (c_A, c_B)), a function of the observation learnt from training draws' rates. The rollouts fly the env
with the ideal RIS's phases (eq. 12): DAgger uses no reward, and the phase model changes only the rewards
(the observations and the channel draws are the same, a test checks it), while a practical step costs
milliseconds. The clone's metadata names the practical env.

**"track"** (moving users: ``RisUav-v0``, ``RisUavRandom-v0`` or ``RisUavMultiUser-v0`` with
``user_speed``): the same DAgger with the options of "hover", on ``baselines.mobility.track`` made
a feedback law (``TrackExpert``): in slot n, wherever the UAV is, full speed towards the best hover
point of the position and gains in slot n of the user whose turn it is, landing on it (several
users: the re-aimed cyclic hover heuristic, whose schedule gives the served-user labels). Flown
from q0 it is track (a test). The
fixed hover points of "hover" go stale as the user moves; track's are re-read every slot from
what the observation carries then (the user's position and its slot's channel), never the future.

**"designs"** (``RisUavMultiUser-v0``): optimiser designs tracked by a feedback law.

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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from numpy.typing import NDArray

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.cli import run_standalone
from agents.policy import build_model, read_model, save_packed
from agents.wrappers import InstanceScaledReward
from baselines.settings import (
    Family,
    add_family_options,
    family_arguments,
    family_for,
    family_options,
    register_family,
    setting_of,
)
from ris_uav_env import plugins
from ris_uav_env.observation import channel_features
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs
from ris_uav_env.phases import PHASE_ARGUMENTS, PracticalPhases, draw_flight, make_phase_model, slot_snr
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json
from ris_uav_env.seeds import TRAINING, check_training_seeds
from ris_uav_env.vector import RisUavVectorEnv


def _hover_options(parser: argparse.ArgumentParser) -> None:
    """The options of the "hover" family."""
    parser.add_argument("--seed", type=int, default=0, help="seed of instances and network (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=14, help="DAgger rounds (default: %(default)s)")
    parser.add_argument("--n-envs", type=int, default=64, help="flights rolled out together (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=800, help="vector steps per round (default: %(default)s)")
    parser.add_argument("--epochs", type=int, default=20, help="passes over the data per round (default: %(default)s)")
    parser.add_argument("--noise", type=float, default=0.3, help="action noise std of round 0 (default: %(default)s)")
    parser.add_argument("--net", type=int, nargs="+", default=[64, 64], help="hidden layers (default: %(default)s)")
    parser.add_argument(
        "--from-model", type=Path, help="skip cloning: fine-tune this model of an earlier `ris-uav imitate` run"
    )
    parser.add_argument(
        "--finetune-steps", type=int, default=0, help="PPO env steps after cloning, 0 for none (default: %(default)s)"
    )
    parser.add_argument(
        "--warmup-steps", type=int, default=200_000, help="PPO steps fitting only the value net (default: %(default)s)"
    )


def _designs_options(parser: argparse.ArgumentParser) -> None:
    """The options of the "designs" family: DAgger on tracked optimiser designs."""
    parser.add_argument(
        "--algo", choices=("ppo", "sac"), default="ppo", help="SB3 policy whose actor is cloned (default: ppo)"
    )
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
        help="continue DAgger from this clone of the designs expert (its algo, network and normalisation; "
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
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory, new or empty (default: runs/imitate-<timestamp>/)"
    )
    parser.add_argument("--env", default="RisUavRandom-v0", help="the setting's Gymnasium id (default: %(default)s)")
    add_env_kwargs_argument(
        parser, "the setting's env arguments, KEY=VALUE items or one JSON object (e.g. phase_bits=1, T=200)"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)")
    add_family_options(parser, family_options("expert"))


def run(args: argparse.Namespace) -> int:
    """DAgger from the setting's expert family, with that family's options."""
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    # A bad env argument fails first, in the env's own line (then the kwargs pick the setting).
    gym.make(plugins.check_env_id(args.env), **env_kwargs).close()
    setting = setting_of(args.env, env_kwargs)
    family = family_for(setting, "expert")
    chosen = family_arguments(args, family_options("expert"), family.name, f"{args.env} ({setting.name})")
    return int(family.run(chosen, setting, env_kwargs) or 0)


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

    def rebind(self, vec: Any, i: int) -> None:
        """Use flight i's current instance and channel (after its reset)."""
        self.bind(i, *vec.flight(i))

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


class TrackExpert:
    """``baselines.mobility.track`` as the feedback expert of K flights among moving users: in
    slot n, from the UAV's position, full speed towards track's target of slot n
    (``mobility.track_targets``: the best hover point of the position and gains then of the
    user whose turn it is), landing on it (``expert_action``, the move of track's ``_toward``;
    the env projects it as track does); with several users, score +1 for the user track serves
    in slot n and -1 for the others (the re-aimed cyclic heuristic's schedule)."""

    def __init__(self, num_envs: int, D: float, U: int = 1) -> None:
        self.targets: list[NDArray[np.float64]] = [np.zeros((1, 2))] * num_envs  # (N_i, 2) m per flight
        self.schedules: list[NDArray[np.int64]] = [np.zeros(1, dtype=np.int64)] * num_envs  # (N_i,)
        self.D = D
        self.U = U

    @classmethod
    def of(cls, vec: Any) -> TrackExpert:
        """The expert of every flight of ``vec`` (a reset vector env with ``user_speed``)."""
        users = getattr(vec, "users", None)
        expert = cls(vec.num_envs, vec.scenarios.D, 1 if users is None else len(users))
        for i in range(vec.num_envs):
            expert.rebind(vec, i)
        return expert

    def rebind(self, vec: Any, i: int) -> None:
        """Use flight i's current instance, channel(s) and user path (after its reset)."""
        from baselines.mobility import track_targets

        self.targets[i], self.schedules[i] = track_targets(*vec.flight(i), vec.user_paths[i])

    def act(self, vec: Any) -> NDArray[np.float32]:
        """The expert's actions (K, 2), or (K, 2 + U) with the users' scores, where the UAVs are now."""
        positions = vec.positions
        rows = [min(int(n), len(t)) - 1 for n, t in zip(vec.slots, self.targets, strict=True)]
        targets = np.stack([t[r] for t, r in zip(self.targets, rows, strict=True)])
        move = expert_action(positions[:, 0], positions[:, 1], targets, self.D)
        if self.U == 1:
            return move
        scores = -np.ones((len(rows), self.U), dtype=np.float32)
        scores[np.arange(len(rows)), [s[r] for s, r in zip(self.schedules, rows, strict=True)]] = 1.0
        return np.concatenate([move, scores], axis=1)


EXPECTED_STEP = (2.0, 1.0)
"""Spacing (x, y) of ``ExpectedHoverTable``'s candidate hover points, m."""
EXPECTED_MARGIN = (20.0, 10.0)
"""How far (x, y) the candidates reach beyond the box of w_G and w_R, m."""


class ExpectedHoverTable:
    """The hover point of largest expected practical rate given the observation's channel features.

    ``rates`` (K, P) holds one slot's rate (bps/Hz, eq. 6, under ``model``'s phases) at the P candidate
    ``points`` (a grid of ``EXPECTED_STEP`` over the box of w_G and w_R widened by ``EXPECTED_MARGIN``,
    where every draw's best practical hover point lies, ``baselines.practical.best_hover_point``) on K
    draws whose features (c_A, c_B) of the observation (``observation.channel_features``) are ``features``
    (K, 2). ``target(f)`` is the candidate whose rate, averaged over the draws with Gaussian weights
    ``exp(-|f - f_k|^2 / (2 h^2))`` (Nadaraya-Watson), is largest: a function of the observation alone.
    """

    def __init__(self, scenario: Any, model: Any, seeds: list[int], bandwidth: float) -> None:
        corners = np.array([scenario.w_G, scenario.w_R], dtype=float)
        lo, hi = corners.min(axis=0) - EXPECTED_MARGIN, corners.max(axis=0) + EXPECTED_MARGIN
        axes = [np.arange(lo[j], hi[j] + EXPECTED_STEP[j] / 2, EXPECTED_STEP[j]) for j in (0, 1)]
        self.points = np.stack([g.ravel() for g in np.meshgrid(*axes)], axis=1)
        self.rates = np.empty((len(seeds), len(self.points)))
        self.features = np.empty((len(seeds), 2))
        for k, seed in enumerate(seeds):
            channel, _ = draw_flight(scenario, seed)
            snr = slot_snr(scenario, channel, self.points[:, 0], self.points[:, 1], model)
            self.rates[k] = np.log2(1.0 + snr)  # eq. (6)
            self.features[k] = features_of(scenario, channel)
        self.bandwidth = bandwidth

    def expected(self, features: NDArray) -> NDArray[np.float64]:
        """The kernel-weighted mean rate (P,) of every candidate at the features (2,)."""
        weights = np.exp(-0.5 * np.sum((self.features - features) ** 2, axis=1) / self.bandwidth**2)
        return weights @ self.rates / max(weights.sum(), np.finfo(float).tiny)

    def target(self, features: NDArray) -> NDArray[np.float64]:
        """The candidate point (2,), m, of largest expected rate at the features (2,)."""
        return self.points[int(np.argmax(self.expected(features)))]


def features_of(scenario: Any, channel: Any) -> NDArray[np.float64]:
    """(c_A, c_B) of the observation (entries 4-5) of a flight on ``channel``."""
    return np.array(channel_features(scenario, channel.h_tilde, channel.h_rg), dtype=float)


class PracticalHoverExpert(HoverExpert):
    """``HoverExpert`` with one hover point per flight: where one slot's SNR under the practical phases of
    ``model`` (a ``phases.PracticalPhases`` with perfect CSI) is largest (``baselines.practical.best_hover_point``),
    or, with a ``table``, the point of largest expected rate given the observation (``ExpectedHoverTable``)."""

    def __init__(
        self, num_envs: int, q_F: tuple[float, float], D: float, model: Any, table: ExpectedHoverTable | None = None
    ) -> None:
        super().__init__(num_envs, q_F, D, most=1)
        self.model = model
        self.table = table

    def bind(self, i: int, scenario: Any, channel: Any) -> None:
        from baselines.practical import best_hover_point

        if self.table is None:
            self.points[i, 0] = best_hover_point(scenario, channel, self.model)
        else:
            self.points[i, 0] = self.table.target(features_of(scenario, channel))
        # One point per flight: its rate only has to be positive for ``target``'s choice.
        self.rates[i, 0] = 1.0
        self.valid[i, 0] = True


@dataclass(frozen=True)
class PracticalHoverExperts:
    """``collect``'s expert type of the "practical hover" family: ``of(vec)`` is the
    ``PracticalHoverExpert`` of ``model`` (and ``table``) for every flight of ``vec``."""

    model: Any
    table: ExpectedHoverTable | None = None

    def of(self, vec: Any) -> PracticalHoverExpert:
        expert = PracticalHoverExpert(vec.num_envs, vec.scenarios.q_F, vec.scenarios.D, self.model, self.table)
        for i in range(vec.num_envs):
            expert.bind(i, *vec.flight(i))
        return expert


def collect(
    vec: Any, act: Any, steps: int, rng: np.random.Generator, noise: float, expert_type: Any = HoverExpert
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Roll out ``act(obs, expert_actions)`` plus Gaussian noise for ``steps`` vector steps;
    return the visited observations and the labels of ``expert_type`` (``HoverExpert``,
    ``TrackExpert``, ``PracticalHoverExperts``: its ``of(vec)``) there."""
    # The labelled draws are training draws (ris_uav_env.seeds), disjoint from validation and test.
    first = int(rng.integers(TRAINING.start, TRAINING.stop - vec.num_envs + 1))
    check_training_seeds(first, vec.num_envs)
    obs, _ = vec.reset(seed=first)
    expert = expert_type.of(vec)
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
            expert.rebind(vec, i)
        pending = terminated
    return np.concatenate(observations), np.concatenate(labels)


def _start_run(args: argparse.Namespace) -> tuple[np.random.Generator, float]:
    """Claim ``--out`` (a fresh run folder, or an empty one given), seed torch and NumPy with
    ``--seed``; the generator and the start time (s, ``perf_counter``)."""
    import torch

    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("imitate"))
    if any(args.out.iterdir()):
        raise FileExistsError(f"{args.out} is not empty: choose a new --out (nothing is written over a run)")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    return np.random.default_rng(args.seed), time.perf_counter()


def _run_hover(
    args: argparse.Namespace,
    env_id: str,
    env_kwargs: dict[str, Any],
    expert_type: Any = HoverExpert,
    rollout_kwargs: dict[str, Any] | None = None,
) -> int:
    """DAgger on the hover-point expert (``HoverExpert``, ``TrackExpert`` among moving users, or
    ``PracticalHoverExperts``) of the setting's vector env; the rollouts fly it with
    ``rollout_kwargs`` where given (the same observations and draws, cheaper rewards), and the
    clone records ``env_kwargs``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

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
    if args.from_model is not None:
        check_from_model(args.from_model, env_id)
    rng, start = _start_run(args)
    spec = gym.spec(env_id)
    rollout = env_kwargs if rollout_kwargs is None else rollout_kwargs
    vec = load_env_creator(spec.vector_entry_point)(num_envs=args.n_envs, **spec.kwargs, **rollout)

    # The normalisation statistics come from the cloning data and stay frozen (training=False);
    # the env itself is used only by the PPO fine-tuning.
    venv = VecNormalize(
        make_vec_env(
            f"ris_uav_env:{env_id}",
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
        obs_k, act_k = collect(vec, behaviour, args.steps, rng, noise, expert_type)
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
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": args.seed,
        "trained_by": trained_by,
    }
    path = save_packed(model, args.out / "model.zip", venv, metadata)
    command = getattr(args, "command_line", None)
    record = {
        **provenance(command),
        "expert": getattr(expert_type, "__name__", None) or type(expert_type).__name__,
        "env_kwargs": env_kwargs,
        **({} if rollout_kwargs is None else {"rollout_env_kwargs": rollout_kwargs}),
        "seed": args.seed,
        "rounds": history,
        "args": {k: str(v) for k, v in vars(args).items()},
    }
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


def expert_design(
    env_id: str, env_kwargs: dict[str, Any], seed: int, refined: bool = False
) -> tuple[NDArray, NDArray, float]:
    """The expert's design on the draw of ``seed``: trajectory (N, 2) m, schedule (N,) and its
    min rate (bps/Hz); the heuristic with ``sweep_order``'s fixed order, refined by BCD-SCA's
    binary step where ``refined`` (``baselines.multiuser.refined_ordered_heuristic``)."""
    from baselines.multiuser import Flight, draw, ordered_heuristic, refined_ordered_heuristic, sweep_order

    env = gym.make(env_id, **env_kwargs).unwrapped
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
    env_id: str, env_kwargs: dict[str, Any], seeds: list[int], expert: TrackingExpert, act: Any, noise: float, rng: Any
) -> tuple[NDArray, NDArray, NDArray, tuple[NDArray, NDArray]]:
    """Fly the K draws of ``seeds`` with ``act(obs, expert_actions)`` (plus Gaussian noise of
    std ``noise`` on the moves); the visited observations and the expert's labels there (rows
    n K + i: slot n + 1 of draw i), the min rate of each flight, and the flights (trajectories
    (K, N, 2) m, schedules (K, N))."""
    envs = RisUavVectorEnv(num_envs=len(seeds), variant=gym.spec(env_id).kwargs["variant"], **env_kwargs)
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


def hindsight_schedules(
    env_id: str, env_kwargs: dict[str, Any], seeds: list[int], flights: tuple[NDArray, NDArray]
) -> NDArray:
    """The schedules (K, N) that ``baselines.multiuser.improve_schedule`` makes of the flown
    ones on the flown trajectories: the served users that, in hindsight, balance the max-min
    on the policy's own trajectory. The clones' trajectories are as good as the expert's and
    their schedules lose the rest (``results/multiuser/stages/README.md``), so where the
    schedule is wrong these labels say how to mend it without asking the policy to fly the
    expert's exact timing."""
    from baselines.multiuser import Flight, draw, improve_schedule

    env = gym.make(env_id, **env_kwargs).unwrapped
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


def _run_designs(args: argparse.Namespace, setting: Any, env_kwargs: dict[str, Any]) -> int:
    """DAgger on the designs of ``baselines.multiuser`` tracked by ``TrackingExpert``."""
    import torch
    from joblib import Parallel, delayed
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from tqdm import tqdm

    env_id = setting.env_id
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
    # The flight time is recorded in the clone's env kwargs (``--init-from`` checks it).
    env_kwargs = {**env_kwargs, "T": float(env_kwargs.get("T", 740.0))}
    init = _init_record(args.init_from, env_id, env_kwargs["T"]) if args.init_from is not None else None
    if init is not None:
        args.algo = init["metadata"]["algo"]
    rng, start = _start_run(args)
    seeds = list(range(args.seed, args.seed + total))
    designs = Parallel(n_jobs=args.jobs)(
        delayed(expert_design)(env_id, env_kwargs, s, args.expert == "refined")
        for s in tqdm(seeds, desc="expert designs", disable=args.no_progress)
    )
    expert_rates = np.array([d[2] for d in designs])
    print(f"{total} designs in {time.perf_counter() - start:.0f} s; expert mean min rate {expert_rates.mean():.4f}")
    # Normalisation statistics from the data, frozen (training=False) while cloning.
    venv = VecNormalize(
        make_vec_env(env_id, n_envs=8, seed=args.seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv),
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
            env_id, env_kwargs, seeds[rows], expert, behaviour, args.noise if from_expert else 0.0, rng
        )
        if args.schedule_labels == "hindsight" and not from_expert:
            act_k = relabel_schedule(act_k, hindsight_schedules(env_id, env_kwargs, seeds[rows], flights))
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
    metadata = {"algo": args.algo, "env_id": env_id, "env_kwargs": env_kwargs, "seed": args.seed}
    metadata["trained_by"] = "dagger"
    if init is not None:
        metadata["init_from"] = str(args.init_from)
    path = save_packed(model, args.out / "model.zip", venv, metadata)
    record = {
        **provenance(getattr(args, "command_line", None)),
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


def _init_record(path: Path, env_id: str, T: float) -> dict[str, Any]:
    """The packed record of the clone ``--init-from`` continues, checked to be one of this
    command's at flight time ``T``, and the zip readable without unpickling anything
    (``agents.policy.read_model``), before the expert designs take their minutes."""
    if not path.is_file():
        raise ValueError(f"--init-from {path}: no such model file")
    record = read_model(path, training=True).record
    metadata = record.get("metadata", {})
    if metadata.get("env_id") != env_id or metadata.get("trained_by") != "dagger":
        raise ValueError(f"--init-from {path}: not a DAgger clone of `ris-uav imitate --env {env_id}`")
    if metadata.get("env_kwargs", {}).get("T") != T:
        raise ValueError(f"--init-from {path}: cloned at T = {metadata.get('env_kwargs', {}).get('T')} s, not {T:g} s")
    return record


def _hover_family(expert_type: Any) -> Callable[..., int]:
    def run(args: argparse.Namespace, setting: Any, env_kwargs: dict[str, Any]) -> int:
        return _run_hover(args, setting.env_id, env_kwargs, expert_type)

    return run


def _practical_hover_options(parser: argparse.ArgumentParser) -> None:
    """The options of the "practical hover" family: those of "hover" and the expected-rate target's."""
    _hover_options(parser)
    parser.add_argument(
        "--expected-draws",
        type=int,
        default=0,
        help="training draws (seeds 0 ..) of the expected-rate target given the observation; 0: each draw's "
        "best practical hover point (default: %(default)s)",
    )
    parser.add_argument(
        "--bandwidth", type=float, default=0.05, help="kernel bandwidth in (c_A, c_B) (default: %(default)s)"
    )


def _run_practical_hover(args: argparse.Namespace, setting: Any, env_kwargs: dict[str, Any]) -> int:
    """DAgger on ``PracticalHoverExperts``, the rollouts flown with the ideal RIS's phases."""
    if env_kwargs.get("csi_error"):
        raise ValueError("--env-kwargs csi_error: the practical hover expert designs on the true channel (perfect CSI)")
    if args.expected_draws < 0:
        raise ValueError(f"--expected-draws {args.expected_draws}: expected >= 0")
    if not (np.isfinite(args.bandwidth) and args.bandwidth > 0):
        raise ValueError(f"--bandwidth {args.bandwidth}: expected a finite value > 0")
    phase = {k: v for k, v in env_kwargs.items() if k in PHASE_ARGUMENTS}
    model = make_phase_model("practical", **phase)
    assert isinstance(model, PracticalPhases)
    rollout = {k: v for k, v in env_kwargs.items() if k != "phase_mode" and k not in PHASE_ARGUMENTS}
    table = None
    if args.expected_draws > 0:
        check_training_seeds(0, args.expected_draws)
        scenario = gym.make(setting.env_id, **env_kwargs).unwrapped.scenario
        table = ExpectedHoverTable(scenario, model, list(range(args.expected_draws)), args.bandwidth)
    return _run_hover(args, setting.env_id, env_kwargs, PracticalHoverExperts(model, table), rollout)


for _family in (
    Family("expert", "hover", _hover_options, _hover_family(HoverExpert)),
    Family("expert", "track", _hover_options, _hover_family(TrackExpert)),
    Family("expert", "practical hover", _practical_hover_options, _run_practical_hover),
    Family("expert", "designs", _designs_options, _run_designs),
):
    register_family(_family)


def main(argv: list[str] | None = None) -> int:
    """The same as ``ris-uav imitate``."""
    return run_standalone("imitate", argv)


if __name__ == "__main__":
    sys.exit(main())
