"""``ris-uav evaluate``'s "instances" family: a policy of a setting that draws instances
(``RisUavRandom-v0``, a generalist) against per-instance SCA (JT&PB), with its report.

Three measurements, each through ``baselines.compare`` (R-bar of eq. 8, one formula):

1. Test random instances: instance j is ``draw_instance(TEST.start + j)``
   (``ris_uav_env.seeds``), the instance and channel ``RisUavRandomEnv().reset(seed=...)`` draws.
   SCA (JT&PB), HT/PB and the generalist fly it, with the upper bound of ``baselines.bounds``.
   The worst instances are classified from their geometry (``classify``).
2. Cost of the trajectories: SCA's summed solve times against the generalist flying every
   instance at once in ``RisUavRandomVectorEnv.fly`` (one batched ``predict`` per slot, no
   rewards computed), and one at a time through ``compare``.
3. The paper scenario at each Fig. 3 T: the generalist, pinned to ``Scenario(T=T)``, against
   JT&PB on the draws of ``draw_flight(Scenario(T=T), seed)``, the first K test seeds.

Instances and paper draws run in worker processes; each loads the policy once
(``_loaded``, cached per process). The report: ``evaluation.json`` (``--json``: every instance,
every draw, the summary, provenance) and beside it ``summary.md``, ``ratio_hist.png`` and
``worst_trajectories.png``.
"""

from __future__ import annotations

import argparse
import functools
import math
import time
from collections.abc import Callable
from concurrent.futures import as_completed
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.imitation import HoverExpert
from agents.policy import load_policy
from baselines.compare import PolicyMethod, compare, compare_with_bound
from baselines.executor import process_pool
from baselines.reproduce import FIG3_T
from baselines.settings import setting_of
from baselines.stats import bootstrap_ci
from ris_uav_env.channel import gains, hover_rate
from ris_uav_env.instances import PINNABLE
from ris_uav_env.options import positive_int
from ris_uav_env.phases import average_rate, draw_flight
from ris_uav_env.records import claim_outputs, provenance, provenance_markdown, save_figure, write_json, write_text
from ris_uav_env.scenario import Scenario
from ris_uav_env.seeds import scored_seeds
from ris_uav_env.variants import draw_instance
from ris_uav_env.vector import RisUavRandomVectorEnv

SCA = "JT&PB"
HEURISTIC = "HT/PB"
LEARNED = "generalist"
ENV_ID = "RisUavRandom-v0"

TARGET_MEAN_RATIO = 0.98
TARGET_WORST_RATIO = 0.90
TARGET_SPEEDUP = 1000.0
TARGET_PAPER_GAP = 0.02
"""Largest |mean over draws of generalist / JT&PB - 1| per T on the paper scenario."""

RIS_DOMINATED = "RIS-dominated"
SHORT_T = "short T"
LONG_DETOUR = "long detour"
OTHER = "other"
LONG_DETOUR_M = 100.0
"""A landmark farther than this from the q0-qF segment (m) is a long detour: the paper's
user sits 50 m off it, the random users up to 130 m."""
WORST_TABLE_ROWS = 10
BLAS_THREADS = 1
"""BLAS threads per process. The actor's products are tiny ((100, 15) @ (15, 64)); with two
OpenBLAS threads per process on the shared 2-core machine, one batch of 100 flights took
2-4 s instead of 0.36 s (measured), so every process here computes on one thread."""


def init_worker() -> None:
    """One BLAS and torch thread per worker process (see ``BLAS_THREADS``)."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(BLAS_THREADS)


@functools.cache
def _loaded(model: str) -> tuple[Any, dict[str, Any]]:
    """The policy of ``model`` and its env kwargs, loaded once per process."""
    policy = load_policy(model)
    return policy, dict(policy.metadata.get("env_kwargs", {}))


def _methods(model: str, sca_options: dict[str, Any]) -> list[Any]:
    """The setting's baselines (``baselines.settings``: JT&PB, HT/PB) and the policy."""
    policy, env_kwargs = _loaded(model)
    baselines = setting_of(ENV_ID, env_kwargs).baselines(env_kwargs, sca_options)
    return [*baselines, PolicyMethod(policy, LEARNED, env_id=ENV_ID, env_kwargs=env_kwargs)]


