"""``python -m agents.multiuser_figures``: the min user rate against T for every method of
``RisUavMultiUser-v0``, from committed records (no solve, no flight).

Reads the baselines' record of ``python -m baselines.multiuser_report`` (BCD-SCA, the
heuristic and the upper bound at several T) and the records of ``ris-uav evaluate`` on
multi-user policies (each at its own T, on the same held-out draws when the report ran with
``--seed 20000``), and plots min_k R-bar_k (bps/Hz) against T with 95% CIs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.stats import t_half_width
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    provenance,
    provenance_markdown,
    save_figure,
    standalone,
    write_text,
)

REPORT_NAMES = ("BCD-SCA", "heuristic", "upper bound")
HOVER_RADIUS_D = 0.2
"""A hover: consecutive positions within this fraction of D (one slot's largest move) of the
first, i.e. the UAV flies below a fifth of v_max there."""
HOVER_MIN_SLOTS = 3


def hover_points(
    q: NDArray[np.float64], schedule: NDArray[np.int_], D: float, delta_t: float, U: int
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Where a trajectory ``q`` (N, 2) in m hovers, drawn one dot per slot a stack of dots that
    hides how long the UAV stays: each run of at least ``HOVER_MIN_SLOTS`` consecutive positions
    within ``HOVER_RADIUS_D * D`` m of the run's first, runs within ``D`` m of each other merged
    (a figure cannot tell them apart). Per point, in the order flown: its mean position (m) and
    the time (s, slots times ``delta_t``) spent there serving each of the ``U`` users
    (``schedule`` (N,): the served user of each slot)."""
    centres: list[NDArray[np.float64]] = []
    seconds: list[NDArray[np.float64]] = []
    start = 0
    for n in range(1, len(q) + 1):
        if n < len(q) and np.hypot(*(q[n] - q[start])) <= HOVER_RADIUS_D * D:
            continue
        if n - start >= HOVER_MIN_SLOTS:
            centre, time = q[start:n].mean(axis=0), np.bincount(schedule[start:n], minlength=U) * delta_t
            near = [i for i, c in enumerate(centres) if np.hypot(*(c - centre)) <= D]
            if near:
                i = near[0]
                total = seconds[i].sum() + time.sum()
                centres[i] = (seconds[i].sum() * centres[i] + time.sum() * centre) / total
                seconds[i] = seconds[i] + time
            else:
                centres.append(centre)
                seconds.append(time)
        start = n
    return list(zip(centres, seconds, strict=True))


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--baselines", type=Path, required=True, help="baselines.json of baselines.multiuser_report")
    parser.add_argument(
        "--evaluation", type=Path, action="append", default=[], help="evaluation.json of ris-uav evaluate (repeatable)"
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for min_rate_vs_T.png and .md")
    add_overwrite_argument(parser)


def curves(baselines: dict[str, Any], evaluations: list[dict[str, Any]]) -> dict[str, dict[float, dict[int, float]]]:
    """Per method, per T (s), per draw seed: the min rate, bps/Hz."""
    out: dict[str, dict[float, dict[int, float]]] = {name: {} for name in REPORT_NAMES}
    for record in baselines["draws_records"]:
        for name in REPORT_NAMES:
            value = record[name] if name == "upper bound" else record[name]["min_rate"]
            out[name].setdefault(float(record["T"]), {})[int(record["seed"])] = float(value)
    for evaluation in evaluations:
        T = float(evaluation["env_kwargs"].get("T", 740.0))
        for name in evaluation["models"]:
            rates = evaluation["per_draw"][name]["min_rate"]
            out.setdefault(name, {})[T] = dict(zip(evaluation["seeds"], rates, strict=True))
    return out


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = args.out
    claim_outputs([out / "min_rate_vs_T.png", out / "min_rate_vs_T.md"], args.overwrite)
    baselines = json.loads(args.baselines.read_text())
    evaluations = [json.loads(p.read_text()) for p in args.evaluation]
    data = curves(baselines, evaluations)
    reference = data["BCD-SCA"]
    fig, (ax, ax_ratio) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"BCD-SCA": "o-", "heuristic": "s--", "upper bound": "k:"}
    lines = [
        "| method | T (s) | draws | mean min rate (bps/Hz) | 95% CI half-width | ratio to BCD-SCA, paired (95% CI) |",
        "|---|---|---|---|---|---|",
    ]
    for i, (name, by_T) in enumerate(data.items()):
        Ts = sorted(by_T)
        shift = 6.0 * (i - 1.5)  # spreads the error bars of methods at the same T, s
        style = styles.get(name, ("^", "v", "D", "P")[i % 4])
        values = [np.array(list(by_T[T].values())) for T in Ts]
        ratios = [np.array([by_T[T][s] / reference[T][s] for s in by_T[T]]) for T in Ts]
        means = np.array([v.mean() for v in values])
        half = np.array([t_half_width(v) for v in values])
        r_means = np.array([r.mean() for r in ratios])
        r_half = np.array([t_half_width(r) for r in ratios])
        ax.errorbar(np.add(Ts, shift), means, yerr=half, fmt=style, capsize=3, ms=5, label=name, lw=1.2)
        ax_ratio.errorbar(np.add(Ts, shift), r_means, yerr=r_half, fmt=style, capsize=3, ms=5, label=name, lw=1.2)
        lines += [
            f"| {name} | {T:g} | {len(v)} | {m:.4f} | {h:.4f} | {rm:.4f} ± {rh:.4f} |"
            for T, v, m, h, rm, rh in zip(Ts, values, means, half, r_means, r_half, strict=True)
        ]
    seeds = sorted({r["seed"] for r in baselines["draws_records"]})
    ax.set_title(f"RisUavMultiUser-v0, 4 users, {len(seeds)} draws (seeds {seeds[0]}-{seeds[-1]}), 95% CI", fontsize=9)
    ax.set_ylabel(r"min user rate $\min_k \bar{R}_k$ (bps/Hz)")
    ax_ratio.set_title("the same draws, each method's min rate / BCD-SCA's (paired), 95% CI", fontsize=9)
    ax_ratio.set_ylabel("ratio to BCD-SCA (-)")
    for a in (ax, ax_ratio):
        a.set_xlabel("flight time T (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "min_rate_vs_T.png", dpi=130)
    plt.close(fig)
    sources = ", ".join(str(p) for p in [args.baselines, *args.evaluation])
    header = provenance_markdown(provenance(getattr(args, "command_line", None)))
    text = "\n".join(["# Min user rate against T", "", *header, "", f"Records: {sources}.", "", *lines])
    write_text(out / "min_rate_vs_T.md", text + "\n")
    print(f"wrote {out / 'min_rate_vs_T.png'} and {out / 'min_rate_vs_T.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return standalone("python -m agents.multiuser_figures", configure, run, argv, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
