"""``ris-uav bench`` (or ``python -m ris_uav_env.bench``): throughput benchmarks, each against
its reference measured in the same run.

* single env: ``RisUavEnv`` steps/s against ``CartPole-v1`` unwrapped;
* vector env: ``RisUavVectorEnv`` at each ``--sizes`` against Gymnasium's
  ``CartPoleVectorEnv`` and against ``gym.make_vec(..., vectorization_mode="sync")``;
* SB3 PPO (``agents/hyperparams/ppo.yml``) through the adapter against ``make_vec_env``
  (DummyVecEnv) at the same ``n_envs``;
* SCA (``baselines.sca.solve``) wall time against N, when ``baselines`` is importable;
* a profile of the vector env's hot path (per-call cost of each physics function).

Environments run the paper's scenario (T = 740 s, N = 740 slots) with uniform random
actions drawn beforehand (a bank of 16 batches, so the sampler is not timed). Each
measurement is repeated ``--repeats`` times, alternating with its reference, and the best
repetition is kept: the machine is shared, and interference only ever slows a run down.
Wall-clock and process CPU time are both recorded. Writes ``bench.json``, ``bench.md`` and
``bench_profile.txt`` (a cProfile of two flights at the largest size) under ``--out``;
``bench_quick.*`` with ``--quick``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

VECTOR_SIZES = (1, 64, 1024, 8192)
PPO_N_ENVS = (8, 64, 256)
SCA_N = (100, 300, 740)
ACTION_BANK = 16

Timing = dict[str, float]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="CI smoke: small sizes and budgets, writes bench_quick.*")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    parser.add_argument("--sizes", type=int, nargs="+", help=f"vector env sizes (default {VECTOR_SIZES})")
    parser.add_argument("--seconds", type=float, help="time budget of one measurement, s (default 1.0; quick 0.1)")
    parser.add_argument("--repeats", type=int, help="repetitions, best kept (default 3; quick 1)")
    parser.add_argument("--ppo-n-envs", type=int, nargs="*", help=f"PPO n_envs (default {PPO_N_ENVS}; none to skip)")
    parser.add_argument("--ppo-rollouts", type=int, help="PPO rollouts per measurement (default 2; quick 1)")
    parser.add_argument("--sca-N", type=int, nargs="*", help=f"SCA slot counts (default {SCA_N}; none to skip)")


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    quick = bool(args.quick)
    settings = {
        "quick": quick,
        "sizes": args.sizes or ([1, 64, 1024] if quick else list(VECTOR_SIZES)),
        "seconds": args.seconds if args.seconds is not None else (0.1 if quick else 1.0),
        "repeats": args.repeats if args.repeats is not None else (1 if quick else 3),
        "ppo_n_envs": args.ppo_n_envs if args.ppo_n_envs is not None else ([8] if quick else list(PPO_N_ENVS)),
        "ppo_rollouts": args.ppo_rollouts if args.ppo_rollouts is not None else 1 if quick else 2,
        "sca_N": args.sca_N if args.sca_N is not None else ([100] if quick else list(SCA_N)),
        "T": 740.0,
    }
    for name in ("sizes", "ppo_n_envs", "sca_N"):
        if any(v < 1 for v in settings[name]):
            raise ValueError(f"--{name.replace('_', '-')}: values must be >= 1, got {settings[name]}")
    if settings["seconds"] <= 0 or settings["repeats"] < 1 or settings["ppo_rollouts"] < 1:
        raise ValueError("--seconds must be > 0, --repeats and --ppo-rollouts >= 1")
    return settings


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> Timing:
    wall, cpu = _clock()
    return {"wall_s": wall - start[0], "cpu_s": cpu - start[1]}


def _rate(steps: int, timing: Timing) -> dict[str, float]:
    return {
        "env_steps": steps,
        **timing,
        "steps_per_s": steps / timing["wall_s"],
        "steps_per_cpu_s": steps / max(timing["cpu_s"], 1e-9),
    }


def _best(runs: list[dict[str, float]]) -> dict[str, float]:
    return max(runs, key=lambda r: r["steps_per_s"])


def _alternate(measures: dict[str, Callable[[], dict[str, float]]], repeats: int) -> dict[str, dict[str, float]]:
    """Each measurement ``repeats`` times, interleaved, the best repetition of each kept."""
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in measures}
    for _ in range(repeats):
        for name, measure in measures.items():
            runs[name].append(measure())
    return {name: {**_best(r), "repeats": len(r)} for name, r in runs.items()}


# ---------------------------------------------------------------- single env
def _single_steps(env: Any, actions: list[Any], steps: int) -> Timing:
    env.reset(seed=0)
    start = _clock()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i % len(actions)])
        if terminated or truncated:
            env.reset()
    return _since(start)


def bench_single(settings: dict[str, Any]) -> dict[str, Any]:
    import gymnasium as gym
    import numpy as np

    from ris_uav_env.env import RisUavEnv

    ours = RisUavEnv(T=settings["T"])
    cartpole = gym.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(0)
    ours_actions = list(rng.uniform(-1, 1, (ACTION_BANK, 2)).astype(np.float32))
    cartpole_actions = rng.integers(0, 2, ACTION_BANK).tolist()
    # Size the run from a short probe so that one measurement takes about --seconds.
    probe = 2000
    per_step = _single_steps(ours, ours_actions, probe)["wall_s"] / probe
    steps = max(probe, int(settings["seconds"] / per_step))
    results = _alternate(
        {
            "RisUav-v0": lambda: _rate(steps, _single_steps(ours, ours_actions, steps)),
            "CartPole-v1": lambda: _rate(steps, _single_steps(cartpole, cartpole_actions, steps)),
        },
        settings["repeats"],
    )
    return {
        "results": results,
        "ratio_vs_cartpole": results["RisUav-v0"]["steps_per_s"] / results["CartPole-v1"]["steps_per_s"],
        "target_ratio": 0.5,
    }


# ---------------------------------------------------------------- vector env
def _vector_calls(env: Any, actions: Any, calls: int) -> Timing:
    start = _clock()
    for i in range(calls):
        env.step(actions[i % len(actions)])
    return _since(start)


def _native_flights(env: Any, actions: Any, seconds: float) -> tuple[int, Timing]:
    """Whole flights (N steps and the autoreset step) until ``seconds`` have passed."""
    per_flight = env.scenario.N + 1
    calls = 0
    start = _clock()
    while True:
        for i in range(per_flight):
            env.step(actions[i % len(actions)])
        calls += per_flight
        timing = _since(start)
        if timing["wall_s"] >= seconds:
            return calls, timing


def bench_vector(settings: dict[str, Any]) -> dict[str, Any]:
    import gymnasium as gym
    import numpy as np
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    from ris_uav_env.vector import RisUavVectorEnv

    rows = []
    for K in settings["sizes"]:
        rng = np.random.default_rng(K)
        actions = rng.uniform(-1, 1, (ACTION_BANK, K, 2)).astype(np.float32)
        cartpole_actions = rng.integers(0, 2, (ACTION_BANK, K))
        native = RisUavVectorEnv(num_envs=K, T=settings["T"])
        native.reset(seed=0)
        # One whole flight first: the pooled position buffers then exist and are paged in.
        _vector_calls(native, actions, native.scenario.N + 1)
        cartpole = CartPoleVectorEnv(num_envs=K)
        cartpole.reset(seed=0)
        _vector_calls(cartpole, cartpole_actions, native.scenario.N + 1)

        native_runs, cartpole_runs = [], []
        for _ in range(settings["repeats"]):
            calls, timing = _native_flights(native, actions, settings["seconds"])
            native_runs.append(_rate(calls * K, timing))
            # As many calls as the native run just made.
            cartpole_runs.append(_rate(calls * K, _vector_calls(cartpole, cartpole_actions, calls)))
        results = {"native": _best(native_runs), "CartPoleVectorEnv": _best(cartpole_runs)}
        sync = gym.make_vec("RisUav-v0", num_envs=K, vectorization_mode="sync", T=settings["T"])
        sync.reset(seed=0)
        start = _clock()
        _vector_calls(sync, actions, 2)
        per_call = _since(start)["wall_s"] / 2
        sync_calls = max(2, int(settings["seconds"] / per_call))
        results["sync"] = _rate(sync_calls * K, _vector_calls(sync, actions, sync_calls))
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
    return {"rows": rows, "targets": {"steps_per_s_at_8192": 5e6, "ratio_vs_cartpole_vector_at_1024": 0.5}}


# ----------------------------------------------------------------------- PPO
def _ppo_run(route: str, n_envs: int, settings: dict[str, Any]) -> dict[str, float]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.hyperparams import load_hyperparams, split
    from agents.sb3_adapter import make_sb3_vec_env

    run_keys, algo_kwargs = split(load_hyperparams("ppo", "RisUav-v0"))
    # The yml's rollout size (n_envs * n_steps) is kept whatever n_envs.
    rollout = run_keys["n_envs"] * algo_kwargs["n_steps"]
    if settings["quick"]:
        rollout = 64 * n_envs
        algo_kwargs["batch_size"] = min(algo_kwargs["batch_size"], rollout)
    algo_kwargs["n_steps"] = max(1, rollout // n_envs)
    env_kwargs = {"T": settings["T"]}
    if route == "adapter":
        venv = make_sb3_vec_env(num_envs=n_envs, seed=0, **env_kwargs)
    else:
        venv = make_vec_env("RisUav-v0", n_envs=n_envs, seed=0, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)
    normalize = run_keys.get("normalize")
    if normalize is not None and normalize is not False:
        venv = VecNormalize(venv, **normalize)
    torch.set_num_threads(1)
    model = PPO(run_keys["policy"], venv, seed=0, device="cpu", verbose=0, **algo_kwargs)

    class RolloutTimer(BaseCallback):
        """Time spent collecting rollouts (env plus policy forward), the rest being training."""

        def __init__(self) -> None:
            super().__init__()
            self.seconds = 0.0
            self._began = 0.0

        def _on_rollout_start(self) -> None:
            self._began = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.seconds += time.perf_counter() - self._began

        def _on_step(self) -> bool:
            return True

    timer = RolloutTimer()
    total = settings["ppo_rollouts"] * algo_kwargs["n_steps"] * n_envs
    start = _clock()
    model.learn(total_timesteps=total, callback=timer)
    timing = _since(start)
    venv.close()
    steps = int(model.num_timesteps)
    return {
        **_rate(steps, timing),
        "rollout_s": timer.seconds,
        "rollout_steps_per_s": steps / timer.seconds,
        "n_steps": algo_kwargs["n_steps"],
        "batch_size": algo_kwargs["batch_size"],
        "n_epochs": algo_kwargs.get("n_epochs", 10),
    }


def bench_ppo(settings: dict[str, Any]) -> dict[str, Any]:
    # Torch's first calls (thread pool, kernels) are slow: a discarded run warms them up.
    _ppo_run("dummy", settings["ppo_n_envs"][0], {**settings, "quick": True, "ppo_rollouts": 1})
    rows = []
    for n_envs in settings["ppo_n_envs"]:
        results = _alternate(
            {
                "adapter": lambda n=n_envs: _ppo_run("adapter", n, settings),
                "DummyVecEnv": lambda n=n_envs: _ppo_run("dummy", n, settings),
            },
            min(settings["repeats"], 2),
        )
        rows.append(
            {
                "n_envs": n_envs,
                "results": results,
                "speedup": results["adapter"]["steps_per_s"] / results["DummyVecEnv"]["steps_per_s"],
                "rollout_speedup": results["adapter"]["rollout_steps_per_s"]
                / results["DummyVecEnv"]["rollout_steps_per_s"],
            }
        )
        print(f"PPO n_envs={n_envs}: adapter / DummyVecEnv = {rows[-1]['speedup']:.2f}x", flush=True)
    return {"rows": rows, "target_speedup": 1.5}


# ----------------------------------------------------------------------- SCA
def bench_sca(settings: dict[str, Any]) -> dict[str, Any]:
    try:
        from baselines import sca
    except ImportError as exc:
        return {"skipped": f"baselines.sca not importable ({exc})"}
    from ris_uav_env.channel import draw_flight
    from ris_uav_env.scenario import Scenario

    rows = []
    for N in settings["sca_N"]:
        sc = Scenario(T=N * Scenario().delta_t)
        channel, _ = draw_flight(sc, 0)
        start = _clock()
        result = sca.solve(sc, channel)
        timing = _since(start)
        rows.append(
            {
                "N": N,
                **timing,
                "iterations": sum(run.iterations for run in result.runs),
                "status": result.status,
                "average_rate": result.average_rate,
            }
        )
        print(f"SCA N={N}: {timing['wall_s']:.2f} s", flush=True)
    return {"rows": rows, "seed": 0}


# ------------------------------------------------------------------- profile
def _hot_path_parts(env: Any, actions: Any) -> dict[str, Callable[[], Any]]:
    """The calls of one ``RisUavVectorEnv.step`` (optimal phases), on the env's current state."""
    from ris_uav_env.channel import distances, rate, snr_aligned
    from ris_uav_env.env import check_action
    from ris_uav_env.motion import move

    sc = env.scenario
    K = env.num_envs
    a = check_action(actions, batch_shape=(K,))
    x, y = env._x, env._y
    d_UG, d_UR = distances(sc, x, y)
    snr = snr_aligned(sc, env._A, env._B, d_UG, d_UR)
    k = sc.N - env._n
    x_F, y_F = sc.q_F
    return {
        "check_action": lambda: check_action(actions, batch_shape=(K,)),
        "distances": lambda: distances(sc, x, y),
        "snr_aligned": lambda: snr_aligned(sc, env._A, env._B, d_UG, d_UR),
        "rate": lambda: rate(snr),
        "move": lambda: move(x, y, a[:, 0], a[:, 1], sc.D, x_F, y_F, k * sc.D),
        "observation": lambda: env._obs(k),
    }


