"""``RisUavMultiUser-v0``: U ground users served by TDMA, as a single env and a native vector env.

Both shells keep the state of their flights (position, slot, each user's received rate) and
call the same functions of ``multiuser`` (the users' rates, ``serve``) and ``motion.move``
(constraint 1), on floats and (U,) arrays for one flight or on (K,) and (K, U) arrays for K.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ris_uav_env.channel import Channel, draw_channels, gains_of
from ris_uav_env.env import check_render_mode, render_ready
from ris_uav_env.flight import action_values, check_options, clip_action
from ris_uav_env.motion import move
from ris_uav_env.multiuser import (
    MultiUserObservation,
    Objective,
    UsersInstance,
    check_channels,
    draw_user_channels,
    get_objective,
    serve,
    user_rates,
)
from ris_uav_env.scenario import Scenario
from ris_uav_env.variants import Variant, check_served, get_variant
from ris_uav_env.vector import check_num_envs, fresh_generators, reseeded

RESET_OPTIONS = ("channels",)


class _Setting:
    """What a multi-user env is made of: its instance (scenario and users), objective and
    observation; built the same way by the single and the vector env."""

    def __init__(
        self, variant: str | Variant, scenario: Scenario | None, objective: Any, kwargs: dict[str, Any], shell: str
    ) -> None:
        self.variant = get_variant(variant)
        sampler, observer, model = self.variant.build(scenario, kwargs)
        check_served(
            self.variant, isinstance(sampler, UsersInstance) and isinstance(observer, MultiUserObservation), shell
        )
        if model.name != "optimal":
            raise ValueError(
                f"phase model {model.name!r}: RisUavMultiUser-v0 aligns the RIS to the served user"
                " in closed form (eq. 12) only"
            )
        self.sampler: UsersInstance = sampler  # type: ignore[assignment]
        self.observer: MultiUserObservation = observer  # type: ignore[assignment]
        self.objective: Objective = get_objective(objective)
        self.scenario = sampler.base
        self.users = sampler.users
        self.U = len(self.users)

    def flight(self, channels: Sequence[Channel]) -> tuple[NDArray, NDArray, NDArray]:
        """A_k, B_k (U,) of eq. (13) and the constant entries of the observation (3U,)."""
        return self.gains(np.array([c.h_tilde for c in channels]), np.stack([c.h_rg for c in channels]))

    def gains(self, h_tilde: NDArray, h_rg: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """``flight`` of channels as arrays, h_tilde (..., U) and h_RG (..., U, M)."""
        A, B = gains_of(self.scenario, h_tilde, h_rg)
        return A, B, self.observer.constant_features(self.sampler.scenarios, self.users, h_tilde, h_rg, A, B)

    def plan(self, options: Any) -> tuple[Channel, ...] | None:
        """The channels that reset ``options`` install (None: draw them), validated."""
        options = check_options(options, RESET_OPTIONS)
        value = options.get("channels")
        return None if value is None else check_channels(self.sampler.scenarios, value)


class RisUavMultiUserEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """
    ## Description
    The paper's UAV, RIS and channel model with U ground users (default 4, at
    ``multiuser.DEFAULT_USERS``: (0, 70) (the paper's user), (-150, 50), (150, 50), (0, -100) m).
    Each user k has its own U-G fading h_tilde_k and R-G channel h_RG,k, drawn at every reset
    (user after user). TDMA: in each slot the UAV serves one user and the RIS aligns its
    phases to that user in closed form (eq. 12), so the served user's rate is eq. (13) with
    its own gains and distances (``multiuser.user_rates``); the others receive nothing.

    ## Action Space
    ``Box(-1, 1, (2 + U,), float32)``: entries 0-1 are the move of the next slot in units of
    ``D = v_max delta_t``, as in ``RisUav-v0``; entries 2 .. 1+U are scores, and the served
    user is the argmax (the lowest index on a tie). One Box serves PPO's Gaussian and SAC's
    squashed Gaussian alike. Out-of-bound finite actions are clipped first (Gymnasium's Box
    convention, ``info["clipped"]``); the move is then scaled back to the unit disk and
    projected to keep qF reachable exactly as in ``RisUav-v0`` (constraint 1).

    ## Observation Space
    ``Box(4 + 5U,)`` float32: position, time left, slack to qF, each user's two channel gains and hover rate,
    each user's rate if served here, and each user's received rate so far S_k[n]
    (``multiuser.MultiUserObservation`` tables them).

    ## Rewards
    With S_k[n] = (1/N) sum_{m<=n} a_k[m] R_k[m] (bps/Hz), step n returns
    ``f(S[n]) - f(S[n-1])``, f the objective: ``min_k`` (``objective="maxmin"``, default) or
    ``sum_k`` (``objective="sum"``). The return telescopes to f(S[N]): the min (or sum) of
    the users' average rates, the problem's objective, exactly.

    ## Starting State, Episode End
    ``q[1] = q0``; N = T / delta_t steps, ``terminated=True`` after step N, ``truncated``
    always False.

    ## Arguments
    ``gym.make("RisUavMultiUser-v0", users=None, objective="maxmin", scenario=None,
    render_mode=None, **fields)``; ``render_mode="rgb_array"`` gives a top view with the users:
    ``users`` any (U, 2) array of positions in m (U >= 1; a wrong shape, NaN or U = 0 raise
    ``ValueError``); ``fields`` override ``Scenario`` fields (e.g. ``T=200``; ``w_G`` raises
    ``ValueError``: the users replace it). A single-user variant raises: ``RisUav-v0`` and
    ``RisUavRandom-v0`` serve those.

    Reset options: ``{"channels": [Channel | {"h_tilde", "h_rg"}, ...]}``, one per user, each
    keeping the SNR finite (``channel.check_channel_snr``).

    ``info`` of every step: ``rate`` (the served user's, bps/Hz), ``served``, ``slot``,
    ``projected``, ``clipped``; the last step adds ``trajectory`` (N, 2) m, ``schedule`` (N,)
    served users, ``user_rates`` (U,) each user's average rate in bps/Hz, and ``objective``.

    ## Version History
    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        objective: str | Objective = "maxmin",
        scenario: Scenario | None = None,
        variant: str | Variant = "multiuser",
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self._setting = setting = _Setting(variant, scenario, objective, kwargs, type(self).__name__)
        self.variant = setting.variant
        self.scenario = setting.scenario
        self.users = setting.users
        self.objective = setting.objective
        self.U = setting.U
        self._users = self.users.tolist()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2 + self.U,), dtype=np.float32)
        self.observation_space = setting.observer.space
        self.channels: tuple[Channel, ...] | None = None
        self._n = 0
        self._last_rate: float | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        installed = self._setting.plan(options)
        super().reset(seed=seed)
        setting = self._setting
        self.channels = (
            installed if installed is not None else draw_user_channels(setting.sampler.scenarios, self.np_random)
        )
        A, B, gains = setting.flight(self.channels)
        # Python floats: one flight's step is a few microseconds of arithmetic.
        self._A, self._B, self._gains = A.tolist(), B.tolist(), gains.tolist()
        self._n = 1
        self._x, self._y = self.scenario.q_0
        self._S = [0.0] * self.U
        self._path = [self.scenario.q_0]
        self._schedule: list[int] = []
        self._rates = self._rates_at(self._x, self._y)
        self._last_rate = None
        return self._obs(self.scenario.N), {"slot": 1}

    def _rates_at(self, x: float, y: float) -> Any:
        return user_rates(self.scenario, self._users, self._A, self._B, x, y)

    def _obs(self, k: int) -> NDArray[np.float32]:
        return self._setting.observer.features(self._x, self._y, k, self._gains, self._rates, self._S)

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        n = self._n
        sc = self.scenario
        N = sc.N
        if n == 0:
            raise RuntimeError("call reset() before step()")
        if n > N:
            raise RuntimeError(f"the flight is over (all N = {N} slots served): call reset()")
        a, clipped = action_values(action, 2 + self.U)
        a_x, a_y, *scores = a
        served = scores.index(max(scores))  # the lowest index on a tie, as np.argmax
        self._S, r, reward = serve(self.objective, self._S, self._rates, served, N)
        self._schedule.append(served)
        self._last_rate = r
        info: dict[str, Any] = {"rate": float(r), "served": served, "slot": n, "clipped": clipped}
        last = n == N
        if last:
            info["projected"] = False
            info["trajectory"] = np.array(self._path)
            info["schedule"] = np.array(self._schedule)
            info["user_rates"] = np.array(self._S)
            info["objective"] = float(self.objective.value(self._S))
        else:
            x_F, y_F = sc.q_F
            self._x, self._y, info["projected"] = move(self._x, self._y, a_x, a_y, sc.D, x_F, y_F, (N - n) * sc.D)
            self._path.append((self._x, self._y))
            self._rates = self._rates_at(self._x, self._y)
        self._n = n + 1
        return self._obs(N - n), reward, last, False, info

    return_scale = 1
    """A flight's return is its objective (bps/Hz) as it is (``RisUavEnv.return_scale`` is N)."""

    @property
    def trajectory(self) -> NDArray[np.float64]:
        """Positions q[1..n] flown so far, (n, 2) in m."""
        return np.array(self._path)

    def render(self) -> NDArray[np.uint8] | None:
        if not render_ready(self.render_mode, self._n > 0):
            return None
        from ris_uav_env.rendering import top_view

        slot = min(self._n, self.scenario.N)
        # Slot n served its user from q[n]: the path's last point after the last slot, the one
        # before it after a move.
        steps = len(self._schedule)
        served = (self._schedule[-1], np.array(self._path[steps - 1])) if steps else None
        return top_view(self.scenario, self.trajectory, self._last_rate, slot, users=self.users, served=served)


class RisUavMultiUserVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """``num_envs`` flights of ``RisUavMultiUser-v0`` in lockstep, batched with NumPy.

    ``gym.make_vec("RisUavMultiUser-v0", num_envs=K)``. Sub-env i is the single env with
    ``reset(seed=s + i)``: the same channels, rates, rewards and moves, computed by the same
    functions on (K, U) arrays. All flights share N and end together; autoreset is
    ``AutoresetMode.NEXT_STEP`` (the step after the last returns the reset observation,
    reward 0). Info keys are those of the single env, as arrays with ``_key`` masks; the
    last step adds ``trajectory`` (K, N, 2), ``schedule`` (K, N), ``user_rates`` (K, U) and
    ``objective`` (K,).

    Reset options: a dict for every sub-env, or a list of K dicts (or None).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        objective: str | Objective = "maxmin",
        scenario: Scenario | None = None,
        variant: str | Variant = "multiuser",
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: the vector env does not render; render a single env")
        if AutoresetMode(autoreset_mode) != AutoresetMode.NEXT_STEP:
            raise ValueError(f"autoreset_mode = {autoreset_mode!r}: only next_step is supported")
        self.num_envs = K = check_num_envs(num_envs)
        self._setting = setting = _Setting(variant, scenario, objective, kwargs, type(self).__name__)
        self.variant = setting.variant
        self.scenario = sc = setting.scenario
        self.users = setting.users
        self.objective = setting.objective
        self.U = U = setting.U
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2 + U,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, K)
        self.single_observation_space = setting.observer.space
        self.observation_space = batch_space(self.single_observation_space, K)
        self._rngs: list[np.random.Generator] | None = None
        self._h_tilde = np.zeros((K, U), dtype=np.complex128)
        self._h_rg = np.zeros((K, U, sc.M), dtype=np.complex128)
        self._x = np.zeros(K)
        self._y = np.zeros(K)
        self._S = np.zeros((K, U))
        self._n = 0
        self._pending = False
        self._path = np.zeros((sc.N, K, 2))
        self._schedule = np.zeros((sc.N, K), dtype=np.int64)
        self._all = np.ones(K, dtype=np.bool_)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | Sequence[dict[str, Any] | None] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """New flights in every sub-env; ``seed`` is an int (sub-env i gets seed + i), a list
        of K ints (None keeps that stream) or None."""
        K = self.num_envs
        fresh = fresh_generators(seed, K)
        if isinstance(options, (list, tuple)):
            if len(options) != K:
                raise ValueError(f"a list of reset options needs num_envs = {K} entries, got {len(options)}")
            plans = [self._setting.plan(o) for o in options]
        else:
            plans = [self._setting.plan(options)] * K
        self._rngs = reseeded(self._rngs, fresh)
        self._start(plans)
        return self._obs(self.scenario.N), {"slot": np.ones(K, dtype=np.int64), "_slot": self._all}

    def _start(self, plans: Sequence[tuple[Channel, ...] | None]) -> None:
        """New flights in every sub-env. Each generator draws its users' channels in the
        single env's order (user after user), so drawing user k for all the generators
        before user k + 1 (eq. 4's LoS part evaluated once per user) gives the same numbers."""
        assert self._rngs is not None
        setting = self._setting
        scenarios = setting.sampler.scenarios
        drawn = [i for i, plan in enumerate(plans) if plan is None]
        for k, sc_k in enumerate(scenarios):
            if drawn:
                self._h_tilde[drawn, k], self._h_rg[drawn, k] = draw_channels(sc_k, [self._rngs[i] for i in drawn])
            for i, plan in enumerate(plans):
                if plan is not None:
                    self._h_tilde[i, k] = plan[k].h_tilde
                    self._h_rg[i, k] = plan[k].h_rg
        self._A, self._B, self._gains = setting.gains(self._h_tilde, self._h_rg)
        self._n = 1
        self._x[:], self._y[:] = self.scenario.q_0
        self._path[0] = self.scenario.q_0
        self._S = np.zeros((self.num_envs, self.U))
        self._pending = False
        self._rates = user_rates(self.scenario, self.users, self._A, self._B, self._x, self._y)

    def _obs(self, k: int) -> NDArray[np.float32]:
        return self._setting.observer.features(self._x, self._y, k, self._gains, self._rates, self._S)

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if self._n == 0:
            raise RuntimeError("call reset() before step()")
        K = self.num_envs
        a, clipped = clip_action(actions, batch_shape=(K,), size=2 + self.U)
        none = np.zeros(K, dtype=np.bool_)
        if self._pending:
            self._start([None] * K)
            info = {"slot": np.ones(K, dtype=np.int64), "_slot": self._all}
            return self._obs(self.scenario.N), np.zeros(K), none, none.copy(), info
        sc = self.scenario
        n, N = self._n, sc.N
        served = np.argmax(a[:, 2:], axis=1)
        self._S, r, reward = serve(self.objective, self._S, self._rates, served, N)
        self._schedule[n - 1] = served
        last = n == N
        projected = none
        if not last:
            x_F, y_F = sc.q_F
            self._x, self._y, projected = move(self._x, self._y, a[:, 0], a[:, 1], sc.D, x_F, y_F, (N - n) * sc.D)
            self._path[n, :, 0] = self._x
            self._path[n, :, 1] = self._y
            self._rates = user_rates(sc, self.users, self._A, self._B, self._x, self._y)
        values = {
            "rate": r,
            "served": served,
            "slot": np.full(K, n),
            "projected": projected,
            "clipped": none if clipped is None else clipped,
        }
        info: dict[str, Any] = {}
        for key, value in values.items():
            info[key] = value
            info[f"_{key}"] = self._all
        if last:
            self._pending = True
            summary = {
                "trajectory": self._path.transpose(1, 0, 2).copy(),
                "schedule": self._schedule.T.copy(),
                "user_rates": self._S.copy(),
                "objective": self.objective.value(self._S),
            }
            for key, value in summary.items():
                info[key] = value
                info[f"_{key}"] = self._all
        self._n = n + 1
        return self._obs(N - n), np.asarray(reward, dtype=np.float64), np.full(K, last), none.copy(), info

    @property
    def positions(self) -> NDArray[np.float64]:
        """The UAV position q[n] of every sub-env, (K, 2) in m."""
        return np.stack([self._x, self._y], axis=1)

    @property
    def channels(self) -> list[tuple[Channel, ...]]:
        """Each sub-env's channels, one per user."""
        if self._rngs is None:
            raise RuntimeError("call reset() before reading channels")
        return [
            tuple(Channel(h_tilde=self._h_tilde[i, k], h_rg=self._h_rg[i, k]) for k in range(self.U))
            for i in range(self.num_envs)
        ]
