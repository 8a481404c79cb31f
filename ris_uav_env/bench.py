"""Throughput of the environments against Gymnasium's CartPole, each measured in the same run.

Library functions behind ``ris-uav bench`` (the command, with the SB3 and SCA parts, is
``agents.bench``). Every function takes a registered id, so a new variant is benchmarked by
passing its id:

* ``bench_single``: the single env's steps/s against ``CartPole-v1`` unwrapped;
* ``bench_vector``: the native vector env at each size against Gymnasium's
  ``CartPoleVectorEnv`` and against ``gym.make_vec(..., vectorization_mode="sync")``;
* ``profile_hot_path`` and ``cprofile_flight``: where the vector env's step spends its time.

Environments run with uniform random actions drawn beforehand (a bank of 16 batches, so the
sampler is not timed). Each measurement is repeated, alternating with its reference, and the
best repetition is kept: the machine is shared, and interference only ever slows a run down.
Wall-clock and process CPU time are both recorded.
"""

from __future__ import annotations

import cProfile
import functools
import io
import itertools
import pstats
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

import ris_uav_env  # noqa: F401  (registers the ids)
from ris_uav_env.channel import distances, rate
from ris_uav_env.flight import clip_action
from ris_uav_env.motion import move
from ris_uav_env.vector import RisUavVectorEnv

ACTION_BANK = 16

Timing = dict[str, float]


SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl", "avx512_vnni", "amx_tile")
"""The CPU flags that pick NumPy's, OpenBLAS's and XLA's kernels: what a speed figure depends on."""


