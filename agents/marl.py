"""Multi-agent PPO on the PettingZoo env of several UAVs, with RLlib's multi-agent API (the ``ray``
and ``pettingzoo`` extras).

The env is ``ris_uav_env.multi_uav_pettingzoo.parallel_env`` in RLlib's own wrapper,
``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv``, trained by RLlib's PPO on its
current API stack (``PPOConfig().multi_agent(policies=..., policy_mapping_fn=...)``). Two learners,
``VARIANTS``:

* ``"ippo"``: independent PPO, one RLModule per UAV (``uav_k`` -> module ``uav_k``), each with its
  own actor and its own critic on that UAV's observation.
* ``"shared"``: parameter-shared PPO, one RLModule for every UAV (every agent -> ``shared``), trained
  on all the agents' samples. The agents' observations differ (own position first), so the shared
  policy still acts per UAV.
* ``"mappo"``: MAPPO (Yu et al., "The surprising effectiveness of PPO in cooperative multi-agent
  games", NeurIPS 2022): the shared actor of ``"shared"`` on the agent's own observation, and a
  centralised critic on the agent-specific global state (the agent's observation followed by
  ``state()``, the single-agent env's observation: every UAV's slack and link rates too). Each
  agent observes ``WithState``'s concatenation; ``CentralCritic``, an RLModule of RLlib's current
  API stack, reads only the first part for the actor. The critic trains, the actor acts: at
  execution a UAV needs only its own observation.

Every training flight is a training draw (``ris_uav_env.seeds.TRAINING``), never a validation or
test seed: RLlib seeds each env once, with s, and that env then flies draws 1000 s, 1000 s + 1, ...
(``DRAWS_PER_SEED``).

Example (``tests/test_marl.py`` runs a tiny one)::

    from agents.marl import fly_policy, ray_session, train

    with ray_session(num_cpus=2):
        trained = train("shared", iterations=2, env_config={"K": 2, "T": 40})
        info = fly_policy(trained, seed=10000, deterministic=False)  # a validation draw
        print(info["objective"])  # the flight's min user rate, bps/Hz
        trained.stop()
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from ris_uav_env.multi_uav_pettingzoo import parallel_env
from ris_uav_env.seeds import TRAINING, check_not_test

ENV_NAME = "RisUavMultiUavParallel-v0"
VARIANTS: tuple[str, ...] = ("ippo", "shared", "mappo")
MAPPO_ENV_NAME = "RisUavMultiUavParallelWithState-v0"
SHARED_MODULE = "shared"
DRAWS_PER_SEED = 1000


def _training_env_class() -> type:
    """``ParallelPettingZooEnv`` whose resets walk the training seeds (imported here: Ray is an extra)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    class TrainingDraws(ParallelPettingZooEnv):  # type: ignore[misc]
        """RLlib seeds each of an env runner's envs once (``seed`` s, s + 1, ... over its envs); that
        env's resets are then the training draws 1000 s, 1000 s + 1, ... (so that the envs of one
        runner fly distinct draws for their first 1000 flights each)."""

        def __init__(self, env: Any) -> None:
            super().__init__(env)
            self.next_seed = 0

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
            if seed is not None:
                self.next_seed = DRAWS_PER_SEED * seed
            draw = TRAINING[self.next_seed % len(TRAINING)]
            self.next_seed += 1
            return super().reset(seed=draw, options=options)

    return TrainingDraws


def with_state_class() -> type:
    """``WithState``, the PettingZoo wrapper of MAPPO's observations (imported here: PettingZoo is an
    extra)."""
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class WithState(BaseParallelWrapper):  # type: ignore[misc]
        """Each agent observes its own observation followed by ``state()`` (float32): the input of
        MAPPO's centralised critic, whose actor reads the first ``local_size`` entries only."""

        def __init__(self, env: Any) -> None:
            super().__init__(env)
            agent = env.possible_agents[0]
            self.local_size = int(env.observation_space(agent).shape[0])
            state = env.state_space
            self.observation_spaces = {
                a: spaces.Box(
                    np.concatenate([env.observation_space(a).low, state.low]),
                    np.concatenate([env.observation_space(a).high, state.high]),
                    dtype=np.float32,
                )
                for a in env.possible_agents
            }

        def observation_space(self, agent: str) -> Any:
            return self.observation_spaces[agent]

        def _with_state(self, obs: dict[str, Any]) -> dict[str, Any]:
            state = self.env.state()
            return {a: np.concatenate([o, state], dtype=np.float32) for a, o in obs.items()}

        def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
            obs, infos = self.env.reset(seed=seed, options=options)
            return self._with_state(obs), infos

        def step(self, actions: dict[str, Any]) -> Any:
            obs, rewards, terminations, truncations, infos = self.env.step(actions)
            return self._with_state(obs), rewards, terminations, truncations, infos

    return WithState


