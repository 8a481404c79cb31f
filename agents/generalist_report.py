"""The report of ``ris-uav generalist``: the summary table (markdown) and two figures."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.generalist_eval import (
    BLAS_THREADS,
    ENV_ID,
    HEURISTIC,
    LEARNED,
    LONG_DETOUR,
    LONG_DETOUR_M,
    OTHER,
    RIS_DOMINATED,
    SCA,
    SHORT_T,
    TARGET_MEAN_RATIO,
    TARGET_PAPER_GAP,
    TARGET_SPEEDUP,
    TARGET_WORST_RATIO,
    WORST_TABLE_ROWS,
)
from ris_uav_env.records import provenance_markdown, save_figure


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

    from ris_uav_env.scenario import Scenario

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
