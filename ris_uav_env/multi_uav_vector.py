"""The native vector env of several UAVs (``gym.make_vec("RisUavMultiUav-v0", num_envs=B)``): B
flights of ``ris_uav_env.multi_uav`` stepped together with NumPy by ``multi_uav.fly_slot``, the
step the single-agent env flies at batch 1 and the functional backend under JAX.

Every flight of one fleet has the same N, so the flights advance in lockstep: the slot index is
one int, and they end (and reset) together.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ris_uav_env.channel import gains_of
from ris_uav_env.flight import clip_action
from ris_uav_env.multi_uav import (
    SEPARATION_STATUSES,
    MultiUavObservation,
    action_size,
    build,
    decode,
    draw_links,
    fly_slot,
    pair_distances,
)
from ris_uav_env.vector import check_autoreset_mode, check_num_envs, fresh_generators, reseeded


class RisUavMultiUavVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """``num_envs`` independent flights of ``RisUavMultiUav-v0``, batched with NumPy.

    Sub-env i is the single-agent env (same spaces, rewards, dynamics and checks, computed by
    ``multi_uav.fly_slot`` on arrays with a leading axis of B flights).

    ## Seeding
    ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list of B seeds sets each one), so sub-env i
    replays the single env's ``reset(seed=s + i)``: each draws its links (``multi_uav.draw_links``)
    from its own generator. Autoresets draw from the same generators.

    ## Episodes and autoreset
    The flights share the slot index and finish together (``terminated`` all True after slot N;
    ``truncated`` always False). ``autoreset_mode`` ``NEXT_STEP`` (default: the step after the last
    returns the new flights' observations, reward 0, ignoring its actions) or ``SAME_STEP`` (the
    last step returns them; the terminal observations and info are in ``info["final_obs"]`` and
    ``info["final_info"]``).

    ## Info
    Gymnasium's vector convention (each key an array over the sub-envs, ``_key`` its mask). Every
    step: the single env's keys, ``slot``, ``served`` (B, K), ``ris_link`` (B, 2), ``rate`` (B, K)
    bps/Hz, ``positions`` (B, K, 2) m, ``projected`` (B, K), ``separation`` (B,) str,
    ``min_separation`` (B,) m and ``clipped`` (B,); the last adds ``trajectory`` (B, K, N, 2) m,
    ``schedule`` (B, N, K), ``ris_links`` (B, N, 2), ``user_rates`` (B, U) bps/Hz and ``objective``
    (B,). ``reset`` gives ``slot`` (all 1).

    ## Arguments
    ``num_envs``, ``autoreset_mode`` and the single env's keyword arguments (``K``, ``users``,
    ``q0s``, ``qFs``, ``d_min``, ``objective``, ``interference``, Scenario fields). No reset options.

    >>> import gymnasium as gym, ris_uav_env
    >>> envs = gym.make_vec("RisUavMultiUav-v0", num_envs=4, K=3, T=100)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape
    (4, 34)
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        variant: str = "multi-uav",
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if variant != "multi-uav":
            raise ValueError(f"variant = {variant!r}: RisUavMultiUavVectorEnv flies the variant 'multi-uav' only")
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: RisUavMultiUav-v0 does not render yet")
        self.num_envs = check_num_envs(num_envs)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self.fleet, self.objective = build(**kwargs)
        self.observer = MultiUavObservation(self.fleet)
        self._size = action_size(self.fleet.U)
        self.single_observation_space = self.observer.global_space
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.fleet.K * self._size,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._pending = False
        self.n = 0
        """The slot index n of q[n], shared by the flights (0 before the first reset)."""

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """New flights; ``options`` must be None or empty (this env takes none yet)."""
        if options:
            raise ValueError(f"options = {options!r}: RisUavMultiUav-v0 takes no reset options yet")
        self._rngs = reseeded(self._rngs, fresh_generators(seed, self.num_envs))
        self._start()
        return self._obs(), self._reset_info()

    def _start(self) -> None:
        """Every flight at its q0, its links drawn from its own generator (the single env's order)."""
        assert self._rngs is not None
        fleet = self.fleet
        draws = [draw_links(fleet, rng) for rng in self._rngs]
        self.h_tilde = np.stack([h for h, _ in draws])
        self.h_rg = np.stack([h for _, h in draws])
        A, B = gains_of(fleet.scenario, self.h_tilde, self.h_rg[:, None])  # eq. (13): (B, K, U), (B, 1, U)
        self.A, self.B = A, B[:, 0]
        self.q = np.broadcast_to(fleet.q0s, (self.num_envs, fleet.K, 2)).copy()
        self.S = np.zeros((self.num_envs, fleet.U))
        self.n = 1
        self._path = [self.q]
        self._schedule: list[NDArray] = []
        self._links: list[NDArray] = []
        self._pending = False

    def _obs(self) -> NDArray[np.float32]:
        return self.observer.observe(self.q, self.n, self.S, self.A, self.B)

    def _reset_info(self) -> dict[str, Any]:
        return {"slot": np.ones(self.num_envs, dtype=np.int64), "_slot": np.ones(self.num_envs, dtype=np.bool_)}

    # ------------------------------------------------------------------- step
    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if self._rngs is None:
            raise RuntimeError("call reset() before step()")
        B = self.num_envs
        fleet = self.fleet
        a, clipped = clip_action(actions, (B,), fleet.K * self._size)
        if self._pending:  # NEXT_STEP: the step after the last starts new flights
            self._start()
            false = np.zeros(B, dtype=np.bool_)
            return self._obs(), np.zeros(B), false, false.copy(), self._reset_info()
        moves, served, link_uav = decode(a.reshape(B, fleet.K, self._size), fleet.U)
        n = self.n
        slot = fly_slot(fleet, self.objective, self.h_tilde, self.h_rg, self.q, n, self.S, moves, served, link_uav)
        rows = np.arange(B)[:, None]
        info = {
            "slot": np.full(B, n),
            "served": served,
            "ris_link": np.stack([link_uav, slot.link_user], axis=-1),
            "rate": slot.rates[rows, np.arange(fleet.K), served],
            "positions": self.q,
            "projected": slot.projected,
            "separation": np.array([SEPARATION_STATUSES[s] for s in slot.separation.tolist()], dtype=object),
            "min_separation": np.min(pair_distances(self.q), axis=-1, initial=np.inf),
            "clipped": np.zeros(B, dtype=np.bool_) if clipped is None else clipped,
        }
        self.S = slot.S
        self._schedule.append(served)
        self._links.append(info["ris_link"])
        last = n == fleet.scenario.N
        if not last:
            self.q = slot.q
            self._path.append(self.q)
        self.n = n + 1
        if last:
            info |= {
                "trajectory": np.stack(self._path, axis=2),
                "schedule": np.stack(self._schedule, axis=1),
                "ris_links": np.stack(self._links, axis=1),
                "user_rates": self.S.copy(),
                "objective": np.asarray(self.objective.value(self.S), dtype=np.float64),
            }
        info |= {f"_{key}": np.ones(B, dtype=np.bool_) for key in list(info)}
        obs = self._obs()
        terminated = np.full(B, last)
        if last and self.autoreset_mode == AutoresetMode.SAME_STEP:
            final = np.empty(B, dtype=object)
            final[:] = list(obs)
            info |= {"final_obs": final, "_final_obs": terminated.copy(), "final_info": dict(info)}
            info["_final_info"] = terminated.copy()
            self._start()
            obs = self._obs()
        elif last:
            self._pending = True
        return obs, np.asarray(slot.reward, dtype=np.float64), terminated, np.zeros(B, dtype=np.bool_), info
