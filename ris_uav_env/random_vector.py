"""``RisUavRandom-v0`` batched: K flights of different instances and lengths stepped with NumPy."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ris_uav_env.channel import distances, gains, phases_for, rate, snr_aligned, snr_full
from ris_uav_env.env import check_action
from ris_uav_env.motion import move
from ris_uav_env.observation import channel_observation
from ris_uav_env.random_env import InstanceObservationModel, RisUavRandomEnv
from ris_uav_env.vector import AUTORESET_MODES, check_autoreset_mode


@dataclass
class ScenarioBatch:
    """The fields the physics reads, with the instance-dependent ones as arrays over sub-envs.

    ``channel``, ``motion`` and ``observation`` functions broadcast, so they take this in
    place of one ``Scenario``. Shared fields are those of the random env's base scenario.
    """

    w_G: tuple[NDArray[np.float64], NDArray[np.float64]]
    w_R: tuple[NDArray[np.float64], NDArray[np.float64]]
    z_R: NDArray[np.float64]
    N: NDArray[np.int64]
    z_U: float
    gamma0: float
    kappa: float
    rho: float
    M: int
    d_over_lambda: float
    D: float
    q_0: tuple[float, float]
    q_F: tuple[float, float]
    span: float


@dataclass
class _Batch:
    """The channel of every sub-env, as ``channel``'s functions expect one ``Channel``."""

    h_tilde: NDArray[np.complex128]
    h_rg: NDArray[np.complex128]


class RisUavRandomVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """``num_envs`` flights of ``RisUavRandom-v0``, each its own instance, stepped together.

    The vector entry point of ``RisUavRandom-v0``: ``gym.make_vec("RisUavRandom-v0",
    num_envs=K)``. Sub-env i draws its instance, channel and phases exactly as a single
    ``RisUavRandomEnv`` reset with seed ``s + i`` (it keeps one for the draws), and is then
    stepped by the shared physics on arrays. Flights have different lengths N_i, so every
    sub-env keeps its own slot index and is reset on its own (autoreset).

    ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default; the step after a sub-env's last
    step resets it, with reward 0) or ``AutoresetMode.SAME_STEP`` (the last step returns the
    reset observation; ``info["final_obs"]``/``info["final_info"]`` hold the terminal ones).
    Info follows the vector convention (arrays and ``_key`` masks): ``rate``, ``snr``,
    ``d_UG``, ``d_UR``, ``slot``, ``projected`` every step, and ``trajectory`` (an object
    array of (N_i, 2) arrays, m) and ``average_rate`` (bps/Hz) for the sub-envs that finish.

    Arguments are those of ``RisUavRandomEnv`` plus ``num_envs`` and ``autoreset_mode``.
    Reset options: a dict applies to every sub-env; a list of K dicts (or None) to each.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int = 1, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: expected a whole number >= 1")
        if kwargs.get("render_mode") is not None:
            raise ValueError("RisUavRandomVectorEnv does not render; use the single RisUavRandom-v0")
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = K = int(num_envs)
        self.envs = [RisUavRandomEnv(**kwargs) for _ in range(K)]
        first = self.envs[0]
        self.phase_mode = first.phase_mode
        base = first.base_scenario
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, K)
        self.single_observation_space = first.observation_space
        self.observation_space = batch_space(self.single_observation_space, K)
        self.scenarios = ScenarioBatch(
            w_G=(np.zeros(K), np.zeros(K)),
            w_R=(np.zeros(K), np.zeros(K)),
            z_R=np.zeros(K),
            N=np.zeros(K, dtype=np.int64),
            z_U=base.z_U,
            gamma0=base.gamma0,
            kappa=base.kappa,
            rho=base.rho,
            M=base.M,
            d_over_lambda=base.d_over_lambda,
            D=base.D,
            q_0=base.q_0,
            q_F=base.q_F,
            span=base.span,
        )
        self._observer = InstanceObservationModel(base, first.ranges)
        N_max = self._observer.N_max
        self._path = np.zeros((N_max, K, 2))
        self._n = np.zeros(K, dtype=np.int64)
        self._x = np.zeros(K)
        self._y = np.zeros(K)
        self._A = np.zeros(K)
        self._B = np.zeros(K)
        self._h_abs = np.zeros(K)
        self._g_mean = np.zeros(K)
        self._channels = _Batch(np.zeros(K, dtype=np.complex128), np.zeros((K, base.M), dtype=np.complex128))
        self._theta = np.zeros((K, base.M)) if self.phase_mode == "random" else None
        self._return = np.zeros(K)
        self._pending = np.zeros(K, dtype=np.bool_)
        self._started = False
        self._obs_buffer = np.zeros((K, self.single_observation_space.shape[0]), dtype=np.float32)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | list[Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env: ``seed`` s gives sub-env i the seed s + i (a list sets each)."""
        K = self.num_envs
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds: list[int | None] = [None if seed is None else int(seed) + i for i in range(K)]
        elif isinstance(seed, Sequence) and len(seed) == K:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an int or a list of num_envs = {K} ints/None, got {seed!r}")
        if isinstance(options, list):
            if len(options) != K:
                raise ValueError(f"a list of reset options needs num_envs = {K} entries, got {len(options)}")
            per_env = options
        else:
            per_env = [options] * K
        for i in range(K):
            self._reset_one(i, seeds[i], per_env[i])
        self._bind()
        self._started = True
        self._pending[:] = False
        return self._obs(), {"slot": self._n.copy(), "_slot": np.ones(K, dtype=np.bool_)}

    def _reset_one(self, i: int, seed: int | None, options: dict[str, Any] | None) -> None:
        env = self.envs[i]
        env.reset(seed=seed, options=options)
        sc, channel = env.scenario, env.channel
        assert channel is not None
        b = self.scenarios
        b.w_G[0][i], b.w_G[1][i] = sc.w_G
        b.w_R[0][i], b.w_R[1][i] = sc.w_R
        b.z_R[i] = sc.z_R
        b.N[i] = sc.N
        self._A[i], self._B[i] = gains(sc, channel)
        self._h_abs[i], self._g_mean[i] = channel_observation(sc, channel)
        self._channels.h_tilde[i] = channel.h_tilde
        self._channels.h_rg[i] = channel.h_rg
        if self._theta is not None:
            self._theta[i] = env.theta
        self._n[i] = 1
        self._x[i], self._y[i] = sc.q_0
        self._path[0, i] = sc.q_0
        self._return[i] = 0.0

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        K = self.num_envs
        a = check_action(actions, batch_shape=(K,))
        pending = self._pending.copy()
        for i in np.flatnonzero(pending):
            self._reset_one(i, None, None)
        if pending.any():
            self._bind()
        b = self.scenarios
        n = self._n
        x, y = self._x, self._y
        d_UG, d_UR = distances(b, x, y)
        snr = self._snr(x, y, d_UG, d_UR)
        reward = np.where(pending, 0.0, rate(snr))
        terminated = (n == b.N) & ~pending
        self._return += reward
        x_F, y_F = b.q_F
        reach = np.maximum(b.N - n, 1) * b.D
        x_new, y_new, projected = move(x, y, a[:, 0], a[:, 1], b.D, x_F, y_F, reach)
        moving = ~terminated & ~pending
        self._x = np.where(moving, x_new, x)
        self._y = np.where(moving, y_new, y)
        rows = np.flatnonzero(moving)
        self._path[n[rows], rows, 0] = self._x[rows]
        self._path[n[rows], rows, 1] = self._y[rows]
        slot = n.copy()
        self._n = np.where(moving, n + 1, n)
        obs = self._obs(done=terminated)
        active = ~pending
        info = {
            "rate": reward,
            "snr": snr,
            "d_UG": d_UG,
            "d_UR": d_UR,
            "slot": slot,
            "projected": projected & moving,
        }
        info = {**info, **{f"_{key}": active for key in info}}
        if terminated.any():
            info.update(self._summaries(terminated))
        truncated = np.zeros(K, dtype=np.bool_)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._pending = terminated
            return obs, reward, terminated, truncated, info
        final_obs = np.empty(K, dtype=object)
        for i in np.flatnonzero(terminated):
            final_obs[i] = obs[i]
            self._reset_one(i, None, None)
        if terminated.any():
            self._bind()
            obs = self._obs()
            info = {"final_obs": final_obs, "_final_obs": terminated, "final_info": info, "_final_info": terminated}
        return obs, reward, terminated, truncated, info

    def fly(self, act: Callable[[NDArray[np.float32]], Any]) -> list[NDArray[np.float64]]:
        """Fly every sub-env from its reset to the end of its flight, ``act(obs)`` giving the
        (K, 2) actions each slot, and return the trajectories ((N_i, 2) arrays, m).

        Observations and moves are those of ``step``, but no rate, reward or info is
        computed: this is what producing trajectories with a policy costs. Call it right
        after ``reset``; ``step`` needs a new ``reset`` afterwards.
        """
        if not self._started or self._pending.any() or (self._n != 1).any():
            raise RuntimeError("fly() starts from a fresh reset(): call reset() first")
        self._started = False
        b = self.scenarios
        K = self.num_envs
        x, y, n = self._x, self._y, self._n
        for j in range(1, int(b.N.max())):
            a = check_action(act(self._obs()), batch_shape=(K,))
            reach = np.maximum(b.N - n, 1) * b.D
            x_new, y_new, _ = move(x, y, a[:, 0], a[:, 1], b.D, b.q_F[0], b.q_F[1], reach)
            moving = n < b.N
            self._x = x = np.where(moving, x_new, x)
            self._y = y = np.where(moving, y_new, y)
            self._path[j, :, 0] = x
            self._path[j, :, 1] = y
            self._n = n = n + moving
        return [self._path[:N_i, i].copy() for i, N_i in enumerate(b.N)]

    @property
    def positions(self) -> NDArray[np.float64]:
        """The UAV position q[n] of every sub-env, (K, 2) in m."""
        return np.stack([self._x, self._y], axis=1)

    @property
    def slots(self) -> NDArray[np.int64]:
        """The slot index n (1..N_i) of every sub-env's current position q[n]."""
        return self._n.copy()

    def _summaries(self, terminated: NDArray[np.bool_]) -> dict[str, Any]:
        K = self.num_envs
        trajectories = np.empty(K, dtype=object)
        average = np.zeros(K)
        for i in np.flatnonzero(terminated):
            N_i = int(self.scenarios.N[i])
            trajectories[i] = self._path[:N_i, i].copy()
            average[i] = self._return[i] / N_i
        return {
            "trajectory": trajectories,
            "_trajectory": terminated,
            "average_rate": average,
            "_average_rate": terminated,
        }

    def _snr(self, x: NDArray, y: NDArray, d_UG: NDArray, d_UR: NDArray) -> NDArray[np.float64]:
        """Eq. (13) with the optimal phases, else eq. (5) with the mode's phases."""
        b = self.scenarios
        if self.phase_mode == "optimal":
            return snr_aligned(b, self._A, self._B, d_UG, d_UR)
        theta = self._theta if self.phase_mode == "random" else phases_for(b, self._channels, x, y, "zero")
        return snr_full(b, self._channels, x, y, theta)

    def _bind(self) -> None:
        """Give the observation model the current instances; their constant entries are
        written once here, not every step."""
        self._observer.bind(self.scenarios, self._A, self._B)
        constant = self._observer.constant_features(self._h_abs, self._g_mean)
        for j, feature in zip(self._observer.CONSTANT, constant, strict=True):
            self._obs_buffer[:, j] = feature

    def _obs(self, done: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
        """Observations; ``k`` (slots left) is 0 for a sub-env whose flight just ended."""
        k = self.scenarios.N - self._n + 1
        if done is not None:
            k = np.where(done, 0, k)
        dynamic = self._observer.dynamic_features(self._x, self._y, k)
        for j, feature in zip(self._observer.DYNAMIC, dynamic, strict=True):
            self._obs_buffer[:, j] = feature
        return self._obs_buffer.copy()


__all__ = ["AUTORESET_MODES", "RisUavRandomVectorEnv", "ScenarioBatch"]
