"""``ris-uav compare`` (``--env RisUav-v0``): R-bar against the RIS phase resolution b and against the CSI error eps.

Two sweeps over seeded channel draws (draw k: seed ``seed + k``, the draw of
``env.reset(seed=seed + k)``, the same draws for every b, eps and T):

* **b-bit phases** at each ``--bits-T``: JT&PB (SCA, Algorithm 1, continuous phases) and
  HT/PB with continuous phases; then for each b the continuous SCA trajectory flown with
  b-bit phases ("SCA, quantise after"), the quantisation-aware SCA (``baselines.discrete``,
  the RIS amplitude scaled by sinc(pi / 2^b)) and the heuristic, all scored with the
  optimal discrete rule (``phase_rule="optimal"``). Also recorded: the nearest rule on the
  quantise-after trajectory (per-slot gain of optimal over nearest) and the
  quantisation-aware model's own R-bar (how close the sinc approximation is at M = 90).
* **Imperfect CSI** at ``--csi-T``: for each eps, SCA designed on the estimate and flown with
  eq. (12) phases on the estimate, scored on the true channel; the perfect-CSI JT&PB (a
  genie reference); the same genie trajectory flown with the estimated phases; HT/PB with
  the estimated phases. ``--csi-refresh slot`` re-estimates the channel every slot (the
  design made before the flight sees slot 1's estimate, the phases each slot's own).

Every method is scored through ``baselines.compare`` (``average_rate`` of the variant's phase
model); the continuous upper bound (``baselines.bounds``) is checked against every R-bar.
The draws run in a ``ProcessPoolExecutor``. ``--parts bench`` adds the throughput of the
variant envs against CartPole-v1 (``ris_uav_env.bench``). Outputs under ``--out`` (default a
fresh folder under runs/): ``variants.md``, ``variants.json``, ``bits.png``, ``csi.png``,
``bench.md``, ``bench.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.bounds import upper_bound
from baselines.compare import HeuristicMethod, ScaMethod, compare
from baselines.executor import process_pool
from baselines.stats import t_half_width
from ris_uav_env.bench import bench_single, bench_vector
from ris_uav_env.phases import draw_flight, make_phase_model, slot_rates
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.scenario import Scenario

BITS: tuple[int, ...] = (1, 2, 3, 4)
BITS_T: tuple[int, ...] = (740, 100)
CSI_EPS: tuple[float, ...] = (0.0, 0.01, 0.05, 0.1, 0.2, 0.5)
CSI_T = 740
CONTINUOUS = "continuous"

QUANTISE_AFTER = "SCA, quantise after"
QUANT_AWARE = "SCA, quantisation-aware"
HEURISTIC = "HT"
BITS_METHODS: tuple[str, ...] = (QUANTISE_AFTER, QUANT_AWARE, HEURISTIC)
NEAREST = "SCA, quantise after, nearest rule"
MODEL = "quantisation-aware model (design objective)"

ON_ESTIMATE = "SCA on the estimate"
GENIE = "JT&PB, perfect CSI (genie)"
GENIE_ESTIMATED = "genie trajectory, estimated phases"
CSI_HEURISTIC = "HT/PB"
CSI_METHODS: tuple[str, ...] = (ON_ESTIMATE, GENIE, GENIE_ESTIMATED, CSI_HEURISTIC)
BOUND = "upper bound"
GAIN_RESOLUTION = 1e-9
"""bps/Hz: a per-slot gain of the optimal rule over the nearest one counts above this."""


@dataclass
class FixedTrajectory:
    """A method that flies a trajectory designed elsewhere (N, 2) in m, under ``phase_mode``."""

    name: str
    phase_mode: str
    q: NDArray[np.float64]

    def trajectory(self, scenario: Any, channel: Any) -> NDArray[np.float64]:
        return self.q


def _bits_task(T: int, seed: int, bits: tuple[int, ...]) -> dict[str, Any]:
    """One draw at one T: every b-bit method, the continuous references and the bound."""
    from baselines import discrete

    sc = Scenario(T=float(T))
    channel, _ = draw_flight(sc, seed)
    sca = ScaMethod(options={"dpp": True})
    continuous = compare(sc, channel, [sca, HeuristicMethod("HT/PB", "optimal")])
    q_c = continuous["JT&PB"].trajectory
    record: dict[str, Any] = {
        "T": T,
        "seed": seed,
        BOUND: upper_bound(sc, channel),
        CONTINUOUS: {
            QUANTISE_AFTER: continuous["JT&PB"].average_rate,
            QUANT_AWARE: continuous["JT&PB"].average_rate,  # sinc(0) = 1: the same problem
            HEURISTIC: continuous["HT/PB"].average_rate,
        },
    }
    for b in bits:
        model = make_phase_model(phase_bits=b)
        methods = [
            FixedTrajectory(QUANTISE_AFTER, model.name, q_c),
            ScaMethod(QUANT_AWARE, model.name, solver="discrete", options={"bits": b, "dpp": True}),
            HeuristicMethod(HEURISTIC, model.name),
        ]
        results = compare(sc, channel, methods)
        entry: dict[str, Any] = {name: r.average_rate for name, r in results.items()}
        optimal = slot_rates(sc, channel, q_c, model)
        nearest = slot_rates(sc, channel, q_c, make_phase_model(phase_bits=b, phase_rule="nearest"))
        gain = optimal - nearest
        entry[NEAREST] = float(nearest.mean())
        entry["optimal - nearest, mean per slot"] = float(gain.mean())
        entry["optimal - nearest, min per slot"] = float(gain.min())
        # Beyond float rounding: the sweep's running sums can differ from the nearest rule's
        # by an ulp on slots where the two choose the same phases.
        entry["slots where optimal > nearest"] = float(np.mean(gain > GAIN_RESOLUTION))
        entry[MODEL] = discrete.model_rate(sc, channel, results[QUANT_AWARE].trajectory, b)
        record[str(b)] = entry
    return record


def _csi_task(T: int, seed: int, eps_values: tuple[float, ...], refresh: str = "flight") -> dict[str, Any]:
    """One draw: every CSI method at every eps (estimates refreshed per ``refresh``), and the bound."""
    sc = Scenario(T=float(T))
    channel, _ = draw_flight(sc, seed)
    genie = ScaMethod(GENIE, options={"dpp": True})
    q_g = genie.trajectory(sc, channel)
    record: dict[str, Any] = {"T": T, "seed": seed, "refresh": refresh, BOUND: upper_bound(sc, channel)}
    for eps in eps_values:
        model = make_phase_model(csi_error=eps, csi_refresh=refresh)
        _, state = draw_flight(sc, seed, model)  # the channel is drawn first: the same one
        methods = [
            ScaMethod(ON_ESTIMATE, model.name, options={"dpp": True}),
            FixedTrajectory(GENIE, "optimal", q_g),
            FixedTrajectory(GENIE_ESTIMATED, model.name, q_g),
            HeuristicMethod(CSI_HEURISTIC, model.name),
        ]
        results = compare(sc, channel, methods, theta=state)
        record[f"{eps:g}"] = {name: r.average_rate for name, r in results.items()}
    return record


def _stats(values: list[float]) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    return {"mean": float(x.mean()), "ci95": t_half_width(x), "min": float(x.min()), "max": float(x.max())}


def summarise(
    bits_records: list[dict[str, Any]], csi_records: list[dict[str, Any]], extra: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Means with 95% CIs (Student t over the draws) and the checks. ``extra`` names methods
    added to the records where they were flown (trained policies, ``agents.figures``);
    their paired ratios are summarised at those levels too."""
    bits_summary: dict[str, Any] = {}
    for T in sorted({r["T"] for r in bits_records}, reverse=True):
        rows = [r for r in bits_records if r["T"] == T]
        levels = [k for k in rows[0] if k not in ("T", "seed", BOUND)]
        per: dict[str, Any] = {}
        for level in levels:
            keys = [k for k in rows[0][level] if isinstance(rows[0][level][k], float)]
            per[level] = {k: _stats([r[level][k] for r in rows]) for k in keys}
            if level != CONTINUOUS:
                kept = [r[level][QUANTISE_AFTER] / r[CONTINUOUS][QUANTISE_AFTER] for r in rows]
                per[level]["rate kept by quantising (vs continuous SCA)"] = _stats(kept)
                aware = [r[level][QUANT_AWARE] / r[level][QUANTISE_AFTER] for r in rows]
                per[level]["quantisation-aware / quantise after"] = _stats(aware)
                model = [r[level][MODEL] / r[level][QUANT_AWARE] for r in rows]
                per[level]["model R-bar / achieved R-bar (quantisation-aware)"] = _stats(model)
            # Paired per draw: the between-draw spread of R-bar cancels in the ratio.
            names = (*BITS_METHODS, *(e for e in extra if e in rows[0][level]))
            per[level]["ratio to continuous JT&PB"] = {
                name: _stats([r[level][name] / r[CONTINUOUS][QUANTISE_AFTER] for r in rows]) for name in names
            }
        per[BOUND] = _stats([r[BOUND] for r in rows])
        bits_summary[str(T)] = per
    csi_summary: dict[str, Any] = {}
    for T in sorted({r["T"] for r in csi_records}):
        rows = [r for r in csi_records if r["T"] == T]
        levels = [k for k in rows[0] if k not in ("T", "seed", "refresh", BOUND)]
        present = {level: (*CSI_METHODS, *(e for e in extra if e in rows[0][level])) for level in levels}
        csi_summary[str(T)] = {
            level: {
                **{name: _stats([r[level][name] for r in rows]) for name in present[level]},
                "ratio to the genie": {
                    name: _stats([r[level][name] / r[level][GENIE] for r in rows]) for name in present[level]
                },
            }
            for level in levels
        }
        csi_summary[str(T)][BOUND] = _stats([r[BOUND] for r in rows])
    rates = [
        (r[BOUND], value)
        for r in bits_records
        for level, entry in r.items()
        if isinstance(entry, dict)
        for name, value in entry.items()
        if name in BITS_METHODS or name == NEAREST
    ]
    rates += [
        (r[BOUND], entry[name])
        for r in csi_records
        for entry in r.values()
        if isinstance(entry, dict)
        for name in CSI_METHODS
    ]
    gains = [
        entry["optimal - nearest, min per slot"]
        for r in bits_records
        for entry in r.values()
        if isinstance(entry, dict) and "optimal - nearest, min per slot" in entry
    ]
    checks = {
        "bound_holds_for_every_method_and_draw": bool(all(value <= bound for bound, value in rates)),
        "rates_checked_against_bound": len(rates),
        "optimal_never_below_nearest_on_any_slot": bool(all(g >= 0 for g in gains)),
        "smallest_optimal_minus_nearest_per_slot": float(min(gains)) if gains else None,
    }
    refresh = csi_records[0].get("refresh", "flight") if csi_records else "flight"
    return {"bits": bits_summary, "csi": csi_summary, "csi_refresh": refresh, "checks": checks}