def cpu() -> dict[str, Any]:
    """The CPU a measurement ran on: its model name and which of ``SIMD_FLAGS`` it has (from
    ``/proc/cpuinfo``; empty where the system has none)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {"model": None, "simd": []}
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    fields = {key.strip(): value.strip() for key, value in fields.items()}
    flags = set(fields.get("flags", "").split())
    return {"model": fields.get("model name"), "simd": [f for f in SIMD_FLAGS if f in flags]}


def clock() -> tuple[float, float]:
    """Wall-clock and process CPU time, s."""
    return time.perf_counter(), time.process_time()


def since(start: tuple[float, float]) -> Timing:
    """Wall-clock and CPU seconds since ``start`` (a ``clock()``)."""
    wall, cpu = clock()
    return {"wall_s": wall - start[0], "cpu_s": cpu - start[1]}


def steps_rate(steps: int, timing: Timing) -> dict[str, float]:
    """``timing`` with the steps per wall-clock and per CPU second."""
    return {
        "env_steps": steps,
        **timing,
        "steps_per_s": steps / timing["wall_s"],
        "steps_per_cpu_s": steps / max(timing["cpu_s"], 1e-9),
    }


def best(runs: list[dict[str, float]]) -> dict[str, float]:
    return max(runs, key=lambda r: r["steps_per_s"])


def alternate(measures: dict[str, Callable[[], dict[str, float]]], repeats: int) -> dict[str, dict[str, float]]:
    """Each measurement ``repeats`` times, interleaved, the best repetition of each kept."""
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in measures}
    for _ in range(repeats):
        for name, measure in measures.items():
            runs[name].append(measure())
    return {name: {**best(r), "repeats": len(r)} for name, r in runs.items()}


# ---------------------------------------------------------------- single env
def _single_steps(env: Any, actions: list[Any], steps: int) -> Timing:
    env.reset(seed=0)
    start = clock()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i % len(actions)])
        if terminated or truncated:
            env.reset()
    return since(start)


def bench_single(settings: dict[str, Any], env_id: str = "RisUav-v0") -> dict[str, Any]:
    """Steps/s of ``env_id`` (unwrapped, with ``settings["env_kwargs"]``) and of CartPole-v1,
    each measurement taking about ``settings["seconds"]``, best of ``settings["repeats"]``."""
    ours = gym.make(env_id, **settings.get("env_kwargs", {})).unwrapped
    cartpole = gym.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(0)
    ours_actions = list(rng.uniform(-1, 1, (ACTION_BANK, *ours.action_space.shape)).astype(np.float32))
    cartpole_actions = rng.integers(0, 2, ACTION_BANK).tolist()
    # Size the run from a short probe so that one measurement takes about --seconds.
    probe = 2000
    per_step = _single_steps(ours, ours_actions, probe)["wall_s"] / probe
    steps = max(probe, int(settings["seconds"] / per_step))
    results = alternate(
        {
            env_id: lambda: steps_rate(steps, _single_steps(ours, ours_actions, steps)),
            "CartPole-v1": lambda: steps_rate(steps, _single_steps(cartpole, cartpole_actions, steps)),
        },
        settings["repeats"],
    )
    return {
        "results": results,
        "env_id": env_id,
        "ratio_vs_cartpole": results[env_id]["steps_per_s"] / results["CartPole-v1"]["steps_per_s"],
        "target_ratio": 0.5,
    }


# ---------------------------------------------------------------- vector env
def _vector_calls(env: Any, actions: Any, calls: int) -> Timing:
    start = clock()
    for i in range(calls):
        env.step(actions[i % len(actions)])
    return since(start)


def _native_flights(env: Any, actions: Any, seconds: float) -> tuple[int, Timing]:
    """Whole flights (N steps and the autoreset step) until ``seconds`` have passed."""
    per_flight = env.scenario.N + 1
    calls = 0
    start = clock()
    while True:
        for i in range(per_flight):
            env.step(actions[i % len(actions)])
        calls += per_flight
        timing = since(start)
        if timing["wall_s"] >= seconds:
            return calls, timing


def bench_vector(settings: dict[str, Any], env_id: str = "RisUav-v0") -> dict[str, Any]:
    """Env-steps/s of the native vector env of ``env_id`` at each of ``settings["sizes"]``,
    against ``CartPoleVectorEnv`` and ``SyncVectorEnv`` of the single env."""
    env_kwargs = settings.get("env_kwargs", {})

    rows = []
    for K in settings["sizes"]:
        rng = np.random.default_rng(K)
        native = gym.make_vec(env_id, num_envs=K, **env_kwargs)
        actions = rng.uniform(-1, 1, (ACTION_BANK, *native.action_space.shape)).astype(np.float32)
        cartpole_actions = rng.integers(0, 2, (ACTION_BANK, K))
        native.reset(seed=0)
        # One whole flight first: the pooled position buffers then exist and are paged in.
        _vector_calls(native, actions, native.scenario.N + 1)
        cartpole = CartPoleVectorEnv(num_envs=K)
        cartpole.reset(seed=0)
        _vector_calls(cartpole, cartpole_actions, native.scenario.N + 1)

        native_runs, cartpole_runs = [], []
        for _ in range(settings["repeats"]):
            calls, timing = _native_flights(native, actions, settings["seconds"])
            native_runs.append(steps_rate(calls * K, timing))
            # As many calls as the native run just made.
            cartpole_runs.append(steps_rate(calls * K, _vector_calls(cartpole, cartpole_actions, calls)))
        results = {"native": best(native_runs), "CartPoleVectorEnv": best(cartpole_runs)}
        sync = gym.make_vec(env_id, num_envs=K, vectorization_mode="sync", **env_kwargs)
        sync.reset(seed=0)
        start = clock()
        _vector_calls(sync, actions, 2)
        per_call = since(start)["wall_s"] / 2
        sync_calls = max(2, int(settings["seconds"] / per_call))
        results["sync"] = steps_rate(sync_calls * K, _vector_calls(sync, actions, sync_calls))
        sync.close()
        rows.append(
            {
                "num_envs": K,
                "results": results,
                "ratio_vs_cartpole_vector": results["native"]["steps_per_s"]
                / results["CartPoleVectorEnv"]["steps_per_s"],
                "cpu_ratio_vs_cartpole_vector": results["native"]["steps_per_cpu_s"]
                / results["CartPoleVectorEnv"]["steps_per_cpu_s"],
                "speedup_vs_sync": results["native"]["steps_per_s"] / results["sync"]["steps_per_s"],
            }
        )
        print(
            f"vector K={K}: native {results['native']['steps_per_s'] / 1e6:.2f} M/s, "
            f"CartPoleVectorEnv {results['CartPoleVectorEnv']['steps_per_s'] / 1e6:.2f} M/s, "
            f"sync {results['sync']['steps_per_s'] / 1e6:.3f} M/s",
            flush=True,
        )
    return {
        "env_id": env_id,
        "rows": rows,
        "targets": {"steps_per_s_at_8192": 5e6, "ratio_vs_cartpole_vector_at_1024": 1.0},
    }


# ------------------------------------------------------------------- profile
def _hot_path_parts(env: Any, actions: Any) -> dict[str, Callable[[], Any]]:
    """The calls of one vector env step, on the env's current state (lockstep envs)."""
    sc = env.scenario
    K = env.num_envs
    a, _ = clip_action(actions, batch_shape=(K,))
    x, y = env._x, env._y
    d_UG, d_UR = distances(sc, x, y)
    _, snr_of = env._serve(sc, None, 1)
    snr = snr_of(x, y, d_UG, d_UR, 1)
    k = sc.N - env._n
    x_F, y_F = sc.q_F
    return {
        "clip_action": lambda: clip_action(actions, batch_shape=(K,)),
        "distances": lambda: distances(sc, x, y),
        "snr": lambda: snr_of(x, y, d_UG, d_UR, 1),
        "rate": lambda: rate(snr),
        "move": lambda: move(x, y, a[:, 0], a[:, 1], sc.D, x_F, y_F, k * sc.D),
        "observation": lambda: env._obs(k),
    }


