"""``RisUav-v0`` for RLlib's current API stack (needs the ``ray`` extra).

``register()`` registers the env with ``ray.tune.registry.register_env``. RLlib's
``SingleAgentEnvRunner`` calls the creator with the ``env_config`` for one env, and with
``env_config | {"num_envs": n}`` when ``config.env_runners(gym_env_vectorize_mode=
"vector_entry_point")`` asks for gymnasium's vector entry point: the creator then returns the
native ``RisUavVectorEnv`` (NumPy over the n flights, ``metadata["autoreset_mode"]`` =
NEXT_STEP, what the env runner expects) instead of n copies of the single env.

Example (``train_ppo_example`` below, run by ``tests/test_ray.py``)::

    import ray
    from agents.rllib import train_ppo_example

    ray.init()
    for row in train_ppo_example(iterations=3, T=60):
        print(row["iteration"], row["average_rate"])  # R-bar (bps/Hz) of the episodes sampled
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ris_uav_env.env import RisUavEnv
from ris_uav_env.scenario import make_scenario
from ris_uav_env.vector import RisUavVectorEnv

ENV_NAME = "RisUav-v0"
VECTOR_ENTRY_POINT = "vector_entry_point"
"""The value (not the name) of ``gymnasium.VectorizeMode.VECTOR_ENTRY_POINT``, as RLlib takes it."""


def env_creator(env_config: dict[str, Any]) -> gym.Env[Any, Any] | gym.vector.VectorEnv[Any, Any, Any]:
    """The creator given to ``register_env``: one ``RisUavEnv``, or a ``RisUavVectorEnv`` when
    ``env_config`` has ``num_envs``; the other entries are the env's arguments (e.g. ``T=60``).

    RLlib samples unclipped Gaussian actions; the envs clip out-of-bound actions to the Box
    themselves (Gymnasium's convention), so no wrapper is needed.
    """
    kwargs = dict(env_config)
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return RisUavEnv(**kwargs)
    return RisUavVectorEnv(num_envs=int(num_envs), **kwargs)


def register(name: str = ENV_NAME) -> str:
    """Register ``env_creator`` under ``name`` for RLlib (in the Ray cluster's registry, so every
    env runner finds it) and return ``name``."""
    from ray.tune.registry import register_env

    register_env(name, env_creator)
    return name


def ppo_config(
    env_config: dict[str, Any] | None = None,
    *,
    num_env_runners: int = 1,
    num_envs_per_env_runner: int = 8,
    train_batch_size: int | None = None,
    seed: int = 0,
) -> Any:
    """A ``PPOConfig`` on the current API stack for ``RisUav-v0`` with ``env_config`` (env
    arguments, e.g. ``{"T": 60}``), vectorised through the native ``RisUavVectorEnv``.

    By default a train batch is one episode of every env of every runner (N slots each).
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    env_config = dict(env_config or {})
    n_slots = make_scenario(None, env_config).N
    runners = max(num_env_runners, 1)
    batch = train_batch_size if train_batch_size is not None else n_slots * num_envs_per_env_runner * runners
    return (
        PPOConfig()
        .environment(register(), env_config=env_config)
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            gym_env_vectorize_mode=VECTOR_ENTRY_POINT,
            num_cpus_per_env_runner=1,
        )
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=batch, minibatch_size=min(256, batch), num_epochs=2)
        .debugging(seed=seed)
    )


def train_ppo_example(
    iterations: int = 3, T: float = 60, num_env_runners: int = 1, num_envs_per_env_runner: int = 8, seed: int = 0
) -> list[dict[str, Any]]:
    """Train PPO with RLlib for ``iterations`` iterations on ``RisUav-v0`` with flight time ``T``
    (s) and return one row per iteration: ``iteration``, ``env_steps`` (sampled in total),
    ``episode_return_mean``, ``average_rate`` (its R-bar in bps/Hz, return / N) and
    ``env_classes`` (the vector env class of each env runner: ``RisUavVectorEnv``).

    Needs a connected Ray (``ray.init(...)``) with ``num_env_runners`` + 1 CPUs.
    """
    n_slots = make_scenario(None, {"T": T}).N
    config = ppo_config(
        {"T": T}, num_env_runners=num_env_runners, num_envs_per_env_runner=num_envs_per_env_runner, seed=seed
    )
    algo = config.build_algo()
    rows: list[dict[str, Any]] = []
    try:
        envs = algo.env_runner_group.foreach_env_runner(
            lambda runner: type(runner.env.unwrapped).__name__, local_env_runner=num_env_runners == 0
        )
        for _ in range(iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            ret = runners.get("episode_return_mean")
            rows.append(
                {
                    "iteration": int(result["training_iteration"]),
                    "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0)),
                    "episode_return_mean": None if ret is None else float(ret),
                    "average_rate": None if ret is None else float(ret) / n_slots,
                    "env_classes": envs,
                }
            )
    finally:
        algo.stop()
    return rows
