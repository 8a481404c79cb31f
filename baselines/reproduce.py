"""``ris-uav reproduce``: the paper's Fig. 2 (trajectories at T = 740 s) and Fig. 3 (R-bar vs T).

Every draw k uses seed ``seed + k`` at every T, through ``ris_uav_env.draw_flight`` (the
draw of ``env.reset(seed=seed + k)``); JT&PB, T/NPB, HT/PB and HT/NPB are scored on it by
``baselines.compare`` together with the upper bound of ``baselines.bounds``. The (T, draw)
tasks run in parallel processes. Outputs, under ``--out``: ``fig2.png``, ``fig3.png``,
``fig3.csv`` (one row per T and curve), ``fig3.json`` (every draw, the summary, the checks)
and ``reproduce.md`` (the table, the checks, the command, date and machine).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from baselines.executor import add_backend_arguments, backend_flags, executor_from_args

FIG3_T: tuple[int, ...] = (60, 100, 200, 300, 400, 500, 600, 740)
QUICK_T: tuple[int, ...] = (60, 100, 200)
FIG2_T = 740
METHODS: tuple[str, ...] = ("JT&PB", "T/NPB", "HT/PB", "HT/NPB")
BOUND = "upper bound"
TARGET_RATIO = 0.998
NPB_GAP = "T/NPB - HT/NPB"
NPB_METHODS: tuple[str, ...] = ("T/NPB", "HT/NPB")
PHASE_MEAN = " (phase mean)"
PHASE_STREAM = 1
"""Second key of the seed sequence of the extra NPB phase draws."""
LEARNED = "learned (generalist)"
"""The curve of ``--policy``: a RisUavRandom-v0 policy pinned to the paper instance."""
LEARNED_GAP = 0.02
"""Largest |mean over draws of learned / JT&PB - 1| per T that the check accepts."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=None, help="channel draws K per T (default 50; 3 with --quick)")
    parser.add_argument("--T", type=int, nargs="+", default=None, help=f"flight times in s (default {FIG3_T})")
    parser.add_argument("--seed", type=int, default=0, help="draw k uses seed SEED + k (default 0)")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default results/, results/quick/)")
    parser.add_argument("--quick", action="store_true", help=f"a smoke run: T = {QUICK_T}, 3 draws")
    parser.add_argument(
        "--phase-draws", type=int, default=32, help="phase vectors averaged per flight for the NPB check (default 32)"
    )
    parser.add_argument(
        "--policy",
        type=Path,
        default=None,
        help=f"a RisUavRandom-v0 model zip: adds the curve {LEARNED!r} next to JT&PB",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(parser)


@functools.cache
def _load_generalist(path: str) -> Any:
    """The policy of ``--policy``, loaded once per worker process."""
    from agents.policy import load_policy

    return load_policy(path)


def _curves(records: list[dict[str, Any]]) -> tuple[str, ...]:
    """The method curves of the run: the paper's four, then the learned one if ``--policy``."""
    return (*METHODS, LEARNED) if records and LEARNED in records[0] else METHODS


def _task(T: int, seed: int, phase_draws: int, policy: str | None = None) -> dict[str, Any]:
    """One (T, draw): R-bar of the four methods, the bound, and the SCA statistics.

    The NPB methods are also scored averaged over ``phase_draws`` phase vectors (the one of
    ``draw_flight`` first, then draws of ``default_rng((seed, PHASE_STREAM))``), shared by
    both methods: the same flights with the phase lottery averaged out.
    """
    import numpy as np

    from baselines.compare import compare_seed, paper_methods
    from ris_uav_env.channel import average_rate, draw_flight, draw_random_phases
    from ris_uav_env.scenario import Scenario

    sc = Scenario(T=float(T))
    # A worker solves many draws of each scenario: the compiled DPP problem pays off (sca_scaling.md).
    methods = paper_methods(dpp=True)
    if policy is not None:
        from baselines.compare import PolicyMethod

        generalist = _load_generalist(policy)
        env_kwargs = generalist.metadata.get("env_kwargs", {})
        methods.append(PolicyMethod(generalist, LEARNED, env_id="RisUavRandom-v0", env_kwargs=env_kwargs))
    results, bound = compare_seed(sc, seed, methods)
    record: dict[str, Any] = {"T": T, "seed": seed, BOUND: bound}
    record.update({name: result.average_rate for name, result in results.items()})
    channel, theta = draw_flight(sc, seed, "random")
    rng = np.random.default_rng((seed, PHASE_STREAM))
    thetas = [theta] + [draw_random_phases(sc.M, rng) for _ in range(phase_draws - 1)]
    for name in NPB_METHODS:
        q = results[name].trajectory
        record[name + PHASE_MEAN] = float(np.mean([average_rate(sc, channel, q, "random", t) for t in thetas]))
    for method in methods[:2]:
        sca = method.last_result
        record[f"{method.name} stats"] = {
            "iterations_all_starts": sum(run.iterations for run in sca.runs),
            "iterations": sca.iterations,
            "status": sca.status,
            "wall_time_s": sca.wall_time_s,
            "max_iter_starts": sca.max_iter_stopped,
            "start": next(run.start for run in sca.runs if run.trajectory is sca.trajectory),
        }
    return record


def _summary(records: list[dict[str, Any]], Ts: list[int]) -> dict[int, dict[str, dict[str, float]]]:
    import numpy as np
    from scipy import stats

    out: dict[int, dict[str, dict[str, float]]] = {}
    for T in Ts:
        rows = [r for r in records if r["T"] == T]
        out[T] = {}
        for name in (*_curves(records), BOUND, *(m + PHASE_MEAN for m in NPB_METHODS)):
            x = np.array([r[name] for r in rows])
            half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else 0.0
            out[T][name] = {"mean": float(x.mean()), "ci95": half, "min": float(x.min()), "max": float(x.max())}
        for suffix in ("", PHASE_MEAN):
            diff = np.array([r["T/NPB" + suffix] - r["HT/NPB" + suffix] for r in rows])
            half = (
                float(stats.t.ppf(0.975, diff.size - 1) * diff.std(ddof=1) / np.sqrt(diff.size))
                if diff.size > 1
                else 0.0
            )
            out[T][NPB_GAP + suffix] = {
                "mean": float(diff.mean()),
                "ci95": half,
                "min": float(diff.min()),
                "max": float(diff.max()),
            }
        ratio = np.array([r["JT&PB"] / r[BOUND] for r in rows])
        out[T]["JT&PB / bound"] = {"mean": float(ratio.mean()), "min": float(ratio.min()), "max": float(ratio.max())}
        if LEARNED in _curves(records):
            ratio = np.array([r[LEARNED] / r["JT&PB"] for r in rows])
            out[T][LEARNED + " / JT&PB"] = {
                "mean": float(ratio.mean()),
                "min": float(ratio.min()),
                "max": float(ratio.max()),
                "of_means": out[T][LEARNED]["mean"] / out[T]["JT&PB"]["mean"],
            }
    return out


def _checks(records: list[dict[str, Any]], summary: dict[int, dict[str, dict[str, float]]]) -> dict[str, Any]:
    ratios = [r["JT&PB"] / r[BOUND] for r in records]
    m = {T: {name: s[name]["mean"] for name in METHODS} for T, s in summary.items()}
    ordering = {T: bool(v["JT&PB"] > v["HT/PB"] > v["T/NPB"] >= v["HT/NPB"]) for T, v in m.items()}
    averaged = {
        T: bool(
            s["JT&PB"]["mean"]
            > s["HT/PB"]["mean"]
            > s["T/NPB" + PHASE_MEAN]["mean"]
            >= s["HT/NPB" + PHASE_MEAN]["mean"]
        )
        for T, s in summary.items()
    }
    # T/NPB >= HT/NPB not rejected: the paired difference's 95% CI reaches 0 or above.
    tie_or_better = {T: bool(s[NPB_GAP]["mean"] + s[NPB_GAP]["ci95"] >= 0) for T, s in summary.items()}
    stats = [r["JT&PB stats"] for r in records]
    learned: dict[str, Any] = {}
    if LEARNED in _curves(records):
        within = {T: bool(abs(s[LEARNED + " / JT&PB"]["mean"] - 1) <= LEARNED_GAP) for T, s in summary.items()}
        learned = {
            "learned_within_2pct_of_JTPB": {str(T): ok for T, ok in within.items()},
            "learned_within_2pct_at_every_T": all(within.values()),
            "learned_bound_holds": bool(all(r[LEARNED] <= r[BOUND] for r in records)),
        }
    return {
        **learned,
        "min_sca_over_bound": float(min(ratios)),
        "draws_below_target": int(sum(x < TARGET_RATIO for x in ratios)),
        "target_ratio": TARGET_RATIO,
        "bound_holds": bool(all(r[name] <= r[BOUND] for r in records for name in METHODS)),
        "ordering_JTPB_gt_HTPB_gt_TNPB_ge_HTNPB": {str(T): ok for T, ok in ordering.items()},
        "ordering_holds_at_every_T": all(ordering.values()),
        "ordering_phase_mean_NPB": {str(T): ok for T, ok in averaged.items()},
        "ordering_phase_mean_NPB_holds_at_every_T": all(averaged.values()),
        "TNPB_ge_HTNPB_not_rejected_at_95": {str(T): ok for T, ok in tie_or_better.items()},
        "sca_status_counts": {s: sum(x["status"] == s for x in stats) for s in sorted({x["status"] for x in stats})},
        "sca_runs_stopped_by_max_iter": int(sum(bool(x["max_iter_starts"]) for x in stats)),
        "sca_iterations_max": int(max(x["iterations"] for x in stats)),
        "sca_iterations_all_starts_max": int(max(x["iterations_all_starts"] for x in stats)),
        "sca_wall_time_s_max": float(max(x["wall_time_s"] for x in stats)),
    }


def _machine() -> dict[str, Any]:
    u = platform.uname()
    return {
        "uname": f"{u.system} {u.node} {u.release} {u.version} {u.machine}",
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
    }


def _median_draw(seeds: list[int]) -> int:
    """The seed whose direct-link fading |h_tilde| is the median of ``seeds``: a typical draw."""
    import numpy as np

    from ris_uav_env.channel import draw_flight
    from ris_uav_env.scenario import Scenario

    sc = Scenario(T=float(FIG2_T))
    strength = [abs(draw_flight(sc, seed)[0].h_tilde) for seed in seeds]
    return seeds[int(np.argsort(strength)[len(seeds) // 2])]


def _fig2(out: Path, seed: int) -> dict[str, float]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.compare import compare_seed, paper_methods
    from ris_uav_env.scenario import Scenario

    sc = Scenario(T=float(FIG2_T))
    results, _ = compare_seed(sc, seed, paper_methods())
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    styles = {"JT&PB": ("tab:red", "-", "o"), "T/NPB": ("tab:blue", "--", "s"), "HT/PB": ("k", ":", "^")}
    for name, (color, line, marker) in styles.items():
        q = results[name].trajectory
        label = "HT (HT/PB = HT/NPB)" if name == "HT/PB" else name
        ax.plot(q[:, 0], q[:, 1], line, color=color, marker=marker, markevery=20, ms=4, label=label)
    ax.plot(*sc.w_G, "g*", ms=14, label="user $w_G$")
    ax.plot(*sc.w_R, "mD", ms=9, label="RIS $w_R$")
    ax.plot(*zip(sc.q_0, sc.q_F, strict=True), "kx", ms=8, label="$q_0$, $q_F$")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Fig. 2: UAV trajectories, T = {FIG2_T} s (seed {seed}: median $|\\tilde h|$ of the draws)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig2.png", dpi=150)
    plt.close(fig)
    return {name: r.average_rate for name, r in results.items()}


def _fig3(out: Path, summary: dict[int, dict[str, dict[str, float]]], K: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    Ts = sorted(summary)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    styles = {
        "JT&PB": ("tab:red", "-o"),
        "T/NPB": ("tab:blue", "-s"),
        "HT/PB": ("tab:green", "-^"),
        "HT/NPB": ("tab:purple", "-v"),
    }
    if LEARNED in summary[Ts[0]]:
        styles[LEARNED] = ("tab:orange", "--D")
    for name, (color, fmt) in styles.items():
        mean = np.array([summary[T][name]["mean"] for T in Ts])
        half = np.array([summary[T][name]["ci95"] for T in Ts])
        ax.plot(Ts, mean, fmt, color=color, ms=4, label=name)
        ax.fill_between(Ts, mean - half, mean + half, color=color, alpha=0.2)
    ax.plot(Ts, [summary[T][BOUND]["mean"] for T in Ts], "k--", label="upper bound")
    ax.set_xlabel("T (s)")
    ax.set_ylabel("average achievable rate (bps/Hz)")
    ax.set_title(f"Fig. 3: R-bar vs T, mean of K = {K} draws, 95% CI bands")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig3.png", dpi=150)
    plt.close(fig)


def _markdown(
    command: str, summary: dict[int, dict[str, dict[str, float]]], checks: dict[str, Any], meta: dict[str, Any]
) -> str:
    curves = (*METHODS, LEARNED) if LEARNED in next(iter(summary.values())) else METHODS
    head = "| T (s) | " + " | ".join(curves) + " | upper bound | JT&PB / bound (min) |"
    lines = [head, "|" + "---|" * (len(curves) + 3)]
    for T, s in sorted(summary.items()):
        cells = [f"{s[name]['mean']:.4f} ± {s[name]['ci95']:.4f}" for name in (*curves, BOUND)]
        lines.append(f"| {T} | " + " | ".join(cells) + f" | {s['JT&PB / bound']['min']:.5f} |")
    learned_checks = []
    if LEARNED in curves:
        learned_checks = [
            f"- {LEARNED} / JT&PB per T (mean over draws; min): "
            + "; ".join(
                f"{T}: {s[LEARNED + ' / JT&PB']['mean']:.4f} ({s[LEARNED + ' / JT&PB']['min']:.4f})"
                for T, s in sorted(summary.items())
            )
            + f". Within {100 * LEARNED_GAP:.0f}% at every T: {checks['learned_within_2pct_at_every_T']}; "
            f"below the bound on every draw: {checks['learned_bound_holds']}.",
        ]
    ordering = checks["ordering_JTPB_gt_HTPB_gt_TNPB_ge_HTNPB"]
    failing = [T for T, ok in ordering.items() if not ok]
    return "\n".join(
        [
            "# Reproduction of Figs. 2 and 3 (Li et al., IEEE WCL 2020)",
            "",
            f"R-bar in bps/Hz, mean ± 95% confidence half-width over K = {meta['draws']} channel draws "
            f"(seeds {meta['seed']}..{meta['seed'] + meta['draws'] - 1}, the same draws at every T). "
            "NPB curves use i.i.d. uniform RIS phases drawn once per flight.",
            "",
            *lines,
            "",
            f"![Fig. 2](fig2.png) Fig. 2: the draw of seed {meta['fig2_seed']}, the median |h_tilde| of the K draws.",
            "![Fig. 3](fig3.png)",
            "",
            "## Checks",
            f"- JT&PB / upper bound: min over every draw and T = {checks['min_sca_over_bound']:.5f} "
            f"(target >= {TARGET_RATIO}); draws below target: {checks['draws_below_target']}.",
            f"- Every method's R-bar <= the bound on every draw: {checks['bound_holds']}.",
            f"- Ordering JT&PB > HT/PB > T/NPB >= HT/NPB of the means at every T: "
            f"{checks['ordering_holds_at_every_T']}"
            + (f" (fails at T = {', '.join(failing)})" if failing else "")
            + ".",
            "- T/NPB - HT/NPB, mean ± 95% CI of the paired difference per T (same channel and phases; T/NPB "
            "designs for the expected power over the phases, a flight sees one phase draw): "
            + "; ".join(
                f"{T}: {s[NPB_GAP]['mean']:+.5f} ± {s[NPB_GAP]['ci95']:.5f}" for T, s in sorted(summary.items())
            )
            + ". T/NPB >= HT/NPB is consistent with the draws (not rejected at 95%) at every T: "
            + f"{all(checks['TNPB_ge_HTNPB_not_rejected_at_95'].values())}.",
            f"- With each NPB flight averaged over {meta['phase_draws']} phase draws (same draws for both), "
            "T/NPB - HT/NPB per T: "
            + "; ".join(
                f"{T}: {s[NPB_GAP + PHASE_MEAN]['mean']:+.5f} ± {s[NPB_GAP + PHASE_MEAN]['ci95']:.5f}"
                for T, s in sorted(summary.items())
            )
            + "; ordering JT&PB > HT/PB > T/NPB >= HT/NPB of these means at every T: "
            + f"{checks['ordering_phase_mean_NPB_holds_at_every_T']}.",
            f"- SCA (JT&PB) statuses: {checks['sca_status_counts']}; runs where max_iter stopped a start: "
            f"{checks['sca_runs_stopped_by_max_iter']}; most iterations of the best start "
            f"{checks['sca_iterations_max']}, of all starts together {checks['sca_iterations_all_starts_max']}; "
            f"longest solve {checks['sca_wall_time_s_max']:.2f} s (both starts, construction included, "
            "in a parallel worker).",
            *learned_checks,
            "",
            "## Provenance",
            f"- Command: `{command}`",
            f"- Date (UTC): {meta['date']}; wall time {meta['wall_time_s']:.0f} s with {meta['jobs']} worker(s).",
            f"- Machine: `{meta['machine']['uname']}`, nproc = {meta['machine']['nproc']}, "
            f"Python {meta['machine']['python']}.",
            "",
        ]
    )


def run(args: argparse.Namespace) -> int:
    K = args.draws if args.draws is not None else (3 if args.quick else 50)
    Ts = sorted(args.T if args.T is not None else (QUICK_T if args.quick else FIG3_T))
    if args.phase_draws < 1:
        raise ValueError(f"--phase-draws {args.phase_draws}: must be >= 1")
    if K < 2:
        raise ValueError(f"--draws {K}: need at least 2 draws for a confidence interval")
    if any(T <= 0 for T in Ts):
        raise ValueError(f"--T {Ts}: flight times must be positive")
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ValueError(f"--jobs {jobs}: must be >= 1")
    executor = executor_from_args(args)
    out = args.out if args.out is not None else Path("results/quick" if args.quick else "results")
    out.mkdir(parents=True, exist_ok=True)
    command = (
        f"ris-uav reproduce --draws {K} --T {' '.join(map(str, Ts))} --seed {args.seed} --jobs {jobs} "
        f"--phase-draws {args.phase_draws}{backend_flags(executor)}"
    )
    if args.out is not None:
        command += f" --out {args.out}"
    policy = None
    if args.policy is not None:
        if not args.policy.is_file():
            raise ValueError(f"--policy {args.policy}: no such file")
        policy = str(args.policy)
        command += f" --policy {args.policy}"

    from tqdm import tqdm

    began = time.perf_counter()
    tasks = [(T, args.seed + k) for T in sorted(Ts, reverse=True) for k in range(K)]
    with tqdm(total=len(tasks), desc="Fig. 3 draws", disable=args.no_progress) as bar:
        records = executor.map(_task, [(T, seed, args.phase_draws, policy) for T, seed in tasks], bar.update)
    records.sort(key=lambda r: (r["T"], r["seed"]))
    fig2_seed = _median_draw([args.seed + k for k in range(K)])
    fig2_rates = _fig2(out, fig2_seed)
    summary = _summary(records, Ts)
    checks = _checks(records, summary)
    meta = {
        "command": command,
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S"),
        "machine": _machine(),
        "draws": K,
        "seed": args.seed,
        "T": Ts,
        "jobs": jobs,
        "backend": executor.describe(),
        "phase_draws": args.phase_draws,
        "wall_time_s": time.perf_counter() - began,
        "fig2_seed": fig2_seed,
    }
    _fig3(out, summary, K)
    with open(out / "fig3.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["T_s", "curve", "mean_bps_hz", "ci95_bps_hz", "min_bps_hz", "max_bps_hz", "draws"])
        for T, s in sorted(summary.items()):
            for name in (*_curves(records), BOUND, *(m + PHASE_MEAN for m in NPB_METHODS)):
                v = s[name]
                writer.writerow(
                    [T, name, f"{v['mean']:.6f}", f"{v['ci95']:.6f}", f"{v['min']:.6f}", f"{v['max']:.6f}", K]
                )
    document = {
        "meta": meta,
        "checks": checks,
        "summary": {str(T): s for T, s in summary.items()},
        "fig2": {"seed": fig2_seed, "T": FIG2_T, "rates": fig2_rates},
        "draws": records,
    }
    (out / "fig3.json").write_text(json.dumps(document, indent=1) + "\n")
    (out / "reproduce.md").write_text(_markdown(command, summary, checks, meta))
    print(f"wrote {out}/fig2.png, fig3.png, fig3.csv, fig3.json, reproduce.md in {meta['wall_time_s']:.0f} s")
    print(
        f"min JT&PB / bound = {checks['min_sca_over_bound']:.5f}; "
        f"ordering at every T: {checks['ordering_holds_at_every_T']}"
    )
    if policy is not None:
        print(
            f"{LEARNED} within {100 * LEARNED_GAP:.0f}% of JT&PB at every T: {checks['learned_within_2pct_at_every_T']}"
        )
    return 0
