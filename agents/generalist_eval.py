"""The generalist's evaluation against per-instance SCA: the computation behind ``ris-uav generalist``.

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
(``_loaded``, cached per process). The report (tables, figures) is ``agents.generalist_report``.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.stats import bootstrap_ci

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
    from agents.policy import load_policy

    policy = load_policy(model)
    return policy, dict(policy.metadata.get("env_kwargs", {}))


def _methods(model: str, sca_options: dict[str, Any]) -> list[Any]:
    from baselines.compare import HeuristicMethod, PolicyMethod, ScaMethod

    policy, env_kwargs = _loaded(model)
    return [
        ScaMethod(options=dict(sca_options)),
        HeuristicMethod(HEURISTIC, "optimal"),
        PolicyMethod(policy, LEARNED, env_id=ENV_ID, env_kwargs=env_kwargs),
    ]


def landmarks(scenario: Any, channel: Any) -> dict[str, Any]:
    """The two landmarks of an instance (user ``w_G`` and RIS ``w_R``) and the geometry of the
    better one p (higher hover rate, eq. 13 with the optimal phases): its route
    ``|q0 - p| + |p - qF|`` (m), the longest flight ``N D`` (m), and its distance from the
    q0-qF segment (m)."""
    from ris_uav_env.channel import gains, hover_rate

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
    from baselines.compare import compare_with_bound
    from ris_uav_env.variants import draw_instance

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
    from baselines.compare import compare
    from ris_uav_env.phases import draw_flight
    from ris_uav_env.scenario import Scenario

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
    from ris_uav_env.instances import PINNABLE
    from ris_uav_env.variants import draw_instance

    instances = [draw_instance(seed, **env_kwargs) for seed in seeds]
    options = [
        {"scenario": {name: getattr(sc, name) for name in PINNABLE}, "channel": channel} for sc, channel in instances
    ]
    return instances, options


def _score(instances: list[Any], trajectories: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """R-bar (eq. 8, bps/Hz) of each instance's trajectory."""
    from ris_uav_env.phases import average_rate

    return np.array([average_rate(sc, ch, q) for (sc, ch), q in zip(instances, trajectories, strict=True)])


def fly_expert(seeds: list[int], env_kwargs: dict[str, Any]) -> NDArray[np.float64]:
    """R-bar (bps/Hz) per instance of the generalist's teacher, ``agents.imitation.HoverExpert``,
    flown like the generalist in ``RisUavRandomVectorEnv.fly``."""
    from agents.imitation import HoverExpert
    from ris_uav_env.vector import RisUavRandomVectorEnv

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
    from ris_uav_env.vector import RisUavRandomVectorEnv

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
    with ProcessPoolExecutor(max_workers=jobs, initializer=init_worker) as pool:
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
