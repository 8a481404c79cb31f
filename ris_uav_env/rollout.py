"""The one loop that flies a policy through the envs, single or vector, for every scorer.

A *policy* is anything with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)``: an SB3 model, ``agents.policy.Policy``, a heuristic.
``fly`` flies one flight of a single env, ``fly_vector`` K flights of a vector env in lockstep
(one batched ``predict`` per slot); both return a ``Flight``: the last step's info, the return
and the time spent in the policy. ``fly_batched`` (K draws of a setting at once, their R-bar)
and ``fly_moving`` (one flight among moving users, optionally held still) are the scorers'
forms of them. ``baselines.compare.PolicyMethod``, ``agents.evaluate``, ``agents.figures``,
``agents.sweep`` and ``agents.jax_ppo`` fly through here. Gymnasium and NumPy only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ris_uav_env.vector import RisUavVectorEnv


@dataclass(frozen=True)
class Flight:
    """What a flight (or K in lockstep) ended with.

    Attributes:
        info: the last step's info (arrays over the flights of a vector env).
        total_reward: the summed reward (K,) of a vector env, a float of a single one.
        steps: the slots flown.
        policy_seconds: wall time inside ``predict``, s.
        seconds: wall time of the whole flight, the reset included, s.
    """

    info: dict[str, Any]
    total_reward: Any
    steps: int
    policy_seconds: float
    seconds: float

    @property
    def score(self) -> Any:
        """What the setting's objective made of the flight: ``info["objective"]`` where it reports
        one (the users' min or sum of R-bar_k, bps/Hz; EE, bit/Hz/J), else R-bar (eq. 8, bps/Hz)."""
        return self.info["objective"] if "objective" in self.info else self.info["average_rate"]


def fly(
    policy: Any, env: Any, seed: int | None = None, options: dict[str, Any] | None = None, deterministic: bool = True
) -> Flight:
    """One flight of ``policy`` in the single env ``env`` from ``reset(seed, options)``, to its
    end (terminated or truncated); a recurrent policy's state is carried from slot to slot."""
    began = time.perf_counter()
    obs, _ = env.reset(seed=seed, options=options)
    state, start = None, np.ones((1,), dtype=bool)
    total, spent, steps = 0.0, 0.0, 0
    while True:
        before = time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=deterministic)
        spent += time.perf_counter() - before
        start = np.zeros((1,), dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        if terminated or truncated:
            return Flight(info, total, steps, spent, time.perf_counter() - began)


def fly_vector(
    policy: Any, envs: Any, seed: Any = None, options: dict[str, Any] | None = None, max_steps: int | None = None
) -> Flight:
    """K flights of ``policy`` (deterministic) in the vector env ``envs`` from ``reset(seed,
    options)``, in lockstep until every one has ended in the same step (the autoreset of a
    flight that ended before the others would start another).

    Raises:
        RuntimeError: when the flights have not all ended after ``max_steps`` slots.
    """
    began = time.perf_counter()
    obs, _ = envs.reset(seed=seed, options=options)
    ended = np.zeros(envs.num_envs, dtype=bool)
    total = np.zeros(envs.num_envs)
    spent, steps, info = 0.0, 0, {}
    while not ended.all():
        if max_steps is not None and steps >= max_steps:
            raise RuntimeError(f"the vector env did not end its flights after {max_steps} steps")
        before = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        spent += time.perf_counter() - before
        obs, reward, terminated, truncated, info = envs.step(action)
        total += reward
        ended = np.logical_or(terminated, truncated)
        steps += 1
    return Flight(info, total, steps, spent, time.perf_counter() - began)


def fly_batched(
    policy: Any,
    scenario: Any,
    seeds: list[int],
    phase_mode: str = "optimal",
    env_id: str = "RisUav-v0",
    **env_kwargs: Any,
) -> tuple[NDArray[np.float64], float]:
    """R-bar (K,) of ``policy`` flying all ``seeds`` at once in the native vector env of
    ``env_id`` (``env_kwargs`` such as ``phase_bits`` or ``csi_error`` pick the variant), and the
    wall time of the whole batch, s. Sub-env i replays ``reset(seed=seeds[i])``, the draw
    ``compare_seed`` scores, so the rates match the serial ones up to float32 rounding."""
    variant = gym.spec(env_id).kwargs["variant"]
    envs = RisUavVectorEnv(num_envs=len(seeds), variant=variant, scenario=scenario, phase_mode=phase_mode, **env_kwargs)
    flight = fly_vector(policy, envs, seed=list(seeds), max_steps=scenario.N)
    return np.asarray(flight.info["average_rate"], dtype=float), flight.seconds


def fly_moving(policy: Any, env: Any, seed: int, still: bool = False) -> tuple[float, float, Any]:
    """One flight of ``policy`` from ``reset(seed)``: its objective (R-bar), seconds per decision
    and the env (for the draw the baselines get). ``still``: the draw's users held at their
    first positions (the reset option ``user_path``; the instance and channel are the draw's):
    user speed 0 seen through the moving-user observation the policy was trained on."""
    options: dict[str, Any] | None = None
    if still:
        env.reset(seed=seed)
        u = env.unwrapped
        drawn, path = u.scenario, u.user_path
        options = {"user_path": np.broadcast_to(path[0], path.shape).copy()}
        if "scenario" in u.reset_options:  # a variant that draws T: pin the draw's (pinned fields are drawn too)
            options["scenario"] = {"T": drawn.T}
        env.reset(seed=seed, options=options)
        if u.scenario != drawn:
            raise RuntimeError(f"seed {seed}: holding the users still changed the draw's instance")
    flight = fly(policy, env, seed, options)
    return flight.total_reward / env.unwrapped.return_scale, flight.policy_seconds / flight.steps, env
