"""How near a policy of the observation can come to each draw's best practical hover point, on training draws.

On the practical RIS one slot's rate depends on the whole channel, while ``RisUav-v0``'s observation
carries two features of it, (c_A, c_B). Per training draw this reports the one-slot practical rate
(bps/Hz) at: the draw's best practical hover point (``baselines.practical.best_hover_point``, what the
matched SCA can aim at); the ideal RIS's best hover point (``baselines.sca.best_hover_point``, where the
SCA designed for the ideal RIS hovers, a function of (c_A, c_B)); and the target of
``agents.imitation.ExpectedHoverTable`` built on the *other* draws (leave-one-out) at each bandwidth,
the hover point of largest expected rate given (c_A, c_B). Ratios are to the draw's best.

Run from the repository root::

    PYTHONPATH=. python results/practical/expected_hover.py --draws 200 --out results/practical/expected-hover
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from agents.imitation import ExpectedHoverTable
from baselines import practical, sca
from baselines.stats import t_half_width
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.phases import make_phase_model, slot_snr
from ris_uav_env.records import (
    claim_outputs,
    command_line,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)
from ris_uav_env.seeds import check_training_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--draws", type=int, default=200, help="training draws, seeds 0 .. (default 200)")
    parser.add_argument("--bandwidths", type=float, nargs="+", default=[0.02, 0.05, 0.1], help="kernel bandwidths")
    parser.add_argument("--out", type=Path, required=True, help="output folder (expected_hover.json, .md)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier run's files")
    args = parser.parse_args(argv)
    try:
        if args.draws < 3:
            raise ValueError("--draws must be >= 3")
        if not all(np.isfinite(h) and h > 0 for h in args.bandwidths):
            raise ValueError("--bandwidths must be finite and > 0")
        check_training_seeds(0, args.draws)
        outputs = claim_outputs([args.out / f"expected_hover.{ext}" for ext in ("json", "md")], args.overwrite)
    except (ValueError, OSError) as exc:
        print(f"expected_hover.py: error: {exc}", file=sys.stderr)
        return 2
    began, load_start = time.perf_counter(), os.getloadavg()
    scenario, model = Scenario(), make_phase_model("practical")
    seeds = list(range(args.draws))
    table = ExpectedHoverTable(scenario, model, seeds, args.bandwidths[0])

    def rate(channel: object, point: np.ndarray) -> float:
        return float(np.log2(1.0 + slot_snr(scenario, channel, point[0], point[1], model)))  # eq. (6)

    best, ideal = np.empty(args.draws), np.empty(args.draws)
    kernel = {h: np.empty(args.draws) for h in args.bandwidths}
    for k, seed in enumerate(seeds):
        channel, _ = draw_flight(scenario, seed)
        best[k] = rate(channel, practical.best_hover_point(scenario, channel, model))
        ideal[k] = rate(channel, sca.best_hover_point(scenario, sca.Lemma1.beamforming(scenario, channel)))
        others = np.arange(args.draws) != k
        for h in args.bandwidths:
            weights = np.exp(-0.5 * np.sum((table.features[others] - table.features[k]) ** 2, axis=1) / h**2)
            kernel[h][k] = table.rates[k, int(np.argmax(weights @ table.rates[others]))]
    rows = {"best practical hover point (full channel)": best, "ideal RIS's hover point": ideal}
    rows.update({f"expected-rate point, bandwidth {h:g} (leave-one-out)": kernel[h] for h in args.bandwidths})
    summary = {
        name: {
            "mean_rate": float(r.mean()),
            "ratio_to_best": float((r / best).mean()),
            "ratio_ci95": t_half_width(r / best),
            "min_ratio": float((r / best).min()),
        }
        for name, r in rows.items()
    }
    record = {
        **provenance(command_line(argv, program="python results/practical/expected_hover.py")),
        "seeds": [seeds[0], seeds[-1]],
        "candidates": len(table.points),
        "wall_s": time.perf_counter() - began,
        "load_average": {"start": list(load_start), "end": list(os.getloadavg())},
        "summary": summary,
        "per_draw": {"features": table.features.tolist(), **{n: r.tolist() for n, r in rows.items()}},
    }
    text = "\n".join(
        [
            "# One slot's practical rate at hover points a policy of the observation can and cannot aim at",
            "",
            *provenance_markdown(record),
            f"Load average (1, 5, 15 min) at the start {' '.join(f'{v:.2f}' for v in load_start)},"
            f" at the end {' '.join(f'{v:.2f}' for v in record['load_average']['end'])};"
            f" wall time {record['wall_s']:.0f} s",
            "",
            f"{args.draws} training draws (seeds {seeds[0]}..{seeds[-1]}), RisUav-v0, beta_min = 0.2, phi = 0.43 pi,"
            f" alpha = 1.6; {len(table.points)} candidate points. Rate in bps/Hz; ratio: mean of the per-draw"
            " ratios to the draw's best (95% t half-width).",
            "",
            *markdown_table(
                ["hover point", "mean rate", "/ best (mean +- 95% t)", "min / best"],
                [
                    [
                        n,
                        f"{s['mean_rate']:.4f}",
                        f"{s['ratio_to_best']:.4f} +- {s['ratio_ci95']:.4f}",
                        f"{s['min_ratio']:.4f}",
                    ]
                    for n, s in summary.items()
                ],
            ),
            "",
        ]
    )
    write_json(outputs[0], record)
    write_text(outputs[1], text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
