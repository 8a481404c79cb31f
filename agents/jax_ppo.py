"""PPO trained end to end in JAX on a functional env (``ris_uav_env.functional``), PureJaxRL-style.

One ``jax.jit`` holds the whole run: every update collects ``n_steps`` slots of ``n_envs``
flights with a ``lax.scan`` over the vmapped ``env.step``, computes GAE (Schulman et al. 2016)
with a reverse ``lax.scan``, and takes ``n_epochs`` passes of ``n_minibatches`` clipped-surrogate
steps (Schulman et al. 2017) with optax's Adam after global-norm gradient clipping; a
``lax.scan`` runs the updates. The policy is SB3's ``MlpPolicy`` for PPO in plain pytrees: a
tanh MLP for the Gaussian mean with a state-independent log std, a separate tanh MLP for the
value, orthogonal initialisation (gains sqrt 2, 0.01 for the mean head, 1 for the value head).
Observations and rewards are normalised as SB3's ``VecNormalize`` does (running moments of the
observations and of the discounted return, clipped at 10), inside the jit.

The run is a function of its seed: the same seed on the same machine gives the same weights.
The learned policy is saved in the one model format of both backends, the ``model.zip`` of
``ris-uav train`` (``save_model``: an SB3 PPO ``MlpPolicy`` of the same weights, with the
observation statistics packed by ``agents.policy.save_packed``), so ``agents.policy.load_policy``
and every command (``ris-uav evaluate``) read it as they read an SB3 model: it flies the NumPy
envs, so every score of it comes from the NumPy env and ``baselines.compare``, not from the JAX
env it was trained on. ``load_policy`` still reads a ``policy.npz`` of the earlier format
(``results/jax/ppo``), as ``NumpyPolicy``.

``ris-uav train --backend jax`` runs it (``run``); ``--params KEY=VALUE`` overrides the fields
of ``PPOConfig``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.hyperparams import whole_rounds
from agents.policy import Policy, save_packed, statistics_record
from agents.policy import load_policy as load_model
from agents.safe_io import load_npz, loads_json
from ris_uav_env.options import parse_env_kwargs
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json
from ris_uav_env.rollout import fly
from ris_uav_env.seeds import check_training_seeds, validation_seeds

MODEL_FILE = "model.zip"
FORMAT = "ris-uav-jax-ppo-1"
"""The ``format`` entry of an earlier run's ``policy.npz``: what ``load_policy`` reads."""
OBS_EPSILON = 1e-8
CLIP_OBS = 10.0
CLIP_REWARD = 10.0
PRNG_IMPL = "unsafe_rbg"
"""JAX's PRNG of a run: XLA's RngBitGenerator, which compiles to a quarter fewer kernels than
threefry (measured: 10.5 s against 14.2 s of CPU time to compile a run); its ``split`` is
weaker than threefry's, which PPO's exploration noise and channel draws do not notice."""
SEEDS_PRNG_IMPL = "threefry2x32"
"""JAX's PRNG of runs trained together (``Trainer.fit_seeds``): under ``vmap`` threefry draws each
key's own numbers, where ``unsafe_rbg``'s batched draws depend on every key of the batch (measured:
row 1 of a vmapped ``uniform`` over the keys of seeds (3, 4) and (5, 4) differs)."""


