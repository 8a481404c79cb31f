"""Learning curves: R-bar / SCA on the training-time evaluation seeds against env steps and wall time.

``python -m agents.curves --runs runs/ppo-s0 runs/ppo-s1 ... --out results/agents/learning_curves``

Each run directory of ``ris-uav train`` holds ``evaluations.json``: R-bar per evaluation seed
at each evaluation. The denominator, SCA's R-bar on the same seeds, is solved once per seed
through ``baselines.compare`` and cached in ``--sca-cache`` (JSON), so re-plotting costs
nothing. Writes ``OUT.json`` (the data) and ``OUT.png``.
"""

from __future__ import annotations

import argparse
import ast
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy import read_record
from baselines.compare import ScaMethod, compare_seed
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, save_figure, write_json
from ris_uav_env.scenario import make_scenario
from ris_uav_env.seeds import check_not_test

TARGETS = (0.95, 0.99)


def sca_rates(seeds: list[int], env_kwargs: dict[str, Any], cache: Path) -> dict[int, float]:
    """SCA's R-bar for each seed, from ``cache`` where present; the rest are solved and added.
    The curves pick runs and hyperparameters (``ris-uav sweep``): never on test seeds."""
    check_not_test(seeds, "learning curves (choosing a run or hyperparameters)")

    key = json.dumps(env_kwargs, sort_keys=True)
    table: dict[str, Any] = json.loads(cache.read_text()) if cache.is_file() else {}
    entries = table.setdefault(key, {})
    scenario = make_scenario(None, env_kwargs)
    for seed in seeds:
        if str(seed) not in entries:
            results, bound = compare_seed(scenario, seed, [ScaMethod()])
            sca = results["JT&PB"]
            entries[str(seed)] = {
                "average_rate": sca.average_rate,
                "upper_bound": bound,
                "wall_time_s": sca.wall_time_s,
            }
            cache.parent.mkdir(parents=True, exist_ok=True)
            write_json(cache, table)
    return {seed: float(entries[str(seed)]["average_rate"]) for seed in seeds}


def first_reaching(ratio: list[float], values: list[float], target: float) -> float | None:
    """The first of ``values`` where ``ratio`` reaches ``target`` (None if never)."""
    for r, v in zip(ratio, values, strict=True):
        if r >= target:
            return v
    return None


def curve(run: Path, cache: Path) -> dict[str, Any]:
    """The learning-curve record of one run directory."""
    evaluations = json.loads((run / "evaluations.json").read_text())
    meta = read_record(run / "best_model.zip")["metadata"]
    sca = sca_rates(evaluations["seeds"], meta.get("env_kwargs", {}), cache)
    denominator = np.array([sca[s] for s in evaluations["seeds"]])
    ratios = np.array(evaluations["average_rate"]) / denominator
    mean = ratios.mean(axis=1).tolist()
    record: dict[str, Any] = {
        "run": str(run),
        "algo": meta["algo"],
        "seed": meta["seed"],
        "timesteps": evaluations["timesteps"],
        "wall_time_s": evaluations["wall_time_s"],
        "ratio_to_sca_mean": mean,
        "ratio_to_sca_worst": ratios.min(axis=1).tolist(),
        "average_rate": evaluations["average_rate"],
        "eval_seeds": evaluations["seeds"],
    }
    for target in TARGETS:
        record[f"first_steps_at_{target}"] = first_reaching(mean, evaluations["timesteps"], target)
        record[f"first_wall_time_s_at_{target}"] = first_reaching(mean, evaluations["wall_time_s"], target)
    if (run / "run.json").is_file():
        info = json.loads((run / "run.json").read_text())
        record["command"] = info.get("command")
        record["machine"] = info.get("machine")
    return record


def _readable(word: str) -> str:
    """One ``--params`` override ``key=value`` as a legend reads it: a dict value (SB3's
    ``normalize``) as its keys, each set True named alone, the others as ``key=value``."""
    key, _, text = word.partition("=")
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return word
    if not isinstance(value, dict):
        return f"{key}={value}"
    items = [str(k) if v is True else f"{k}={v}" for k, v in value.items() if v is not False]
    return f"{key}: {', '.join(items)}" if items else f"no {key}"


def curve_label(c: dict[str, Any]) -> str:
    """``seed S``, with the run's ``--params`` overrides when it had any (same words everywhere)."""
    words = shlex.split(c.get("command", ""))
    params = []
    if "--params" in words:
        for word in words[words.index("--params") + 1 :]:
            if word.startswith("--"):
                break
            params.append(_readable(word))
    return f"seed {c['seed']}" + (f" ({'; '.join(params)})" if params else "")


def plot(curves: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = sorted({c["algo"] for c in curves})
    fig, axes = plt.subplots(2, len(algos), figsize=(5.5 * len(algos), 7), squeeze=False)
    for j, algo in enumerate(algos):
        for c in sorted((c for c in curves if c["algo"] == algo), key=lambda c: c["seed"]):
            axes[0, j].plot(c["timesteps"], c["ratio_to_sca_mean"], "-", label=curve_label(c))
            axes[1, j].plot(np.array(c["wall_time_s"]) / 60, c["ratio_to_sca_mean"], "-", label=curve_label(c))
        for i, (xlabel, by) in enumerate((("environment steps", "steps"), ("training wall time (min)", "wall time"))):
            ax = axes[i, j]
            for target in TARGETS:
                ax.axhline(target, color="grey", ls=":", lw=1)
            ax.set_ylim(0.8, 1.005)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("mean R-bar / SCA (JT&PB) R-bar (-)")
            ax.set_title(f"{algo.upper()} on RisUav-v0, by {by}")
            ax.grid(alpha=0.3)
            ax.legend(
                fontsize=8,
                title_fontsize=8,
                loc="lower right",
                title=f"dotted: {' and '.join(map(str, TARGETS))} of SCA (JT&PB), on the eval seeds",
            )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.curves", description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--runs", type=Path, nargs="+", help="run directories of ris-uav train")
    source.add_argument("--from-json", type=Path, help="draw the figure of an earlier OUT.json again (no runs needed)")
    parser.add_argument(
        "--out", type=Path, default=None, help="writes OUT.json, OUT.png (default: runs/curves-<timestamp>/curves)"
    )
    parser.add_argument(
        "--sca-cache",
        type=Path,
        default=None,
        help="SCA R-bar per evaluation seed, read and extended (default: beside OUT; the committed one is "
        "results/agents/sca_eval_seeds.json)",
    )
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = fresh_run_dir("curves") / "curves"
    check_writable(args.out.parent)
    if args.sca_cache is None:
        args.sca_cache = args.out.with_name("sca_eval_seeds.json")
    if args.from_json is not None:
        plot(json.loads(args.from_json.read_text())["curves"], args.out.with_suffix(".png"))
        print(f"wrote {args.out.with_suffix('.png')} from {args.from_json}")
        return 0
    curves = [curve(run, args.sca_cache) for run in args.runs]
    record = {**provenance(), "curves": curves}
    write_json(args.out.with_suffix(".json"), record)
    plot(curves, args.out.with_suffix(".png"))
    for c in curves:
        print(
            f"{c['algo']} seed {c['seed']}: final {c['ratio_to_sca_mean'][-1]:.4f}"
            f" (worst {c['ratio_to_sca_worst'][-1]:.4f}),"
            f" 0.95 at {c['first_steps_at_0.95']} steps / {c['first_wall_time_s_at_0.95']} s"
        )
    print(f"wrote {args.out.with_suffix('.json')} and {args.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