def _refreshed(summary: dict[str, Any]) -> str:
    """A title's note when the CSI sweep re-estimated the channel every slot."""
    return ", estimate refreshed every slot" if summary.get("csi_refresh") == "slot" else ""


def _fmt(s: dict[str, float], digits: int = 4) -> str:
    return f"{s['mean']:.{digits}f} ± {s['ci95']:.{digits}f}"


def report_markdown(summary: dict[str, Any], meta: dict[str, Any]) -> str:
    lines = ["# Realistic RIS: b-bit phases and imperfect CSI", "", *provenance_markdown(meta), ""]
    lines += [
        f"K = {meta['draws']} channel draws (seeds {meta['seed']}..{meta['seed'] + meta['draws'] - 1}), "
        f"R-bar in bps/Hz, mean ± 95% CI (Student t); wall time {meta['wall_time_s']:.0f} s with "
        f"{meta['jobs']} worker processes.",
        "",
    ]
    for T, per in summary["bits"].items():
        lines += [f"## R-bar against the phase bits b, T = {T} s", ""]
        levels = [k for k in per if k not in (BOUND,)]
        rows = []
        for level in levels:
            label = "continuous" if level == CONTINUOUS else f"b = {level}"
            rows.append([label, *(_fmt(per[level][m]) for m in BITS_METHODS)])
        lines += markdown_table(["phases", *BITS_METHODS], rows)
        lines += ["", f"Upper bound (continuous phases): {_fmt(per[BOUND])}.", ""]
        rows = []
        for level in levels:
            if level == CONTINUOUS:
                continue
            p = per[level]
            rows.append(
                [
                    f"b = {level}",
                    f"{p['rate kept by quantising (vs continuous SCA)']['mean']:.4f}",
                    f"{p['quantisation-aware / quantise after']['mean']:.5f} "
                    f"(min {p['quantisation-aware / quantise after']['min']:.5f}, "
                    f"max {p['quantisation-aware / quantise after']['max']:.5f})",
                    f"{p[MODEL]['mean']:.4f} vs {p[QUANT_AWARE]['mean']:.4f} "
                    f"(ratio {p['model R-bar / achieved R-bar (quantisation-aware)']['mean']:.4f})",
                    f"{_fmt(p[NEAREST])}",
                    f"{p['optimal - nearest, mean per slot']['mean']:.2e}",
                    f"{100 * p['slots where optimal > nearest']['mean']:.1f}%",
                ]
            )
        lines += markdown_table(
            [
                "b",
                "rate kept (quantise after / continuous SCA)",
                "quantisation-aware / quantise after",
                "sinc model R-bar vs achieved (quantisation-aware trajectory)",
                "nearest rule R-bar (quantise-after trajectory)",
                "optimal - nearest, mean per slot (bps/Hz)",
                "slots where optimal > nearest (by > 1e-9 bps/Hz)",
            ],
            rows,
        )
        lines.append("")
    for T, per in summary["csi"].items():
        lines += [f"## R-bar against the CSI error eps (NMSE), T = {T} s{_refreshed(summary)}", ""]
        levels = [k for k in per if k != BOUND]
        rows = [[level, *(_fmt(per[level][m]) for m in CSI_METHODS)] for level in levels]
        lines += markdown_table(["eps", *CSI_METHODS], rows)
        lines += ["", f"Upper bound (perfect CSI, continuous phases): {_fmt(per[BOUND])}.", ""]
    lines += ["## Checks", "", "```", *(f"{k}: {v}" for k, v in summary["checks"].items()), "```", ""]
    return "\n".join(lines)