def profile_hot_path(sizes: list[int], seconds: float) -> dict[str, Any]:
    """Per-call cost of each part of ``RisUavVectorEnv.step`` and of a reset, in microseconds,
    at the state after a few random steps; the parts run in the order ``step`` calls them."""
    import numpy as np

    from ris_uav_env.vector import RisUavVectorEnv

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
            start = _clock()
            while True:
                part()
                calls += 1
                timing = _since(start)
                if timing["wall_s"] >= seconds / 10 and calls >= 20:
                    break
            row["us_per_call"][name] = 1e6 * timing["cpu_s"] / calls
        start = _clock()
        env.reset()
        row["reset_ms"] = 1e3 * _since(start)["cpu_s"]
        row["reset_us_per_step"] = 1e3 * row["reset_ms"] / env.scenario.N
        # The steps of one flight without its last: no reset inside, projections near the end.
        calls = env.scenario.N - 1
        start = _clock()
        for i in range(calls):
            env.step(actions[i % ACTION_BANK])
        row["step_us"] = 1e6 * _since(start)["cpu_s"] / calls
        rows.append(row)
    return {"rows": rows, "clock": "process CPU time"}


def cprofile_flight(num_envs: int) -> str:
    """cProfile of ``RisUavVectorEnv`` over two flights (with their autoresets), by own time."""
    import cProfile
    import io
    import pstats

    import numpy as np

    from ris_uav_env.vector import RisUavVectorEnv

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


