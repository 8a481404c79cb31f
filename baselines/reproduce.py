"""The paper's Fig. 2 (trajectories at T = 740 s) and Fig. 3 (R-bar vs T): the sweep and its report.

The ``ris-uav reproduce`` command (``agents.reproduce``) parses the arguments and calls
``sweep`` and ``write_report``. Every draw k uses seed ``seed + k`` at every T, through
``ris_uav_env.draw_flight`` (the draw of ``env.reset(seed=seed + k)``); JT&PB, T/NPB, HT/PB
and HT/NPB are scored on it by ``baselines.compare`` together with the upper bound of
``baselines.bounds``. The (T, draw) tasks run in parallel processes or on Ray
(``baselines.executor``); a learned curve is any ``Method`` passed in from above as a
picklable factory (``extra``), so this module never imports ``agents``. Outputs:
``fig2.png``, ``fig3.png``, ``fig3.csv`` (one row per T and curve), ``fig3.json`` (every
draw, the summary, the checks) and ``reproduce.md`` (the table, the checks, the command,
date and machine).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from baselines.compare import compare_seed, paper_methods
from baselines.executor import Executor
from baselines.stats import bootstrap_ci, t_half_width
from ris_uav_env.phases import average_rate, draw_flight, draw_random_phases
from ris_uav_env.records import provenance_markdown, save_figure, write_json, write_text
from ris_uav_env.scenario import Scenario

FIG3_T: tuple[int, ...] = (60, 100, 200, 300, 400, 500, 600, 740)
QUICK_T: tuple[int, ...] = (60, 100, 200)
FIG2_T = 740
METHODS: tuple[str, ...] = ("JT&PB", "T/NPB", "HT/PB", "HT/NPB")
BOUND = "upper bound"
TARGET_RATIO = 0.998
ORDERING: tuple[tuple[str, str, str], ...] = (
    ("JT&PB", ">", "HT/PB"),
    ("HT/PB", ">", "T/NPB"),
    ("T/NPB", ">=", "HT/NPB"),
)
"""The paper's ordering of the means, pair by pair: (higher, relation, lower)."""
NPB_GAP = "T/NPB - HT/NPB"
NPB_METHODS: tuple[str, ...] = ("T/NPB", "HT/NPB")
PHASE_MEAN = " (phase mean)"
PHASE_STREAM = 1
"""Second key of the seed sequence of the extra NPB phase draws."""
LEARNED = "learned (generalist)"
"""The curve of ``--policy``: a RisUavRandom-v0 policy pinned to the paper instance."""
LEARNED_GAP = 0.02
"""Largest |mean over draws of learned / JT&PB - 1| per T that the check accepts."""
OUTPUTS: tuple[str, ...] = ("fig2.png", "fig3.png", "fig3.csv", "fig3.json", "reproduce.md")
"""The files ``write_report`` writes under its folder."""


def _curves(records: list[dict[str, Any]]) -> tuple[str, ...]:
    """The method curves of the run: the paper's four, then the learned one if ``--policy``."""
    return (*METHODS, LEARNED) if records and LEARNED in records[0] else METHODS


def _task(T: int, seed: int, phase_draws: int, extra: Callable[[], Any] | None = None) -> dict[str, Any]:
    """One (T, draw): R-bar of the four methods, the bound, and the SCA statistics.

    The NPB methods are also scored averaged over ``phase_draws`` phase vectors (the one of
    ``draw_flight`` first, then draws of ``default_rng((seed, PHASE_STREAM))``), shared by
    both methods: the same flights with the phase lottery averaged out.
    """
    sc = Scenario(T=float(T))
    # A worker solves many draws of each scenario: the compiled DPP problem pays off (sca_scaling.md).
    methods = paper_methods(dpp=True)
    if extra is not None:
        methods.append(extra())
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