def profile_hot_path(sizes: list[int], seconds: float) -> dict[str, Any]:
    """Per-call cost of each part of ``RisUavVectorEnv.step`` (``RisUav-v0``) and of a reset,
    in microseconds, at the state after a few random steps, in the order ``step`` calls them."""
    rows = []
    for K in sizes:
        env = RisUavVectorEnv(num_envs=K)
        env.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-1, 1, (ACTION_BANK, K, 2)).astype(np.float32)
        # A whole flight, then 10 steps: pooled buffers paged in, early-flight state (no projection).
        for i in range(env.scenario.N + 11):
            env.step(actions[i % ACTION_BANK])
        parts = _hot_path_parts(env, actions[0])
        row: dict[str, Any] = {"num_envs": K, "us_per_call": {}}
        for name, part in parts.items():
            part()
            calls = 0
            start = clock()
            while True:
                part()
                calls += 1
                timing = since(start)
                if timing["wall_s"] >= seconds / 10 and calls >= 20:
                    break
            row["us_per_call"][name] = 1e6 * timing["cpu_s"] / calls
        start = clock()
        env.reset()
        row["reset_ms"] = 1e3 * since(start)["cpu_s"]
        row["reset_us_per_step"] = 1e3 * row["reset_ms"] / env.scenario.N
        # The steps of one flight without its last: no reset inside, projections near the end.
        calls = env.scenario.N - 1
        start = clock()
        for i in range(calls):
            env.step(actions[i % ACTION_BANK])
        row["step_us"] = 1e6 * since(start)["cpu_s"] / calls
        rows.append(row)
    return {"rows": rows, "clock": "process CPU time"}


def cprofile_flight(num_envs: int) -> str:
    """cProfile of ``RisUavVectorEnv`` over two flights (with their autoresets), by own time."""
    env = RisUavVectorEnv(num_envs=num_envs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (ACTION_BANK, num_envs, 2)).astype(np.float32)
    calls = 2 * (env.scenario.N + 1)
    for i in range(env.scenario.N + 1):
        env.step(actions[i % ACTION_BANK])
    profiler = cProfile.Profile()
    profiler.enable()
    for i in range(calls):
        env.step(actions[i % ACTION_BANK])
    profiler.disable()
    out = io.StringIO()
    out.write(f"RisUavVectorEnv(num_envs={num_envs}), {calls} step calls (two flights with their autoresets)\n")
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(20)
    return out.getvalue()


# ------------------------------------------------------------- functional
FUNCTIONAL_SETUPS: dict[str, dict[str, Any]] = {"paper": {"T": 740.0}, "1-bit": {"T": 740.0, "phase_bits": 1}}
"""The settings of ``bench_functional``: ``RisUav-v0`` keyword arguments (the paper's, and a
1-bit RIS with the exact discrete optimum)."""


