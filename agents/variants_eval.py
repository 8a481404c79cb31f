"""``ris-uav variants-agent``: a policy trained on a b-bit ``RisUav-v0`` against that variant's baselines.

On held-out channel draws (seeds from ``agents.seeds.eval_seeds``' held-out range, disjoint
from training and training-evaluation seeds) every method flies ``RisUav-v0`` and is scored
by ``baselines.compare`` with the b-bit phases (optimal rule): the policy
(``PolicyMethod`` on ``phase_bits=b``), the continuous SCA trajectory flown with b-bit
phases ("SCA, quantise after"), the quantisation-aware SCA (``baselines.discrete``) and the
heuristic; the continuous upper bound is the reference no method can beat. Writes
``OUT/agent-bits{b}.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from ris_uav_env.records import (
    check_writable,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

FIRST_SEED = 20000
"""The held-out draws of ``ris-uav evaluate``: never used in training or its evaluations."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help="a model zip of `ris-uav train`")
    parser.add_argument("--phase-bits", type=int, required=True, help="the b the policy was trained on")
    parser.add_argument("--episodes", type=int, default=50, help="held-out channel draws (default: %(default)s)")
    parser.add_argument("--T", type=float, default=740.0, help="flight time, s (default: %(default)s)")
    parser.add_argument("--name", default="PPO", help="table name of the policy (default: %(default)s)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/variants-agent-<timestamp>/)"
    )


def run(args: argparse.Namespace) -> int:
    from agents.policy import load_policy
    from baselines.bounds import upper_bound
    from baselines.compare import HeuristicMethod, PolicyMethod, ScaMethod, compare
    from baselines.stats import bootstrap_ci
    from baselines.variants import HEURISTIC, QUANT_AWARE, QUANTISE_AFTER, FixedTrajectory
    from ris_uav_env.phases import draw_flight, make_phase_model
    from ris_uav_env.scenario import Scenario

    if args.episodes < 2:
        raise ValueError(f"--episodes {args.episodes}: need at least 2 draws")
    model = make_phase_model(phase_bits=args.phase_bits)
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("variants-agent"))
    sc = Scenario(T=args.T)
    policy = load_policy(args.model)
    env_kwargs = {"T": args.T} if args.T != Scenario().T else {}
    names = (args.name, QUANTISE_AFTER, QUANT_AWARE, HEURISTIC)
    rates: dict[str, list[float]] = {name: [] for name in names}
    times: dict[str, list[float]] = {name: [] for name in names}
    bounds = []
    began = time.perf_counter()
    for k in range(args.episodes):
        seed = FIRST_SEED + k
        channel, _ = draw_flight(sc, seed)
        sca = ScaMethod(options={"dpp": True})
        q_c = sca.trajectory(sc, channel)
        methods: list[Any] = [
            PolicyMethod(policy, args.name, env_kwargs=env_kwargs, phase_mode=model.name),
            FixedTrajectory(QUANTISE_AFTER, model.name, q_c),
            ScaMethod(QUANT_AWARE, model.name, solver="discrete", options={"bits": args.phase_bits, "dpp": True}),
            HeuristicMethod(HEURISTIC, model.name),
        ]
        for name, result in compare(sc, channel, methods).items():
            rates[name].append(result.average_rate)
            # The quantise-after trajectory was designed above: its time is the SCA solve's.
            times[name].append(sca.last_result.wall_time_s if name == QUANTISE_AFTER else result.wall_time_s)
        bounds.append(upper_bound(sc, channel))
    best = np.maximum(rates[QUANTISE_AFTER], rates[QUANT_AWARE])
    summary: dict[str, Any] = {}
    for name in names:
        r = np.asarray(rates[name])
        ratio = r / best
        summary[name] = {
            "mean_average_rate": float(r.mean()),
            "ratio_to_best_sca_mean": float(ratio.mean()),
            "ratio_to_best_sca_ci95": bootstrap_ci(ratio),
            "ratio_to_best_sca_worst": float(ratio.min()),
            "draws_above_best_sca": int(np.sum(ratio > 1)),
            "mean_gain_where_above": float((r - best)[ratio > 1].mean()) if np.any(ratio > 1) else 0.0,
            "wall_time_s_mean": float(np.mean(times[name])),
        }
    command = getattr(args, "command_line", None)
    record = {
        **provenance(command),
        "model": str(args.model),
        "phase_bits": args.phase_bits,
        "phase_mode": model.name,
        "T": args.T,
        "seeds": [FIRST_SEED, FIRST_SEED + args.episodes - 1],
        "wall_time_s": time.perf_counter() - began,
        "summary": summary,
        "bound_holds": bool(all(r <= b for name in names for r, b in zip(rates[name], bounds, strict=True))),
        "average_rate": rates,
        "upper_bound": bounds,
    }
    rows = []
    for name, s in summary.items():
        low, high = s["ratio_to_best_sca_ci95"]
        rows.append(
            [
                name,
                f"{s['mean_average_rate']:.4f}",
                f"{s['ratio_to_best_sca_mean']:.4f} ({low:.4f}-{high:.4f})",
                f"{s['ratio_to_best_sca_worst']:.4f}",
                f"{s['draws_above_best_sca']} (mean gain {s['mean_gain_where_above']:.2e})",
                f"{1e3 * s['wall_time_s_mean']:.1f} ms",
            ]
        )
    lines = [
        f"# {args.name} on `RisUav-v0` with phase_bits={args.phase_bits} against that variant's baselines",
        "",
        *provenance_markdown(record),
        "",
        f"{args.episodes} held-out draws (seeds {FIRST_SEED}-{FIRST_SEED + args.episodes - 1}), T = {args.T:g} s, "
        f"every method scored with {args.phase_bits}-bit phases (optimal rule); best SCA = the better of the two "
        f"SCA baselines on each draw; mean continuous upper bound {np.mean(bounds):.4f} bps/Hz "
        f"(holds for every method and draw: {record['bound_holds']}).",
        "",
        *markdown_table(
            ["method", "mean R-bar", "ratio to best SCA (95% CI)", "worst ratio", "draws above best SCA", "time"], rows
        ),
        "",
    ]
    stem = args.out / f"agent-bits{args.phase_bits}"
    write_json(stem.with_suffix(".json"), record)
    write_text(stem.with_suffix(".md"), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from agents.cli import run_standalone

    raise SystemExit(run_standalone("variants-agent"))