# -------------------------------------------------------------------- report
def _machine() -> dict[str, Any]:
    import gymnasium
    import numpy as np

    versions = {"python": platform.python_version(), "numpy": np.__version__, "gymnasium": gymnasium.__version__}
    for name in ("stable_baselines3", "torch"):
        try:
            versions[name] = __import__(name).__version__
        except ImportError:
            versions[name] = None
    try:
        uname = subprocess.run(["uname", "-a"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        uname = " ".join(platform.uname())
    return {"uname": uname, "nproc": os.cpu_count(), "versions": versions}


def _fmt_rate(value: float) -> str:
    return f"{value / 1e6:.2f} M" if value >= 1e6 else f"{value / 1e3:.1f} k"


def _fmt_ratio(value: float) -> str:
    return f"{value:.2f}x" if value < 10 else f"{value:.0f}x"


def _markdown(report: dict[str, Any]) -> str:
    lines = [
        "# Benchmarks",
        "",
        f"Command: `{report['command']}`  ",
        f"Date: {report['date']}  ",
        f"Machine: `{report['machine']['uname']}`, {report['machine']['nproc']} CPUs  ",
        f"Load average (1/5/15 min) before: {report['load_before']}, after: {report['load_after']}  ",
        f"Scenario: T = {report['settings']['T']:g} s; best of {report['settings']['repeats']} interleaved "
        "repetitions; steps/s from wall-clock time (CPU-time figures in bench.json).",
        "",
    ]
    single = report.get("single")
    if single:
        r = single["results"]
        lines += [
            "## Single environment (unwrapped)",
            "",
            "| env | steps/s | ratio | target |",
            "|---|---|---|---|",
            f"| RisUav-v0 | {_fmt_rate(r['RisUav-v0']['steps_per_s'])} | {single['ratio_vs_cartpole']:.2f}x CartPole "
            f"| >= {single['target_ratio']}x |",
            f"| CartPole-v1 | {_fmt_rate(r['CartPole-v1']['steps_per_s'])} | 1 | |",
            "",
        ]
    vector = report.get("vector")
    if vector:
        lines += [
            "## Vector environment (env-steps/s)",
            "",
            "| num_envs | RisUavVectorEnv | CartPoleVectorEnv | ratio | ratio (CPU time) "
            "| SyncVectorEnv(RisUav-v0) | speed-up vs sync |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in vector["rows"]:
            r = row["results"]
            lines.append(
                f"| {row['num_envs']} | {_fmt_rate(r['native']['steps_per_s'])} "
                f"| {_fmt_rate(r['CartPoleVectorEnv']['steps_per_s'])} | {row['ratio_vs_cartpole_vector']:.2f}x "
                f"| {row['cpu_ratio_vs_cartpole_vector']:.2f}x "
                f"| {_fmt_rate(r['sync']['steps_per_s'])} | {_fmt_ratio(row['speedup_vs_sync'])} |"
            )
        lines += [
            "",
            "Targets: >= 5 M env-steps/s at 8192 envs; >= 0.5x CartPoleVectorEnv at 1024 envs. The native runs",
            "include their autoresets (whole flights); the sync runs are too short to reach one at large sizes.",
            "",
        ]
    ppo = report.get("ppo")
    if ppo and ppo.get("rows"):
        lines += [
            "## SB3 PPO (agents/hyperparams/ppo.yml, VecNormalize), training steps/s",
            "",
            "| n_envs | n_steps | adapter | DummyVecEnv | speed-up | rollout-only speed-up |",
            "|---|---|---|---|---|---|",
        ]
        for row in ppo["rows"]:
            r = row["results"]
            lines.append(
                f"| {row['n_envs']} | {r['adapter']['n_steps']} | {r['adapter']['steps_per_s']:.0f} "
                f"| {r['DummyVecEnv']['steps_per_s']:.0f} | {row['speedup']:.2f}x | {row['rollout_speedup']:.2f}x |"
            )
        lines += [
            "",
            f"Target: >= {ppo['target_speedup']}x. Rollout-only: the time SB3 spends collecting (env and policy",
            "forward), without the gradient epochs.",
            "",
        ]
    sca = report.get("sca")
    if sca:
        lines += ["## SCA (baselines.sca.solve, all starts, seed 0)", ""]
        if "skipped" in sca:
            lines += [f"Skipped: {sca['skipped']}", ""]
        else:
            lines += ["| N | wall time | iterations | status |", "|---|---|---|---|"]
            for row in sca["rows"]:
                lines.append(f"| {row['N']} | {row['wall_s']:.2f} s | {row['iterations']} | {row['status']} |")
            lines.append("")
    profile = report.get("profile")
    if profile:
        names = list(profile["rows"][0]["us_per_call"])
        lines += [
            "## Hot path of RisUavVectorEnv.step (CPU microseconds per call)",
            "",
            "| num_envs | " + " | ".join(names) + " | whole step (in flight) | reset (per step of a flight) |",
            "|---" * (len(names) + 3) + "|",
        ]
        for row in profile["rows"]:
            parts = " | ".join(f"{row['us_per_call'][name]:.1f}" for name in names)
            lines.append(f"| {row['num_envs']} | {parts} | {row['step_us']:.1f} | {row['reset_us_per_step']:.1f} |")
        lines += ["", "A cProfile of two flights at the largest size is in the `_profile.txt` beside this file.", ""]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    settings = _settings(args)
    # ``main`` records its own argv; through the ``ris-uav`` console script it is sys.argv.
    command = getattr(args, "command_line", None) or shlex.join(["ris-uav", *sys.argv[1:]])
    report: dict[str, Any] = {
        "command": command,
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "machine": _machine(),
        "settings": settings,
        "load_before": [round(v, 2) for v in os.getloadavg()],
    }
    report["single"] = bench_single(settings)
    print(f"single: {report['single']['ratio_vs_cartpole']:.2f}x CartPole-v1", flush=True)
    report["vector"] = bench_vector(settings)
    if settings["ppo_n_envs"]:
        report["ppo"] = bench_ppo(settings)
    if settings["sca_N"]:
        report["sca"] = bench_sca(settings)
    report["profile"] = profile_hot_path([K for K in settings["sizes"] if K >= 64] or settings["sizes"], 1.0)
    cprofile = cprofile_flight(max(settings["sizes"]))
    report["load_after"] = [round(v, 2) for v in os.getloadavg()]
    stem = "bench_quick" if settings["quick"] else "bench"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{stem}.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / f"{stem}.md").write_text(_markdown(report))
    (args.out / f"{stem}_profile.txt").write_text(f"{report['command']}\n{report['date']}\n\n{cprofile}")
    print(f"wrote {stem}.json, {stem}.md and {stem}_profile.txt under {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ris_uav_env.bench", description=__doc__)
    configure(parser)
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["python", "-m", "ris_uav_env.bench", *(sys.argv[1:] if argv is None else argv)])
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
