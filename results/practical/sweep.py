"""R-bar of the practical RIS against beta_min and against alpha: the record behind
docs/results/practical-ris.md.

For each test draw (``ris_uav_env.seeds.test_seeds``; draw k is ``reset(seed=1000000 + k)``'s
channel) the paper's SCA is solved once for the ideal RIS; then for each (beta_min, alpha) of
the two sweeps (the other parameter at the fit of Abeywickrama et al.: beta_min = 0.2,
alpha = 1.6; phi = 0.43 pi throughout) four numbers are recorded, every one flown through the
practical phase model (``average_rate`` with ``phase_mode="practical"``):

* "SCA, ideal model": the ideal-RIS SCA trajectory (the mismatched optimiser);
* "SCA, matched": ``baselines.practical.solve`` from that trajectory;
* "HT": the heuristic trajectory;
* "upper bound": ``baselines.bounds.upper_bound`` (the ideal RIS's, valid since beta <= 1).

Run from the repository root (a few CPU-minutes at the defaults)::

    PYTHONPATH=. python results/practical/sweep.py --draws 8 --T 100 --overwrite

It writes practical.json (every draw's numbers and the provenance), practical.md (the tables)
and practical.png next to this file (or under ``--out``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from baselines import heuristic, practical, sca
from baselines.bounds import upper_bound
from baselines.stats import t_half_width
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.phases import average_rate, make_phase_model
from ris_uav_env.practical import PAPER_ALPHA, PAPER_BETA_MIN
from ris_uav_env.records import (
    claim_outputs,
    command_line,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.seeds import test_seeds

HERE = Path(__file__).resolve().parent
BETA_MINS = (0.2, 0.4, 0.6, 0.8, 1.0)
ALPHAS = (0.0, 0.8, 1.6, 2.4, 3.2)
CURVES = (practical.MISMATCHED, practical.MATCHED, practical.HEURISTIC)
BOUND = "upper bound"


def one_draw(scenario: Scenario, seed: int) -> dict:
    """Every sweep point of one draw: R-bar (bps/Hz) of each design, and its wall time (s)."""
    channel, _ = draw_flight(scenario, seed)
    ideal = sca.solve(scenario, channel, dpp=True)
    q_ht = heuristic.trajectory(scenario)
    points = [("beta_min", b, b, PAPER_ALPHA) for b in BETA_MINS] + [("alpha", a, PAPER_BETA_MIN, a) for a in ALPHAS]
    out = {"seed": seed, "ideal_sca": ideal.average_rate, BOUND: upper_bound(scenario, channel), "points": []}
    for sweep, value, beta_min, alpha in points:
        model = make_phase_model("practical", beta_min=beta_min, beta_alpha=alpha)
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


def summary(draws: list[dict]) -> dict:
    """Per sweep point: mean and 95% t half-width of each curve, and of the matched-minus-mismatched gap."""
    table: dict = {}
    for i, point in enumerate(draws[0]["points"]):
        rows = [d["points"][i] for d in draws]
        entry = {"sweep": point["sweep"], "value": point["value"]}
        for name in CURVES:
            values = [r[name] for r in rows]
            entry[name] = {"mean": float(np.mean(values)), "ci95": t_half_width(values)}
        for key, name in (("gap", practical.MATCHED), ("heuristic_gap", practical.HEURISTIC)):
            gap = [r[name] - r[practical.MISMATCHED] for r in rows]
            entry[key] = {"mean": float(np.mean(gap)), "ci95": t_half_width(gap), "min": float(np.min(gap))}
        table[f"{point['sweep']}={point['value']:g}"] = entry
    bounds = [d[BOUND] for d in draws]
    ideal = [d["ideal_sca"] for d in draws]
    return {
        "points": table,
        BOUND: {"mean": float(np.mean(bounds)), "ci95": t_half_width(bounds)},
        "ideal_sca": {"mean": float(np.mean(ideal)), "ci95": t_half_width(ideal)},
    }


def markdown(record: dict) -> str:
    s = record["summary"]
    lines = [
        "# Practical RIS: R-bar against beta_min and alpha",
        "",
        *provenance_markdown(record),
        "",
        f"{record['draws']} test draws (seeds {record['seeds'][0]}..{record['seeds'][-1]}), T = {record['T']:g} s, "
        f"M = {record['M']}; phi = 0.43 pi. R-bar in bps/Hz, mean +- 95% t half-width over the draws. "
        f"Ideal-RIS JT&PB: {s['ideal_sca']['mean']:.4f} +- {s['ideal_sca']['ci95']:.4f}; "
        f"upper bound {s[BOUND]['mean']:.4f}.",
        "",
    ]
    for sweep, fixed in (("beta_min", f"alpha = {PAPER_ALPHA}"), ("alpha", f"beta_min = {PAPER_BETA_MIN}")):
        lines += [f"## Against {sweep} ({fixed})", ""]
        rows = []
        for entry in s["points"].values():
            if entry["sweep"] != sweep:
                continue
            cells = [f"{entry['value']:g}"]
            cells += [f"{entry[n]['mean']:.4f} +- {entry[n]['ci95']:.4f}" for n in CURVES]
            for key in ("gap", "heuristic_gap"):
                g = entry[key]
                cells.append(f"{g['mean']:+.4f} +- {g['ci95']:.4f} (min {g['min']:+.4f})")
            rows.append(cells)
        header = [sweep, *CURVES, f"{practical.MATCHED} - {practical.MISMATCHED}", f"HT - {practical.MISMATCHED}"]
        lines += markdown_table(header, rows)
        lines.append("")
    return "\n".join(lines) + "\n"


def figure(record: dict, path: Path) -> None:
    """Top: R-bar of each design (mean, 95% CI over the draws; the points of the three designs
    side by side). Bottom: the paired differences to the mismatched SCA on the same draws."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = record["summary"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col", sharey="row")
    styles = {
        practical.MISMATCHED: {"marker": "o", "linestyle": "-", "color": "C0"},
        practical.MATCHED: {"marker": "x", "linestyle": "--", "color": "C1"},
        practical.HEURISTIC: {"marker": "s", "linestyle": ":", "color": "C2"},
    }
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
        for j, name in enumerate(CURVES):
            top.errorbar(
                x + (j - 1) * shift, [e[name]["mean"] for e in entries], yerr=[e[name]["ci95"] for e in entries],
                label=name, capsize=3, **styles[name],
            )  # fmt: skip
        top.axhline(s[BOUND]["mean"], color="grey", linewidth=1, label="upper bound (mean over the draws)")
        bottom.axhline(
            0.0, label=f"{practical.MISMATCHED} (reference)", **{**styles[practical.MISMATCHED], "marker": None}
        )
        for key, name in (("gap", practical.MATCHED), ("heuristic_gap", practical.HEURISTIC)):
            bottom.errorbar(
                x, [e[key]["mean"] for e in entries], yerr=[e[key]["ci95"] for e in entries],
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
        f"Practical RIS: {record['draws']} test draws, T = {record['T']:g} s, mean and 95% CI;"
        " every design flown with the phases optimal under beta"
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--draws", type=int, default=8, help="test draws (default 8)")
    parser.add_argument("--T", type=float, default=100.0, help="flight time, s (default 100)")
    parser.add_argument("--out", type=Path, default=HERE, help="output folder (default this script's)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier run's files")
    args = parser.parse_args(argv)
    if args.draws < 2:
        print("sweep.py: error: --draws must be >= 2 (a confidence interval needs two draws)", file=sys.stderr)
        return 2
    try:
        outputs = claim_outputs([args.out / f"practical.{ext}" for ext in ("json", "md", "png")], args.overwrite)
        scenario = Scenario(T=args.T)
    except (ValueError, OSError) as exc:
        print(f"sweep.py: error: {exc}", file=sys.stderr)
        return 2
    seeds = test_seeds(args.draws)
    began = time.perf_counter()
    draws = [one_draw(scenario, seed) for seed in seeds]
    record = {
        **provenance(command_line(argv, program="python results/practical/sweep.py")),
        "draws": args.draws,
        "seeds": seeds,
        "T": args.T,
        "M": scenario.M,
        "wall_s": time.perf_counter() - began,
        "summary": summary(draws),
        "per_draw": draws,
    }
    write_json(outputs[0], record)
    write_text(outputs[1], markdown(record))
    figure(record, outputs[2])
    print(markdown(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