def _figures(
    out: Path, summary: dict[str, Any], extra_styles: dict[str, tuple[str, str, str]] | None = None, suffix: str = ""
) -> list[Path]:
    """``bits{suffix}.png`` and ``csi{suffix}.png``; ``extra_styles`` (colour, line, marker) adds
    the methods of ``summarise``'s ``extra``, drawn at the levels where they were flown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    extra_styles = extra_styles or {}
    styles = {
        QUANTISE_AFTER: ("tab:red", "-", "o"),
        QUANT_AWARE: ("tab:blue", "--", "s"),
        HEURISTIC: ("k", ":", "^"),
        **extra_styles,
    }
    if summary["bits"]:
        Ts = list(summary["bits"])
        fig, axes = plt.subplots(2, len(Ts), figsize=(5.4 * len(Ts), 7.6), squeeze=False)
        for col, T in enumerate(Ts):
            per = summary["bits"][T]
            levels = [k for k in per if k not in (BOUND, CONTINUOUS)] + [CONTINUOUS]
            x = np.arange(1, len(levels) + 1, dtype=float)
            for row, ax in enumerate(axes[:, col]):
                for j, (name, (color, line, marker)) in enumerate(styles.items()):
                    shown = [i for i, level in enumerate(levels) if name in per[level]]
                    if not shown:
                        continue
                    stats = [per[levels[i]][name] if row == 0 else per[levels[i]]["ratio to continuous JT&PB"][name]
                             for i in shown]  # fmt: skip
                    # A small horizontal offset keeps overlapping curves visible.
                    ax.errorbar(x[shown] + 0.07 * (j - 1), [s["mean"] for s in stats], yerr=[s["ci95"] for s in stats],
                                color=color, ls=line, marker=marker, ms=5, capsize=3, label=name)  # fmt: skip
                if row == 0:
                    ax.axhline(per[BOUND]["mean"], color="0.5", lw=0.8, ls="-.", label="upper bound (continuous)")
                    ax.set_ylabel("average rate R-bar (bps/Hz)")
                    ax.set_title(f"T = {T} s: R-bar, mean ± 95% CI")
                else:
                    ax.set_ylabel("R-bar / continuous JT&PB (same draw)")
                    ax.set_title(f"T = {T} s: paired ratio, mean ± 95% CI")
                ax.set_xticks(x, [("cont." if level == CONTINUOUS else level) for level in levels])
                ax.set_xlabel("RIS phase resolution b (bits)")
                ax.grid(alpha=0.3)
        handles, labels = axes[0][0].get_legend_handles_labels()
        # Below the panels, as in the CSI figure, where it hides no error bar; four entries a row.
        rows = -(-len(labels) // 4)
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0.02 + 0.025 * rows, 1, 1))
        path = out / f"bits{suffix}.png"
        save_figure(fig, path, dpi=120)
        plt.close(fig)
        written.append(path)
    if summary["csi"]:
        csi_styles = {
            ON_ESTIMATE: ("tab:red", "-", "o"),
            GENIE: ("tab:green", "--", "D"),
            GENIE_ESTIMATED: ("tab:purple", "-.", "v"),
            CSI_HEURISTIC: ("k", ":", "^"),
            **extra_styles,
        }
        for T, per in summary["csi"].items():
            fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.4))
            levels = [k for k in per if k != BOUND]
            x = np.arange(len(levels), dtype=float)  # equally spaced: eps spans two decades
            for col, ax in enumerate(axes):
                for j, (name, (color, line, marker)) in enumerate(csi_styles.items()):
                    shown = [i for i, level in enumerate(levels) if name in per[level]]
                    if not shown:
                        continue
                    stats = [per[levels[i]][name] if col == 0 else per[levels[i]]["ratio to the genie"][name]
                             for i in shown]  # fmt: skip
                    means, half = [s["mean"] for s in stats], [s["ci95"] for s in stats]
                    ax.errorbar(x[shown] + 0.06 * (j - 1.5), means, yerr=half,
                                color=color, ls=line, marker=marker, ms=5, capsize=3, label=name)  # fmt: skip
                ax.set_xticks(x, levels)
                ax.set_xlabel("CSI error eps (NMSE of the small-scale estimate)")
                ax.grid(alpha=0.3)
            axes[0].axhline(per[BOUND]["mean"], color="0.5", lw=0.8, ls="-.", label="upper bound (perfect CSI)")
            axes[0].set_ylabel("average rate R-bar (bps/Hz)")
            axes[0].set_title(f"T = {T} s{_refreshed(summary)}: R-bar, mean ± 95% CI")
            axes[1].set_ylabel("R-bar / genie JT&PB (same draw)")
            axes[1].set_title(f"T = {T} s: paired ratio, mean ± 95% CI")
            handles, labels = axes[0].get_legend_handles_labels()
            # Below the panels, where it hides no error bar; four entries a row.
            rows = -(-len(labels) // 4)
            fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False)
            fig.tight_layout(rect=(0, 0.05 + 0.035 * rows, 1, 1))
            path = out / f"csi{suffix}.png"
            save_figure(fig, path, dpi=120)
            plt.close(fig)
            written.append(path)
    return written


def sweep(args: argparse.Namespace) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run every (sweep, T, draw) task in ``args.jobs`` processes; records sorted by T and seed."""
    tasks: list[tuple[Any, ...]] = [
        (_bits_task, T, args.seed + k, (tuple(args.bits),)) for T in args.bits_T for k in range(args.draws)
    ]
    tasks += [
        (_csi_task, T, args.seed + k, (tuple(args.eps), args.csi_refresh))
        for T in args.csi_T
        for k in range(args.draws)
    ]
    bits_records: list[dict[str, Any]] = []
    csi_records: list[dict[str, Any]] = []
    began = time.perf_counter()
    with process_pool(args.jobs) as pool:
        futures = {pool.submit(task, T, seed, *extra): task for task, T, seed, extra in tasks}
        for done, future in enumerate(as_completed(futures), 1):
            (bits_records if futures[future] is _bits_task else csi_records).append(future.result())
            if done % max(1, len(tasks) // 20) == 0 or done == len(tasks):
                print(f"{done}/{len(tasks)} tasks, {time.perf_counter() - began:.0f} s", flush=True)
    key = lambda r: (-r["T"], r["seed"])  # noqa: E731
    return sorted(bits_records, key=key), sorted(csi_records, key=key)


def bench(out: Path, command: str, seconds: float, repeats: int, bits: tuple[int, ...]) -> dict[str, Any]:
    """Single-env steps/s against CartPole-v1 and native vector throughput at 1024 envs for
    the b-bit envs (optimal rule, M = 90) and the CSI env (eps = 0.1, one estimate per flight
    and one per slot), in one run."""
    settings = {"seconds": seconds, "repeats": repeats, "sizes": [1024]}
    cases = {f"phase_bits={b}": {"phase_bits": b} for b in bits}
    cases["csi_error=0.1"] = {"csi_error": 0.1}
    cases["csi_error=0.1, csi_refresh=slot"] = {"csi_error": 0.1, "csi_refresh": "slot"}
    cases["paper (continuous, perfect CSI)"] = {}
    targets = {name: 0.25 if name.startswith("phase_bits") else 0.5 for name in cases}
    record: dict[str, Any] = {**provenance(command), "settings": settings, "cases": {}}
    for name, kwargs in cases.items():
        single = bench_single({**settings, "env_kwargs": kwargs})
        vector = bench_vector({**settings, "env_kwargs": kwargs})
        record["cases"][name] = {"env_kwargs": kwargs, "single": single, "vector": vector, "target": targets[name]}
        print(f"{name}: {single['ratio_vs_cartpole']:.2f}x CartPole", flush=True)
    rows = []
    for name, case in record["cases"].items():
        single = case["single"]
        ours = single["results"]["RisUav-v0"]["steps_per_s"]
        cart = single["results"]["CartPole-v1"]["steps_per_s"]
        v = case["vector"]["rows"][0]
        rows.append(
            [
                name,
                f"{ours / 1e3:.1f} k",
                f"{cart / 1e3:.1f} k",
                f"{single['ratio_vs_cartpole']:.2f}x",
                f">= {case['target']}x",
                "yes" if single["ratio_vs_cartpole"] >= case["target"] else "**no**",
                f"{v['results']['native']['steps_per_s'] / 1e6:.2f} M",
                f"{v['ratio_vs_cartpole_vector']:.2f}x",
                f"{v['speedup_vs_sync']:.0f}x",
            ]
        )
    lines = [
        "# Throughput of the realistic-RIS envs",
        "",
        *provenance_markdown(record),
        "",
        "`RisUav-v0` with the env arguments below (M = 90, T = 740 s, b-bit envs with the optimal rule), "
        "single env against CartPole-v1 measured alternately in the same run (best of "
        f"{repeats}, ~{seconds:g} s each), and the native vector env at 1024 envs against CartPoleVectorEnv "
        "and SyncVectorEnv.",
        "",
        *markdown_table(
            [
                "env arguments",
                "single steps/s",
                "CartPole-v1 steps/s",
                "ratio",
                "target",
                "met",
                "vector env-steps/s (1024 envs)",
                "vs CartPoleVectorEnv",
                "vs SyncVectorEnv",
            ],
            rows,
        ),
        "",
    ]
    write_json(out / "bench.json", record)
    write_text(out / "bench.md", "\n".join(lines))
    return record


SWEEP_KEYS: tuple[str, ...] = ("bits_draws", "csi_draws", "draws", "seed")
"""What a ``variants.json`` holds for ``--parts report`` and ``ris-uav figures``."""


def read_sweep(path: Path, report: bool = False) -> dict[str, Any]:
    """The record of a sweep (``variants.json``), checked before anything is written: a JSON
    object with ``SWEEP_KEYS`` whose draws summarise (and, with ``report``, whose metadata makes
    the markdown report).

    Raises:
        FileNotFoundError: no such file.
        ValueError: naming the file, when it is not JSON or not such a record.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (the variants.json of `ris-uav compare`)")
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a JSON file ({exc})") from exc
    missing = [key for key in SWEEP_KEYS if key not in record] if isinstance(record, dict) else list(SWEEP_KEYS)
    if missing:
        raise ValueError(f"{path}: not a record of `ris-uav compare` (no {', '.join(missing)})")
    try:
        summary = summarise(record["bits_draws"], record["csi_draws"])
        if report:
            report_markdown(summary, record)
    except (KeyError, TypeError, IndexError, AttributeError, ValueError, ZeroDivisionError) as exc:
        raise ValueError(f"{path}: its draws are not those of `ris-uav compare` ({type(exc).__name__}: {exc})") from exc
    return record


def outputs(summary_parts: tuple[bool, bool]) -> list[str]:
    """The files ``write_report`` writes, given whether there is a b sweep and a CSI sweep."""
    bits, csi = summary_parts
    return ["variants.json", "variants.md", *(["bits.png"] if bits else []), *(["csi.png"] if csi else [])]


def checks_table(checks: dict[str, Any]) -> str:
    """The sweep's checks as a two-column table for the terminal."""
    width = max(len(name) for name in checks)
    lines = [f"{'check':<{width}}  value", f"{'-' * width}  -----"]
    lines += [f"{name:<{width}}  {value}" for name, value in checks.items()]
    return "\n".join(lines)


def write_report(
    out: Path, meta: dict[str, Any], bits_records: list[dict[str, Any]], csi_records: list[dict[str, Any]]
) -> dict[str, Any]:
    """``variants.json`` (every draw, the summary), ``variants.md`` and the figures; the
    markdown is made before any file is written."""
    summary = summarise(bits_records, csi_records)
    text = report_markdown(summary, meta)
    write_json(
        out / "variants.json", {**meta, "summary": summary, "bits_draws": bits_records, "csi_draws": csi_records}
    )
    write_text(out / "variants.md", text)
    figures = _figures(out, summary)
    print(f"wrote {out}/variants.md, variants.json, {', '.join(p.name for p in figures)}")
    print(checks_table(summary["checks"]))
    return summary


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=50, help="channel draws K (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="draw k uses seed SEED + k (default 0)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--bits", type=int, nargs="+", default=list(BITS), help=f"phase bits (default {BITS})")
    parser.add_argument("--bits-T", type=int, nargs="*", default=list(BITS_T), help=f"T of the b sweep, s {BITS_T}")
    parser.add_argument("--eps", type=float, nargs="+", default=list(CSI_EPS), help=f"CSI errors (default {CSI_EPS})")
    parser.add_argument("--csi-T", type=int, nargs="*", default=[CSI_T], help=f"T of the CSI sweep, s ({CSI_T})")
    parser.add_argument(
        "--csi-refresh", choices=("flight", "slot"), default="flight", help="CSI estimate per flight or per slot"
    )
    parser.add_argument(
        "--parts",
        nargs="+",
        choices=("sweep", "report", "bench"),
        default=["sweep", "bench"],
        help="what to run (default sweep and bench; report: rewrite the tables and figures from OUT/variants.json)",
    )
    parser.add_argument("--bench-seconds", type=float, default=1.0, help="seconds per bench measurement")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default runs/variants-DATE; results/variants to commit)"
    )
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: must be >= 1")

    for b in args.bits:
        make_phase_model(phase_bits=b)
    for eps in args.eps:
        make_phase_model(csi_error=eps)
    if not (math.isfinite(args.bench_seconds) and args.bench_seconds > 0):
        raise ValueError(f"--bench-seconds {args.bench_seconds}: expected a finite time > 0")
    if any(T <= 0 for T in (*args.bits_T, *args.csi_T)):
        raise ValueError(f"--bits-T {args.bits_T}, --csi-T {args.csi_T}: flight times must be > 0 s")
    out = args.out if args.out is not None else fresh_run_dir("variants")
    sweeping = "sweep" in args.parts
    reporting = not sweeping and "report" in args.parts
    record = read_sweep(out / "variants.json", report=True) if reporting else None
    # --parts report rewrites the report of OUT/variants.json in place (what it is asked to do).
    claimed = outputs((bool(args.bits_T), bool(args.csi_T))) if sweeping else []
    claimed += ["bench.json", "bench.md"] if "bench" in args.parts else []
    claim_outputs([out / name for name in claimed], args.overwrite)
    if reporting:
        claim_outputs([out / name for name in outputs((True, True))], overwrite=True)
    command = getattr(args, "command_line", None)
    if sweeping:
        began = time.perf_counter()
        bits_records, csi_records = sweep(args)
        meta = {
            **provenance(command),
            "draws": args.draws,
            "seed": args.seed,
            "jobs": args.jobs,
            "bits": args.bits,
            "bits_T": args.bits_T,
            "eps": args.eps,
            "csi_T": args.csi_T,
            "csi_refresh": args.csi_refresh,
            "wall_time_s": time.perf_counter() - began,
        }
        write_report(out, meta, bits_records, csi_records)
    elif record is not None:
        bits_records, csi_records = record.pop("bits_draws"), record.pop("csi_draws")
        record.pop("summary", None)
        write_report(out, record, bits_records, csi_records)
    if "bench" in args.parts:
        bench(out, command, args.bench_seconds, 3, tuple(b for b in args.bits if b <= 3))
        print(f"wrote {out}/bench.md")
    return 0