def bench_functional(settings: dict[str, Any], setups: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Env-steps/s of the functional JAX env (``ris_uav_env.functional``) of ``RisUav-v0`` with
    each of ``setups`` (default ``FUNCTIONAL_SETUPS``) at each of ``settings["functional_sizes"]``,
    beside the NumPy vector env and CartPoleVectorEnv in the same run.

    Every method flies whole flights: K envs, N steps and one reset (the NumPy env's autoreset
    call), counted as K (N + 1) env-steps, as ``bench_vector`` counts them:

    * ``numpy``: ``gym.make_vec`` (``RisUavVectorEnv``), N + 1 ``step`` calls;
    * ``CartPoleVectorEnv``: as many calls;
    * ``jit(vmap(step))``: a Python loop of N jitted, vmapped ``step`` calls and one ``reset``,
      the state staying in JAX arrays;
    * ``lax.scan``: one jitted call of ``reset`` and a ``lax.scan`` of ``step`` over the N slots.

    Actions come from a bank of 16 batches drawn beforehand, uniform on [-1, 1]^2 (a (16, K, 2)
    array), indexed by the slot in the NumPy and the ``jit(vmap(step))`` loops; inside the
    ``lax.scan`` each env's action starts at the bank's first batch and turns by its own angle
    (from the second) every slot, so that no slot-indexed read enters the scanned step.
    Compilation is timed apart (``compile_s``) and excluded from the rates; each rate is the best
    of ``settings["repeats"]``, wall-clock (CPU time in the record).
    Returns one row per setup and size; ``jax`` is imported here only.
    """
    import jax

    setups = FUNCTIONAL_SETUPS if setups is None else setups
    rows = []
    for name, env_kwargs in setups.items():
        for K in settings["functional_sizes"]:
            row = _functional_row(env_kwargs, K, settings["repeats"])
            rows.append({"setup": name, **row})
            r = row["results"]
            print(
                f"functional {name} K={K}: numpy {r['numpy']['steps_per_s'] / 1e6:.2f} M/s, "
                f"jit(vmap(step)) {r['jit(vmap(step))']['steps_per_s'] / 1e6:.2f} M/s, "
                f"lax.scan {r['lax.scan']['steps_per_s'] / 1e6:.2f} M/s, "
                f"CartPoleVectorEnv {r['CartPoleVectorEnv']['steps_per_s'] / 1e6:.2f} M/s",
                flush=True,
            )
    return {
        "rows": rows,
        "device": str(jax.devices()[0]),
        "jax": jax.__version__,
        "devices": jax.device_count(),
        "targets": {"paper_vs_numpy_at_8192": 6.0, "1-bit_vs_numpy_at_8192": 3.0},
    }


def _functional_row(env_kwargs: dict[str, Any], K: int, repeats: int) -> dict[str, Any]:
    """``bench_functional``'s four measurements of ``RisUav-v0`` with ``env_kwargs`` at K envs."""
    import jax
    import jax.numpy as jnp

    from ris_uav_env.functional import make

    env, params = make("RisUav-v0", **env_kwargs)
    N = env.base.N
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))

    def episode(keys: Any, bank: Any) -> Any:
        _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
        # Each env's action turns by its own angle every slot, from the bank's first batch (the
        # second gives the angles): indexing the bank by the slot inside the scan, as the loops
        # above do, costs XLA's CPU backend a large share of the step (a dynamic slice fused
        # into the step's elementwise loop keeps that loop from vectorising).
        start = bank[0, :, 0] + 1j * bank[0, :, 1]
        turn = jnp.exp(1j * jnp.pi * bank[1, :, 0])

        def body(carry: Any, _: Any) -> Any:
            state, total, a = carry
            action = jnp.stack([a.real, a.imag], axis=-1)
            _, state, reward, _, _ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(keys, state, action, params)
            return (state, total + reward, a * turn), None

        (_, total, _), _ = jax.lax.scan(body, (state, jnp.zeros(keys.shape[0]), start), None, length=N)
        return total

    scan = jax.jit(episode)
    rng = np.random.default_rng(K)
    actions = rng.uniform(-1, 1, (ACTION_BANK, K, 2)).astype(np.float32)
    bank = jnp.asarray(actions)
    keys = jax.random.split(jax.random.PRNGKey(0), K)
    start = clock()
    _, state = reset(keys, params)
    jax.block_until_ready(step(keys, state, bank[0], params))
    compile_step = since(start)["wall_s"]
    start = clock()
    jax.block_until_ready(scan(keys, bank))
    compile_scan = since(start)["wall_s"]

    def loop() -> dict[str, float]:
        start = clock()
        _, state = reset(keys, params)
        for i in range(N):
            _, state, reward, _, _ = step(keys, state, bank[i % ACTION_BANK], params)
        jax.block_until_ready(reward)
        return steps_rate(K * (N + 1), since(start))

    def scanned(keys: Any = keys, bank: Any = bank) -> dict[str, float]:
        start = clock()
        jax.block_until_ready(scan(keys, bank))
        return steps_rate(K * (N + 1), since(start))

    # The same jitted flight with its K envs split over every JAX device (the CPU's cores, where
    # the command asked XLA for one host device per core): XLA runs one device's program on one
    # thread, so a single device leaves the other cores idle.
    devices = jax.devices()
    sharded: dict[str, Callable[[], dict[str, float]]] = {}
    compile_sharded = None
    if len(devices) > 1 and K % len(devices) == 0:
        from jax.sharding import Mesh, NamedSharding, PartitionSpec

        mesh = Mesh(np.array(devices), ("batch",))
        split_keys = jax.device_put(keys, NamedSharding(mesh, PartitionSpec("batch")))
        split_bank = jax.device_put(bank, NamedSharding(mesh, PartitionSpec(None, "batch")))
        start = clock()
        jax.block_until_ready(scan(split_keys, split_bank))
        compile_sharded = since(start)["wall_s"]
        sharded[SHARDED.format(len(devices))] = lambda: scanned(split_keys, split_bank)

    native = gym.make_vec("RisUav-v0", num_envs=K, **env_kwargs)
    native.reset(seed=0)
    _vector_calls(native, actions, N + 1)  # the pooled buffers paged in
    cartpole = CartPoleVectorEnv(num_envs=K)
    cartpole.reset(seed=0)
    cartpole_actions = rng.integers(0, 2, (ACTION_BANK, K))
    results = alternate(
        {
            "numpy": lambda: steps_rate(K * (N + 1), _vector_calls(native, actions, N + 1)),
            "CartPoleVectorEnv": lambda: steps_rate(K * (N + 1), _vector_calls(cartpole, cartpole_actions, N + 1)),
            "jit(vmap(step))": loop,
            "lax.scan": scanned,
            **sharded,
        },
        repeats,
    )
    numpy_rate = results["numpy"]["steps_per_s"]
    row = {
        "env_kwargs": env_kwargs,
        "num_envs": K,
        "N": N,
        "devices": len(devices),
        "results": results,
        "compile_s": {"jit(vmap(step))": compile_step, "lax.scan": compile_scan},
        "step_vs_numpy": results["jit(vmap(step))"]["steps_per_s"] / numpy_rate,
        "scan_vs_numpy": results["lax.scan"]["steps_per_s"] / numpy_rate,
        "scan_vs_cartpole_vector": results["lax.scan"]["steps_per_s"] / results["CartPoleVectorEnv"]["steps_per_s"],
    }
    for name in sharded:
        row["compile_s"][name] = compile_sharded
        row["sharded_scan_vs_numpy"] = results[name]["steps_per_s"] / numpy_rate
    return row


