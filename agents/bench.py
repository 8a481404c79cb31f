"""``ris-uav bench`` (or ``python -m agents.bench``): throughput benchmarks, each against its
reference measured in the same run.

* single and vector env of ``--env`` (default ``RisUav-v0``) against CartPole
  (``ris_uav_env.bench``);
* SB3 PPO (``agents/hyperparams/ppo.yml``) through ``agents.sb3_adapter`` against
  ``make_vec_env`` (DummyVecEnv) at the same ``n_envs``;
* SCA (``baselines.scaling.bench_sca``) wall time against N;
* a profile of the vector env's hot path (per-call cost of each part of a step);
* the cost of a step under each phase model (``ris_uav_env.bench.PHASE_MODEL_SETUPS``: eq. (12),
  a 1-bit RIS, imperfect CSI, the practical RIS and a 2-bit practical RIS), single env and
  vector env at 64 envs and, with the ``jax`` extra, the functional env's ``jit(vmap(step))`` at
  64 envs (``--phase-models numpy`` for the NumPy envs only, the default with ``--quick``;
  ``off`` to skip);
* the functional JAX env (``ris_uav_env.functional``: ``jit(vmap(step))`` and a ``lax.scan`` over
  a flight) against the NumPy vector env and CartPoleVectorEnv, for the paper's setting and a
  1-bit RIS (``ris_uav_env.bench.bench_functional``; needs the ``jax`` extra, else skipped).

Writes ``bench.json``, ``bench.md`` and ``bench_profile.txt`` (a cProfile of two flights at
the largest size) under ``--out``; ``bench_quick.*`` with ``--quick``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from agents.cli import run_standalone
from agents.hyperparams import load_hyperparams, split
from agents.jax_ppo import request_cpu_devices
from baselines.scaling import bench_sca
from ris_uav_env import plugins
from ris_uav_env.bench import (
    FUNCTIONAL_SETUPS,
    SHARDED,
    alternate,
    bench_functional,
    bench_phase_models,
    bench_single,
    bench_vector,
    clock,
    cprofile_flight,
    cpu,
    profile_hot_path,
    since,
    steps_rate,
)
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

VECTOR_SIZES = (1, 64, 1024, 8192)
PPO_N_ENVS = (8, 64, 256)
SCA_N = (100, 300, 740)
FUNCTIONAL_SIZES = (1024, 8192)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="CI smoke: small sizes and budgets, writes bench_quick.*")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/bench-<timestamp>/)"
    )
    parser.add_argument("--sizes", type=int, nargs="+", help=f"vector env sizes (default {VECTOR_SIZES})")
    parser.add_argument("--seconds", type=float, help="time budget of one measurement, s (default 1.0; quick 0.1)")
    parser.add_argument("--repeats", type=int, help="repetitions, best kept (default 3; quick 1)")
    parser.add_argument("--ppo-n-envs", type=int, nargs="*", help=f"PPO n_envs (default {PPO_N_ENVS}; none to skip)")
    parser.add_argument("--ppo-rollouts", type=int, help="PPO rollouts per measurement (default 2; quick 1)")
    parser.add_argument("--sca-N", type=int, nargs="*", help=f"SCA slot counts (default {SCA_N}; none to skip)")
    parser.add_argument(
        "--functional-sizes",
        type=int,
        nargs="*",
        help=f"functional JAX env sizes (default {FUNCTIONAL_SIZES}; none with --quick; none to skip)",
    )
    parser.add_argument(
        "--functional-T",
        type=float,
        nargs=2,
        metavar=("PAPER", "BITS"),
        help="flight time T (s) of the functional benchmark's paper and 1-bit settings (default 740 740)",
    )
    parser.add_argument(
        "--cpu-devices",
        type=int,
        default=None,
        help="JAX host devices for the functional benchmark (XLA_FLAGS=--xla_force_host_platform_device_count),"
        " whose lax.scan is also measured with the envs split over them (default: the CPUs, "
        f"{os.cpu_count()} here; 1 for one device)",
    )
    parser.add_argument(
        "--env", default="RisUav-v0", help="registered id of the single and vector env benchmarks (default RisUav-v0)"
    )
    parser.add_argument(
        "--phase-models",
        choices=("on", "numpy", "off"),
        default=None,
        help="measure a step's cost under each phase model: on the NumPy envs and, with the jax extra, the"
        " functional env (on; the default), on the NumPy envs only (numpy; the default with --quick), or not",
    )
    add_overwrite_argument(parser)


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
        "functional_sizes": (
            args.functional_sizes if args.functional_sizes is not None else ([] if quick else list(FUNCTIONAL_SIZES))
        ),
        "functional_T": list(args.functional_T) if args.functional_T else [740.0, 740.0],
        "T": 740.0,
        "env_id": args.env,
        "phase_models": (getattr(args, "phase_models", None) or ("numpy" if quick else "on")) != "off",
        "phase_models_functional": (getattr(args, "phase_models", None) or ("numpy" if quick else "on")) == "on",
        "env_kwargs": {"T": 740.0} if args.env == "RisUav-v0" else {},
    }
    settings["cpu_devices"] = args.cpu_devices if args.cpu_devices is not None else (os.cpu_count() or 1)
    if settings["cpu_devices"] < 1:
        raise ValueError(f"--cpu-devices {settings['cpu_devices']}: expected at least 1")
    for name in ("sizes", "ppo_n_envs", "sca_N", "functional_sizes"):
        if any(v < 1 for v in settings[name]):
            raise ValueError(f"--{name.replace('_', '-')}: values must be >= 1, got {settings[name]}")
    if not (math.isfinite(settings["seconds"]) and settings["seconds"] > 0):
        raise ValueError(f"--seconds {settings['seconds']}: expected a finite time > 0")
    if not all(math.isfinite(T) and T > 0 for T in settings["functional_T"]):
        raise ValueError(f"--functional-T {settings['functional_T']}: expected flight times > 0 s")
    if settings["repeats"] < 1 or settings["ppo_rollouts"] < 1:
        raise ValueError("--repeats and --ppo-rollouts must be >= 1")
    plugins.check_env_id(args.env)
    return settings


# ----------------------------------------------------------------------- PPO
def _ppo_run(route: str, n_envs: int, settings: dict[str, Any]) -> dict[str, float]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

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
    start = clock()
    model.learn(total_timesteps=total, callback=timer)
    timing = since(start)
    venv.close()
    steps = int(model.num_timesteps)
    return {
        **steps_rate(steps, timing),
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
        results = alternate(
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


def _fmt_rate(value: float) -> str:
    return f"{value / 1e6:.2f} M" if value >= 1e6 else f"{value / 1e3:.1f} k"


def _fmt_ratio(value: float) -> str:
    return f"{value:.2f}x" if value < 10 else f"{value:.0f}x"


def _markdown(report: dict[str, Any]) -> str:
    lines = [
        "# Benchmarks",
        "",
        *provenance_markdown(report),
        "",
        f"CPU: {report['cpu']['model']}; SIMD flags: {', '.join(report['cpu']['simd']) or 'none read'}  ",
        f"Load average (1/5/15 min) before: {report['load_before']}, after: {report['load_after']}  ",
        f"Scenario: T = {report['settings']['T']:g} s; best of {report['settings']['repeats']} interleaved "
        "repetitions; steps/s from wall-clock time (CPU-time figures in bench.json).",
        "",
    ]
    single = report.get("single")
    env_id = report["settings"]["env_id"]
    if single:
        r = single["results"]
        lines += [
            "## Single environment (unwrapped)",
            "",
            "| env | steps/s | ratio | target |",
            "|---|---|---|---|",
            f"| {env_id} | {_fmt_rate(r[env_id]['steps_per_s'])} | {single['ratio_vs_cartpole']:.2f}x CartPole "
            f"| >= {single['target_ratio']}x |",
            f"| CartPole-v1 | {_fmt_rate(r['CartPole-v1']['steps_per_s'])} | 1 | |",
            "",
        ]
    vector = report.get("vector")
    if vector:
        targets = vector["targets"]
        lines += [
            "## Vector environment (env-steps/s)",
            "",
            f"| num_envs | {env_id} native | CartPoleVectorEnv | ratio | ratio (CPU time) "
            f"| SyncVectorEnv({env_id}) | speed-up vs sync |",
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
            f"Targets: >= {targets['steps_per_s_at_8192'] / 1e6:g} M env-steps/s at 8192 envs; >="
            f" {targets['ratio_vs_cartpole_vector_at_1024']:g}x CartPoleVectorEnv at 1024 envs. The native runs",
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
    functional = report.get("functional")
    if functional:
        lines += _functional_markdown(functional)
    phase_models = report.get("phase_models")
    if phase_models:
        K = phase_models["num_envs"]
        jax_rows = all("functional" in row["results"] for row in phase_models["rows"])
        lines += [
            f"## Phase models: cost of a step of RisUav-v0 (T = {phase_models['T']:g} s, resets included)",
            "",
            f"| setting | phase_mode | single env steps/s | us per step | vector env-steps/s ({K} envs) "
            "| us per vector step |" + (f" functional env-steps/s ({K} envs) | us per functional step | compile |"
            if jax_rows else ""),
            "|---|---|---|---|---|---|" + ("---|---|---|" if jax_rows else ""),
        ]  # fmt: skip
        for row in phase_models["rows"]:
            r = row["results"]
            line = (
                f"| {row['setup']} | {row['phase_mode']} | {_fmt_rate(r['single']['steps_per_s'])} "
                f"| {row['single_us_per_step']:.1f} | {_fmt_rate(r['vector']['steps_per_s'])} "
                f"| {row['vector_us_per_call']:.0f} |"
            )
            if jax_rows:
                line += (
                    f" {_fmt_rate(r['functional']['steps_per_s'])} | {row['functional_us_per_call']:.0f} "
                    f"| {row['functional_compile_s']:.1f} s |"
                )
            lines.append(line)
        if jax_rows:
            lines += [
                "",
                "Functional: `jit(vmap(step))` of `ris_uav_env.functional` in JAX's default float (float32),",
                "one call per vector step, no resets; its compilation is timed apart (compile).",
            ]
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


def _functional_markdown(functional: dict[str, Any]) -> list[str]:
    """The functional env's section of ``bench.md``."""
    lines = ["## Functional JAX env (env-steps/s)", ""]
    if "skipped" in functional:
        return [*lines, f"Skipped: {functional['skipped']}", ""]
    devices = functional.get("devices", 1)
    sharded = SHARDED.format(devices)
    lines += [
        f"JAX {functional['jax']} on `{functional['device']}`, {devices} CPU device(s). Whole flights of"
        " `RisUav-v0` (N steps and a reset, counted K (N + 1) env-steps as above); compilation timed apart and"
        " excluded. The NumPy vector env runs on one core; `jit(vmap(step))` and `lax.scan` on one JAX device"
        f" (one core); `{sharded}` is the same `lax.scan` with the envs split over the {devices} devices.",
        "",
        f"| setting | T | num_envs | NumPy vector env | jit(vmap(step)) | lax.scan | {sharded} | CartPoleVectorEnv "
        f"| step / NumPy | scan / NumPy | {sharded} / NumPy | compile (step, scan) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in functional["rows"]:
        r = row["results"]
        compile_s = row["compile_s"]
        split = _fmt_rate(r[sharded]["steps_per_s"]) if sharded in r else "-"
        split_ratio = f"{row['sharded_scan_vs_numpy']:.2f}x" if "sharded_scan_vs_numpy" in row else "-"
        lines.append(
            f"| {row['setup']} | {row['env_kwargs']['T']:g} s | {row['num_envs']} "
            f"| {_fmt_rate(r['numpy']['steps_per_s'])} "
            f"| {_fmt_rate(r['jit(vmap(step))']['steps_per_s'])} | {_fmt_rate(r['lax.scan']['steps_per_s'])} "
            f"| {split} | {_fmt_rate(r['CartPoleVectorEnv']['steps_per_s'])} | {row['step_vs_numpy']:.2f}x "
            f"| {row['scan_vs_numpy']:.2f}x | {split_ratio} "
            f"| {compile_s['jit(vmap(step))']:.0f} s, {compile_s['lax.scan']:.0f} s |"
        )
    targets = functional["targets"]
    lines += [
        "",
        f"| target at 8192 envs | one device / NumPy | {devices} devices / NumPy | met |",
        "|---|---|---|---|",
    ]
    for setup, key in (("paper", "paper_vs_numpy_at_8192"), ("1-bit", "1-bit_vs_numpy_at_8192")):
        for row in functional["rows"]:
            if row["setup"] != setup or row["num_envs"] != 8192:
                continue
            one = max(row["step_vs_numpy"], row["scan_vs_numpy"])
            every = row.get("sharded_scan_vs_numpy")
            met = "yes" if max(one, every or 0.0) >= targets[key] else "**no**"
            every_text = "-" if every is None else f"{every:.2f}x"
            lines.append(f"| {setup}: >= {targets[key]:g}x | {one:.2f}x | {every_text} | {met} |")
    return [*lines, ""]


def _functional(settings: dict[str, Any]) -> dict[str, Any]:
    """``bench_functional`` on the settings' sizes and flight times, or why it was skipped."""
    request_cpu_devices(settings["cpu_devices"])
    try:
        import jax  # noqa: F401
    except ImportError:
        return {"skipped": "jax is not installed (pip install ris-uav-env[jax])"}
    T_paper, T_bits = settings["functional_T"]
    setups = {
        "paper": {**FUNCTIONAL_SETUPS["paper"], "T": T_paper},
        "1-bit": {**FUNCTIONAL_SETUPS["1-bit"], "T": T_bits},
    }
    return bench_functional(settings, setups)


def run(args: argparse.Namespace) -> int:
    settings = _settings(args)
    args.out = args.out if args.out is not None else fresh_run_dir("bench")
    stem = "bench_quick" if settings["quick"] else "bench"
    claim_outputs([args.out / f"{stem}{end}" for end in (".json", ".md", "_profile.txt")], args.overwrite)
    report: dict[str, Any] = {
        **provenance(getattr(args, "command_line", None)),
        "cpu": cpu(),
        "settings": settings,
        "load_before": [round(v, 2) for v in os.getloadavg()],
    }
    report["single"] = bench_single(settings, settings["env_id"])
    print(f"single: {report['single']['ratio_vs_cartpole']:.2f}x CartPole-v1", flush=True)
    report["vector"] = bench_vector(settings, settings["env_id"])
    if settings["ppo_n_envs"]:
        report["ppo"] = bench_ppo(settings)
    if settings["sca_N"]:
        report["sca"] = bench_sca(settings["sca_N"])
    if settings["functional_sizes"]:
        report["functional"] = _functional(settings)
    if settings["phase_models"]:
        report["phase_models"] = bench_phase_models(settings)
    report["profile"] = profile_hot_path([K for K in settings["sizes"] if K >= 64] or settings["sizes"], 1.0)
    cprofile = cprofile_flight(max(settings["sizes"]))
    report["load_after"] = [round(v, 2) for v in os.getloadavg()]
    write_json(args.out / f"{stem}.json", report, indent=2)
    write_text(args.out / f"{stem}.md", _markdown(report))
    write_text(args.out / f"{stem}_profile.txt", f"{report['command']}\n{report['date_utc']}\n\n{cprofile}")
    print(f"wrote {stem}.json, {stem}.md and {stem}_profile.txt under {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.bench``: the same as ``ris-uav bench``."""
    return run_standalone("bench", argv)


if __name__ == "__main__":
    sys.exit(main())
