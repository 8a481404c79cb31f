"""``ris-uav compare --env RisUav-v0 --env-kwargs phase_mode=practical``: R-bar of the practical RIS
against beta_min and against alpha (the "practical" family of ``baselines.settings``), the record
behind docs/results/practical-ris.md.

For each draw (``--seed-range``, test by default: draw k is ``reset(seed=...)``'s channel) the
paper's SCA is solved once for the ideal RIS; then for each (beta_min, alpha) of the two sweeps
(the other parameter at the fit of Abeywickrama et al.: beta_min = 0.2, alpha = 1.6; phi = 0.43 pi
unless ``beta_phi`` is given) four numbers are recorded, every one flown through the practical
phase model (``average_rate`` with ``phase_mode="practical"``):

* "SCA, ideal model": the ideal-RIS SCA trajectory (the mismatched optimiser);
* "SCA, matched": ``baselines.practical.solve`` from that trajectory;
* "HT": the heuristic trajectory;
* "upper bound": ``baselines.bounds.upper_bound`` (the ideal RIS's, valid since beta <= 1).

The committed record (a few CPU-minutes)::

    ris-uav compare --env RisUav-v0 --env-kwargs phase_mode=practical --draws 8 --T 100 --out results/practical

It writes practical.json (every draw's numbers and the provenance), practical.md (the tables)
and practical.png under ``--out``. ``summary``, ``markdown`` and ``figure`` also draw a record with
more curves (``record["curves"]``, each added to every point of every draw): ``ris-uav figures`` (its
"practical" family) adds the agent's that way, which this layer cannot fly (it imports no agents).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines import heuristic, practical, sca
from baselines.bounds import upper_bound
from baselines.stats import t_half_width
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.phases import average_rate, make_phase_model
from ris_uav_env.practical import PAPER_ALPHA, PAPER_BETA_MIN
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

BETA_MINS = (0.2, 0.4, 0.6, 0.8, 1.0)
ALPHAS = (0.0, 0.8, 1.6, 2.4, 3.2)
CURVES = (practical.MISMATCHED, practical.MATCHED, practical.HEURISTIC)
BOUND = "upper bound"


def one_draw(scenario: Scenario, seed: int, beta_phi: float | None = None) -> dict:
    """Every sweep point of one draw: R-bar (bps/Hz) of each design, and its wall time (s)."""
    channel, _ = draw_flight(scenario, seed)
    ideal = sca.solve(scenario, channel, dpp=True)
    q_ht = heuristic.trajectory(scenario)
    points = [("beta_min", b, b, PAPER_ALPHA) for b in BETA_MINS] + [("alpha", a, PAPER_BETA_MIN, a) for a in ALPHAS]
    out = {"seed": seed, "ideal_sca": ideal.average_rate, BOUND: upper_bound(scenario, channel), "points": []}
    for sweep, value, beta_min, alpha in points:
        model = make_phase_model("practical", beta_min=beta_min, beta_phi=beta_phi, beta_alpha=alpha)
        began = time.perf_counter()
        matched = practical.solve(scenario, channel, phase_mode=model, init=ideal.trajectory, dpp=True)
        out["points"].append(
            {
                "sweep": sweep,
                "value": value,
                practical.MISMATCHED: average_rate(scenario, channel, ideal.trajectory, model),
                practical.MATCHED: matched.average_rate,
                practical.HEURISTIC: average_rate(scenario, channel, q_ht, model),
                "matched_rounds": matched.iterations,
                "matched_wall_s": time.perf_counter() - began,
            }
        )
    return out


def summary(draws: list[dict], curves: tuple[str, ...] = CURVES) -> dict:
    """Per sweep point: mean and 95% t half-width of each of ``curves`` (the baselines', then any a
    caller added to every point of ``draws``, such as an agent's), the paired difference of every other
    curve to the mismatched SCA (mean, half-width, least), and each added curve's ratio to the matched
    SCA (the mean of the per-draw ratios)."""
    table: dict = {}
    for i, point in enumerate(draws[0]["points"]):
        rows = [d["points"][i] for d in draws]
        entry: dict = {"sweep": point["sweep"], "value": point["value"], "minus_mismatched": {}, "ratio_to_matched": {}}
        for name in curves:
            values = [r[name] for r in rows]
            entry[name] = {"mean": float(np.mean(values)), "ci95": t_half_width(values)}
            if name != practical.MISMATCHED:
                gap = [r[name] - r[practical.MISMATCHED] for r in rows]
                entry["minus_mismatched"][name] = {
                    "mean": float(np.mean(gap)),
                    "ci95": t_half_width(gap),
                    "min": float(np.min(gap)),
                }
            if name not in CURVES:
                entry["ratio_to_matched"][name] = float(np.mean([r[name] / r[practical.MATCHED] for r in rows]))
        table[f"{point['sweep']}={point['value']:g}"] = entry
    bounds = [d[BOUND] for d in draws]
    ideal = [d["ideal_sca"] for d in draws]
    return {
        "points": table,
        BOUND: {"mean": float(np.mean(bounds)), "ci95": t_half_width(bounds)},
        "ideal_sca": {"mean": float(np.mean(ideal)), "ci95": t_half_width(ideal)},
    }


def curves_of(record: dict) -> tuple[str, ...]:
    """The curves of a sweep record: the baselines', and those a caller added (``record["curves"]``)."""
    return tuple(record.get("curves", CURVES))


def markdown(record: dict) -> str:
    """The tables of a sweep record; ``record["notes"]`` (markdown lines) follow its description."""
    s = record["summary"]
    curves = curves_of(record)
    added = [n for n in curves if n not in CURVES]
    lines = [
        f"# Practical RIS: R-bar against beta_min and alpha{''.join(f', {n}' for n in added)}",
        "",
        *provenance_markdown(record),
        "",
        f"{record['draws']} {record['seed_range']} draws (seeds {record['seeds'][0]}..{record['seeds'][-1]}),"
        f" T = {record['T']:g} s, M = {record['M']}; phi = {record['beta_phi'] / np.pi:g} pi."
        " R-bar in bps/Hz, mean +- 95% t half-width over the draws; differences paired per draw. "
        f"Ideal-RIS JT&PB: {s['ideal_sca']['mean']:.4f} +- {s['ideal_sca']['ci95']:.4f}; "
        f"upper bound {s[BOUND]['mean']:.4f}.",
        "",
        *record.get("notes", []),
    ]
    others = [n for n in curves if n != practical.MISMATCHED]
    for sweep, fixed in (("beta_min", f"alpha = {PAPER_ALPHA}"), ("alpha", f"beta_min = {PAPER_BETA_MIN}")):
        lines += [f"## Against {sweep} ({fixed})", ""]
        rows = []
        for entry in s["points"].values():
            if entry["sweep"] != sweep:
                continue
            cells = [f"{entry['value']:g}"]
            cells += [f"{entry[n]['mean']:.4f} +- {entry[n]['ci95']:.4f}" for n in curves]
            for name in others:
                g = entry["minus_mismatched"][name]
                cells.append(f"{g['mean']:+.4f} +- {g['ci95']:.4f} (min {g['min']:+.4f})")
            cells += [f"{entry['ratio_to_matched'][n]:.4f}" for n in added]
            rows.append(cells)
        header = [
            sweep,
            *curves,
            *(f"{n} - {practical.MISMATCHED}" for n in others),
            *(f"{n} / {practical.MATCHED}" for n in added),
        ]
        lines += markdown_table(header, rows)
        lines.append("")
    return "\n".join(lines) + "\n"


STYLES = (
    {"marker": "o", "linestyle": "-", "color": "C0"},
    {"marker": "x", "linestyle": "--", "color": "C1"},
    {"marker": "s", "linestyle": ":", "color": "C2"},
    {"marker": "^", "linestyle": "-.", "color": "C3"},
    {"marker": "v", "linestyle": (0, (5, 1)), "color": "C4"},
)
"""Marker, line and colour of the record's curves, in ``curves_of``'s order."""


def figure(record: dict, path: Path) -> None:
    """Top: R-bar of each design (mean, 95% CI over the draws; the points of the designs side by
    side). Bottom: the paired differences to the mismatched SCA on the same draws."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = record["summary"]
    curves = curves_of(record)
    if len(curves) > len(STYLES):
        raise ValueError(f"{len(curves)} curves: the figure draws at most {len(STYLES)}")
    styles = dict(zip(curves, STYLES, strict=False))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex="col", sharey="row")
    for column, (sweep, label) in enumerate(
        (
            ("beta_min", r"least amplitude $\beta_{\min}$ (dimensionless; $\alpha$ = 1.6)"),
            ("alpha", r"steepness $\alpha$ (dimensionless; $\beta_{\min}$ = 0.2)"),
        )
    ):
        entries = [e for e in s["points"].values() if e["sweep"] == sweep]
        x = np.array([e["value"] for e in entries])
        shift = 0.012 * (x.max() - x.min())
        top, bottom = axes[0, column], axes[1, column]
        for j, name in enumerate(curves):
            top.errorbar(
                x + (j - (len(curves) - 1) / 2) * shift, [e[name]["mean"] for e in entries],
                yerr=[e[name]["ci95"] for e in entries], label=name, capsize=3, **styles[name],
            )  # fmt: skip
        top.axhline(s[BOUND]["mean"], color="grey", linewidth=1, label="upper bound (mean over the draws)")
        bottom.axhline(
            0.0, label=f"{practical.MISMATCHED} (reference)", **{**styles[practical.MISMATCHED], "marker": None}
        )
        others = [n for n in curves if n != practical.MISMATCHED]
        for j, name in enumerate(others):
            g = [e["minus_mismatched"][name] for e in entries]
            bottom.errorbar(
                x + (j - (len(others) - 1) / 2) * shift, [v["mean"] for v in g], yerr=[v["ci95"] for v in g],
                label=f"{name} - {practical.MISMATCHED}", capsize=3, **styles[name],
            )  # fmt: skip
        bottom.set_xlabel(label)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("average rate R-bar (bps/Hz)")
    axes[1, 0].set_ylabel("paired difference of R-bar (bps/Hz)")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    axes[1, 0].legend(loc="lower left", fontsize=8)
    fig.suptitle(
        f"Practical RIS: {record['draws']} {record['seed_range']} draws, T = {record['T']:g} s, mean and 95% CI;\n"
        "every design flown with the phases optimal under beta"
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=8, help="channel draws (default 8)")
    parser.add_argument("--first", type=int, default=0, help="index of the first draw in the range (default 0)")
    add_seed_range_argument(parser)
    parser.add_argument("--T", type=float, nargs="+", default=[100.0], help="flight time, s, one (default 100)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (practical.json, .md, .png)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    kwargs: dict[str, Any] = dict(getattr(args, "env_kwargs", {}) or {})
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    if len(args.T) != 1:
        raise ValueError(f"--T {args.T}: the practical sweep takes one flight time")
    other = sorted(set(kwargs) - {"phase_mode", "beta_phi"})
    if other:
        raise ValueError(
            f"--env-kwargs {', '.join(other)}: the practical sweep varies beta_min and beta_alpha itself and"
            " takes phase_mode and beta_phi only"
        )
    beta_phi = kwargs.get("beta_phi")
    phi = make_phase_model("practical", beta_phi=beta_phi).reflection.phi  # checks beta_phi
    scenario = Scenario(T=args.T[0])
    outputs = claim_outputs([args.out / f"practical.{ext}" for ext in ("json", "md", "png")], args.overwrite)
    seeds = scored_seeds(args.seed_range, args.draws, args.first)
    began = time.perf_counter()
    draws = []
    for seed in seeds:
        draws.append(one_draw(scenario, seed, beta_phi))
        print(f"seed {seed}: ideal JT&PB {draws[-1]['ideal_sca']:.4f} bps/Hz", flush=True)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "draws": args.draws,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "T": scenario.T,
        "M": scenario.M,
        "beta_phi": phi,
        "wall_s": time.perf_counter() - began,
        "summary": summary(draws),
        "per_draw": draws,
    }
    write_json(outputs[0], record)
    write_text(outputs[1], markdown(record))
    figure(record, outputs[2])
    print(f"wrote {', '.join(str(p) for p in outputs)}")
    return 0