@dataclass(frozen=True)
class PPOConfig:
    """The hyperparameters of one run; names as SB3's PPO where SB3 has them."""

    total_timesteps: int = 300_000
    n_envs: int = 64
    n_steps: int = 128
    """Slots per env per rollout: a rollout is ``n_envs * n_steps`` transitions."""
    n_epochs: int = 4
    n_minibatches: int = 4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    learning_rate: float = 3e-4
    anneal_lr: bool = True
    """Learning rate linearly to 0 over the run (PureJaxRL's ``ANNEAL_LR``)."""
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0
    hidden: tuple[int, ...] = (64, 64)
    norm_obs: bool = True
    norm_reward: bool = True

    @property
    def n_updates(self) -> int:
        """Rollouts the run collects: the whole ones in ``total_timesteps`` (rounded down, the
        runs of the committed records; ``run`` says so where that is fewer steps)."""
        return self.total_timesteps // (self.n_envs * self.n_steps)

    @property
    def steps(self) -> int:
        """Environment steps the run takes: whole rollouts, at most ``total_timesteps``."""
        return self.n_updates * self.n_envs * self.n_steps

    def check(self) -> None:
        """Raise ``ValueError`` (one line) for a configuration no run can have."""
        for name in ("total_timesteps", "n_envs", "n_steps", "n_epochs", "n_minibatches"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} = {value!r}: expected an int >= 1")
        if self.n_updates < 1:
            raise ValueError(
                f"total_timesteps = {self.total_timesteps}: less than one rollout of n_envs x n_steps = "
                f"{self.n_envs} x {self.n_steps}"
            )
        if (self.n_envs * self.n_steps) % self.n_minibatches:
            raise ValueError(
                f"n_minibatches = {self.n_minibatches} does not divide the rollout of {self.n_envs * self.n_steps}"
            )
        for name in ("gamma", "gae_lambda"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} = {value!r}: expected a number in [0, 1]")
        for name in ("learning_rate", "clip_range", "max_grad_norm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        for name in ("ent_coef", "vf_coef"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number >= 0")
        if not -20.0 <= self.log_std_init <= 2.0:
            raise ValueError(f"log_std_init = {self.log_std_init!r}: expected a log std in [-20, 2]")
        if not self.hidden or any(not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ValueError(f"hidden = {self.hidden!r}: expected a tuple of layer widths >= 1")


def config_from(overrides: dict[str, Any], base: PPOConfig | None = None) -> PPOConfig:
    """``base`` (default ``PPOConfig()``) with ``overrides`` on top, checked.

    Raises:
        ValueError: one line, for an unknown field, a value of the wrong type or a bad value.
    """
    base = base if base is not None else PPOConfig()
    fields = {f.name: f for f in dataclasses.fields(PPOConfig)}
    values: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in fields:
            raise ValueError(f"--params {key}: not a JAX PPO setting; expected one of {', '.join(fields)}")
        default = getattr(base, key)
        if isinstance(default, tuple):
            value = tuple(value) if isinstance(value, list | tuple) else value
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"--params {key}={value!r}: expected True or False")
        elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not type(default):
            raise ValueError(f"--params {key}={value!r}: expected a {type(default).__name__}")
        values[key] = value
    config = dataclasses.replace(base, **values)
    config.check()
    return config


# ---------------------------------------------------------------------------------------------
# Networks: plain pytrees, [(W, b), ...] per MLP, so that the NumPy policy reads the same arrays.


def _orthogonal(rng: np.random.Generator, n_in: int, n_out: int, gain: float) -> NDArray[np.float32]:
    """A (n_in, n_out) matrix with orthonormal rows or columns times ``gain`` (Saxe et al. 2014;
    SB3's ``nn.init.orthogonal_``): the Q of a Gaussian matrix, signs fixed by R's diagonal."""
    a = rng.standard_normal((max(n_in, n_out), min(n_in, n_out)))
    q, r = np.linalg.qr(a)
    q *= np.sign(np.diag(r))
    return (gain * (q if n_in >= n_out else q.T)).astype(np.float32)


def init_params(seed: int, n_obs: int, n_act: int, config: PPOConfig) -> dict[str, Any]:
    """Actor MLP (mean), log std and value MLP, initialised as SB3's ``MlpPolicy`` (orthogonal,
    gain sqrt 2 for the hidden layers, 0.01 for the mean head, 1 for the value head; zero biases).
    Drawn in NumPy from ``seed``, outside the jit: an orthogonal init compiles to dozens of XLA
    kernels, seconds of a short run's compilation."""
    rng = np.random.default_rng(seed)

    def mlp(sizes: list[int], head_gain: float) -> list[tuple[NDArray[np.float32], NDArray[np.float32]]]:
        gains = [float(np.sqrt(2.0))] * (len(sizes) - 2) + [head_gain]
        return [
            (_orthogonal(rng, n_in, n_out, g), np.zeros(n_out, np.float32))
            for n_in, n_out, g in zip(sizes[:-1], sizes[1:], gains, strict=True)
        ]

    return {
        "pi": mlp([n_obs, *config.hidden, n_act], 0.01),
        "log_std": np.full(n_act, config.log_std_init, np.float32),
        "vf": mlp([n_obs, *config.hidden, 1], 1.0),
    }


def _mlp(layers: list[tuple[Any, Any]], x: Any, tanh: Callable[[Any], Any]) -> Any:
    for w, b in layers[:-1]:
        x = tanh(x @ w + b)
    w, b = layers[-1]
    return x @ w + b


def _gaussian_log_prob(mean: Any, log_std: Any, action: Any) -> Any:
    import jax.numpy as jnp

    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


# ---------------------------------------------------------------------------------------------
# Running moments (SB3's RunningMeanStd), updated inside the jit.


class Moments(NamedTuple):
    mean: Any
    var: Any
    count: Any


def _moments(shape: tuple[int, ...]) -> Moments:
    import jax.numpy as jnp

    # SB3's epsilon count: the first batch all but replaces the prior (0 mean, unit var).
    return Moments(jnp.zeros(shape, jnp.float32), jnp.ones(shape, jnp.float32), jnp.float32(1e-4))


def _update_moments(m: Moments, batch: Any) -> Moments:
    """Chan et al.'s parallel update of mean and variance with a batch (axis 0)."""
    import jax.numpy as jnp

    batch_mean = jnp.mean(batch, axis=0)
    batch_var = jnp.var(batch, axis=0)
    n = batch.shape[0]
    delta = batch_mean - m.mean
    total = m.count + n
    mean = m.mean + delta * n / total
    m2 = m.var * m.count + batch_var * n + delta**2 * m.count * n / total
    return Moments(mean, m2 / total, total)