def landmarks(scenario: Any, channel: Any) -> dict[str, Any]:
    """The two landmarks of an instance (user ``w_G`` and RIS ``w_R``) and the geometry of the
    better one p (higher hover rate, eq. 13 with the optimal phases): its route
    ``|q0 - p| + |p - qF|`` (m), the longest flight ``N D`` (m), and its distance from the
    q0-qF segment (m)."""
    A, B = gains(scenario, channel)
    r_G = float(hover_rate(scenario, A, B, scenario.w_G))
    r_R = float(hover_rate(scenario, A, B, scenario.w_R))
    p = np.array(scenario.w_R if r_R > r_G else scenario.w_G, dtype=float)
    q0, qF = np.array(scenario.q_0, dtype=float), np.array(scenario.q_F, dtype=float)
    route = float(np.linalg.norm(p - q0) + np.linalg.norm(qF - p))
    t = float(np.clip(np.dot(p - q0, qF - q0) / np.dot(qF - q0, qF - q0), 0.0, 1.0))
    off_route = float(np.linalg.norm(p - (q0 + t * (qF - q0))))
    return {
        "hover_rate_user": r_G,
        "hover_rate_ris": r_R,
        "better_landmark": "RIS" if r_R > r_G else "user",
        "route_m": route,
        "flight_m": float(scenario.N * scenario.D),
        "off_route_m": off_route,
    }


def classify(record: dict[str, Any]) -> list[str]:
    """Why an instance may be hard: RIS-dominated (hovering above the RIS beats hovering above
    the user), short T (the flight cannot reach the better landmark p and come back,
    ``|q0 - p| + |p - qF| > N D``), long detour (p lies more than ``LONG_DETOUR_M`` from the
    q0-qF segment); ``[OTHER]`` when none applies."""
    labels = []
    if record["hover_rate_ris"] > record["hover_rate_user"]:
        labels.append(RIS_DOMINATED)
    if record["route_m"] > record["flight_m"]:
        labels.append(SHORT_T)
    if record["off_route_m"] > LONG_DETOUR_M:
        labels.append(LONG_DETOUR)
    return labels or [OTHER]


def _instance_task(
    model: str, sca_options: dict[str, Any], seed: int
) -> tuple[dict[str, Any], dict[str, NDArray[np.float64]]]:
    """One held-out instance: its geometry, the three methods' R-bar and times, the bound."""
    scenario, channel = draw_instance(seed, **_loaded(model)[1])
    methods = _methods(model, sca_options)
    results, bound = compare_with_bound(scenario, channel, methods)
    sca = methods[0].last_result
    record: dict[str, Any] = {
        "seed": seed,
        "T": scenario.T,
        "N": scenario.N,
        "w_G": list(scenario.w_G),
        "w_R": list(scenario.w_R),
        "z_R": scenario.z_R,
        "abs_h_tilde": float(abs(channel.h_tilde)),
        **landmarks(scenario, channel),
        "sca_rate": results[SCA].average_rate,
        "sca_status": sca.status,
        "sca_iterations": sca.iterations,
        "sca_iterations_all_starts": sum(run.iterations for run in sca.runs),
        "sca_max_iter_starts": sca.max_iter_stopped,
        "sca_wall_time_s": results[SCA].wall_time_s,
        "heuristic_rate": results[HEURISTIC].average_rate,
        "generalist_rate": results[LEARNED].average_rate,
        "generalist_wall_time_s": results[LEARNED].wall_time_s,
        "ratio": results[LEARNED].average_rate / results[SCA].average_rate,
        "heuristic_ratio": results[HEURISTIC].average_rate / results[SCA].average_rate,
        "upper_bound": float(bound),
    }
    record["classes"] = classify(record)
    return record, {name: results[name].trajectory for name in (SCA, HEURISTIC, LEARNED)}


def _paper_task(model: str, sca_options: dict[str, Any], T: int, seed: int) -> dict[str, Any]:
    """One paper-scenario draw: JT&PB and the generalist pinned to ``Scenario(T=T)``."""
    scenario = Scenario(T=float(T))
    channel, _ = draw_flight(scenario, seed)
    methods = [m for m in _methods(model, sca_options) if m.name != HEURISTIC]
    results = compare(scenario, channel, methods)
    return {
        "T": T,
        "seed": seed,
        "better_landmark": landmarks(scenario, channel)["better_landmark"],
        "sca_rate": results[SCA].average_rate,
        "sca_status": methods[0].last_result.status,
        "generalist_rate": results[LEARNED].average_rate,
        "ratio": results[LEARNED].average_rate / results[SCA].average_rate,
    }