def flight_env(variant: str, env_config: dict[str, Any] | None = None) -> Any:
    """The PettingZoo env that ``variant``'s modules observe, made with ``env_config`` (the keyword
    arguments of ``RisUavMultiUav-v0``): ``WithState`` of it for ``"mappo"``."""
    env = parallel_env(**dict(env_config or {}))
    return with_state_class()(env) if check_variant(variant) == "mappo" else env


def env_creator(env_config: dict[str, Any], variant: str = "shared") -> Any:
    """The creator given to ``register_env``: ``flight_env(variant, env_config)`` in RLlib's wrapper,
    reset on the training seeds."""
    return _training_env_class()(flight_env(variant, env_config))


def register(variant: str = "shared") -> str:
    """Register ``variant``'s ``env_creator`` for RLlib and return its name."""
    from ray.tune.registry import register_env

    name = MAPPO_ENV_NAME if check_variant(variant) == "mappo" else ENV_NAME
    register_env(name, functools.partial(env_creator, variant=variant))
    return name


def central_critic_class() -> type:
    """``CentralCritic``, MAPPO's RLModule (imported here: Ray and torch are extras)."""
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.apis import ValueFunctionAPI
    from ray.rllib.core.rl_module.torch import TorchRLModule

    def mlp(inputs: int, hidden: list[int], outputs: int) -> Any:
        # PyTorch's default initialisation, as RLlib's default PPO module (DefaultModelConfig) has.
        layers: list[Any] = []
        for width in hidden:
            layers += [torch.nn.Linear(inputs, width), torch.nn.Tanh()]
            inputs = width
        return torch.nn.Sequential(*layers, torch.nn.Linear(inputs, outputs))

    class CentralCritic(TorchRLModule, ValueFunctionAPI):  # type: ignore[misc]
        """An actor on the first ``local_size`` observation entries (the agent's own observation) and
        a critic on all of them (the agent-specific global state), each an MLP of ``hidden`` tanh
        units; the actor's outputs are the means and log standard deviations of a diagonal
        Gaussian (RLlib's default distribution for a Box)."""

        def setup(self) -> None:
            self.local_size = int(self.model_config["local_size"])
            hidden = list(self.model_config.get("hidden", [256, 256]))
            actions = int(np.prod(self.action_space.shape))
            self.actor = mlp(self.local_size, hidden, 2 * actions)
            self.critic = mlp(int(self.observation_space.shape[0]), hidden, 1)

        def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
            return {Columns.ACTION_DIST_INPUTS: self.actor(batch[Columns.OBS][..., : self.local_size])}

        def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> Any:
            return self.critic(batch[Columns.OBS]).squeeze(-1)

    return CentralCritic


def module_of(variant: str, agent: str) -> str:
    """The RLModule that acts for ``agent`` in ``variant``."""
    return agent if variant == "ippo" else SHARED_MODULE


def check_variant(variant: str) -> str:
    """``variant`` if it is one of ``VARIANTS``; ``ValueError`` (one line) otherwise."""
    if variant not in VARIANTS:
        raise ValueError(f"variant = {variant!r}: expected one of {', '.join(VARIANTS)}")
    return variant


def ppo_config(
    variant: str,
    env_config: dict[str, Any] | None = None,
    *,
    episodes_per_batch: int = 8,
    num_envs: int = 1,
    num_epochs: int = 4,
    lr: float = 3e-4,
    seed: int = 0,
) -> Any:
    """A ``PPOConfig`` (current API stack) of ``variant`` on the PettingZoo env with ``env_config``:
    sampled in the driver (no env runner processes, so it fits a 2-CPU machine) from
    ``num_envs`` envs at once, a train batch of ``episodes_per_batch`` flights (N env steps each, K
    agent steps per env step)."""
    check_variant(variant)
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    env_config = dict(env_config or {})
    probe = flight_env(variant, env_config)
    agents = list(probe.possible_agents)
    n_slots = probe.fleet.scenario.N
    modules = sorted({module_of(variant, a) for a in agents})
    spec = (
        RLModuleSpec(module_class=central_critic_class(), model_config={"local_size": probe.local_size})
        if variant == "mappo"
        else RLModuleSpec()
    )
    batch = episodes_per_batch * n_slots
    return (
        PPOConfig()
        .environment(register(variant), env_config=env_config)
        .env_runners(num_env_runners=0, num_envs_per_env_runner=num_envs)
        .learners(num_learners=0)
        .multi_agent(
            policies=set(modules),
            policy_mapping_fn=(lambda aid, *args, **kwargs: module_of(variant, aid)),
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs=dict.fromkeys(modules, spec)))
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(512, batch),
            num_epochs=num_epochs,
            lr=lr,
            gamma=1.0,
            lambda_=0.95,
        )
        .debugging(seed=seed)
    )


