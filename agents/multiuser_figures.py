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

from baselines.stats import t_half_width
from ris_uav_env.records import check_writable, provenance, provenance_markdown, save_figure, write_text

REPORT_NAMES = ("BCD-SCA", "heuristic", "upper bound")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--baselines", type=Path, required=True, help="baselines.json of baselines.multiuser_report")
    parser.add_argument(
        "--evaluation", type=Path, action="append", default=[], help="evaluation.json of ris-uav evaluate (repeatable)"
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for min_rate_vs_T.png and .md")


def curves(baselines: dict[str, Any], evaluations: list[dict[str, Any]]) -> dict[str, dict[float, list[float]]]:
    """Per method, per T (s): the min rates of every draw, bps/Hz."""
    out: dict[str, dict[float, list[float]]] = {name: {} for name in REPORT_NAMES}
    for record in baselines["draws_records"]:
        for name in REPORT_NAMES:
            value = record[name] if name == "upper bound" else record[name]["min_rate"]
            out[name].setdefault(float(record["T"]), []).append(float(value))
    for evaluation in evaluations:
        T = float(evaluation["env_kwargs"].get("T", 740.0))
        for name in evaluation["models"]:
            out.setdefault(name, {})[T] = list(evaluation["per_draw"][name]["min_rate"])
    return out


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = check_writable(args.out)
    baselines = json.loads(args.baselines.read_text())
    evaluations = [json.loads(p.read_text()) for p in args.evaluation]
    data = curves(baselines, evaluations)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    styles = {"BCD-SCA": "o-", "heuristic": "s--", "upper bound": "k:"}
    lines = ["| method | T (s) | draws | mean min rate (bps/Hz) | 95% CI half-width |", "|---|---|---|---|---|"]
    for i, (name, by_T) in enumerate(data.items()):
        Ts = sorted(by_T)
        means = np.array([np.mean(by_T[T]) for T in Ts])
        half = np.array([t_half_width(np.asarray(by_T[T])) for T in Ts])
        style = styles.get(name, ("^", "v", "D", "P")[i % 4])
        ax.errorbar(Ts, means, yerr=half, fmt=style, capsize=3, ms=5, label=name, lw=1.2)
        lines += [
            f"| {name} | {T:g} | {len(by_T[T])} | {m:.4f} | {h:.4f} |" for T, m, h in zip(Ts, means, half, strict=True)
        ]
    ax.set_xlabel("flight time T (s)")
    ax.set_ylabel(r"min user rate $\min_k \bar{R}_k$ (bps/Hz)")
    seeds = sorted({r["seed"] for r in baselines["draws_records"]})
    ax.set_title(f"RisUavMultiUser-v0, 4 users, {len(seeds)} draws (seeds {seeds[0]}-{seeds[-1]}), 95% CI", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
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
    parser = argparse.ArgumentParser(prog="python -m agents.multiuser_figures", description=__doc__)
    configure(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