def _pinned(seeds: list[int], env_kwargs: dict[str, Any]) -> tuple[list[Any], list[dict[str, Any]]]:
    """The (scenario, channel) of every seed and the reset options that pin them."""
    instances = [draw_instance(seed, **env_kwargs) for seed in seeds]
    options = [
        {"scenario": {name: getattr(sc, name) for name in PINNABLE}, "channel": channel} for sc, channel in instances
    ]
    return instances, options


def _score(instances: list[Any], trajectories: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """R-bar (eq. 8, bps/Hz) of each instance's trajectory."""
    return np.array([average_rate(sc, ch, q) for (sc, ch), q in zip(instances, trajectories, strict=True)])


def fly_expert(seeds: list[int], env_kwargs: dict[str, Any]) -> NDArray[np.float64]:
    """R-bar (bps/Hz) per instance of the generalist's teacher, ``agents.imitation.HoverExpert``,
    flown like the generalist in ``RisUavRandomVectorEnv.fly``."""
    instances, options = _pinned(seeds, env_kwargs)
    envs = RisUavRandomVectorEnv(num_envs=len(seeds), **env_kwargs)
    envs.reset(options=options)
    expert = HoverExpert.of(envs)
    return _score(instances, envs.fly(lambda obs: np.clip(expert.act(envs), -1.0, 1.0)))


def fly_pinned_batch(policy: Any, seeds: list[int], env_kwargs: dict[str, Any], repeats: int = 5) -> dict[str, Any]:
    """Every instance of ``seeds`` flown at once, ``repeats`` times: a reset of
    ``RisUavRandomVectorEnv(num_envs=len(seeds))`` with the instances pinned, then
    ``fly`` with the policy called on the (K, obs_dim) batch each slot. Returns R-bar per
    instance (bps/Hz, scored after the timing by ``channel.average_rate``), the wall time of
    reset and flight (s) of the median repeat, with its parts in the reset and in the
    policy's calls (normalisation and network, s), every repeat's time, and the time of
    building the env (s)."""
    instances, options = _pinned(seeds, env_kwargs)
    began = time.perf_counter()
    envs = RisUavRandomVectorEnv(num_envs=len(seeds), **env_kwargs)
    built = time.perf_counter()
    times, inference, resets = [], [], []
    in_policy = [0.0]

    def act(obs: NDArray[np.float32]) -> NDArray[np.float32]:
        start = time.perf_counter()
        action = policy.predict(obs, deterministic=True)[0]
        in_policy[0] += time.perf_counter() - start
        return action

    for _ in range(repeats):
        in_policy[0] = 0.0
        start = time.perf_counter()
        envs.reset(options=options)
        reset = time.perf_counter()
        trajectories = envs.fly(act)
        times.append(time.perf_counter() - start)
        resets.append(reset - start)
        inference.append(in_policy[0])
    rates = _score(instances, trajectories)
    middle = int(np.argsort(times)[len(times) // 2])
    return {
        "average_rate": rates,
        "wall_time_s": times[middle],
        "reset_s": resets[middle],
        "inference_s": inference[middle],
        "repeats_s": times,
        "construction_s": built - began,
        "policy_calls": max(len(q) for q in trajectories) - 1,
    }


def _ratio_stats(values: NDArray[np.float64]) -> dict[str, Any]:
    return {
        "mean": float(values.mean()),
        "ci95": bootstrap_ci(values),
        "median": float(np.median(values)),
        "min": float(values.min()),
        "below_0.98": int((values < TARGET_MEAN_RATIO).sum()),
        "below_0.90": int((values < TARGET_WORST_RATIO).sum()),
    }


def summarise(instances: list[dict[str, Any]], paper: list[dict[str, Any]], cost: dict[str, Any]) -> dict[str, Any]:
    """Ratios, their targets, the classes of the instances and the paper-scenario gaps."""
    ratio = np.array([r["ratio"] for r in instances])
    by_class = {}
    for label in (RIS_DOMINATED, SHORT_T, LONG_DETOUR, OTHER):
        values = np.array([r["ratio"] for r in instances if label in r["classes"]])
        by_class[label] = {
            "instances": int(values.size),
            "mean_ratio": float(values.mean()) if values.size else None,
            "min_ratio": float(values.min()) if values.size else None,
        }
    worst = sorted(instances, key=lambda r: r["ratio"])[:WORST_TABLE_ROWS]
    per_T: dict[str, Any] = {}
    for T in sorted({r["T"] for r in paper}):
        rows = [r for r in paper if r["T"] == T]
        sca = float(np.mean([r["sca_rate"] for r in rows]))
        learned = float(np.mean([r["generalist_rate"] for r in rows]))
        per_T[str(T)] = {
            "draws": len(rows),
            "sca_mean": sca,
            "generalist_mean": learned,
            "ratio_of_means": learned / sca,
            "mean_ratio": float(np.mean([r["ratio"] for r in rows])),
            "min_ratio": float(np.min([r["ratio"] for r in rows])),
            "ris_dominated_draws": sum(r["better_landmark"] == "RIS" for r in rows),
            "within_2pct": bool(abs(float(np.mean([r["ratio"] for r in rows])) - 1) <= TARGET_PAPER_GAP),
        }
    stats = _ratio_stats(ratio)
    return {
        "generalist_over_sca": stats,
        "heuristic_over_sca": _ratio_stats(np.array([r["heuristic_ratio"] for r in instances])),
        "expert_over_sca": _ratio_stats(np.array([r["expert_rate"] / r["sca_rate"] for r in instances])),
        "generalist_over_heuristic": _ratio_stats(
            np.array([r["generalist_rate"] / r["heuristic_rate"] for r in instances])
        ),
        "sca_over_bound": _ratio_stats(np.array([r["sca_rate"] / r["upper_bound"] for r in instances])),
        "generalist_over_bound": _ratio_stats(np.array([r["generalist_rate"] / r["upper_bound"] for r in instances])),
        "sca_status_counts": {
            s: sum(r["sca_status"] == s for r in instances) for s in sorted({r["sca_status"] for r in instances})
        },
        "by_class": by_class,
        "worst_seeds": [r["seed"] for r in worst],
        "worst_classes": {label: sum(label in r["classes"] for r in worst) for label in by_class},
        "cost": cost,
        "paper": per_T,
        "targets": {
            "mean_ratio_ge_0.98": bool(stats["mean"] >= TARGET_MEAN_RATIO),
            "no_instance_below_0.90": bool(stats["min"] >= TARGET_WORST_RATIO),
            "batch_speedup_ge_1000": bool(cost["batch_speedup"] >= TARGET_SPEEDUP),
            "paper_within_2pct_every_T": all(v["within_2pct"] for v in per_T.values()) if per_T else None,
        },
    }


def run_instances(
    model: str,
    seeds: list[int],
    paper_tasks: list[tuple[int, int]],
    sca_options: dict[str, Any],
    jobs: int,
    progress: Callable[[Any, int], Any] | None = None,
) -> tuple[list[dict[str, Any]], dict[int, dict[str, NDArray[np.float64]]], list[dict[str, Any]]]:
    """Every held-out instance and paper draw in ``jobs`` worker processes: the instance
    records (by seed), their trajectories and the paper records (by T and seed)."""
    instances: list[dict[str, Any]] = []
    trajectories: dict[int, dict[str, NDArray[np.float64]]] = {}
    paper: list[dict[str, Any]] = []
    with process_pool(jobs, initializer=init_worker) as pool:
        futures = {pool.submit(_instance_task, model, sca_options, seed): "instance" for seed in seeds}
        futures.update({pool.submit(_paper_task, model, sca_options, T, k): "paper" for T, k in paper_tasks})
        done = as_completed(futures) if progress is None else progress(as_completed(futures), len(futures))
        for future in done:
            if futures[future] == "instance":
                record, q = future.result()
                instances.append(record)
                trajectories[record["seed"]] = q
            else:
                paper.append(future.result())
    instances.sort(key=lambda r: r["seed"])
    paper.sort(key=lambda r: (r["T"], r["seed"]))
    return instances, trajectories, paper


def cost(instances: list[dict[str, Any]], batch: dict[str, Any]) -> dict[str, Any]:
    """SCA's time against the generalist's, serial (through ``compare``) and batched."""
    sca_total = float(sum(r["sca_wall_time_s"] for r in instances))
    serial_total = float(sum(r["generalist_wall_time_s"] for r in instances))
    return {
        "instances": len(instances),
        "sca_total_s": sca_total,
        "sca_median_s": float(np.median([r["sca_wall_time_s"] for r in instances])),
        "sca_max_s": float(np.max([r["sca_wall_time_s"] for r in instances])),
        "sca_instances_max_iter": sum(bool(r["sca_max_iter_starts"]) for r in instances),
        "serial_total_s": serial_total,
        "serial_speedup": sca_total / serial_total,
        "batch_s": batch["wall_time_s"],
        "batch_construction_s": batch["construction_s"],
        "batch_policy_calls": batch["policy_calls"],
        "batch_repeats_s": batch["repeats_s"],
        "batch_reset_s": batch["reset_s"],
        "batch_inference_s": batch["inference_s"],
        "batch_speedup": sca_total / batch["wall_time_s"],
        "inference_speedup": sca_total / batch["inference_s"],
        "batch_max_abs_diff": float(
            np.max(np.abs(batch["average_rate"] - np.array([r["generalist_rate"] for r in instances])))
        ),
    }


def _yes(ok: bool | None) -> str:
    return "not measured" if ok is None else "yes" if ok else "**no**"


def markdown(summary: dict[str, Any], instances: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """``summary.md``: targets, ratios, classes, worst instances, cost, paper scenario, provenance."""
    g, c, t = summary["generalist_over_sca"], summary["cost"], summary["targets"]
    paper = summary["paper"]
    worst_gap = max((abs(v["mean_ratio"] - 1) for v in paper.values()), default=math.nan)
    gap = f"largest gap {100 * worst_gap:.2f}%" if paper else "no draws (--paper-draws 0)"
    n = len(instances)
    lines = [
        f"# Generalist ({ENV_ID}) against per-instance SCA",
        "",
        f"Model `{meta['model']}`; {n} test random instances (seeds {instances[0]['seed']}.."
        f"{instances[-1]['seed']}, `draw_instance(seed)`); ratio = generalist R-bar / SCA (JT&PB) R-bar "
        "per instance, both scored by `baselines.compare`.",
        "",
        "| target | measured | met |",
        "|---|---|---|",
        f"| mean generalist / SCA >= {TARGET_MEAN_RATIO} | {g['mean']:.4f} "
        f"(95% CI {g['ci95'][0]:.4f}-{g['ci95'][1]:.4f}) | {_yes(t['mean_ratio_ge_0.98'])} |",
        f"| no instance below {TARGET_WORST_RATIO} | min {g['min']:.4f}; {g['below_0.90']} of {n} below "
        f"| {_yes(t['no_instance_below_0.90'])} |",
        f"| {n} trajectories >= {TARGET_SPEEDUP:.0f}x cheaper than SCA (batched, reset + observations + "
        f"network + motion) | {c['batch_speedup']:.0f}x ({c['sca_total_s']:.1f} s vs {c['batch_s']:.3f} s; the "
        f"network calls alone: {c['inference_speedup']:.0f}x) | {_yes(t['batch_speedup_ge_1000'])} |",
        f"| paper scenario within {100 * TARGET_PAPER_GAP:.0f}% of JT&PB at every T (mean ratio) | {gap} "
        f"| {_yes(t['paper_within_2pct_every_T'])} |",
        "",
        "## Ratios on the held-out instances",
        "",
        "| ratio | mean (95% CI) | median | min | below 0.98 | below 0.90 |",
        "|---|---|---|---|---|---|",
    ]
    for label, key in (
        ("generalist / SCA", "generalist_over_sca"),
        ("expert (the generalist's DAgger teacher) / SCA", "expert_over_sca"),
        ("HT/PB / SCA", "heuristic_over_sca"),
        ("generalist / HT/PB", "generalist_over_heuristic"),
        ("SCA / upper bound", "sca_over_bound"),
        ("generalist / upper bound", "generalist_over_bound"),
    ):
        s = summary[key]
        lines.append(
            f"| {label} | {s['mean']:.4f} ({s['ci95'][0]:.4f}-{s['ci95'][1]:.4f}) | {s['median']:.4f} "
            f"| {s['min']:.4f} | {s['below_0.98']} | {s['below_0.90']} |"
        )
    lines += [
        "",
        f"SCA statuses: {summary['sca_status_counts']}. The upper bound is loose when the best hover point "
        "is far off the q0-qF route, so SCA / bound is not SCA's optimality gap there.",
        "",
        "![ratios](ratio_hist.png)",
        "",
        "## What makes an instance hard",
        "",
        f"Classes (an instance may have several): {RIS_DOMINATED} = hovering above the RIS beats hovering above "
        f"the user (eq. 13); {SHORT_T} = the flight cannot reach the better landmark p and come back, "
        f"|q0 - p| + |p - qF| > N D; {LONG_DETOUR} = p lies more than {LONG_DETOUR_M:.0f} m from the q0-qF "
        f"segment; {OTHER} = none of these. Largest route / N D over the instances: "
        f"{max(r['route_m'] / r['flight_m'] for r in instances):.2f}.",
        "",
        f"| class | instances | mean ratio | min ratio | among the {WORST_TABLE_ROWS} worst |",
        "|---|---|---|---|---|",
    ]
    for label, s in summary["by_class"].items():
        mean = "-" if s["mean_ratio"] is None else f"{s['mean_ratio']:.4f}"
        low = "-" if s["min_ratio"] is None else f"{s['min_ratio']:.4f}"
        lines.append(f"| {label} | {s['instances']} | {mean} | {low} | {summary['worst_classes'][label]} |")
    lines += [
        "",
        f"The {WORST_TABLE_ROWS} worst instances (hover rates r_G above the user and r_R above the RIS, bps/Hz):",
        "",
        "| seed | T (s) | w_G (m) | x_R (m) | z_R (m) | \\|h_tilde\\| | r_G | r_R | route / N D | off route (m) "
        "| SCA | generalist | ratio | expert ratio | HT/PB ratio | bound | classes |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    by_seed = {r["seed"]: r for r in instances}
    for seed in summary["worst_seeds"]:
        r = by_seed[seed]
        lines.append(
            f"| {seed} | {r['T']:.0f} | ({r['w_G'][0]:.0f}, {r['w_G'][1]:.0f}) | {r['w_R'][0]:.0f} | {r['z_R']:.1f} "
            f"| {r['abs_h_tilde']:.2f} | {r['hover_rate_user']:.3f} | {r['hover_rate_ris']:.3f} "
            f"| {r['route_m'] / r['flight_m']:.2f} | {r['off_route_m']:.0f} | {r['sca_rate']:.4f} "
            f"| {r['generalist_rate']:.4f} | {r['ratio']:.4f} | {r['expert_rate'] / r['sca_rate']:.4f} "
            f"| {r['heuristic_ratio']:.4f} | {r['upper_bound']:.4f} "
            f"| {', '.join(r['classes'])} |"
        )
    lines += [
        "",
        "![worst trajectories](worst_trajectories.png)",
        "",
        f"## Cost of {n} trajectories",
        "",
        "| producer | total wall time (s) | per trajectory (ms) | SCA / this |",
        "|---|---|---|---|",
        f"| SCA (JT&PB), summed per-instance solves (both starts, construction included) | {c['sca_total_s']:.2f} "
        f"| {1e3 * c['sca_total_s'] / n:.1f} | 1x |",
        f"| generalist, one batch: `RisUavRandomVectorEnv(num_envs={n})` reset pinned, then `fly`, "
        f"{c['batch_policy_calls']} batched policy calls (median of {len(c['batch_repeats_s'])} runs) "
        f"| {c['batch_s']:.4f} | {1e3 * c['batch_s'] / n:.3f} | {c['batch_speedup']:.0f}x |",
        f"| of which the reset (instances pinned, channels installed, constant observation entries) "
        f"| {c['batch_reset_s']:.4f} | {1e3 * c['batch_reset_s'] / n:.3f} | |",
        f"| of which the policy's calls alone (normalisation and network, no observation or motion) "
        f"| {c['batch_inference_s']:.4f} | {1e3 * c['batch_inference_s'] / n:.3f} | {c['inference_speedup']:.0f}x |",
        f"| generalist, one at a time (`PolicyMethod`, summed) | {c['serial_total_s']:.3f} "
        f"| {1e3 * c['serial_total_s'] / n:.2f} | {c['serial_speedup']:.0f}x |",
        "",
        f"SCA and one-at-a-time times are measured inside the {meta['jobs']} worker processes, the batch in the "
        f"main process after them ({', '.join(f'{t:.4f}' for t in c['batch_repeats_s'])} s), every process on "
        f"{BLAS_THREADS} BLAS thread; building the vector env took "
        f"{c['batch_construction_s']:.3f} s more (not counted). SCA per instance: median {c['sca_median_s']:.2f} s, "
        f"max {c['sca_max_s']:.2f} s; {c['sca_instances_max_iter']} instance(s) had a start stopped by max_iter "
        "(the heuristic start crawling when the best hover point is far from the user). "
        f"Batched R-bar vs per-instance `compare`: max |difference| = {c['batch_max_abs_diff']:.1e} "
        "bps/Hz.",
        "",
    ]
    if paper:
        lines += [
            "## Paper scenario (Fig. 3 T sweep)",
            "",
            "`Scenario(T=T)` (w_G = (0, 70), w_R = (0, 0), z_R = 40 m), channels of "
            f"`draw_flight(Scenario(T=T), seed)`, seeds {meta['paper_seeds'][0]}..{meta['paper_seeds'][-1]}; "
            f"the generalist flies `{ENV_ID}` pinned to the instance.",
            "",
            "| T (s) | draws | RIS-dominated draws | JT&PB mean | generalist mean | mean ratio | min ratio "
            "| ratio of means | within 2% |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
    for T, v in paper.items():
        lines.append(
            f"| {T} | {v['draws']} | {v['ris_dominated_draws']} | {v['sca_mean']:.4f} | {v['generalist_mean']:.4f} "
            f"| {v['mean_ratio']:.4f} "
            f"| {v['min_ratio']:.4f} | {v['ratio_of_means']:.4f} | {_yes(v['within_2pct'])} |"
        )
    lines += [
        "",
        "## Provenance",
        "",
        *provenance_markdown(meta),
        f"Wall time {meta['wall_time_s']:.0f} s with {meta['jobs']} worker(s).",
        "",
    ]
    return "\n".join(lines)


def plot_histogram(path: Path, instances: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    learned = np.array([r["ratio"] for r in instances])
    heuristic = np.array([r["heuristic_ratio"] for r in instances])
    # The shortfall 1 - ratio on a log axis: the generalist's ratios crowd just below 1,
    # where a linear axis puts them all in one or two bins.
    floor = 1e-6
    bins = np.logspace(np.log10(floor), 0, 37)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for values, name, color, alpha in ((heuristic, "HT/PB", "grey", 0.45), (learned, "generalist", "tab:blue", 0.8)):
        short = 1.0 - values
        at_or_above = int(np.sum(short < floor))
        ax.hist(
            np.clip(short, floor, None),
            bins=bins,
            color=color,
            alpha=alpha,
            label=f"{name} ({at_or_above} with shortfall < {floor:g}, drawn in the first bin)",
        )
    ax.axvline(
        1 - TARGET_WORST_RATIO, color="tab:red", ls=":", label=f"worst-instance target (ratio {TARGET_WORST_RATIO})"
    )
    ax.axvline(1 - TARGET_MEAN_RATIO, color="tab:red", ls="--", label=f"mean target (ratio {TARGET_MEAN_RATIO})")
    ax.axvline(1 - learned.mean(), color="tab:blue", ls="-", label=f"generalist mean (ratio {learned.mean():.4f})")
    ax.set_xscale("log")
    ax.set_xlabel("shortfall to SCA, 1 - R-bar / SCA's R-bar, per instance (log scale)")
    ax.set_ylabel("instances")
    ax.set_title(f"{len(instances)} test RisUavRandom-v0 instances", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.27)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    plt.close(fig)


def plot_worst(path: Path, shown: list[tuple[dict[str, Any], dict[str, NDArray[np.float64]]]]) -> None:
    """Top view of the worst instances: the generalist's trajectory over SCA's and HT/PB's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = Scenario()
    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 2.8 * len(shown)), squeeze=False, sharex=True)
    for ax, (r, q) in zip(axes[:, 0], shown, strict=True):
        ax.plot(q[SCA][:, 0], q[SCA][:, 1], "k-", lw=3, alpha=0.35, label=f"SCA (JT&PB) {r['sca_rate']:.3f}")
        ax.plot(q[HEURISTIC][:, 0], q[HEURISTIC][:, 1], ":", color="grey", label=f"HT/PB {r['heuristic_rate']:.3f}")
        ax.plot(q[LEARNED][:, 0], q[LEARNED][:, 1], "o-", ms=2, lw=1, label=f"generalist {r['generalist_rate']:.3f}")
        ax.plot(*r["w_G"], "r*", ms=12, label=f"user (r_G {r['hover_rate_user']:.2f})")
        ax.plot(*r["w_R"], "bD", ms=7, label=f"RIS, z_R {r['z_R']:.0f} m (r_R {r['hover_rate_ris']:.2f})")
        ax.plot(*base.q_0, "g>", ms=8)
        ax.plot(*base.q_F, "g<", ms=8)
        ax.set_title(
            f"seed {r['seed']}, T = {r['T']:.0f} s: ratio {r['ratio']:.3f} ({', '.join(r['classes'])}); "
            "R-bar in bps/Hz",
            fontsize=9,
        )
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, ncol=3, loc="best")
        ax.set_aspect("equal", adjustable="datalim")
    axes[-1, 0].set_xlabel("x (m)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    plt.close(fig)


BESIDE = ("summary.md", "ratio_hist.png", "worst_trajectories.png")
"""The files a run writes beside its ``--json`` record."""


def configure(parser: argparse.ArgumentParser) -> None:
    """The options of ``ris-uav evaluate``'s "instances" family."""
    parser.add_argument("--episodes", type=positive_int, default=100, help="instances scored (default: %(default)s)")
    parser.add_argument(
        "--paper-draws", type=int, default=10, help="channel draws K per T on the paper scenario (default: %(default)s)"
    )
    parser.add_argument(
        "--paper-T",
        type=int,
        nargs="+",
        default=list(FIG3_T),
        help=f"paper-scenario flight times, s (default {FIG3_T})",
    )
    parser.add_argument(
        "--sca-max-iter",
        type=int,
        default=None,
        help="subproblems per SCA start at most (default: baselines.sca's; lower only for smoke runs)",
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default: %(default)s)")
    parser.add_argument("--worst", type=int, default=4, help="worst instances plotted (default: %(default)s)")


def _check(args: argparse.Namespace) -> None:
    if len(args.model) != 1:
        raise ValueError(f"{len(args.model)} --model: the instances evaluation scores one policy")
    if args.paper_draws < 0:
        raise ValueError(f"--paper-draws {args.paper_draws}: must be >= 0")
    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: must be >= 1")
    if args.worst < 1:
        raise ValueError(f"--worst {args.worst}: must be >= 1")
    if args.sca_max_iter is not None and args.sca_max_iter < 1:
        raise ValueError(f"--sca-max-iter {args.sca_max_iter}: must be >= 1")


def run(args: argparse.Namespace, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path) -> int:
    """The three measurements of one policy; writes ``json_path`` and ``BESIDE`` next to it."""
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    _check(args)
    seeds = scored_seeds(args.seed_range, args.episodes, args.first_draw)
    # The paper draws start at the same index of the range as the instances.
    paper_seeds = scored_seeds(args.seed_range, args.paper_draws, args.first_draw) if args.paper_draws else []
    out = json_path.parent
    claim_outputs([json_path, *(out / name for name in BESIDE)], args.overwrite, "--json")
    threadpool_limits(BLAS_THREADS)
    began = time.perf_counter()
    (policy,) = policies
    model = args.model[0]
    sca_options = {} if args.sca_max_iter is None else {"max_iter": args.sca_max_iter}
    paper_tasks = [(T, seed) for T in sorted(args.paper_T, reverse=True) for seed in paper_seeds]
    progress = None if args.no_progress else lambda it, total: tqdm(it, total=total, desc="instances")
    instances, trajectories, paper = run_instances(str(model), seeds, paper_tasks, sca_options, args.jobs, progress)
    batch = fly_pinned_batch(policy, seeds, env_kwargs)
    for record, rate in zip(instances, fly_expert(seeds, env_kwargs), strict=True):
        record["expert_rate"] = float(rate)
    summary = summarise(instances, paper, cost(instances, batch))
    meta = {
        **provenance(getattr(args, "command_line", None)),
        "model": str(model),
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "policy_metadata": policy.metadata,
        "jobs": args.jobs,
        "sca_options": sca_options,
        "paper_draws": args.paper_draws,
        "paper_seeds": paper_seeds,
        "paper_T": sorted(args.paper_T),
        "wall_time_s": time.perf_counter() - began,
    }
    worst = sorted(instances, key=lambda r: r["ratio"])[: args.worst]
    shown = [(r, trajectories[r["seed"]]) for r in worst]
    plot_histogram(out / "ratio_hist.png", instances)
    plot_worst(out / "worst_trajectories.png", shown)
    record = {
        "meta": meta,
        "summary": summary,
        "instances": instances,
        "paper": paper,
        "batch_average_rate": batch["average_rate"].tolist(),
        "worst_trajectories": {str(r["seed"]): {k: v.tolist() for k, v in q.items()} for r, q in shown},
    }
    write_json(json_path, record)
    text = markdown(summary, instances, meta)
    write_text(out / "summary.md", text)
    print(text)
    print(f"wrote {json_path}, {', '.join(str(out / name) for name in BESIDE)}")
    return 0