def _normalise(m: Moments, x: Any, clip: float) -> Any:
    import jax.numpy as jnp

    return jnp.clip((x - m.mean) / jnp.sqrt(m.var + OBS_EPSILON), -clip, clip)


def flat_layout(shapes: Any) -> tuple[Callable[[Any], Any], Callable[[Any], Any]]:
    """``(ravel, unravel)`` between a pytree of float32 arrays of ``shapes`` (``jax.eval_shape``'s)
    and one flat vector, laid out from the shapes alone (no array is made to find it)."""
    import jax
    import jax.numpy as jnp

    leaves, treedef = jax.tree_util.tree_flatten(shapes)
    ends = np.cumsum([int(np.prod(leaf.shape)) for leaf in leaves])

    def ravel(tree: Any) -> Any:
        return jnp.concatenate([jnp.ravel(x) for x in jax.tree_util.tree_leaves(tree)])

    def unravel(theta: Any) -> Any:
        parts = jnp.split(theta, ends[:-1])
        shaped = [p.reshape(leaf.shape) for p, leaf in zip(parts, leaves, strict=True)]
        return jax.tree_util.tree_unflatten(treedef, shaped)

    return ravel, unravel


class Transition(NamedTuple):
    obs: Any
    action: Any
    log_prob: Any
    value: Any
    reward: Any
    done: Any


class Runner(NamedTuple):
    params: Any
    """The networks as one flat vector (``make_train``'s ``unravel`` gives the pytree)."""
    opt_state: Any
    env_state: Any
    obs: Any
    """The raw (unnormalised) observation of every env after its last step."""
    done: Any
    """Whether each env's flight ended in its last step (then the next step resets it)."""
    obs_moments: Moments
    return_moments: Moments
    discounted_return: Any
    episode_return: Any


def action_size(env: Any) -> int:
    """The action dimension of a functional env: ``env.action_space.shape[0]``."""
    space = getattr(env, "action_space", None)
    shape = getattr(space, "shape", None)
    if not shape or len(shape) != 1:
        raise ValueError(f"{type(env).__name__}: a functional env with a Box action space of one axis is needed")
    return int(shape[0])


@dataclass(frozen=True)
class Trainer:
    """A run's pure training function and what reads its result; ``fit(seed)`` runs it."""

    train: Callable[[Any, Any], tuple[Runner, dict[str, Any]]]
    """``train(key, theta0) -> (final runner state, metrics per update)``, pure: ``jax.jit`` it."""
    unravel: Callable[[Any], dict[str, Any]]
    """``unravel(runner.params)``: the networks as ``init_params``'s pytree."""
    n_obs: int
    n_act: int
    config: PPOConfig

    def initial(self, seed: int) -> NDArray[np.float32]:
        """The flat initial networks of ``seed`` (``init_params``), in ``unravel``'s layout."""
        import jax

        leaves = jax.tree_util.tree_leaves(init_params(seed, self.n_obs, self.n_act, self.config))
        return np.concatenate([np.ravel(x) for x in leaves])

    # Made once per trainer, so that a second call of the same shape reuses the compiled program.
    @functools.cached_property
    def _jitted(self) -> Callable[..., Any]:
        """``jax.jit`` of ``train``."""
        import jax

        return jax.jit(self.train)

    @functools.cached_property
    def _jitted_seeds(self) -> Callable[..., Any]:
        """``jax.jit`` of ``train`` vmapped over seeds."""
        import jax

        return jax.jit(jax.vmap(self.train))

    def fit(self, seed: int) -> tuple[Runner, dict[str, Any]]:
        """The whole run of ``seed`` under one ``jax.jit`` (compiled on this trainer's first call), finished."""
        import jax

        key = jax.random.key(seed, impl=PRNG_IMPL)
        return jax.block_until_ready(self._jitted(key, self.initial(seed)))

    def fit_seeds(self, seeds: list[int]) -> list[tuple[Runner, dict[str, Any]]]:
        """The runs of ``seeds`` as one program, ``train`` vmapped over them under one ``jax.jit``
        (compiled on this trainer's first call with as many seeds). Their keys are ``SEEDS_PRNG_IMPL``'s,
        whose batched draws are each key's own: run i is a function of ``seeds[i]`` alone (the same in
        any list, up to the rounding of batched kernels), but not ``fit(seeds[i])``'s stream
        (``PRNG_IMPL``'s batched draws mix the keys of a batch).

        With several JAX devices (on a CPU, one per core: ``XLA_FLAGS=--xla_force_host_platform_device_count``,
        which ``--cpu-devices`` sets) the seeds are split over them, each device running its share on
        its own thread; the list is padded with repeats of its last seed to a multiple of the device
        count, and the repeats' runs dropped.
        """
        import jax
        import jax.numpy as jnp

        devices = jax.devices()
        padded = [*seeds, *[seeds[-1]] * (-len(seeds) % len(devices))]
        keys = jax.vmap(lambda s: jax.random.key(s, impl=SEEDS_PRNG_IMPL))(jnp.asarray(padded, dtype=jnp.uint32))
        thetas = jnp.asarray(np.stack([self.initial(s) for s in padded]))
        if len(devices) > 1:
            from jax.sharding import Mesh, NamedSharding, PartitionSpec

            split = NamedSharding(Mesh(np.array(devices), ("seed",)), PartitionSpec("seed"))
            keys, thetas = jax.device_put(keys, split), jax.device_put(thetas, split)
        runners, metrics = jax.block_until_ready(self._jitted_seeds(keys, thetas))
        return [jax.tree_util.tree_map(functools.partial(_row, i), (runners, metrics)) for i in range(len(seeds))]


