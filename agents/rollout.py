"""Flights of a policy through the envs: the loops that every scorer of a policy shares.

``fly_batched`` flies K draws at once in the native vector env of a setting (one batched
``predict`` per slot); ``fly_moving`` flies one draw in a single env, optionally with the
draw's users held still. ``agents.evaluate`` and ``agents.figures`` score with them, so the
figures' policies fly exactly what the evaluation records.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ris_uav_env.vector import RisUavVectorEnv


def fly_batched(
    policy: Any,
    scenario: Any,
    seeds: list[int],
    phase_mode: str = "optimal",
    env_id: str = "RisUav-v0",
    **env_kwargs: Any,
) -> tuple[NDArray[np.float64], float]:
    """R-bar (K,) of ``policy`` flying all ``seeds`` at once in the native vector env of
    ``env_id`` (one batched ``predict`` per slot; ``env_kwargs`` such as ``phase_bits`` or
    ``csi_error`` pick the variant), and the wall time of the whole batch, s. Sub-env i replays
    ``reset(seed=seeds[i])``, the draw ``compare_seed`` scores, so the rates match the serial
    ones up to float32 rounding."""
    variant = gym.spec(env_id).kwargs["variant"]
    envs = RisUavVectorEnv(num_envs=len(seeds), variant=variant, scenario=scenario, phase_mode=phase_mode, **env_kwargs)
    start = time.perf_counter()
    obs, _ = envs.reset(seed=list(seeds))
    for _ in range(scenario.N):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, _, info = envs.step(action)
    elapsed = time.perf_counter() - start
    if not np.all(terminated):
        raise RuntimeError("the vector env did not end its flights after N steps")
    return np.asarray(info["average_rate"], dtype=float), elapsed


def fly_moving(policy: Any, env: Any, seed: int, still: bool = False) -> tuple[float, float, Any]:
    """One flight of ``policy`` from ``reset(seed)``: its objective (R-bar), seconds per decision
    and the env (for the draw the baselines get). ``still``: the draw's users held at their
    first positions (the reset option ``user_path``; the instance and channel are the draw's):
    user speed 0 seen through the moving-user observation the policy was trained on."""
    obs, _ = env.reset(seed=seed)
    if still:
        u = env.unwrapped
        drawn, path = u.scenario, u.user_path
        options: dict[str, Any] = {"user_path": np.broadcast_to(path[0], path.shape).copy()}
        if "scenario" in u.reset_options:  # a variant that draws T: pin the draw's (pinned fields are drawn too)
            options["scenario"] = {"T": drawn.T}
        obs, _ = env.reset(seed=seed, options=options)
        if u.scenario != drawn:
            raise RuntimeError(f"seed {seed}: holding the users still changed the draw's instance")
    total = 0.0
    spent = 0.0
    steps = 0
    done = False
    while not done:
        began = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        spent += time.perf_counter() - began
        obs, reward, done, _, _ = env.step(action)
        total += float(reward)
        steps += 1
    return total / env.unwrapped.return_scale, spent / steps, env
