"""``ris-uav evaluate``: trained policies against SCA (JT&PB), the heuristic (HT/PB) and the
upper bound, on test channel draws, through ``baselines.compare``.

Draw j is the channel of ``env.reset(seed=TEST.start + j)`` (``ris_uav_env.seeds``), a seed
that no training or selection uses; ``--seed-range validation`` scores validation draws
instead, the ones to pick a stage or a run on. Every method flies the same draw and is
scored by ``baselines.compare`` (R-bar of eq. 8, one formula). The command prints a table and
writes a JSON record, a markdown table and a plot of learned trajectories over SCA's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.stats import bootstrap_ci
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    provenance,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

SCA = "JT&PB"
HEURISTIC = "HT/PB"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", type=Path, action="append", required=True, help="a model zip of `ris-uav train` (repeatable)"
    )
    parser.add_argument("--name", action="append", help="table name of each --model (default: PPO, SAC, ...)")
    parser.add_argument("--episodes", type=int, default=50, help="channel draws (default: %(default)s)")
    add_seed_range_argument(parser)
    parser.add_argument(
        "--json", type=Path, default=None, help="JSON record (default: runs/evaluate-<timestamp>/evaluation.json)"
    )
    parser.add_argument(
        "--plot", type=Path, default=None, help="trajectory figure (default: trajectories.png beside the JSON record)"
    )
    parser.add_argument("--plot-draws", type=int, default=3, help="draws shown in the figure (default: %(default)s)")
    parser.add_argument(
        "--jobs", type=int, default=1, help="processes for the baselines of RisUavMultiUser-v0 (default: %(default)s)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite_argument(parser)


def fly_batched(
    policy: Any, scenario: Any, seeds: list[int], phase_mode: str = "optimal", **env_kwargs: Any
) -> tuple[NDArray[np.float64], float]:
    """R-bar (K,) of ``policy`` flying all ``seeds`` at once in ``RisUavVectorEnv`` (one
    batched ``predict`` per slot; ``env_kwargs`` such as ``phase_bits`` or ``csi_error`` pick
    the variant), and the wall time of the whole batch, s. Sub-env i replays
    ``reset(seed=seeds[i])``, the draw ``compare_seed`` scores, so the rates match the serial
    ones up to float32 rounding."""
    import time

    from ris_uav_env.vector import RisUavVectorEnv

    envs = RisUavVectorEnv(num_envs=len(seeds), scenario=scenario, phase_mode=phase_mode, **env_kwargs)
    start = time.perf_counter()
    obs, _ = envs.reset(seed=list(seeds))
    for _ in range(scenario.N):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, _, info = envs.step(action)
    elapsed = time.perf_counter() - start
    if not np.all(terminated):
        raise RuntimeError("the vector env did not end its flights after N steps")
    return np.asarray(info["average_rate"], dtype=float), elapsed


def summarise(rates: dict[str, list[float]], times: dict[str, list[float]], bound: list[float]) -> dict[str, Any]:
    """Per method: mean R-bar, ratio to SCA per draw (mean, 95% CI, worst), ratio to the bound,
    and wall time per trajectory."""
    sca = np.array(rates[SCA])
    bound_arr = np.array(bound)
    summary: dict[str, Any] = {}
    for name, values in rates.items():
        r = np.array(values)
        ratio = r / sca
        summary[name] = {
            "mean_average_rate": float(r.mean()),
            "ratio_to_sca_mean": float(ratio.mean()),
            "ratio_to_sca_ci95": bootstrap_ci(ratio),
            "ratio_to_sca_worst": float(ratio.min()),
            "worst_draw_seed_index": int(ratio.argmin()),
            "ratio_to_bound_mean": float((r / bound_arr).mean()),
            "wall_time_s_mean": float(np.mean(times[name])),
            "wall_time_s_median": float(np.median(times[name])),
        }
    sca_time = summary[SCA]["wall_time_s_mean"]
    for entry in summary.values():
        entry["speedup_vs_sca"] = sca_time / entry["wall_time_s_mean"]
    return summary


def table(summary: dict[str, Any], bound_mean: float, seeds: list[int]) -> str:
    """The comparison as a markdown table, then the batched inference times."""
    lines = [
        f"R-bar on {len(seeds)} channel draws (seeds {seeds[0]}-{seeds[-1]}, bps/Hz); ratio = method / SCA per draw; "
        f"mean upper bound {bound_mean:.4f}",
        "",
        "| method | mean R-bar | ratio to SCA (95% CI) | worst ratio | ratio to bound "
        "| wall time / trajectory | SCA time / this |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        low, high = s["ratio_to_sca_ci95"]
        lines.append(
            f"| {name} | {s['mean_average_rate']:.4f} | {s['ratio_to_sca_mean']:.4f} ({low:.4f}-{high:.4f}) "
            f"| {s['ratio_to_sca_worst']:.4f} | {s['ratio_to_bound_mean']:.4f} | {1e3 * s['wall_time_s_mean']:.1f} ms "
            f"| {s['speedup_vs_sca']:.0f}x |"
        )
    lines.append("")
    for name, s in summary.items():
        if "batched_wall_time_s_per_trajectory" in s:
            lines.append(
                f"{name} batched ({len(seeds)} draws in one RisUavVectorEnv): "
                f"{1e3 * s['batched_wall_time_s_per_trajectory']:.2f} ms per trajectory, "
                f"{s['batched_speedup_vs_sca']:.0f}x faster than SCA; "
                f"max |R-bar batched - serial| = {s['batched_max_abs_rate_difference']:.1e} bps/Hz"
            )
    return "\n".join(lines)


def plot(path: Path, scenario: Any, shown: list[dict[str, Any]], names: list[str]) -> None:
    """Top view of the learned trajectories over SCA's, one panel per draw."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 2.6 * len(shown)), squeeze=False, sharex=True)
    for ax, draw in zip(axes[:, 0], shown, strict=True):
        q = draw["trajectories"]
        ax.plot(q[SCA][:, 0], q[SCA][:, 1], "k-", lw=3, alpha=0.35, label=f"SCA (JT&PB) {draw['rates'][SCA]:.3f}")
        ax.plot(
            q[HEURISTIC][:, 0], q[HEURISTIC][:, 1], ":", color="grey", label=f"HT/PB {draw['rates'][HEURISTIC]:.3f}"
        )
        for name, style in zip(names, ("o-", "s--", "^-.", "d:"), strict=False):
            ax.plot(q[name][:, 0], q[name][:, 1], style, ms=2.5, lw=1, label=f"{name} {draw['rates'][name]:.3f}")
        ax.plot(*scenario.w_G, "r*", ms=12, label="user $w_G$")
        ax.plot(*scenario.w_R, "bD", ms=7, label="RIS $w_R$")
        ax.plot(*scenario.q_0, "g>", ms=8)
        ax.plot(*scenario.q_F, "g<", ms=8)
        ax.set_title(f"draw seed {draw['seed']}: R-bar in bps/Hz", fontsize=9)
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, ncol=3, loc="lower center")
        ax.set_aspect("equal", adjustable="datalim")
    axes[-1, 0].set_xlabel("x (m)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from agents.policy import load_policy
    from baselines.compare import HeuristicMethod, PolicyMethod, ScaMethod, compare_seed
    from ris_uav_env.scenario import make_scenario

    seeds = scored_seeds(args.seed_range, args.episodes)
    if args.name is not None and len(args.name) != len(args.model):
        raise ValueError(f"{len(args.name)} --name for {len(args.model)} --model")
    if args.plot_draws < 0:
        raise ValueError(f"--plot-draws {args.plot_draws}: must be >= 0")
    json_path = args.json if args.json is not None else fresh_run_dir("evaluate") / "evaluation.json"
    if json_path.is_dir():
        raise IsADirectoryError(f"--json {json_path}: is a folder; name a file, such as {json_path}/evaluation.json")
    if json_path.suffix == ".md":
        raise ValueError(f"--json {json_path}: the markdown table is written beside it as .md; name a .json file")
    plot_path = args.plot if args.plot is not None else json_path.with_name("trajectories.png")
    policies = [load_policy(path) for path in args.model]
    names = list(args.name) if args.name else [str(p.metadata.get("algo", "policy")).upper() for p in policies]
    names = [n if names.count(n) == 1 else f"{n}-{i}" for i, n in enumerate(names)]
    settings = {
        (p.metadata.get("env_id"), json.dumps(p.metadata.get("env_kwargs", {}), sort_keys=True)) for p in policies
    }
    if len(settings) != 1:
        raise ValueError(f"the models were trained on different envs {sorted(settings)}; evaluate them separately")
    env_id, env_kwargs = next(iter(settings))
    if env_id == "RisUavMultiUser-v0":
        return _run_multiuser(args, policies, names, json.loads(env_kwargs), seeds, json_path, plot_path)
    if env_id != "RisUav-v0":
        raise ValueError(
            f"the models were trained on {env_id}; evaluate compares RisUav-v0 policies "
            "or RisUavMultiUser-v0 policies (use ris-uav generalist for RisUavRandom-v0)"
        )
    fields = json.loads(env_kwargs)
    from ris_uav_env.phases import PHASE_ARGUMENTS

    if set(fields) & set(PHASE_ARGUMENTS):
        return _run_variant(args, names, fields, json_path)
    claim_outputs(_outputs(json_path, plot_path if args.plot_draws else None), args.overwrite, "--json")
    phase_mode = fields.pop("phase_mode", "optimal")
    scenario = make_scenario(None, fields)
    methods = [PolicyMethod(p, name=n, phase_mode=phase_mode) for p, n in zip(policies, names, strict=True)]
    methods += [ScaMethod(), HeuristicMethod(HEURISTIC, "optimal")]
    order = [*names, SCA, HEURISTIC]

    rates: dict[str, list[float]] = {n: [] for n in order}
    times: dict[str, list[float]] = {n: [] for n in order}
    bound: list[float] = []
    shown: list[dict[str, Any]] = []
    for seed in tqdm(seeds, desc=f"{args.seed_range} draws", disable=args.no_progress):
        results, upper = compare_seed(scenario, seed, methods)
        for name in order:
            rates[name].append(results[name].average_rate)
            times[name].append(results[name].wall_time_s)
        bound.append(float(upper))
        if len(shown) < args.plot_draws:
            shown.append(
                {
                    "seed": seed,
                    "rates": {n: results[n].average_rate for n in order},
                    "trajectories": {n: results[n].trajectory for n in order},
                }
            )
    summary = summarise(rates, times, bound)
    for policy, name in zip(policies, names, strict=True):
        batched, elapsed = fly_batched(policy, scenario, seeds, phase_mode)
        per_trajectory = elapsed / len(seeds)
        summary[name]["batched_wall_time_s_per_trajectory"] = per_trajectory
        summary[name]["batched_speedup_vs_sca"] = summary[SCA]["wall_time_s_mean"] / per_trajectory
        summary[name]["batched_max_abs_rate_difference"] = float(np.max(np.abs(batched - np.array(rates[name]))))
    text = table(summary, float(np.mean(bound)), seeds)
    print(text)
    record = {
        **provenance(),
        "env_id": env_id,
        "env_kwargs": json.loads(env_kwargs),
        "models": {n: str(p) for n, p in zip(names, args.model, strict=True)},
        "seeds": seeds,
        "summary": summary,
        "average_rate": rates,
        "wall_time_s": times,
        "upper_bound": bound,
    }
    write_json(json_path, record)
    write_text(json_path.with_suffix(".md"), text + "\n")
    if shown:
        plot(plot_path, scenario, shown, names)
    print(f"wrote {json_path}, {json_path.with_suffix('.md')} and {plot_path if shown else 'no plot'}")
    return 0


def _outputs(json_path: Path, plot_path: Path | None) -> list[Path]:
    """The files a run writes: the JSON record, its markdown table, the figure (if drawn)."""
    return [json_path, json_path.with_suffix(".md"), *([plot_path] if plot_path is not None else [])]


def _run_variant(args: argparse.Namespace, names: list[str], fields: dict[str, Any], json_path: Path) -> int:
    """Policies of a realistic-RIS variant (``phase_bits`` or ``csi_error``), scored against
    that variant's baselines: ``ris-uav variants-agent``'s table, written beside ``--json``."""
    from agents import variants_eval
    from ris_uav_env.scenario import Scenario

    known = {"phase_bits", "csi_error", "T"}
    if set(fields) - known or fields.get("csi_error", 1.0) <= 0:
        raise ValueError(
            f"env_kwargs {fields}: evaluate scores variants of phase_bits, or of csi_error > 0, and T only"
        )
    variant_args = argparse.Namespace(
        model=args.model,
        name=names,
        phase_bits=fields.get("phase_bits"),
        csi_error=fields.get("csi_error"),
        episodes=args.episodes,
        seed_range=args.seed_range,
        T=float(fields.get("T", Scenario().T)),
        out=json_path.parent,
        overwrite=args.overwrite,
        command_line=getattr(args, "command_line", None),
    )
    return variants_eval.run(variant_args)


def _run_multiuser(
    args: argparse.Namespace,
    policies: list[Any],
    names: list[str],
    env_kwargs: dict[str, Any],
    seeds: list[int],
    json_path: Path,
    plot_path: Path,
) -> int:
    """``run`` for ``RisUavMultiUser-v0`` policies: against BCD-SCA and the heuristic."""
    from agents.multiuser_eval import evaluate, plot

    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: must be >= 1")
    claim_outputs(_outputs(json_path, plot_path if args.plot_draws else None), args.overwrite, "--json")
    record, text, first = evaluate(policies, names, env_kwargs, seeds, args.jobs, not args.no_progress)
    print(text)
    models = {n: str(p) for n, p in zip(names, args.model, strict=True)}
    write_json(
        json_path,
        {**provenance(), "env_id": "RisUavMultiUser-v0", "env_kwargs": env_kwargs, "models": models, **record},
    )
    write_text(json_path.with_suffix(".md"), text + "\n")
    if args.plot_draws:
        plot(plot_path, env_kwargs, first, seeds[0])
    print(f"wrote {json_path}, {json_path.with_suffix('.md')} and {plot_path if args.plot_draws else 'no plot'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.evaluate``: the same as ``ris-uav evaluate``."""
    from agents.cli import run_standalone

    return run_standalone("evaluate", argv)


if __name__ == "__main__":
    sys.exit(main())