def _row(i: int, x: Any) -> Any:
    return x[i]


def make_train(env: Any, env_params: Any, config: PPOConfig) -> Trainer:
    """The ``Trainer`` of a run: ``train(key, theta0) -> (final runner state, metrics per update)``.

    ``env`` has the functional API of ``ris_uav_env.functional``: ``reset(key, params) -> (obs,
    state)``, ``step(key, state, action, params) -> (obs, state, reward, terminated, info)``;
    the flights of ``n_envs`` keys share ``env_params``. A terminated flight restarts at the next
    step from a fresh ``reset`` (its terminal value is 0: the flight has ended, eq. 8's sum
    stops at N). Actions are Gaussian samples clipped to [-1, 1] (SB3 clips to the Box too); the
    log-probability is the unclipped sample's.

    Metrics per update: ``episode_return`` (mean raw return of the flights that ended in the
    rollout, NaN where none did), ``episodes`` (their number), ``loss``, ``approx_kl``.
    """
    import jax
    import jax.numpy as jnp
    import optax

    config.check()
    n_act = action_size(env)
    batch = config.n_envs * config.n_steps
    minibatch = batch // config.n_minibatches

    def schedule(count: Any) -> Any:
        done = count // (config.n_epochs * config.n_minibatches)
        return config.learning_rate * (1.0 - done / config.n_updates)

    optimiser = optax.chain(
        optax.clip_by_global_norm(config.max_grad_norm),
        optax.adam(schedule if config.anneal_lr else config.learning_rate, eps=1e-5),
    )
    reset = jax.vmap(lambda k: env.reset(k, env_params))
    step = jax.vmap(lambda k, s, a: env.step(k, s, a, env_params))
    n_obs = jax.eval_shape(lambda: reset(jax.random.split(jax.random.key(0, impl=PRNG_IMPL), 1)))[0].shape[-1]
    # The optimiser sees one flat vector: one Adam and one norm over it compile to a few
    # kernels, where a pytree of layers compiles to a few per layer.
    _, unravel = flat_layout(
        jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), init_params(0, n_obs, n_act, config))
    )

    def policy(theta: Any, obs: Any) -> tuple[Any, Any]:
        params = unravel(theta)
        return _mlp(params["pi"], obs, jnp.tanh), _mlp(params["vf"], obs, jnp.tanh)[..., 0]

    def observe(moments: Moments, obs: Any) -> Any:
        return _normalise(moments, obs, CLIP_OBS) if config.norm_obs else obs

    def env_step(runner: Runner, draws: tuple[Any, Any, Any]) -> tuple[Runner, tuple[Transition, Any]]:
        noise, step_keys, reset_keys = draws

        # The flights that ended in the last step (all of them before the first) start anew:
        # the reset is traced once, here, and runs only in a step where a flight has ended.
        def restart(_: Any) -> tuple[Any, Any]:
            fresh_obs, fresh_state = reset(reset_keys)

            def pick(a: Any, b: Any) -> Any:
                return jnp.where(runner.done.reshape(runner.done.shape + (1,) * (a.ndim - 1)), a, b)

            return pick(fresh_obs.astype(jnp.float32), runner.obs), jax.tree_util.tree_map(
                pick, fresh_state, runner.env_state
            )

        raw_obs, env_state = jax.lax.cond(jnp.any(runner.done), restart, lambda _: (runner.obs, runner.env_state), None)
        obs_moments = _update_moments(runner.obs_moments, raw_obs) if config.norm_obs else runner.obs_moments
        obs = observe(obs_moments, raw_obs)
        mean, value = policy(runner.params, obs)
        log_std = unravel(runner.params)["log_std"]
        action = mean + jnp.exp(log_std) * noise
        log_prob = _gaussian_log_prob(mean, log_std, action)
        next_obs, env_state, reward, done, _ = step(step_keys, env_state, jnp.clip(action, -1.0, 1.0))
        reward = reward.astype(jnp.float32)
        done = done.astype(jnp.bool_)
        # SB3's VecNormalize: the reward over the std of the discounted return.
        discounted = runner.discounted_return * config.gamma + reward
        return_moments = (
            _update_moments(runner.return_moments, discounted[:, None]) if config.norm_reward else runner.return_moments
        )
        scaled = (
            jnp.clip(reward / jnp.sqrt(return_moments.var[0] + OBS_EPSILON), -CLIP_REWARD, CLIP_REWARD)
            if config.norm_reward
            else reward
        )
        episode_return = runner.episode_return + reward
        transition = Transition(obs, action, log_prob, value, scaled, done)
        runner = runner._replace(
            env_state=env_state,
            obs=next_obs.astype(jnp.float32),
            done=done,
            obs_moments=obs_moments,
            return_moments=return_moments,
            discounted_return=jnp.where(done, 0.0, discounted),
            episode_return=jnp.where(done, 0.0, episode_return),
        )
        return runner, (transition, episode_return)

    def gae(traj: Transition, last_value: Any) -> tuple[Any, Any]:
        def back(carry: tuple[Any, Any], t: Transition) -> tuple[tuple[Any, Any], Any]:
            advantage, next_value = carry
            live = 1.0 - t.done
            delta = t.reward + config.gamma * next_value * live - t.value
            advantage = delta + config.gamma * config.gae_lambda * live * advantage
            return (advantage, t.value), advantage

        _, advantages = jax.lax.scan(back, (jnp.zeros_like(last_value), last_value), traj, reverse=True)
        return advantages, advantages + traj.value

    def loss_fn(theta: Any, mb: tuple[Transition, Any, Any]) -> tuple[Any, Any]:
        traj, advantage, target = mb
        mean, value = policy(theta, traj.obs)
        log_std = unravel(theta)["log_std"]
        log_prob = _gaussian_log_prob(mean, log_std, traj.action)
        log_ratio = log_prob - traj.log_prob
        ratio = jnp.exp(log_ratio)
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
        surrogate = jnp.minimum(
            ratio * advantage, jnp.clip(ratio, 1.0 - config.clip_range, 1.0 + config.clip_range) * advantage
        )
        value_loss = jnp.mean((value - target) ** 2)
        # The Gaussian's entropy, sum over the action of log std + (1 + log 2 pi) / 2.
        entropy = jnp.sum(log_std + 0.5 * (1.0 + jnp.log(2 * jnp.pi)))
        loss = -surrogate.mean() + config.vf_coef * value_loss - config.ent_coef * entropy
        approx_kl = jnp.mean((ratio - 1.0) - log_ratio)
        return loss, approx_kl

    grad_fn = jax.value_and_grad(loss_fn, has_aux=True)

    def update(runner: Runner, key: Any) -> tuple[Runner, dict[str, Any]]:
        # The draws of the rollout and of the epochs, made before the scans (one RNG call each).
        k_noise, k_step, k_reset, k_perm = jax.random.split(key, 4)
        slots = (config.n_steps, config.n_envs)
        draws = (
            jax.random.normal(k_noise, (*slots, n_act)),
            jax.random.split(k_step, slots),
            jax.random.split(k_reset, slots),
        )
        runner, (traj, episode_return) = jax.lax.scan(env_step, runner, draws)
        _, last_value = policy(runner.params, observe(runner.obs_moments, runner.obs))
        advantages, targets = gae(traj, last_value)
        flat = jax.tree_util.tree_map(lambda x: x.reshape((batch, *x.shape[2:])), (traj, advantages, targets))
        # A random order per epoch as the argsort of uniform bits: one sort, where
        # jax.random.permutation's rounds of sorts compile to several times the kernels.
        orders = jnp.argsort(jax.random.bits(k_perm, (config.n_epochs, batch)), axis=-1)

        def minibatch_step(carry: tuple[Any, Any], mb: Any) -> tuple[tuple[Any, Any], Any]:
            theta, opt_state = carry
            (loss, kl), grads = grad_fn(theta, mb)
            updates, opt_state = optimiser.update(grads, opt_state, theta)
            return (optax.apply_updates(theta, updates), opt_state), (loss, kl)

        def epoch(carry: tuple[Any, Any], order: Any) -> tuple[tuple[Any, Any], Any]:
            mbs = jax.tree_util.tree_map(
                lambda x: jnp.take(x, order, axis=0).reshape((config.n_minibatches, minibatch, *x.shape[1:])), flat
            )
            return jax.lax.scan(minibatch_step, carry, mbs)

        (theta, opt_state), (loss, kl) = jax.lax.scan(epoch, (runner.params, runner.opt_state), orders)
        ended = traj.done.sum()
        metrics = {
            "episode_return": jnp.where(
                ended > 0, jnp.sum(episode_return * traj.done) / jnp.maximum(ended, 1), jnp.nan
            ),
            "episodes": ended,
            "loss": loss.mean(),
            "approx_kl": kl[-1].mean(),
        }
        return runner._replace(params=theta, opt_state=opt_state), metrics

    def train(key: Any, theta0: Any) -> tuple[Runner, dict[str, Any]]:
        # Placeholders, all "done": the first step resets every env.
        shapes = jax.eval_shape(reset, jax.random.split(key, config.n_envs))
        obs, env_state = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)
        runner = Runner(
            theta0,
            optimiser.init(theta0),
            env_state,
            obs.astype(jnp.float32),
            jnp.ones((config.n_envs,), jnp.bool_),
            _moments((n_obs,)),
            _moments((1,)),
            jnp.zeros((config.n_envs,), jnp.float32),
            jnp.zeros((config.n_envs,), jnp.float32),
        )
        return jax.lax.scan(update, runner, jax.random.split(key, config.n_updates))

    return Trainer(train, unravel, n_obs, n_act, config)