SHARDED = "lax.scan, {} devices"
"""The name of the ``lax.scan`` measurement with the batch split over that many JAX devices."""


# -------------------------------------------------------------- phase models
PHASE_MODEL_SETUPS: dict[str, dict[str, Any]] = {
    "optimal (eq. 12)": {},
    "1-bit": {"phase_bits": 1},
    "CSI eps = 0.1": {"csi_error": 0.1},
    "practical": {"phase_mode": "practical"},
    "2-bit practical": {"phase_mode": "practical", "phase_bits": 2},
}
"""The phase models whose cost per step ``bench_phase_models`` measures (env kwargs of ``RisUav-v0``)."""


def _single_step(env: Any, actions: Any, counter: Any) -> None:
    _, _, terminated, truncated, _ = env.step(actions[next(counter) % ACTION_BANK])
    if terminated or truncated:
        env.reset()


def _vector_step(env: Any, actions: Any, counter: Any) -> None:
    env.step(actions[next(counter) % ACTION_BANK])


def _timed_steps(step: Callable[[], Any], seconds: float) -> tuple[int, Timing]:
    """Calls of ``step`` until ``seconds`` have passed."""
    calls = 0
    start = clock()
    while True:
        step()
        calls += 1
        timing = since(start)
        if timing["wall_s"] >= seconds:
            return calls, timing