@dataclass
class Trained:
    """An RLlib algorithm trained on the env, with the rows of its training iterations."""

    variant: str
    env_config: dict[str, Any]
    algo: Any
    rows: list[dict[str, Any]] = field(default_factory=list)
    wall_time_s: float = 0.0

    def stop(self) -> None:
        self.algo.stop()


def train(
    variant: str,
    iterations: int,
    env_config: dict[str, Any] | None = None,
    *,
    seed: int = 0,
    **config_kwargs: Any,
) -> Trained:
    """Build ``ppo_config(variant, env_config, seed=seed, **config_kwargs)`` and train it for
    ``iterations`` iterations; each row: ``iteration``, ``env_steps`` and ``objective_mean`` (the
    mean return of the sampled flights: the min user rate, bps/Hz, as every agent's return is the
    objective). Needs a connected Ray (``ray_session``)."""
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations = {iterations!r}: expected a whole number >= 1")
    env_config = dict(env_config or {})
    began = time.perf_counter()
    algo = ppo_config(variant, env_config, seed=seed, **config_kwargs).build_algo()
    trained = Trained(variant, env_config, algo)
    for _ in range(iterations):
        result = algo.train()
        runners = result.get("env_runners", {})
        returns = runners.get("agent_episode_returns_mean") or {}
        first = returns.get("uav_0")
        trained.rows.append(
            {
                "iteration": int(result["training_iteration"]),
                "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0)),
                "objective_mean": None if first is None else float(first),
            }
        )
    trained.wall_time_s = time.perf_counter() - began
    return trained


def act(trained: Trained, obs: dict[str, Any], rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
    """Every agent's action for the observations ``obs`` (``flight_env(trained.variant)``'s): the mean of
    its Gaussian, or with ``rng`` a sample of it drawn from ``rng`` (the policy PPO trained, which acts
    by sampling). RLlib's ``TorchDiagGaussian`` takes its inputs as the means, then the log standard
    deviations."""
    import torch

    actions = {}
    for agent, o in obs.items():
        module = trained.algo.get_module(module_of(trained.variant, agent))
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(np.asarray(o, dtype=np.float32)[None])})
        mean, log_std = np.split(out["action_dist_inputs"][0].numpy().astype(np.float64), 2)
        a = mean if rng is None else mean + np.exp(log_std) * rng.standard_normal(mean.shape)
        actions[agent] = a.astype(np.float32)
    return actions


def fly_policy(trained: Trained, seed: int, *, deterministic: bool = True, allow_test: bool = False) -> dict[str, Any]:
    """One flight of the trained policy on draw ``seed`` of the env (its ``env_config``); the last info
    (``objective``: the min user rate, bps/Hz). ``deterministic``: the Gaussians' means; otherwise
    samples from a generator seeded by ``seed``, so a flight is reproducible. Test seeds only with
    ``allow_test`` (scored once)."""
    if not allow_test:
        check_not_test([seed], "scoring a multi-agent policy during selection")
    env = flight_env(trained.variant, trained.env_config)
    obs, _ = env.reset(seed=seed)
    rng = None if deterministic else np.random.default_rng(seed)
    info: dict[str, Any] = {}
    while env.agents:
        obs, _, _, _, infos = env.step(act(trained, obs, rng))
        info = infos["uav_0"]
    return info


class ray_session:  # noqa: N801 - used as a context manager, like open()
    """A private local Ray of ``num_cpus`` CPUs for the block (``address="local"``), shut down after;
    a Ray already connected is used as it is and left running."""

    def __init__(self, num_cpus: int = 2) -> None:
        self.num_cpus = num_cpus
        self.started = False

    def __enter__(self) -> ray_session:
        import ray

        if not ray.is_initialized():
            ray.init(address="local", num_cpus=self.num_cpus, include_dashboard=False, log_to_driver=False)
            self.started = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self.started:
            import ray

            ray.shutdown()
