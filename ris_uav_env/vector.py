"""``RisUav-v0`` batched: ``num_envs`` flights stepped together with NumPy (the vector entry point)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ris_uav_env import observation as obs_lib
from ris_uav_env.channel import (
    Channel,
    PhaseMode,
    distances,
    draw_channels,
    draw_random_phases,
    gains_of,
    phases_for,
    rate,
    snr_aligned,
    snr_full,
)
from ris_uav_env.env import (
    channel_from_option,
    check_action,
    check_phase_mode,
    check_reset_options,
    make_scenario,
    theta_from_option,
)
from ris_uav_env.motion import move
from ris_uav_env.scenario import Scenario

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
STEP_INFO_KEYS = ("rate", "snr", "d_UG", "d_UR", "slot", "projected")
# Position buffers kept for reuse. Fresh memory costs a page fault per 4 KiB on first
# write, which at K = 8192 cost more than the physics of a step (results/profile.md).
PATH_POOL_SIZE = 2


class _ChannelBatch(NamedTuple):
    """The channels of all sub-envs: ``h_tilde`` (K,) and ``h_rg`` (K, M). The physics of
    ``channel`` broadcasts over leading axes, so it takes this in place of one ``Channel``."""

    h_tilde: NDArray[np.complex128]
    h_rg: NDArray[np.complex128]


def check_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode``; DISABLED or an unknown value raises ``ValueError``."""
    try:
        mode = AutoresetMode(mode)
    except ValueError as exc:
        raise ValueError(f"autoreset_mode = {mode!r}: expected one of {[m.value for m in AUTORESET_MODES]}") from exc
    if mode not in AUTORESET_MODES:
        raise ValueError(f"autoreset_mode = {mode!r}: only {[m.value for m in AUTORESET_MODES]} are supported")
    return mode


def _per_env(value: Any, num_envs: int) -> list[Any] | None:
    """The entries of a per-sub-env option (a list or tuple of ``num_envs`` items, each
    non-scalar or None), or None when ``value`` is one value for every sub-env."""
    if isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[0] == num_envs:
        return list(value)
    if isinstance(value, (list, tuple)) and len(value) == num_envs:
        if all(v is None or isinstance(v, (Channel, dict)) or np.ndim(v) >= 1 for v in value):
            return list(value)
    return None


class RisUavVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """``num_envs`` independent flights of ``RisUav-v0``, batched with NumPy.

    The vector entry point of ``RisUav-v0``: ``gym.make_vec("RisUav-v0", num_envs=K, T=100)``
    returns this class. Each sub-env is the single ``RisUavEnv`` (same spaces, rewards,
    dynamics and checks, computed by the same functions of ``channel``, ``motion`` and
    ``observation`` on arrays of shape ``(K,)``).

    ## Seeding
    ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list of K seeds sets each one), so
    sub-env i replays ``RisUavEnv().reset(seed=s + i)`` step for step: every sub-env draws
    its channel, then its random phases, from its own generator, in the single env's order.
    Autoresets draw from the same generators, as the single env does on ``reset()``.

    ## Episodes
    Every flight lasts exactly N steps and ``reset`` resets all sub-envs, so the sub-envs
    always share the slot index n and finish together (``terminated`` is all True at step N).
    ``truncated`` is always False.

    ## Autoreset
    ``autoreset_mode`` (``metadata["autoreset_mode"]``) is ``AutoresetMode.NEXT_STEP``
    (default: the step after the last returns the reset observation, reward 0 and the
    reset info, ignoring the action) or ``AutoresetMode.SAME_STEP`` (the last step returns
    the reset observation; the terminal observation and info are in ``info["final_obs"]``,
    an object array of (6,) observations, and ``info["final_info"]``).

    ## Info
    Gymnasium's vector convention: each key holds an array over the sub-envs and ``_key``
    its mask. Every step: ``rate`` (bps/Hz), ``snr`` (linear), ``d_UG``, ``d_UR`` (m),
    ``slot`` (n), ``projected``; the last step of a flight adds ``trajectory`` (K, N, 2) in m
    and ``average_rate`` (K,) in bps/Hz (eq. 8). ``reset`` gives ``slot`` (all 1).

    ## Arguments
    ``RisUavVectorEnv(num_envs=1, phase_mode="optimal", render_mode=None, scenario=None,
    autoreset_mode=AutoresetMode.NEXT_STEP, **fields)``; ``fields`` override the
    scenario's, as in ``RisUavEnv``.

    Reset options: ``{"channel": Channel | dict}`` installs one channel in every sub-env;
    a list of K entries (Channel, dict, or None to draw) sets each one. In random mode,
    ``{"theta": (M,) phases}`` applies to all, a (K, M) array or a list of K entries
    (None to draw) to each.

    >>> import gymnasium as gym, ris_uav_env
    >>> envs = gym.make_vec("RisUav-v0", num_envs=4, T=100)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["slot"].tolist()
    ((4, 6), [1, 1, 1, 1])
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        phase_mode: PhaseMode = "optimal",
        render_mode: str | None = None,
        scenario: Scenario | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **fields: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: expected a whole number >= 1")
        check_phase_mode(phase_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: expected None or one of {self.metadata['render_modes']}")
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.scenario = make_scenario(scenario, fields)
        self.phase_mode = phase_mode
        self.render_mode = render_mode
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = obs_lib.observation_space(self.scenario)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._observer = obs_lib.ObservationModel(self.scenario)
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._all.setflags(write=False)
        self._rngs: list[np.random.Generator] | None = None
        self._n = 0
        self._autoreset = False
        self._last_rate: NDArray[np.float64] | None = None
        self._theta: NDArray[np.float64] | None = None
        self._path_pool: list[NDArray[np.float64]] = []

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a new flight in every sub-env; ``seed`` is one int (sub-env i gets seed + i),
        a list of K ints (or None: keep that sub-env's stream), or None."""
        K = self.num_envs
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
            seeds: list[int | None] = [None if seed is None else int(seed) + i for i in range(K)]
        elif isinstance(seed, Sequence) and len(seed) == K:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an int or a list of num_envs = {K} ints/None, got {seed!r}")
        options = check_reset_options(options, self.phase_mode)
        if self._rngs is None:
            fresh = np.random.SeedSequence().spawn(K)
            self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in fresh]
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
        return self._reset_all(self._option_entries(options, "channel"), self._option_entries(options, "theta"))

    def _option_entries(self, options: dict[str, Any], key: str) -> list[Any]:
        """One entry of reset option ``key`` per sub-env, None where the sub-env draws it."""
        K = self.num_envs
        if key not in options:
            return [None] * K
        value = options[key]
        entries = _per_env(value, K)
        if entries is None:
            entries = [value] * K
        parse = channel_from_option if key == "channel" else theta_from_option
        return [None if v is None else parse(self.scenario, v) for v in entries]

    def _reset_all(
        self, channels: list[Channel | None], thetas: list[NDArray[np.float64] | None]
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        sc = self.scenario
        K = self.num_envs
        assert self._rngs is not None
        random_mode = self.phase_mode == "random"
        h_tilde = np.empty(K, dtype=np.complex128)
        h_rg = np.empty((K, sc.M), dtype=np.complex128)
        drawn = [i for i, channel in enumerate(channels) if channel is None]
        for i, channel in enumerate(channels):
            if channel is not None:
                h_tilde[i] = channel.h_tilde
                h_rg[i] = channel.h_rg
        if drawn:
            h_tilde[drawn], h_rg[drawn] = draw_channels(sc, [self._rngs[i] for i in drawn])
        # Per sub-env, as RisUavEnv.reset: the channel, then the random phases, from its stream.
        theta_list = (
            [draw_random_phases(sc.M, rng) if t is None else t for rng, t in zip(self._rngs, thetas, strict=True)]
            if random_mode
            else []
        )
        self._A, self._B = gains_of(sc, h_tilde, h_rg)
        self._channels = _ChannelBatch(h_tilde, h_rg)
        self._theta = np.stack(theta_list) if random_mode else None
        self._h_abs, self._g_mean = obs_lib.channel_features(sc, h_tilde, h_rg)
        self._n = 1
        self._autoreset = False
        self._x = np.full(K, sc.q_0[0])
        self._y = np.full(K, sc.q_0[1])
        self._path = self._path_buffer()
        self._path[0, :, 0] = self._x
        self._path[0, :, 1] = self._y
        self._return = np.zeros(K)
        self._last_rate = None
        return self._obs(sc.N), {"slot": np.ones(K, dtype=np.int64), "_slot": self._all}

    # ------------------------------------------------------------------- step
    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        n = self._n
        sc = self.scenario
        K = self.num_envs
        if n == 0:
            raise RuntimeError("call reset() before step()")
        a = check_action(actions, batch_shape=(K,))
        if self._autoreset:
            obs, info = self._reset_all([None] * K, [None] * K)
            return obs, np.zeros(K), np.zeros(K, dtype=np.bool_), np.zeros(K, dtype=np.bool_), info
        x, y = self._x, self._y
        d_UG, d_UR = distances(sc, x, y)
        snr = self._snr(x, y, d_UG, d_UR)
        reward = rate(snr)
        self._return += reward
        terminated = n == sc.N
        if terminated:
            projected = np.zeros(K, dtype=np.bool_)
        else:
            x_F, y_F = sc.q_F
            self._x, self._y, projected = move(x, y, a[:, 0], a[:, 1], sc.D, x_F, y_F, (sc.N - n) * sc.D)
            self._path[n, :, 0] = self._x
            self._path[n, :, 1] = self._y
        self._n = n + 1
        self._last_rate = reward
        obs = self._obs(sc.N - n)
        info = self._masked(
            {"rate": reward, "snr": snr, "d_UG": d_UG, "d_UR": d_UR, "slot": np.full(K, n), "projected": projected}
        )
        done = np.full(K, terminated)
        truncated = np.zeros(K, dtype=np.bool_)
        if not terminated:
            return obs, reward.copy(), done, truncated, info
        info.update(self._masked(self._flight_summary()))
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = True
            return obs, reward.copy(), done, truncated, info
        final_obs = np.empty(K, dtype=object)
        for i in range(K):
            final_obs[i] = obs[i]
        obs, reset_info = self._reset_all([None] * K, [None] * K)
        reset_info.update(
            {"final_obs": final_obs, "_final_obs": self._all, "final_info": info, "_final_info": self._all}
        )
        return obs, reward.copy(), done, truncated, reset_info

    def _snr(self, x: NDArray, y: NDArray, d_UG: NDArray, d_UR: NDArray) -> NDArray[np.float64]:
        """SNR of each sub-env's slot at (x, y): eq. (13) with the optimal phases, else eq. (5)."""
        sc = self.scenario
        if self.phase_mode == "optimal":
            return snr_aligned(sc, self._A, self._B, d_UG, d_UR)
        channels = cast(Channel, self._channels)
        theta = self._theta if self.phase_mode == "random" else phases_for(sc, channels, x, y, "zero")
        return snr_full(sc, channels, x, y, theta)

    def _flight_summary(self) -> dict[str, NDArray[np.float64]]:
        """The flown trajectories (K, N, 2) in m and their R-bar (eq. 8), bps/Hz.

        R-bar is the mean of the N slot rates, which the steps already computed as rewards
        (the same function at the same positions as ``average_rate`` of the trajectory).
        """
        return {"trajectory": self._path.transpose(1, 0, 2), "average_rate": self._return / self.scenario.N}

    def _path_buffer(self) -> NDArray[np.float64]:
        """A (N, K, 2) buffer for the next flight's positions, slot-major so that recording
        a slot writes contiguous memory: a pooled one that no earlier info still holds a view
        of (CPython reference count), else a new one."""
        self._path = np.empty(0)
        for buffer in self._path_pool:
            # References: the pool's, the loop variable's and getrefcount's argument.
            if sys.getrefcount(buffer) <= 3:
                return buffer
        buffer = np.empty((self.scenario.N, self.num_envs, 2))
        self._path_pool = [*self._path_pool[1 - PATH_POOL_SIZE :], buffer]
        return buffer

    def _masked(self, values: dict[str, Any]) -> dict[str, Any]:
        """``values`` with an all-True ``_key`` mask beside each key (every sub-env has it)."""
        info: dict[str, Any] = {}
        for key, value in values.items():
            info[key] = value
            info[f"_{key}"] = self._all
        return info

    def _obs(self, k: int) -> NDArray[np.float32]:
        features = self._observer.features(self._x, self._y, k, self._h_abs, self._g_mean)
        obs = np.empty((self.num_envs, len(features)), dtype=np.float32)
        for j, feature in enumerate(features):
            obs[:, j] = feature
        return obs

    # ------------------------------------------------------------- accessors
    @property
    def trajectories(self) -> NDArray[np.float64]:
        """Positions q[1..n] flown so far by each sub-env, (K, n, 2) in m."""
        if self._n == 0:
            raise RuntimeError("call reset() before reading trajectories")
        return self._path[: min(self._n, self.scenario.N)].transpose(1, 0, 2).copy()

    @property
    def channels(self) -> list[Channel]:
        """The channel of each sub-env's current flight."""
        if self._n == 0:
            raise RuntimeError("call reset() before reading channels")
        h_tilde, h_rg = self._channels
        return [Channel(h_tilde=h_tilde[i], h_rg=h_rg[i]) for i in range(self.num_envs)]

    @property
    def thetas(self) -> NDArray[np.float64] | None:
        """The random-mode phase vectors (K, M) in rad; None in the other modes."""
        return None if self._theta is None else self._theta.copy()

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array"')
            return None
        if self._n == 0:
            raise RuntimeError("call reset() before render()")
        from ris_uav_env.rendering import top_view

        slot = min(self._n, self.scenario.N)
        path = self.trajectories
        rates = [None] * self.num_envs if self._last_rate is None else self._last_rate.tolist()
        return tuple(top_view(self.scenario, path[i], rates[i], slot) for i in range(self.num_envs))