def _summary(records: list[dict[str, Any]], Ts: list[int]) -> dict[int, dict[str, dict[str, Any]]]:
    out: dict[int, dict[str, dict[str, Any]]] = {}
    for T in Ts:
        rows = [r for r in records if r["T"] == T]
        out[T] = {}
        for name in (*_curves(records), BOUND, *(m + PHASE_MEAN for m in NPB_METHODS)):
            x = np.array([r[name] for r in rows])
            out[T][name] = {
                "mean": float(x.mean()),
                "ci95": t_half_width(x),
                # Fig. 3's band: a percentile bootstrap lies within [min, max], so a rate's band never goes below 0
                # (mean -+ the t half-width does, on a few draws).
                "ci95_bootstrap": list(bootstrap_ci(x)),
                "min": float(x.min()),
                "max": float(x.max()),
            }
        # Paired per draw (the same channel for both): the between-draw spread cancels.
        pairs = [(high, low, "") for high, _, low in ORDERING] + [("T/NPB", "HT/NPB", PHASE_MEAN)]
        for high, low, suffix in pairs:
            diff = np.array([r[high + suffix] - r[low + suffix] for r in rows])
            out[T][f"{high} - {low}{suffix}"] = {
                "mean": float(diff.mean()),
                "ci95": t_half_width(diff),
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


def _checks(records: list[dict[str, Any]], summary: dict[int, dict[str, dict[str, Any]]]) -> dict[str, Any]:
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
    pairs = {
        str(T): [
            {
                "higher": high,
                "relation": relation,
                "lower": low,
                "met": bool(m[T][high] > m[T][low] if relation == ">" else m[T][high] >= m[T][low]),
                "difference": s[f"{high} - {low}"]["mean"],
                "ci95": s[f"{high} - {low}"]["ci95"],
            }
            for high, relation, low in ORDERING
        ]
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
        "ordering_pairs": pairs,
        "ordering_phase_mean_NPB": {str(T): ok for T, ok in averaged.items()},
        "ordering_phase_mean_NPB_holds_at_every_T": all(averaged.values()),
        "TNPB_ge_HTNPB_not_rejected_at_95": {str(T): ok for T, ok in tie_or_better.items()},
        "sca_status_counts": {s: sum(x["status"] == s for x in stats) for s in sorted({x["status"] for x in stats})},
        "sca_runs_stopped_by_max_iter": int(sum(bool(x["max_iter_starts"]) for x in stats)),
        "sca_iterations_max": int(max(x["iterations"] for x in stats)),
        "sca_iterations_all_starts_max": int(max(x["iterations_all_starts"] for x in stats)),
        "sca_wall_time_s_max": float(max(x["wall_time_s"] for x in stats)),
    }


def ordering_note(checks: dict[str, Any], draws: int) -> str:
    """The ordering check in words. Where two means are out of order, the 95% CI of their paired
    difference says which it is: a tie (the CI holds 0, the K draws cannot order them) or a
    reversal (the CI excludes 0)."""
    head = "Ordering of the means JT&PB > HT/PB > T/NPB >= HT/NPB"
    notes = []
    for T, pairs in checks["ordering_pairs"].items():
        for pair in (p for p in pairs if not p["met"]):
            high, low = pair["higher"], pair["lower"]
            d, half = pair["difference"], pair["ci95"]
            paired = f"paired difference {d:+.5f} ± {half:.5f} bps/Hz, K = {draws} draws"
            if d + half >= 0:
                notes.append(f"{high} and {low} tie within the 95% CI at T = {T} s ({paired})")
            else:
                notes.append(f"{low} exceeds {high} beyond the 95% CI at T = {T} s ({paired})")
    if not notes:
        return f"{head}: holds at every T (K = {draws} draws)"
    return f"{head}: holds, except that {'; '.join(notes)}"


def _median_draw(seeds: list[int]) -> int:
    """The seed whose direct-link fading |h_tilde| is the median of ``seeds``: a typical draw."""
    sc = Scenario(T=float(FIG2_T))
    strength = [abs(draw_flight(sc, seed)[0].h_tilde) for seed in seeds]
    return seeds[int(np.argsort(strength)[len(seeds) // 2])]


def _fig2(out: Path, seed: int) -> dict[str, float]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = Scenario(T=float(FIG2_T))
    results, _ = compare_seed(sc, seed, paper_methods())
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    # T/NPB and HT often fly the same path (both hover above the user): T/NPB is drawn wide and
    # pale underneath, so both stay visible where they coincide.
    styles = {
        "T/NPB": {"color": "tab:blue", "ls": "-", "lw": 5, "alpha": 0.35, "marker": "s", "ms": 7},
        "HT/PB": {"color": "k", "ls": ":", "lw": 1.5, "marker": "^", "ms": 4},
        "JT&PB": {"color": "tab:red", "ls": "-", "lw": 1.5, "marker": "o", "ms": 4},
    }
    for name, style in styles.items():
        q = results[name].trajectory
        label = "HT (HT/PB = HT/NPB)" if name == "HT/PB" else name
        ax.plot(q[:, 0], q[:, 1], markevery=20, label=label, **style)
        # q[1..N] are the design; the flight ends with the move q[N] -> q[N+1] = qF, at most D by eq. (1).
        ax.plot(*zip(q[-1], sc.q_F, strict=True), color=style["color"], ls="--", lw=1.2)
    ax.plot([], [], color="0.3", ls="--", lw=1.2, label="last move $q[N] \\to q_F$ (eq. 1)")
    ax.plot(*sc.w_G, "g*", ms=14, label="user $w_G$")
    ax.plot(*sc.w_R, "mD", ms=9, label="RIS $w_R$")
    ax.plot(*zip(sc.q_0, sc.q_F, strict=True), "kx", ms=8, label="$q_0$, $q_F$")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Fig. 2: UAV trajectories, T = {FIG2_T} s (seed {seed}: median $|\\tilde h|$ of the draws)")
    ax.grid(alpha=0.3)
    # Below the axes: inside, the legend hid the T/NPB and HT paths.
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)
    fig.tight_layout()
    save_figure(fig, out / "fig2.png", dpi=150)
    plt.close(fig)
    return {name: r.average_rate for name, r in results.items()}


def _fig3(out: Path, summary: dict[int, dict[str, dict[str, Any]]], K: int) -> None:
    """Fig. 3 in two panels: R-bar vs T with 95% CI bands, and below it the curves that
    overlap JT&PB at this scale (the learned one, the bound) as their gap to JT&PB in %."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Ts = sorted(summary)
    fig, (ax, gap) = plt.subplots(
        2, 1, figsize=(6.4, 6.0), sharex=True, gridspec_kw={"height_ratios": [2.2, 1.0], "hspace": 0.08}
    )
    # JT&PB last and on top; the curves that lie on it are hollow or dotted, so it shows through.
    styles = {
        "HT/NPB": {"color": "tab:purple", "ls": "-", "marker": "v", "ms": 4},
        "T/NPB": {"color": "tab:blue", "ls": "--", "marker": "s", "ms": 4, "mfc": "none"},
        "HT/PB": {"color": "tab:green", "ls": "-", "marker": "^", "ms": 4},
        LEARNED: {"color": "tab:orange", "ls": "--", "marker": "D", "ms": 8, "mfc": "none", "mew": 1.2},
        "JT&PB": {"color": "tab:red", "ls": "-", "marker": "o", "ms": 4, "lw": 1.6},
    }
    for name, style in styles.items():
        if name not in summary[Ts[0]]:
            continue
        mean = np.array([summary[T][name]["mean"] for T in Ts])
        low, high = np.array([summary[T][name]["ci95_bootstrap"] for T in Ts]).T
        ax.plot(Ts, mean, label=name, zorder=3, **style)
        ax.fill_between(Ts, low, high, color=style["color"], alpha=0.15, lw=0)
    ax.plot(Ts, [summary[T][BOUND]["mean"] for T in Ts], ":", color="k", lw=1.4, label=BOUND, zorder=4)
    ax.set_ylabel("average achievable rate R-bar (bps/Hz)")
    ax.set_title(f"Fig. 3: R-bar vs T, mean of K = {K} draws, 95% bootstrap CI bands", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="lower right")
    sca = np.array([summary[T]["JT&PB"]["mean"] for T in Ts])
    for name in (LEARNED, BOUND):
        if name in summary[Ts[0]]:
            style = styles.get(name, {"color": "k", "ls": ":", "lw": 1.4})
            ratio = np.array([summary[T][name]["mean"] for T in Ts]) / sca
            gap.plot(Ts, 100 * (ratio - 1), label=name, **style)
    gap.axhline(0.0, color="tab:red", lw=1.6, label="JT&PB")
    gap.set_xlabel("flight time T (s)")
    gap.set_ylabel("mean / JT&PB mean - 1 (%)")
    gap.grid(alpha=0.3)
    gap.legend(fontsize=8, loc="lower right")
    fig.subplots_adjust(left=0.12, right=0.97, top=0.95, bottom=0.09)
    save_figure(fig, out / "fig3.png", dpi=150)
    plt.close(fig)


def _markdown(
    command: str, summary: dict[int, dict[str, dict[str, Any]]], checks: dict[str, Any], meta: dict[str, Any]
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
            f"- {ordering_note(checks, meta['draws'])}.",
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
            "",
            *provenance_markdown(meta),
            f"Wall time {meta['wall_time_s']:.0f} s with {meta['jobs']} worker(s).",
            "",
        ]
    )


def sweep(
    Ts: list[int],
    draws: int,
    seed: int = 0,
    phase_draws: int = 32,
    jobs: int = 1,
    extra: Callable[[], Any] | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Every (T, draw) task of Fig. 3 through ``executor`` (default: a local pool of ``jobs``
    processes; ``baselines.executor`` also runs them on Ray); records sorted by (T, seed).
    Each task carries its seed, so the records are the same whatever the backend.

    ``extra`` (picklable, called once per task) gives one more ``Method`` to score on every
    draw, e.g. a learned policy; its curve is named by the method (``LEARNED`` for the
    generalist of ``ris-uav reproduce --policy``).
    """
    from tqdm import tqdm

    executor = executor if executor is not None else Executor("local", jobs)
    tasks = [(T, seed + k, phase_draws, extra) for T in sorted(Ts, reverse=True) for k in range(draws)]
    with tqdm(total=len(tasks), desc="Fig. 3 draws", disable=not progress) as bar:
        records = executor.map(_task, tasks, bar.update)
    records.sort(key=lambda r: (r["T"], r["seed"]))
    return records


def write_report(out: Path, records: list[dict[str, Any]], meta: dict[str, Any]) -> dict[str, Any]:
    """Fig. 2 (on the median draw), Fig. 3, ``fig3.csv``, ``fig3.json`` and ``reproduce.md``
    under ``out``; ``meta`` is the provenance plus ``draws``, ``seed``, ``T``, ``jobs``,
    ``phase_draws`` and ``wall_time_s``. Returns the checks."""
    K, Ts = meta["draws"], meta["T"]
    fig2_seed = _median_draw([meta["seed"] + k for k in range(K)])
    fig2_rates = _fig2(out, fig2_seed)
    summary = _summary(records, Ts)
    checks = _checks(records, summary)
    meta = {**meta, "fig2_seed": fig2_seed}
    _fig3(out, summary, K)
    rows = [["T_s", "curve", "mean_bps_hz", "ci95_bps_hz", "min_bps_hz", "max_bps_hz", "draws"]]
    for T, s in sorted(summary.items()):
        for name in (*_curves(records), BOUND, *(m + PHASE_MEAN for m in NPB_METHODS)):
            v = s[name]
            rows.append([T, name, f"{v['mean']:.6f}", f"{v['ci95']:.6f}", f"{v['min']:.6f}", f"{v['max']:.6f}", K])
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerows(rows)
    write_text(out / "fig3.csv", buffer.getvalue())
    document = {
        "meta": meta,
        "checks": checks,
        "summary": {str(T): s for T, s in summary.items()},
        "fig2": {"seed": fig2_seed, "T": FIG2_T, "rates": fig2_rates},
        "draws": records,
    }
    write_json(out / "fig3.json", document)
    write_text(out / "reproduce.md", _markdown(meta["command"], summary, checks, meta))
    return checks