# ---------------------------------------------------------------------------------------------
# The learned policy in NumPy: what flies the NumPy envs.


def policy_arrays(
    runner: Runner, unravel: Callable[[Any], dict[str, Any]], config: PPOConfig
) -> dict[str, NDArray[Any]]:
    """The arrays of ``policy.npz``: actor weights ``pi_w{i}``/``pi_b{i}``, the log std and the
    observation statistics (mean 0, variance 1 - epsilon where the run did not normalise)."""
    arrays: dict[str, NDArray[Any]] = {}
    params = unravel(runner.params)
    for i, (w, b) in enumerate(params["pi"]):
        arrays[f"pi_w{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"pi_b{i}"] = np.asarray(b, dtype=np.float32)
    arrays["log_std"] = np.asarray(params["log_std"], dtype=np.float32)
    n_obs = arrays["pi_w0"].shape[0]
    if config.norm_obs:
        arrays["obs_mean"] = np.asarray(runner.obs_moments.mean, dtype=np.float32)
        arrays["obs_var"] = np.asarray(runner.obs_moments.var, dtype=np.float32)
    else:
        arrays["obs_mean"] = np.zeros(n_obs, np.float32)
        arrays["obs_var"] = np.full(n_obs, 1.0 - OBS_EPSILON, np.float32)
    arrays["clip_obs"] = np.float32(CLIP_OBS if config.norm_obs else np.inf)
    for name, value in arrays.items():
        if not np.all(np.isfinite(value) | (name == "clip_obs")):
            raise ValueError(f"the trained policy has non-finite {name}: the run diverged; lower learning_rate")
    return arrays


def save_model(
    path: Path,
    runner: Runner,
    unravel: Callable[[Any], dict[str, Any]],
    config: PPOConfig,
    metadata: dict[str, Any],
    spaces: tuple[Any, Any],
) -> Path:
    """The run's policy as the ``model.zip`` of ``ris-uav train``: SB3's PPO ``MlpPolicy`` of
    ``config.hidden`` (tanh, separate actor and critic nets) on ``spaces`` (the NumPy env's
    observation and action ``Box``), holding the actor, log std and critic of ``runner``, and
    the observation statistics (``agents.policy.statistics_record``), written atomically.

    Raises:
        ValueError: one line, when the run diverged (``policy_arrays``).
    """
    import torch
    from stable_baselines3 import PPO

    arrays = policy_arrays(runner, unravel, config)
    params = unravel(runner.params)
    hidden = list(config.hidden)
    model = PPO(
        "MlpPolicy",
        None,
        _init_setup_model=False,
        policy_kwargs={"net_arch": {"pi": hidden, "vf": hidden}, "log_std_init": config.log_std_init},
        device="cpu",
        seed=metadata.get("seed"),
    )
    model.observation_space, model.action_space = spaces
    model.n_envs = config.n_envs
    model._setup_model()
    state: dict[str, Any] = {"log_std": arrays["log_std"]}
    # SB3 names: Linear layers at even indices of the Sequential (a Tanh between), then the head.
    for net, trunk, head in (
        ("pi", "mlp_extractor.policy_net", "action_net"),
        ("vf", "mlp_extractor.value_net", "value_net"),
    ):
        layers = params[net]
        names = [f"{trunk}.{2 * i}" for i in range(len(layers) - 1)] + [head]
        for name, (w, b) in zip(names, layers, strict=True):
            state[f"{name}.weight"] = np.asarray(w, dtype=np.float32).T
            state[f"{name}.bias"] = np.asarray(b, dtype=np.float32)
    model.policy.load_state_dict({k: torch.tensor(np.array(v)) for k, v in state.items()})
    model.num_timesteps = config.steps
    record = (
        statistics_record(
            metadata, arrays["obs_mean"], arrays["obs_var"], float(runner.obs_moments.count), CLIP_OBS, OBS_EPSILON
        )
        if config.norm_obs
        else None
    )
    return save_packed(model, path, None, metadata, record)


class NumpyPolicy:
    """``predict(obs, deterministic=True) -> (action, None)`` (SB3's signature) on raw
    observations, one ``(n_obs,)`` or a batch ``(n, n_obs)``: the clipped Gaussian mean of the
    actor of ``policy.npz`` after the observation normalisation of training. Only deterministic
    actions: the scores of the project fly the mean."""

    def __init__(self, arrays: dict[str, NDArray[Any]], metadata: dict[str, Any]) -> None:
        self.metadata = metadata
        depth = sum(1 for k in arrays if k.startswith("pi_w"))
        self.layers = [(arrays[f"pi_w{i}"], arrays[f"pi_b{i}"]) for i in range(depth)]
        self.observation_shape = (self.layers[0][0].shape[0],)
        self._mean = arrays["obs_mean"]
        self._inv_scale = (1.0 / np.sqrt(arrays["obs_var"].astype(np.float64) + OBS_EPSILON)).astype(np.float32)
        self._clip = np.float32(arrays["clip_obs"])

    def action(self, obs: Any) -> NDArray[np.float32]:
        z = (np.asarray(obs, np.float32) - self._mean) * self._inv_scale
        z = np.minimum(np.maximum(z, -self._clip), self._clip)
        for w, b in self.layers[:-1]:
            z = np.tanh(z @ w + b)
        w, b = self.layers[-1]
        return np.clip(z @ w + b, -1.0, 1.0)

    def predict(
        self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[NDArray[np.float32], None]:
        if not deterministic:
            raise ValueError("a JAX PPO policy flies its mean only: deterministic=True")
        if np.shape(obs)[-1:] != self.observation_shape:
            raise ValueError(
                f"this policy was trained on observations of shape {self.observation_shape}; got {np.shape(obs)}"
            )
        return self.action(obs), None


def load_policy(path: str | Path) -> NumpyPolicy:
    """The policy of a ``policy.npz`` of ``ris-uav train --backend jax`` (no pickle is read).

    Raises:
        ValueError: one line, when ``path`` is no such file.
    """

    path = Path(path)
    try:
        # Each member's size checked before it is read (agents.safe_io), never a pickle.
        arrays = load_npz(path)
    except ValueError as exc:
        raise ValueError(f"not a policy.npz of ris-uav train --backend jax: {exc}") from None
    if str(arrays.get("format", "")) != FORMAT or "pi_w0" not in arrays:
        raise ValueError(f"{path}: not a policy.npz of ris-uav train --backend jax (format {FORMAT})")
    bad = [k for k, v in arrays.items() if v.dtype.kind == "f" and not np.all(np.isfinite(v))]
    if bad:
        raise ValueError(f"{path}: {bad[0]} holds NaN or infinite values, refused")
    return NumpyPolicy(arrays, loads_json(str(arrays["metadata"]), f"{path}: metadata"))


# ---------------------------------------------------------------------------------------------
# ris-uav train --backend jax


def request_cpu_devices(count: int) -> None:
    """One XLA host device per CPU core asked for, ``count`` (an XLA flag read when JAX starts; no
    effect once ``jax`` has run: the devices of ``jax.devices()`` are then those already made)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if count > 1 and "xla_force_host_platform_device_count" not in flags:
        # First: XLA stops reading the flags at a word it does not parse (``limit_threads``' last).
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={count} {flags}".strip()


def limit_threads(threads: int) -> None:
    """XLA's CPU threads before JAX starts (an XLA flag; no effect once ``jax`` has run)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if threads == 1 and "xla_cpu_multi_thread_eigen" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1".strip()


SB3_ONLY = (
    "resume",
    "init_from",
    "init_log_std",
    "hyperparams",
    "eval_freq",
    "checkpoint_freq",
    "checkpoint_minutes",
    "log_seconds",
    "no_progress",
    "verbose",
)
"""The ``ris-uav train`` options of the SB3 backend: a run here is one compiled call, with no step
between which to evaluate, checkpoint, log or resume."""


def check_jax_arguments(args: argparse.Namespace, defaults: dict[str, Any]) -> None:
    """Refuse (one line) the options of ``ris-uav train`` that the JAX backend does not have, where
    they differ from their ``defaults`` (``ris-uav train``'s), and an algorithm other than PPO."""
    if args.algo != "ppo":
        raise ValueError(f"--backend jax trains PPO only; got --algo {args.algo}")
    for name in SB3_ONLY:
        if getattr(args, name) != defaults[name]:
            raise ValueError(f"--{name.replace('_', '-')}: not with --backend jax (SB3 only)")
    if args.eval_episodes < 1:
        raise ValueError(f"--eval-episodes {args.eval_episodes}: must be >= 1")
    if args.threads < 1:
        raise ValueError(f"--threads {args.threads}: must be >= 1")
    if args.cpu_devices < 1:
        raise ValueError(f"--cpu-devices {args.cpu_devices}: must be >= 1")
    if args.seeds is not None:
        if args.seed != defaults["seed"]:
            raise ValueError("--seed and --seeds: give one (--seeds trains several in one program)")
        if len(set(args.seeds)) != len(args.seeds):
            raise ValueError(f"--seeds {' '.join(map(str, args.seeds))}: a seed named twice")


def run(args: argparse.Namespace, defaults: dict[str, Any]) -> int:
    """Train, save ``policy.npz``, score it on ``--eval-episodes`` validation draws in the NumPy env;
    ``defaults`` are ``ris-uav train``'s (the options that differ from them are refused)."""
    check_jax_arguments(args, defaults)
    overrides = parse_env_kwargs(args.params, "--params")
    for option, value in (("--timesteps", args.timesteps), ("--n-envs", args.n_envs)):
        if value is not None and value < 1:
            raise ValueError(f"{option} {value}: must be >= 1")
    if args.timesteps is not None:
        overrides["total_timesteps"] = args.timesteps
    if args.n_envs is not None:
        overrides["n_envs"] = args.n_envs
    config = config_from(overrides)
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    runs = [args.seed] if args.seeds is None else list(args.seeds)
    for seed in runs:
        check_training_seeds(seed, 1)
    seeds = validation_seeds(args.eval_episodes)
    limit_threads(args.threads)
    request_cpu_devices(args.cpu_devices)
    from ris_uav_env import functional

    # The env's own checks (unknown id or kwargs) before any folder is claimed.
    env, env_params = functional.make(args.env, **env_kwargs)
    action_size(env)
    numpy_env = gym.make(args.env, **env_kwargs)
    spaces = (numpy_env.observation_space, numpy_env.action_space)
    numpy_env.close()
    # The model zip is SB3's format (the agents extra): missing, it is said before the run, not after.
    importlib.import_module("stable_baselines3")
    out = args.out if args.out is not None else fresh_run_dir("train")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"{out} already holds a run; choose another --out")
    check_writable(out.parent if not out.exists() else out)

    _, rounded = whole_rounds(
        config.total_timesteps,
        config.n_envs * config.n_steps,
        "rollout",
        f"n_steps x n_envs = {config.n_steps} x {config.n_envs}",
        up=False,
    )
    if rounded is not None:
        print(rounded)
    import jax

    record = provenance(getattr(args, "command_line", None))
    start = time.perf_counter()
    trainer = make_train(env, env_params, config)
    results = [trainer.fit(args.seed)] if args.seeds is None else trainer.fit_seeds(runs)
    wall = time.perf_counter() - start
    program = {"jax": {"version": jax.__version__, "devices": [str(d) for d in jax.devices()]}}
    if args.seeds is not None:
        # Every run's wall time is the one program's: the seeds trained together.
        program["seeds_in_program"] = runs
    for seed, (runner, metrics) in zip(runs, results, strict=True):
        folder = out if args.seeds is None else out / f"seed{seed}"
        metadata = {
            "algo": "ppo",
            "backend": "jax",
            "env_id": args.env,
            "env_kwargs": env_kwargs,
            "seed": seed,
            "num_timesteps": config.steps,
            "config": dataclasses.asdict(config),
        }
        folder.mkdir(parents=True, exist_ok=True)
        write_json(folder / "config.json", metadata)
        policy = load_model(save_model(folder / MODEL_FILE, runner, trainer.unravel, config, metadata, spaces))
        rates = validation_rates(policy, args.env, env_kwargs, seeds)
        returns = np.asarray(metrics["episode_return"])
        write_json(
            folder / "evaluations.json",
            {"seeds": seeds, "timesteps": [config.steps], "wall_time_s": [round(wall, 2)], "average_rate": [rates]},
        )
        write_json(
            folder / "run.json",
            {
                **record,
                **program,
                "num_timesteps": config.steps,
                "wall_time_s": wall,
                "training_episode_return": [None if np.isnan(r) else float(r) for r in returns],
            },
        )
        print(
            f"seed {seed}: trained {config.steps} steps in {wall:.1f} s (compilation included"
            f"{'; the seeds in one program' if args.seeds is not None else ''}); objective on {len(seeds)} "
            f"validation draws {np.mean(rates):.4f}; model: {folder / MODEL_FILE}"
        )
    return 0


def validation_rates(
    policy: Policy | NumpyPolicy, env_id: str, env_kwargs: dict[str, Any], seeds: list[int]
) -> list[float]:
    """The objective of ``policy`` (R-bar in bps/Hz, or the setting's: ``rollout.Flight.score``) on
    each draw ``env.reset(seed=s)`` of the NumPy env ``env_id``."""
    rates = []
    for seed in seeds:
        env = gym.make(env_id, **env_kwargs)
        rates.append(float(fly(policy, env, seed).score))
        env.close()
    return rates