def _functional_stepper(kwargs: dict[str, Any], T: float, num_envs: int) -> tuple[Callable[[], Any], float] | None:
    """One call of the functional env's ``jit(vmap(step))`` of ``RisUav-v0`` with ``kwargs`` at
    ``num_envs`` flights (JAX's default float, the state carried from call to call, waited for),
    and the seconds its compilation took; None without JAX."""
    try:
        import jax
        import jax.numpy as jnp

        from ris_uav_env.functional import make
    except ImportError:
        return None
    env, params = make("RisUav-v0", T=T, **kwargs)
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    _, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    bank = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (ACTION_BANK, num_envs, 2)).astype(np.float32))
    carried = {"state": state, "i": 0}

    def call() -> None:
        # A flight past its last slot keeps flying (``FunctionalRisUav.step``) at the same cost: no resets.
        _, carried["state"], reward, _, _ = step(keys, carried["state"], bank[carried["i"] % ACTION_BANK], params)
        carried["i"] += 1
        jax.block_until_ready(reward)

    start = clock()
    call()
    return call, since(start)["wall_s"]


def bench_phase_models(
    settings: dict[str, Any], setups: dict[str, dict[str, Any]] | None = None, num_envs: int = 64
) -> dict[str, Any]:
    """Cost of a step of ``RisUav-v0`` under each phase model of ``setups`` (default
    ``PHASE_MODEL_SETUPS``): the single env's steps/s and the native vector env's env-steps/s at
    ``num_envs``, each measurement about ``settings["seconds"]``, best of ``settings["repeats"]``.
    The episodes run on (autoreset), so resets are included at their share of a flight. With
    ``settings["phase_models_functional"]`` and JAX installed, also the functional env's
    ``jit(vmap(step))`` at ``num_envs`` (``functional``: env-steps/s, no resets; its compilation
    timed apart in ``functional_compile_s``)."""

    rows = []
    T = settings.get("T", 740.0)
    for name, kwargs in (PHASE_MODEL_SETUPS if setups is None else setups).items():
        rng = np.random.default_rng(0)
        single = gym.make("RisUav-v0", T=T, **kwargs).unwrapped
        vector = gym.make_vec("RisUav-v0", num_envs=num_envs, T=T, **kwargs)
        actions = rng.uniform(-1, 1, (ACTION_BANK, 2)).astype(np.float32)
        batches = rng.uniform(-1, 1, (ACTION_BANK, num_envs, 2)).astype(np.float32)
        single.reset(seed=0)
        vector.reset(seed=0)
        counter = itertools.count()
        single_step = functools.partial(_single_step, single, actions, counter)
        vector_step = functools.partial(_vector_step, vector, batches, counter)
        functional = _functional_stepper(kwargs, T, num_envs) if settings.get("phase_models_functional") else None
        runs: dict[str, list[dict[str, float]]] = {"single": [], "vector": []}
        if functional is not None:
            runs["functional"] = []
        for _ in range(settings["repeats"]):
            calls, timing = _timed_steps(single_step, settings["seconds"])
            runs["single"].append(steps_rate(calls, timing))
            calls, timing = _timed_steps(vector_step, settings["seconds"])
            runs["vector"].append(steps_rate(calls * num_envs, timing))
            if functional is not None:
                calls, timing = _timed_steps(functional[0], settings["seconds"])
                runs["functional"].append(steps_rate(calls * num_envs, timing))
        results = {key: best(value) for key, value in runs.items()}
        vector.close()
        rows.append(
            {
                "setup": name,
                "env_kwargs": kwargs,
                "phase_mode": single.phase_mode,
                "results": results,
                "single_us_per_step": 1e6 / results["single"]["steps_per_s"],
                "vector_us_per_call": 1e6 * num_envs / results["vector"]["steps_per_s"],
            }
        )
        if functional is not None:
            rows[-1]["functional_us_per_call"] = 1e6 * num_envs / results["functional"]["steps_per_s"]
            rows[-1]["functional_compile_s"] = functional[1]
        print(f"phase model {name}: single {rows[-1]['single_us_per_step']:.1f} us/step", flush=True)
    return {"num_envs": num_envs, "T": T, "rows": rows}
