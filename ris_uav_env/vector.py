"""The native vector env: K flights of any variant stepped together with NumPy.

``RisUavVectorEnv`` is the vector entry point of every registered variant
(``gym.make_vec(id, num_envs=K)``). It holds the state of K flights as arrays and steps
them with ``flight.fly_slot`` (the functional backend's step too: the single env's
``flight.transition``, the energy and the objective's reward), on the link of the user each
flight serves (the variant's action model says which; the population part, ``parts``, gives
the link of each flight's served user). When the variant's instances
all have the same N (``RisUav-v0``) the flights advance in lockstep and the slot index is
one int; otherwise (``RisUavRandom-v0``) every flight has its own slot index and resets on
its own.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ris_uav_env.env import check_render_mode
from ris_uav_env.flight import ResetPlan, advance, fly_slot
from ris_uav_env.mobility import MovingUsers, check_motion, check_path, split_motion
from ris_uav_env.objectives import Objective
from ris_uav_env.parts import acceleration, batch_population
from ris_uav_env.phases import PhaseModel
from ris_uav_env.rendering import top_view
from ris_uav_env.scenario import Scenario
from ris_uav_env.variants import Variant, get_variant

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
# Position buffers kept for reuse in lockstep. Fresh memory costs a page fault per 4 KiB on
# first write, which at K = 8192 cost more than the physics of a step (measured with the
# bench's cProfile, results/bench_profile.txt).
PATH_POOL_SIZE = 2


def check_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode``; DISABLED or an unknown value raises ``ValueError``."""
    try:
        mode = AutoresetMode(mode)
    except ValueError as exc:
        raise ValueError(f"autoreset_mode = {mode!r}: expected one of {[m.value for m in AUTORESET_MODES]}") from exc
    if mode not in AUTORESET_MODES:
        raise ValueError(f"autoreset_mode = {mode!r}: only {[m.value for m in AUTORESET_MODES]} are supported")
    return mode


def check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs = {num_envs!r}: expected a whole number >= 1")
    return int(num_envs)


def fresh_generators(seed: Any, num_envs: int) -> list[np.random.Generator | None]:
    """The new generator of each sub-env from ``reset``'s ``seed`` (one int: sub-env i gets
    seed + i; a list of ``num_envs`` ints or None; None), None where its stream is kept.
    Every seed is checked (by building its generator) before any stream is replaced."""
    if seed is None or isinstance(seed, (int, np.integer)):
        seeds: list[Any] = [None if seed is None else int(seed) + i for i in range(num_envs)]
    elif isinstance(seed, Sequence) and len(seed) == num_envs:
        seeds = list(seed)
    else:
        raise ValueError(f"seed must be None, an int or a list of num_envs = {num_envs} ints/None, got {seed!r}")
    for i, s in enumerate(seeds):
        if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
            raise ValueError(f"seed of sub-env {i} = {s!r}: expected a non-negative integer or None")
    return [None if s is None else seeding.np_random(s)[0] for s in seeds]


def reseeded(
    rngs: list[np.random.Generator] | None, fresh: list[np.random.Generator | None]
) -> list[np.random.Generator]:
    """The sub-envs' generators after a reset: ``fresh`` where given, the old ones elsewhere
    (independent streams spawned from OS entropy before the first seeded reset)."""
    if rngs is None:
        rngs = [np.random.Generator(np.random.PCG64(s)) for s in np.random.SeedSequence().spawn(len(fresh))]
    return [old if new is None else new for old, new in zip(rngs, fresh, strict=True)]


class RisUavVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """``num_envs`` independent flights of a variant (default: ``RisUav-v0``), batched with NumPy.

    ``gym.make_vec("RisUav-v0", num_envs=K, T=100)`` returns this class. Each sub-env is the
    single env of the same variant (same spaces, rewards, dynamics and checks, computed by
    the same functions on arrays of shape ``(K,)``).

    ## Seeding
    ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list of K seeds sets each one), so
    sub-env i replays the single env's ``reset(seed=s + i)`` step for step: every sub-env
    draws its instance, its channel, then its phase state from its own generator, in the
    single env's order. Autoresets draw from the same generators.

    ## Episodes
    With one N for every instance (``RisUav-v0``) the sub-envs share the slot index n and
    finish together (``terminated`` is all True at step N). Otherwise each flight ends and
    resets on its own. ``truncated`` is always False.

    ## Autoreset
    ``autoreset_mode`` (``metadata["autoreset_mode"]``) is ``AutoresetMode.NEXT_STEP``
    (default: the step after a flight's last returns its reset observation, reward 0,
    ignoring its action) or ``AutoresetMode.SAME_STEP`` (the last step returns the reset
    observation; the terminal observation and info are in ``info["final_obs"]`` (an object
    array) and ``info["final_info"]``, masked by ``_final_obs`` / ``_final_info``).

    ## Info
    Gymnasium's vector convention: each key holds an array over the sub-envs and ``_key``
    its mask. Every step: ``rate`` (bps/Hz), ``snr`` (linear), ``d_UG``, ``d_UR`` (m),
    ``slot`` (n), ``projected``, ``clipped``; the last step of a flight adds ``trajectory``
    and ``average_rate`` (bps/Hz, eq. 8): in lockstep a (K, N, 2) array in m, else an object
    array of (N_i, 2) arrays. ``reset`` gives ``slot`` (all 1).

    ## Arguments
    ``RisUavVectorEnv(num_envs=1, phase_mode=None, render_mode=None, scenario=None,
    autoreset_mode=AutoresetMode.NEXT_STEP, variant="paper", objective=None, **kwargs)``;
    ``kwargs`` are those of the single env. A multi-user variant (``RisUavMultiUser-v0``)
    adds ``served`` to every step's info and ``schedule`` (K, N), ``user_rates`` (K, U) and
    ``objective`` (K,) to the last, and takes ``{"channels": [...]}`` (one per user) as its
    reset option; its flights run in lockstep.

    Reset options: a dict applies to every sub-env, and within it ``"channel"`` and
    ``"theta"`` may hold a list of K entries (None to draw) or a (K, M) array, one per
    sub-env; a list of K dicts (or None) gives each sub-env its own options. Every option
    is validated before any sub-env changes.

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
        phase_mode: str | PhaseModel | None = None,
        render_mode: str | None = None,
        scenario: Scenario | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        variant: str | Variant = "paper",
        objective: str | Objective | None = None,
        **kwargs: Any,
    ) -> None:
        self.num_envs = K = check_num_envs(num_envs)
        self.variant = get_variant(variant)
        self.motion, kwargs = split_motion(kwargs)
        parts = self.variant.build(scenario, kwargs, phase_mode, objective)
        self.sampler, self.action_model, self.phase_model, self.objective, self._observer = parts
        check_motion(self.motion, self.sampler, self.phase_model)
        self._population = batch_population(self.sampler, self.phase_model, self._observer, self.objective, K)
        self.users = self.sampler.users
        """The (U, 2) user positions in m of a multi-user setting ((K, U, 2) where each flight
        draws its own); None: the one user w_G."""
        self.U = U = self.sampler.U or 1
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.phase_mode = self.phase_model.name
        self.render_mode = render_mode
        self.base_scenario = base = self.sampler.base
        self.scenario = base
        """The scenario the instances share (the paper's in ``RisUav-v0``); ``flight(i)``
        gives sub-env i's instance."""
        self.reset_options = (*self._population.reset_options, "user_path")
        self.single_action_space = self.action_model.space(U)
        self.action_space = batch_space(self.single_action_space, K)
        self._accel = acceleration(base.a_max)
        self._users = MovingUsers(self.motion, self._observer, base, K, self.sampler.N_max, U)
        # The observation: the model's entries, then the velocity's and the users' (their parts').
        self.single_observation_space = self._users.space(self._accel.space(self._observer.space))
        self._velocity_column = self._observer.space.shape[0]
        self.observation_space = batch_space(self.single_observation_space, K)
        # Lockstep when every instance has the same N: the slot index is one int.
        self._lockstep = "N" not in self.sampler.varying
        self.scenarios: Any = self._population.scenarios
        self._serve: Any = self._population.serve
        self._all = np.ones(K, dtype=np.bool_)
        self._all.setflags(write=False)
        self._none = np.zeros(K, dtype=np.bool_)
        self._none.setflags(write=False)
        self._rngs: list[np.random.Generator] | None = None
        self._x = np.zeros(K)
        self._y = np.zeros(K)
        self._n: Any = 0 if self._lockstep else np.zeros(K, dtype=np.int64)
        self._return = np.zeros(K)
        self._E = np.zeros(K)
        self._power = base.rotary_wing.array_power
        # The last move q[n] - q[n-1] of each flight, m (0 in slot 1): the acceleration bound's.
        self._dx = np.zeros(K)
        self._dy = np.zeros(K)
        # The flights that ended in the last step (NEXT_STEP autoreset); None where none did.
        self._pending: NDArray[np.bool_] | None = None
        self._started = False
        self._last_rate: NDArray[np.float64] | None = None
        self._path_pool: list[NDArray[np.float64]] = []
        self._path = np.zeros((self.sampler.N_max, K, 2))
        self._obs_buffer = np.zeros((K, self.single_observation_space.shape[0]), dtype=np.float32)

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | Sequence[dict[str, Any] | None] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a new flight in every sub-env; ``seed`` is one int (sub-env i gets seed + i),
        a list of K ints (or None: keep that sub-env's stream), or None."""
        K = self.num_envs
        fresh = fresh_generators(seed, K)
        plans = self._population.plans(options, self.reset_options)
        paths = self._user_paths(options, plans)
        if isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
        self._rngs = reseeded(self._rngs, fresh)
        self._users.arm(any(p is not None for p in paths))
        self._serve = self._users.server(self._population.serve)
        self._start(np.arange(K), plans, paths)
        self._started = True
        self._pending = None
        return self._obs(), self._reset_info()

    def _user_paths(self, options: Any, plans: list[ResetPlan]) -> list[Any]:
        """The validated ``"user_path"`` option of each sub-env (None: drawn): one path for
        all, a list of K (arrays or None), or each sub-env's own options' entry."""
        K = self.num_envs
        if isinstance(options, (list, tuple)):
            values = [None if o is None else o.get("user_path") for o in options]
        else:
            value = None if options is None else options.get("user_path")
            per_env = isinstance(value, (list, tuple)) and len(value) == K
            if per_env and all(v is None or isinstance(v, np.ndarray) for v in value):
                values = list(value)
            else:
                values = [value] * K
        paths = []
        for value, plan in zip(values, plans, strict=True):
            if value is None:
                paths.append(None)
                continue
            N = self._population.path_slots(plan)
            paths.append(check_path(value, N, self.U, self.motion, self.base_scenario.delta_t))
        return paths

    def _start(self, rows: NDArray[np.intp], plans: list[ResetPlan], paths: list[Any] | None = None) -> None:
        """New flights in sub-envs ``rows`` (``plans[j]`` for row ``rows[j]``; ``paths[j]`` its
        installed user path, or None)."""
        assert self._rngs is not None
        population = self._population
        population.start(rows, plans, self._rngs)
        self.scenarios, self.users = population.scenarios, population.users
        q_0 = self.base_scenario.q_0
        if self._lockstep:
            self._n = 1
            self._path = self._path_buffer()
        else:
            self._n[rows] = 1
        self._x[rows], self._y[rows] = q_0
        self._path[0, rows] = q_0
        self._return[rows] = 0.0
        self._E[rows] = 0.0
        self._dx[rows] = 0.0
        self._dy[rows] = 0.0
        self._last_rate = None
        self._write_constants()
        population.observe_slots(self._n, self._write_constants)
        # After each flight's other draws, from its own stream (``mobility``), where users move.
        self._users.start_rows(rows, population, self._rngs, paths)
        self._users.bind(self.scenarios, self._n, population.S, self._write_constants)

    def _write_constants(self) -> None:
        """The constant observation entries, written where they change, not every step."""
        for j, feature in zip(self._observer.CONSTANT, self._observer.constant_features(), strict=True):
            self._obs_buffer[:, j] = feature

    def _reset_info(self) -> dict[str, Any]:
        slots = np.full(self.num_envs, self._n) if self._lockstep else self._n.copy()
        values: dict[str, Any] = {"slot": slots}
        self._users.annotate(values, self._n, self._population.shaped)
        return _with_masks(values, self._all)

    @property
    def user_paths(self) -> list[NDArray[np.float64]]:
        """Each sub-env's user positions w[1..N_i], m: (N_i, 2) for one user, (N_i, U, 2) for several."""
        self._require_reset("user_paths")
        population = self._population
        K = self.num_envs
        starts = [population.user_start(i)[1] for i in range(K)]
        paths = self._users.paths(range(K), [sc.N for sc in population.instances], starts)
        return [population.shaped(p) for p in paths]

    # ------------------------------------------------------------------- step
    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        K = self.num_envs
        # The action model gives the moves and the served users; slot n is that user's link.
        a_x, a_y, served, clipped = self.action_model.decode_batch(actions, K, self.U)
        active = self._all
        if self._pending is not None:
            rows = np.flatnonzero(self._pending)
            self._start(rows, [ResetPlan(None, None, None)] * len(rows))
            pending, self._pending = self._pending, None
            if self._lockstep:
                # Every flight ended together: this step only resets.
                return (
                    self._obs(),
                    np.zeros(K),
                    np.zeros(K, dtype=np.bool_),
                    np.zeros(K, dtype=np.bool_),
                    self._reset_info(),
                )
            active = ~pending
        sc = self.scenarios
        population = self._population
        n = self._n
        link, snr_of = self._serve(sc, served, n)
        x_n, y_n = self._x, self._y
        previous = self._accel.previous(self._dx, self._dy, self._lockstep and n == 1)
        # Slot n served and flown (``flight.fly_slot``, the functional backend's step too): E[n] of
        # eq. (12) of Zeng et al. 2019 and the objective's reward. A flight reset by this step
        # stays at q0 and earns nothing.
        flown = fly_slot(
            *(link, snr_of, x_n, y_n, n, sc.N, a_x, a_y, previous, self._power, self.objective),
            *(population.S, population.credited(served), self._E, sc.T, None if active is self._all else active),
        )
        population.keep(flown.S)
        reward, rate, energy = flown.reward, flown.rate, flown.energy
        self._x, self._y = flown.x, flown.y
        if self._lockstep:
            ended = flown.last
            terminated = np.empty(K, dtype=np.bool_)
            terminated.fill(ended)
            if not flown.last:
                self._path[n, :, 0] = flown.x
                self._path[n, :, 1] = flown.y
            population.record(n, served)
            self._n = n + 1
            k: Any = sc.N - n
            slots = np.empty(K, dtype=np.int64)
            slots.fill(n)
        else:
            terminated = flown.last & active
            clipped = None if clipped is None else clipped & active
            moving = ~terminated & active
            rows = np.flatnonzero(moving)
            self._path[n[rows], rows, 0] = flown.x[rows]
            self._path[n[rows], rows, 1] = flown.y[rows]
            self._n = n + moving
            k = np.where(terminated, 0, sc.N - self._n + 1)
            slots = n
            ended = bool(terminated.any())
        self._return += rate
        self._E = flown.E
        self._dx, self._dy = self._accel.track(self._dx, self._dy, ~terminated & active, self._x, self._y, x_n, y_n)
        self._last_rate = rate
        population.observe_slots(self._n, self._write_constants)
        self._users.bind(sc, self._n, population.S, self._write_constants)
        obs = self._obs(k)
        values = {
            "rate": rate,
            "snr": flown.snr,
            "d_UG": flown.d_UG,
            "d_UR": flown.d_UR,
            "slot": slots,
            "projected": flown.projected,
            "clipped": self._none if clipped is None else clipped,
            "energy": energy,
        }
        self._accel.annotate(values, flown.accel_violated)
        population.annotate(values, served)
        self._users.annotate(values, n, population.shaped)
        info = _with_masks(values, active)
        truncated = np.zeros(K, dtype=np.bool_)
        if not ended:
            return obs, reward.copy(), terminated, truncated, info
        info.update(self._summaries(terminated))
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._pending = terminated
            return obs, reward.copy(), terminated, truncated, info
        return self._same_step_reset(obs, reward, terminated, info, tuple(values))

    def _same_step_reset(
        self,
        obs: NDArray[np.float32],
        reward: NDArray[np.float64],
        terminated: NDArray[np.bool_],
        info: dict[str, Any],
        keys: tuple[str, ...],
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """SAME_STEP autoreset of the flights that just ended, in Gymnasium's layout: their
        entries of ``info`` become the reset info, the step's (``keys``) go to ``final_info``."""
        K = self.num_envs
        rows = np.flatnonzero(terminated)
        final_obs = np.empty(K, dtype=object)
        for i in rows:
            final_obs[i] = obs[i]
        self._start(rows, [ResetPlan(None, None, None)] * len(rows))
        live = ~terminated
        reset_info: dict[str, Any] = {}
        for key in keys:
            if live.any():
                reset_info[key] = info[key]
                reset_info[f"_{key}"] = info[f"_{key}"] & live
        slots = info["slot"].copy() if live.any() else np.zeros(K, dtype=np.int64)
        slots[rows] = 1
        reset_info.update({"slot": slots, "_slot": (info["_slot"] & live) | terminated})
        reset_info.update(
            {"final_obs": final_obs, "_final_obs": terminated, "final_info": info, "_final_info": terminated}
        )
        return self._obs(), reward.copy(), terminated, np.zeros(K, dtype=np.bool_), reset_info

    def _summaries(self, terminated: NDArray[np.bool_]) -> dict[str, Any]:
        """The flown trajectories in m and their R-bar (eq. 8), bps/Hz, of the flights that
        ended. R-bar is the mean of the N slot rates the steps already computed as rewards
        (the same function at the same positions as ``average_rate`` of the trajectory)."""
        if self._lockstep:
            trajectories: Any = self._path.transpose(1, 0, 2)
            average = self._return / self.scenarios.N
        else:
            trajectories = np.empty(self.num_envs, dtype=object)
            average = np.zeros(self.num_envs)
            for i in np.flatnonzero(terminated):
                N_i = int(self.scenarios.N[i])
                trajectories[i] = self._path[:N_i, i].copy()
                average[i] = self._return[i] / N_i
        summary = {"trajectory": trajectories, "energy_total": self._E.copy()}
        self._population.summary(summary, self._E, average)
        return _with_masks(summary, terminated)

    def _path_buffer(self) -> NDArray[np.float64]:
        """A (N, K, 2) buffer for the next lockstep flights' positions, slot-major so that
        recording a slot writes contiguous memory: a pooled one that no earlier info still
        holds a view of (CPython reference count), else a new one."""
        self._path = np.empty(0)
        for buffer in self._path_pool:
            # References: the pool's, the loop variable's and getrefcount's argument.
            if sys.getrefcount(buffer) <= 3:
                return buffer
        buffer = np.empty((self.sampler.N_max, self.num_envs, 2))
        self._path_pool = [*self._path_pool[1 - PATH_POOL_SIZE :], buffer]
        return buffer

    def _obs(self, k: Any = None) -> NDArray[np.float32]:
        """Observations with ``k`` slots left (default: those of flights at their q[n]): the
        model's entries, then the velocity's and the users' (their parts')."""
        if k is None:
            k = self.scenarios.N - self._n + 1
        dynamic = self._observer.dynamic_features(self._x, self._y, k)
        for j, feature in zip(self._observer.DYNAMIC, dynamic, strict=True):
            self._obs_buffer[:, j] = feature
        velocity = self._accel.columns(self._dx, self._dy, self.base_scenario.D)
        for j, feature in enumerate(velocity, start=self._velocity_column):
            self._obs_buffer[:, j] = feature
        self._users.write(self._obs_buffer, self._n)
        return self._obs_buffer.copy()

    # ------------------------------------------------------------------- fly
    def fly(self, act: Callable[[NDArray[np.float32]], Any]) -> list[NDArray[np.float64]]:
        """Fly every sub-env from its reset to the end of its flight, ``act(obs)`` giving the
        (K, 2) actions each slot, and return the trajectories ((N_i, 2) arrays, m).

        Observations and moves are those of ``step``, but no rate, reward or info is
        computed: this is what producing trajectories with a policy costs. Call it right
        after ``reset``; ``step`` needs a new ``reset`` afterwards.
        """
        if not self._started or self._pending is not None or np.any(self._n != 1):
            raise RuntimeError("fly() starts from a fresh reset(): call reset() first")
        self._population.check_fly(self.variant.name)
        self._started = False
        K = self.num_envs
        sc = self.scenarios
        N = np.broadcast_to(sc.N, (K,))
        x, y = self._x, self._y
        n = np.ones(K, dtype=np.int64)
        for j in range(1, int(N.max())):
            a_x, a_y, _, _ = self.action_model.decode_batch(act(self._obs(N - n + 1)), K, self.U)
            # ``step``'s move (``flight.advance``), the acceleration bound included.
            previous = self._accel.previous(self._dx, self._dy, False)
            x_new, y_new, _, _ = advance(sc, x, y, n, N, a_x, a_y, previous)
            moving = n < N
            self._dx, self._dy = self._accel.track(self._dx, self._dy, moving, x_new, y_new, x, y)
            self._x = x = x_new
            self._y = y = y_new
            self._path[j, :, 0] = x
            self._path[j, :, 1] = y
            n = n + moving
            # ``slots`` and ``positions`` follow the flight, for experts that read them in ``act``.
            self._n = int(n[0]) if self._lockstep else n
        return [self._path[:N_i, i].copy() for i, N_i in enumerate(N.tolist())]

    # ------------------------------------------------------------- accessors
    def _require_reset(self, what: str) -> None:
        if self._rngs is None:
            raise RuntimeError(f"call reset() before reading {what}")

    @property
    def positions(self) -> NDArray[np.float64]:
        """The UAV position q[n] of every sub-env, (K, 2) in m."""
        return np.stack([self._x, self._y], axis=1)

    @property
    def slots(self) -> NDArray[np.int64]:
        """The slot index n (1..N_i) of every sub-env's current position q[n]."""
        return np.broadcast_to(self._n, (self.num_envs,)).copy()

    @property
    def trajectories(self) -> list[NDArray[np.float64]] | NDArray[np.float64]:
        """Positions q[1..n] flown so far by each sub-env, in m: (K, n, 2) in lockstep, else
        a list of (n_i, 2) arrays."""
        self._require_reset("trajectories")
        if self._lockstep:
            return self._path[: min(self._n, self.base_scenario.N)].transpose(1, 0, 2).copy()
        N = self.scenarios.N
        return [self._path[: min(n, N[i]), i].copy() for i, n in enumerate(self._n.tolist())]

    @property
    def channels(self) -> list[Any]:
        """The channel of each sub-env's current flight (a tuple of one per user where the
        setting has several)."""
        self._require_reset("channels")
        return [self._population.channel(i) for i in range(self.num_envs)]

    @property
    def thetas(self) -> Any:
        """The phase model's per-flight states stacked (K, ...) (the random phases in rad);
        None for models without one. With several users, one such stack per user."""
        return self._population.thetas()

    def flight(self, i: int) -> tuple[Scenario, Any]:
        """The scenario and channel of sub-env i's current flight (with several users, a
        tuple of one channel per user)."""
        self._require_reset("flights")
        return self._population.instances[i], self._population.channel(i)

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array"')
            return None
        self._require_reset("render")

        paths = self.trajectories
        rates = [None] * self.num_envs if self._last_rate is None else self._last_rate.tolist()
        slots = self.slots
        instances, users = self._population.instances, self._population.users_of
        return tuple(
            top_view(instances[i], paths[i], rates[i], min(int(slots[i]), instances[i].N), users=users(i))
            for i in range(self.num_envs)
        )


class RisUavRandomVectorEnv(RisUavVectorEnv):
    """``RisUavRandom-v0`` batched: K flights, each its own instance and length.

    The vector entry point of ``RisUavRandom-v0``: ``gym.make_vec("RisUavRandom-v0",
    num_envs=K)``. Sub-env i draws its instance, channel and phases exactly as a single
    ``RisUavRandomEnv`` reset with seed ``s + i``. Arguments are those of
    ``RisUavRandomEnv`` plus ``num_envs`` and ``autoreset_mode``.
    """

    def __init__(self, num_envs: int = 1, variant: str | Variant = "random", **kwargs: Any) -> None:
        super().__init__(num_envs=num_envs, variant=variant, **kwargs)


@functools.cache
def _mask_key(key: str) -> str:
    return f"_{key}"


def _with_masks(values: dict[str, Any], mask: NDArray[np.bool_]) -> dict[str, Any]:
    """Gymnasium's vector info: each entry of ``values`` followed by ``_<key>``, the sub-envs it holds for."""
    info: dict[str, Any] = {}
    for key, value in values.items():
        info[key] = value
        info[_mask_key(key)] = mask
    return info
