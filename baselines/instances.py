"""``ris-uav compare --env RisUavRandom-v0``: the setting's optimiser baselines on drawn instances
(the "instances" compare family of ``baselines.settings``).

Each of ``--draws`` draws of ``--seed-range`` is the instance and channel of ``env.reset(seed=s)``
of the env made with the env kwargs (geometry and T drawn per reset); the setting's baselines
(``Setting.baselines``: JT&PB, the SCA trajectory, and HT/PB, the heuristic) fly it and
``compare.compare_with_bound`` scores them with R-bar (eq. 8, bps/Hz) beside the certified upper
bound. Writes ``instances.json`` (every draw: the instance's T and geometry, each method's R-bar
and time), ``instances.md`` (mean R-bar, the ratio to the reference per draw: mean, 95% CI,
worst; the ratio to the bound) and ``instances.png`` (the ratios' histogram) under ``--out``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines.compare import compare_with_bound
from baselines.settings import setting_of
from baselines.stats import bootstrap_ci, t_half_width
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


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=20, help="drawn instances (default 20)")
    parser.add_argument("--first", type=int, default=0, help="index of the first draw in the range (default 0)")
    add_seed_range_argument(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder (instances.json, .md, .png)")
    add_overwrite_argument(parser)


def score_draw(env: Any, methods: list[Any], seed: int) -> dict[str, Any]:
    """The instance of ``env.reset(seed=seed)`` and every method's R-bar (bps/Hz) and time (s) on
    it, with the upper bound."""
    env.reset(seed=seed)
    u = env.unwrapped
    sc = u.scenario
    results, bound = compare_with_bound(sc, u.channel, methods, u.theta)
    return {
        "seed": seed,
        "T": sc.T,
        "w_G": list(sc.w_G),
        "w_R": list(sc.w_R),
        "z_R": sc.z_R,
        "upper_bound": bound,
        "methods": {n: {"average_rate": r.average_rate, "wall_time_s": r.wall_time_s} for n, r in results.items()},
    }


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    setting = setting_of(args.env, args.env_kwargs)
    env = gym.make(args.env, **args.env_kwargs)
    seeds = scored_seeds(args.seed_range, args.draws, args.first)
    paths = claim_outputs([args.out / f"instances.{ext}" for ext in ("json", "md", "png")], args.overwrite)
    methods = setting.baselines(args.env_kwargs, {})
    reference = setting.reference[0]
    began = time.perf_counter()
    draws = []
    for seed in seeds:
        draws.append(score_draw(env, methods, seed))
        rates = {n: round(m["average_rate"], 4) for n, m in draws[-1]["methods"].items()}
        print(f"seed {seed}: T {draws[-1]['T']:g} s, {rates}", flush=True)
    names = list(draws[0]["methods"])
    rate = {n: np.array([d["methods"][n]["average_rate"] for d in draws]) for n in names}
    bound = np.array([d["upper_bound"] for d in draws])
    summary = {
        name: {
            "mean_average_rate": float(values.mean()),
            "ci95": t_half_width(values),
            "ratio_to_reference_mean": float((values / rate[reference]).mean()),
            "ratio_to_reference_ci95": bootstrap_ci(values / rate[reference]),
            "ratio_to_reference_worst": float((values / rate[reference]).min()),
            "ratio_to_bound_mean": float((values / bound).mean()),
        }
        for name, values in rate.items()
    }
    record = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": args.env,
        "env_kwargs": args.env_kwargs,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "reference": reference,
        "wall_time_s": time.perf_counter() - began,
        "summary": summary,
        "draws": draws,
    }
    write_json(paths[0], record)
    rows = [
        [
            name,
            f"{s['mean_average_rate']:.4f} ± {s['ci95']:.4f}",
            f"{s['ratio_to_reference_mean']:.4f} ({s['ratio_to_reference_ci95'][0]:.4f}-"
            f"{s['ratio_to_reference_ci95'][1]:.4f})",
            f"{s['ratio_to_reference_worst']:.4f}",
            f"{s['ratio_to_bound_mean']:.4f}",
        ]
        for name, s in summary.items()
    ]
    text = [
        f"# Optimiser baselines on drawn instances of {args.env}",
        "",
        *provenance_markdown(record),
        "",
        f"{len(seeds)} {args.seed_range} draws (seeds {seeds[0]}-{seeds[-1]}), env kwargs {args.env_kwargs}: each"
        " draw's instance (T, geometry) and channel. R-bar (eq. 8) in bps/Hz, mean ± 95% t half-width; the ratio"
        f" to {reference} per draw, mean (95% bootstrap CI) and worst; the ratio to the certified upper bound.",
        "",
        *markdown_table(["method", "R-bar", f"ratio to {reference}", "worst", "ratio to bound"], rows),
        "",
    ]
    write_text(paths[1], "\n".join(text))
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    ratios = [rate[n] / rate[reference] for n in names if n != reference] + [rate[reference] / bound]
    labels = [f"{n} / {reference}" for n in names if n != reference] + [f"{reference} / upper bound"]
    ax.hist(ratios, bins=20, label=labels)
    ax.set_xlabel("ratio of R-bar, per draw (-)")
    ax.set_ylabel("draws")
    ax.set_title(f"{args.env}: {len(seeds)} {args.seed_range} draws", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, paths[2], dpi=120)
    plt.close(fig)
    print(f"wrote {args.out}/instances.json, instances.md, instances.png")
    return 0
