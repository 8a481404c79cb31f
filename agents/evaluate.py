"""``ris-uav evaluate``: trained policies of any setting against that setting's optimiser
baselines (``baselines.settings``), on test draws.

The setting is ``--env`` and ``--env-kwargs`` (a JSON object or ``KEY=VALUE`` items), or, by
default, the env id and kwargs the models were trained on; ``--env-kwargs`` flies models of
one setting on another (a continuous-trained policy on the 1-bit RIS). Its evaluation family
(``Setting.evaluation``) scores it:

* ``"rate"`` (``RisUav-v0``): R-bar of eq. (8) per channel draw against the setting's
  baselines (JT&PB, HT/PB) and the upper bound, through ``baselines.compare``; a table, a JSON
  record and a plot of learned trajectories over the baselines'.
* ``"variant"`` (a b-bit or imperfect-CSI ``RisUav-v0``): every method scored under the
  variant's phase model against the best of the setting's reference baselines on each draw.
  Under imperfect CSI every method knows only the flight's estimate; the policy sees the
  estimate's observation, as in the CSI env, and the genie JT&PB is a reference only.
* ``"schedule"`` (``RisUavMultiUser-v0``): the max-min rate, the policies flying all draws at
  once in the native vector env, the baselines (BCD-SCA, the hover heuristic) solving each
  draw's ``baselines.multiuser.Flight``, all scored by ``multiuser.schedule_rates``.
* ``"instances"`` (``RisUavRandom-v0``): ``agents.instances``, random instances and the paper
  scenario.
* ``"energy"`` (``objective="energy_efficiency"``): the policies' energy efficiency (bit/Hz/J,
  ``baselines.energy.efficiency`` of each flown trajectory) beside a record of Dinkelbach-SCA and
  the heuristics (``--scores``, ``ris-uav compare``), on its draws.
* ``"moving"`` (``user_speed``): a policy among moving users against ``baselines.mobility``'s
  track, open loop and MPC at several user speeds.

Draw j is the draw of ``env.reset(seed=TEST.start + j)`` (``ris_uav_env.seeds``), a seed
that no training or selection uses; ``--seed-range validation`` scores validation draws
instead, the ones to pick a stage or a run on. The JSON record goes to ``--json``, its
markdown table (and figures) beside it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import ris_uav_env  # noqa: F401  (registers the ids)
from agents import instances
from agents.cli import run_standalone
from agents.figures import plot_schedule
from agents.policy import load_policy
from baselines.bounds import upper_bound
from baselines.compare import PolicyMethod, compare, compare_seed
from baselines.feasibility import is_feasible
from baselines.settings import (
    Family,
    add_family_options,
    family_arguments,
    family_for,
    family_options,
    register_family,
    setting_of,
)
from baselines.stats import bootstrap_ci, t_half_width
from ris_uav_env.energy import acceleration_excess
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs, positive_int
from ris_uav_env.phases import draw_flight, make_phase_model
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
from ris_uav_env.rollout import fly_batched, fly_moving, fly_vector
from ris_uav_env.scenario import Scenario, make_scenario
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds
from ris_uav_env.vector import RisUavVectorEnv


def _draws_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=positive_int, default=50, help="channel draws (default: %(default)s)")


def _plot_options(parser: argparse.ArgumentParser) -> None:
    _draws_options(parser)
    parser.add_argument(
        "--plot", type=Path, default=None, help="trajectory figure (default: trajectories.png beside the JSON record)"
    )
    parser.add_argument("--plot-draws", type=int, default=3, help="draws shown in the figure (default: %(default)s)")


def _schedule_options(parser: argparse.ArgumentParser) -> None:
    _plot_options(parser)
    parser.add_argument("--jobs", type=int, default=1, help="processes for the baselines (default: %(default)s)")


def _energy_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scores", type=Path, required=True, help="a record of ris-uav compare")
    parser.add_argument(
        "--partial", action="store_true", help="score the draws an unfinished --scores run has done (said in the table)"
    )


def _moving_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 5.0], help="user speeds, m/s")
    parser.add_argument("--episodes", type=positive_int, default=10, help="draws per speed (default %(default)s)")
    parser.add_argument("--mpc-k", type=int, default=1, help="MPC re-plan period, slots (default %(default)s)")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", type=Path, action="append", required=True, help="a model zip of `ris-uav train` (repeatable)"
    )
    parser.add_argument("--name", action="append", help="table name of each --model, in order")
    parser.add_argument("--env", default=None, help="the setting's Gymnasium id (default: the models')")
    add_env_kwargs_argument(
        parser, "the setting's env arguments, KEY=VALUE items or one JSON object (default: the models')", default=None
    )
    add_seed_range_argument(parser)
    parser.add_argument(
        "--first-draw",
        type=int,
        default=0,
        help="index j of the first draw in the seed range (test: seed 1000000 + j; default: %(default)s)",
    )
    parser.add_argument(
        "--json", type=Path, default=None, help="JSON record (default: runs/evaluate-<timestamp>/evaluation.json)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite_argument(parser)
    add_family_options(parser, family_options("evaluation"))


def setting_kwargs(args: argparse.Namespace, policies: list[Any]) -> tuple[str, dict[str, Any]]:
    """The env id and kwargs to score on: ``--env`` / ``--env-kwargs``, else the models' (one
    setting for all of them)."""
    trained = {
        (p.metadata.get("env_id"), json.dumps(p.metadata.get("env_kwargs", {}), sort_keys=True)) for p in policies
    }
    if args.env is not None and args.env_kwargs is not None:
        return args.env, parse_env_kwargs(args.env_kwargs)
    if len(trained) != 1:
        raise ValueError(
            f"the models were trained on different settings {sorted(trained)}: name one with --env and --env-kwargs"
        )
    env_id, kwargs = next(iter(trained))
    env_id = args.env if args.env is not None else env_id
    return str(env_id), parse_env_kwargs(args.env_kwargs) if args.env_kwargs is not None else json.loads(kwargs)


def run(args: argparse.Namespace) -> int:
    if args.name is not None and len(args.name) > len(args.model):
        raise ValueError(f"{len(args.name)} --name for {len(args.model)} --model")
    json_path = args.json if args.json is not None else fresh_run_dir("evaluate") / "evaluation.json"
    if json_path.is_dir():
        raise IsADirectoryError(f"--json {json_path}: is a folder; name a file, such as {json_path}/evaluation.json")
    if json_path.suffix == ".md":
        raise ValueError(f"--json {json_path}: the markdown table is written beside it as .md; name a .json file")
    policies = [load_policy(path) for path in args.model]
    env_id, env_kwargs = setting_kwargs(args, policies)
    setting = setting_of(env_id, env_kwargs)
    family = family_for(setting, "evaluation")
    chosen = family_arguments(args, family_options("evaluation"), family.name, f"{env_id} ({setting.name})")
    return int(family.run(chosen, setting, policies, env_kwargs, json_path) or 0)


def _outputs(json_path: Path, plot_path: Path | None) -> list[Path]:
    """The files a run writes: the JSON record, its markdown table, the figure (if drawn)."""
    return [json_path, json_path.with_suffix(".md"), *([plot_path] if plot_path is not None else [])]


def _algo_names(args: argparse.Namespace, policies: list[Any]) -> list[str]:
    """``--name``, else each model's algo (PPO, SAC), numbered where two share one."""
    names = list(args.name or [])
    if names and len(names) != len(args.model):
        raise ValueError(f"{len(names)} --name for {len(args.model)} --model")
    names = names or [str(p.metadata.get("algo", "policy")).upper() for p in policies]
    return [n if names.count(n) == 1 else f"{n}-{i}" for i, n in enumerate(names)]


def _plot_path(args: argparse.Namespace, json_path: Path) -> Path | None:
    if args.plot_draws < 0:
        raise ValueError(f"--plot-draws {args.plot_draws}: must be >= 0")
    if not args.plot_draws:
        return None
    return args.plot if args.plot is not None else json_path.with_name("trajectories.png")


# The "rate" family ----------------------------------------------------------------------


def summarise(
    rates: dict[str, list[float]], times: dict[str, list[float]], bound: list[float], reference: str
) -> dict[str, Any]:
    """Per method: mean R-bar, ratio to the reference baseline (SCA) per draw (mean, 95% CI,
    worst), ratio to the bound, and wall time per trajectory."""
    sca = np.array(rates[reference])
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
    sca_time = summary[reference]["wall_time_s_mean"]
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


def plot(path: Path, scenario: Any, shown: list[dict[str, Any]], names: list[str], baselines: list[str]) -> None:
    """Top view of the learned trajectories over the baselines', one panel per draw: the
    first baseline (the reference) as a thick grey band, the others dotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 2.6 * len(shown)), squeeze=False, sharex=True)
    for ax, draw in zip(axes[:, 0], shown, strict=True):
        q = draw["trajectories"]
        first, *rest = baselines
        ax.plot(q[first][:, 0], q[first][:, 1], "k-", lw=3, alpha=0.35, label=f"{first} {draw['rates'][first]:.3f}")
        for name in rest:
            ax.plot(q[name][:, 0], q[name][:, 1], ":", color="grey", label=f"{name} {draw['rates'][name]:.3f}")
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


def _run_rate(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    """Policies of a setting scored by R-bar per draw against its baselines (``compare_seed``)."""
    from tqdm import tqdm

    seeds = scored_seeds(args.seed_range, args.episodes, args.first_draw)
    names = _algo_names(args, policies)
    plot_path = _plot_path(args, json_path)
    claim_outputs(_outputs(json_path, plot_path), args.overwrite, "--json")
    fields = dict(env_kwargs)
    phase_mode = fields.pop("phase_mode", "optimal")
    scenario = make_scenario(None, fields)
    baselines = setting.baselines(env_kwargs, {})
    reference = setting.reference[0]
    methods = [
        PolicyMethod(p, name=n, env_id=setting.env_id, phase_mode=phase_mode)
        for p, n in zip(policies, names, strict=True)
    ]
    methods += baselines
    order = [*names, *(m.name for m in baselines)]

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
    summary = summarise(rates, times, bound, reference)
    for policy, name in zip(policies, names, strict=True):
        batched, elapsed = fly_batched(policy, scenario, seeds, phase_mode, setting.env_id)
        per_trajectory = elapsed / len(seeds)
        summary[name]["batched_wall_time_s_per_trajectory"] = per_trajectory
        summary[name]["batched_speedup_vs_sca"] = summary[reference]["wall_time_s_mean"] / per_trajectory
        summary[name]["batched_max_abs_rate_difference"] = float(np.max(np.abs(batched - np.array(rates[name]))))
    text = table(summary, float(np.mean(bound)), seeds)
    print(text)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": setting.env_id,
        "env_kwargs": env_kwargs,
        "models": {n: str(p) for n, p in zip(names, args.model, strict=True)},
        "seeds": seeds,
        "summary": summary,
        "average_rate": rates,
        "wall_time_s": times,
        "upper_bound": bound,
    }
    write_json(json_path, record)
    write_text(json_path.with_suffix(".md"), text + "\n")
    if plot_path is not None:
        plot(plot_path, scenario, shown, names, [m.name for m in baselines])
    print(f"wrote {json_path}, {json_path.with_suffix('.md')} and {plot_path or 'no plot'}")
    return 0


# The "variant" family -------------------------------------------------------------------


@dataclass
class EstimatePolicy:
    """A policy under imperfect CSI: ``compare`` hands it the estimate, which the perfect-CSI
    env installs as its channel, so the policy sees the observation the CSI env builds from the
    estimate (``tests/test_realistic.py`` checks the trajectory against the CSI env's);
    ``phase_mode`` is the CSI model's, so the flight is scored on the true channel."""

    inner: Any
    name: str
    phase_mode: str

    def trajectory(self, scenario: Any, channel: Any) -> NDArray[np.float64]:
        return np.asarray(self.inner.trajectory(scenario, channel), dtype=float)


def _ppo_names(args: argparse.Namespace) -> list[str]:
    """``--name``, the rest PPO, PPO 2, ...; every name its own."""
    names = list(args.name or [])
    names += ["PPO" if k == 0 else f"PPO {k + 1}" for k in range(len(names), len(args.model))]
    if len(set(names)) != len(names):
        raise ValueError(f"--name: every model needs its own name, got {names}")
    return names


def _run_variant(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    """Policies on a realistic-RIS variant (``phase_bits`` or ``csi_error``) against that
    variant's baselines, scored under its phase model; ratio to the best of the setting's
    reference baselines on each draw."""
    if set(env_kwargs) - {"phase_bits", "csi_error", "T"}:
        raise ValueError(f"env_kwargs {env_kwargs}: the variant evaluation takes phase_bits or csi_error, and T")
    if {"phase_bits", "csi_error"} <= set(env_kwargs):
        # Its baselines and scoring are of one variant: b-bit phases, or phases designed on a CSI estimate.
        raise ValueError(f"env_kwargs {env_kwargs}: the variant evaluation takes phase_bits or csi_error, not both")
    if args.episodes < 2:
        raise ValueError(f"--episodes {args.episodes}: need at least 2 draws")
    seeds = scored_seeds(args.seed_range, args.episodes, args.first_draw)
    phase_bits, csi_error = env_kwargs.get("phase_bits"), env_kwargs.get("csi_error")
    csi = csi_error is not None
    model = make_phase_model(csi_error=csi_error) if csi else make_phase_model(phase_bits=phase_bits)
    policy_names = _ppo_names(args)
    md_path = json_path.with_suffix(".md")
    claim_outputs([json_path, md_path], args.overwrite, "--json")
    T = float(env_kwargs.get("T", Scenario().T))
    sc = Scenario(T=T)
    flown_kwargs = {"T": T} if T != Scenario().T else {}
    best_of = setting.reference
    baseline_names = tuple(m.name for m in setting.baselines(env_kwargs, {}))
    names = (*policy_names, *baseline_names)
    rates: dict[str, list[float]] = {name: [] for name in names}
    times: dict[str, list[float]] = {name: [] for name in names}
    bounds = []
    began = time.perf_counter()
    for seed in seeds:
        channel, state = draw_flight(sc, seed, model)
        methods: list[Any] = []
        for policy, name in zip(policies, policy_names, strict=True):
            if csi:
                flown = PolicyMethod(policy, name, env_id=setting.env_id, env_kwargs=flown_kwargs)
                methods.append(EstimatePolicy(flown, name, model.name))
            else:
                methods.append(
                    PolicyMethod(policy, name, env_id=setting.env_id, env_kwargs=flown_kwargs, phase_mode=model.name)
                )
        methods += setting.baselines(env_kwargs, {})
        for name, result in compare(sc, channel, methods, theta=state).items():
            rates[name].append(result.average_rate)
            times[name].append(result.wall_time_s)
        bounds.append(upper_bound(sc, channel))
    best = np.max([rates[name] for name in best_of], axis=0)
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
    variant = f"csi_error={csi_error:g}" if csi else f"phase_bits={phase_bits}"
    record = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": setting.env_id,
        "env_kwargs": env_kwargs,
        "models": {name: str(path) for name, path in zip(policy_names, args.model, strict=True)},
        "variant": variant,
        "phase_bits": phase_bits,
        "csi_error": csi_error,
        "phase_mode": model.name,
        "best_sca": list(best_of),
        "T": T,
        "seeds": [seeds[0], seeds[-1]],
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
    genie = [n for n in baseline_names if n not in best_of and "genie" in n]
    if csi:
        scoring = (
            f"every method designed on the flight's estimate (NMSE {csi_error:g}) with eq. (12) phases on the "
            f"estimate and scored on the true channel, except the reference {genie[0]!r}, which knows the true "
            f"channel; best SCA = {', '.join(best_of)}"
        )
    else:
        scoring = (
            f"every method scored with {phase_bits}-bit phases (optimal rule); best SCA = the better of the two "
            "SCA baselines on each draw"
        )
    lines = [
        f"# {', '.join(policy_names)} on `{setting.env_id}` with {variant} against that variant's baselines",
        "",
        *provenance_markdown(record),
        "",
        *(f"Model {name}: `{path}`  " for name, path in record["models"].items()),
        "",
        f"{args.episodes} {args.seed_range} draws (seeds {seeds[0]}-{seeds[-1]}), T = {T:g} s, "
        f"{scoring}; mean continuous upper bound {np.mean(bounds):.4f} bps/Hz "
        f"(holds for every method and draw: {record['bound_holds']}).",
        "",
        *markdown_table(
            ["method", "mean R-bar", "ratio to best SCA (95% CI)", "worst ratio", "draws above best SCA", "time"], rows
        ),
        "",
    ]
    write_json(json_path, record)
    write_text(md_path, "\n".join(lines))
    print("\n".join(lines))
    return 0


# The "schedule" family ------------------------------------------------------------------


def fly_schedule(
    policy: Any, env_id: str, env_kwargs: dict[str, Any], seeds: list[int]
) -> tuple[dict[str, Any], float]:
    """Fly ``policy`` (deterministic) on every seed at once in the native vector env of
    ``env_id``; the last step's info (objective, trajectory, schedule, user_rates as arrays
    over the seeds) and the wall time, s."""
    variant = gym.spec(env_id).kwargs["variant"]
    envs = RisUavVectorEnv(num_envs=len(seeds), variant=variant, **env_kwargs)
    flight = fly_vector(policy, envs, seed=list(seeds))
    return flight.info, flight.seconds


def solve_draw(env_id: str, env_kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """The setting's baselines (``baselines.settings``) and the upper bound on the draw of
    ``seed`` (picklable for joblib)."""
    from baselines.composition import flight_of
    from baselines.multiuser import upper_bound

    # The layout and the channels that ``reset(seed=seed)`` installs (a random-layout id draws both).
    flight = flight_of(gym.make(env_id, **env_kwargs), seed)
    out: dict[str, Any] = {"seed": seed}
    for method in setting_of(env_id, env_kwargs).baselines(env_kwargs, {}):
        result = method.design(flight)
        out[method.name] = {
            "min_rate": result.min_rate,
            "user_rates": result.user_rates.tolist(),
            "trajectory": result.trajectory,
            "schedule": result.schedule,
            "wall_time_s": result.wall_time_s,
            "relaxed_min_rate": result.relaxed_min_rate,
        }
    begun = time.perf_counter()
    out["upper_bound"] = float(upper_bound(flight))
    out["upper_bound_wall_time_s"] = time.perf_counter() - begun
    return out


def summarise_schedule(
    min_rates: dict[str, NDArray], times: dict[str, float], bound: NDArray, reference: str
) -> dict[str, Any]:
    """Per method: mean min rate, ratio to the reference (BCD-SCA) per draw (mean, 95% CI,
    worst), the draws where it beats the reference and by how much, and its wall time per flight."""
    best = min_rates[reference]
    summary: dict[str, Any] = {}
    for name, values in min_rates.items():
        ratio = values / best
        above = values > best
        summary[name] = {
            "mean_min_rate": float(values.mean()),
            "ratio_to_bcd_mean": float(ratio.mean()),
            "ratio_to_bcd_ci95": bootstrap_ci(ratio),
            "ratio_to_bcd_worst": float(ratio.min()),
            "draws_above_bcd": int(above.sum()),
            "mean_gain_where_above_bcd": float((values - best)[above].mean()) if above.any() else 0.0,
            "ratio_to_bound_mean": float((values / bound).mean()),
            "at_most_bound": bool(np.all(values <= bound * (1 + 1e-9))),
            "wall_time_s_per_flight": times[name],
        }
    return summary


def schedule_table(summary: dict[str, Any], bound: NDArray, seeds: list[int], T: float, reference: str) -> str:
    lines = [
        f"Min user rate min_k R-bar_k (bps/Hz) on {len(seeds)} draws (seeds {seeds[0]}-{seeds[-1]}), T = {T:g} s; "
        f"ratio = method / {reference} per draw; mean upper bound {bound.mean():.4f}.",
        "",
        f"| method | mean min rate | ratio to {reference} (95% CI) | worst ratio | draws above {reference} "
        "(mean gain) | ratio to bound | <= bound | time / flight |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        low, high = s["ratio_to_bcd_ci95"]
        lines.append(
            f"| {name} | {s['mean_min_rate']:.4f} | {s['ratio_to_bcd_mean']:.4f} ({low:.4f}-{high:.4f}) "
            f"| {s['ratio_to_bcd_worst']:.4f} | {s['draws_above_bcd']} ({s['mean_gain_where_above_bcd']:.2e}) "
            f"| {s['ratio_to_bound_mean']:.4f} | {s['at_most_bound']} | {1e3 * s['wall_time_s_per_flight']:.1f} ms |"
        )
    return "\n".join(lines)


def evaluate_schedule(
    setting: Any,
    policies: list[Any],
    names: list[str],
    env_kwargs: dict[str, Any],
    seeds: list[int],
    jobs: int,
    progress: bool,
) -> tuple[dict[str, Any], str, dict[str, dict[str, Any]]]:
    """The record, the markdown table, and the designs of the first draw (for the plot)."""
    from joblib import Parallel, delayed
    from tqdm import tqdm

    env_id = setting.env_id
    solved = Parallel(n_jobs=jobs)(
        delayed(solve_draw)(env_id, env_kwargs, seed) for seed in tqdm(seeds, desc="baselines", disable=not progress)
    )
    min_rates: dict[str, NDArray] = {}
    times: dict[str, float] = {}
    first: dict[str, dict[str, Any]] = {}
    per_draw: dict[str, Any] = {}
    for policy, name in zip(policies, names, strict=True):
        info, elapsed = fly_schedule(policy, env_id, env_kwargs, seeds)
        min_rates[name] = np.asarray(info["objective"], dtype=float)
        times[name] = elapsed / len(seeds)
        per_draw[name] = {"min_rate": min_rates[name].tolist(), "user_rates": np.asarray(info["user_rates"]).tolist()}
        first[name] = {
            "trajectory": info["trajectory"][0],
            "schedule": info["schedule"][0],
            "user_rates": info["user_rates"][0].tolist(),
            "min_rate": float(info["objective"][0]),
        }
    baselines = [m.name for m in setting.baselines(env_kwargs, {})]
    for name in baselines:
        min_rates[name] = np.array([d[name]["min_rate"] for d in solved])
        times[name] = float(np.mean([d[name]["wall_time_s"] for d in solved]))
        per_draw[name] = {
            "min_rate": min_rates[name].tolist(),
            "user_rates": [d[name]["user_rates"] for d in solved],
            "relaxed_min_rate": [d[name]["relaxed_min_rate"] for d in solved],
        }
        first[name] = {key: solved[0][name][key] for key in ("trajectory", "schedule", "user_rates", "min_rate")}
    bound = np.array([d["upper_bound"] for d in solved])
    reference = setting.reference[0]
    summary = summarise_schedule(min_rates, times, bound, reference)
    T = float(env_kwargs.get("T", 740.0))
    record = {"seeds": seeds, "summary": summary, "per_draw": per_draw, "upper_bound": bound.tolist()}
    order = [reference, *names, *(n for n in baselines if n != reference)]
    return (
        record,
        schedule_table({n: summary[n] for n in order}, bound, seeds, T, reference),
        {n: first[n] for n in order},
    )


def _run_schedule(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    """Policies of a move+schedule setting against its baselines (max-min rate)."""
    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: must be >= 1")
    seeds = scored_seeds(args.seed_range, args.episodes, args.first_draw)
    names = _algo_names(args, policies)
    plot_path = _plot_path(args, json_path)
    claim_outputs(_outputs(json_path, plot_path), args.overwrite, "--json")
    record, text, first = evaluate_schedule(
        setting, policies, names, env_kwargs, seeds, args.jobs, not args.no_progress
    )
    print(text)
    models = {n: str(p) for n, p in zip(names, args.model, strict=True)}
    write_json(
        json_path,
        {
            **provenance(getattr(args, "command_line", None)),
            "env_id": setting.env_id,
            "env_kwargs": env_kwargs,
            "models": models,
            **record,
        },
    )
    write_text(json_path.with_suffix(".md"), text + "\n")
    if plot_path is not None:
        plot_schedule(plot_path, setting.env_id, env_kwargs, first, seeds[0])
    print(f"wrote {json_path}, {json_path.with_suffix('.md')} and {plot_path or 'no plot'}")
    return 0


# The "energy" family -------------------------------------------------------------------


TRAINING_ENVS = ("RisUav-v0", "ris_uav_env:RisUav-v0")
"""The envs a policy scored here may have been trained on: RisUav-v0, flown with the policy's env kwargs."""


def fly_energy(path: Path, scenario: Any, seeds: list[int]) -> tuple[dict[str, Any], list[Any]]:
    """Fly the policy at ``path`` on ``seeds``: its env kwargs (checked to be the energy
    objective at ``scenario.T``) and the flown trajectories (N, 2) in m."""
    policy = load_policy(path)
    env_id = policy.metadata.get("env_id")
    kwargs = dict(policy.metadata.get("env_kwargs", {}))
    if env_id not in TRAINING_ENVS or kwargs.get("objective") != "energy_efficiency":
        raise ValueError(f"{path}: trained on {env_id} with {kwargs}; expected RisUav-v0, objective=energy_efficiency")
    T = float(kwargs.pop("T", 740.0))
    if T != scenario.T:
        raise ValueError(f"{path}: trained at T = {T:g} s; the scores are at T = {scenario.T:g} s")
    envs = RisUavVectorEnv(num_envs=len(seeds), scenario=scenario, **kwargs)
    info = fly_vector(policy, envs, seed=list(seeds), max_steps=scenario.N).info
    return {"env_id": env_id, "env_kwargs": policy.metadata.get("env_kwargs", {})}, list(info["trajectory"])


def _run_energy(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    """Energy-efficiency policies beside the baselines' record ``--scores`` (Dinkelbach-SCA and the
    heuristics of ``baselines.energy.scores``), on its draws: ``json_path`` and its ``.md``."""
    from baselines import energy
    from baselines.energy.scores import DINKELBACH

    names = args.name if args.name is not None else [p.stem for p in args.model]
    if len(names) != len(args.model):
        raise ValueError(f"{len(names)} --name for {len(args.model)} --model")
    scores = json.loads(args.scores.read_text())
    if not scores.get("complete") and not args.partial:
        raise ValueError(f"{args.scores}: the scores run is not complete (--partial scores the draws it has done)")
    claim_outputs([json_path, json_path.with_suffix(".md")], args.overwrite, "--json")
    sc = Scenario(T=scores["T"])
    draws = scores["draws"]
    planned = len(scores["seeds"])
    seeds = [int(d["seed"]) for d in draws]
    if seeds != [int(s) for s in scores["seeds"][: len(seeds)]]:
        raise ValueError(f"{args.scores}: its draws are not the first of its seeds")
    beats = sum(bool(d["beats_all"]) for d in draws)
    bound = draws[0]["a_max"]
    models: dict[str, Any] = {}
    first: dict[str, Any] = {}
    for name, path in zip(names, args.model, strict=True):
        flown, trajectories = fly_energy(path, sc, seeds)
        models[name] = {"path": str(path), **flown}
        for d, seed, q in zip(draws, seeds, trajectories, strict=True):
            if not is_feasible(sc, q):
                raise RuntimeError(f"{name}, seed {seed}: the flight leaves constraint (1)")
            channel, _ = draw_flight(sc, seed)
            ee, rate, total = energy.efficiency(sc, channel, q)
            d["methods"][name] = {
                "energy_efficiency": ee,
                "average_rate": rate,
                "energy_total": total,
                "acceleration_excess": acceleration_excess(q, sc.q_F, sc.delta_t, bound),
                "within_a_max": energy.is_flyable(sc, q, bound),
            }
        first[name] = trajectories[0]
    methods = list(draws[0]["methods"])
    best = np.array([d["methods"][DINKELBACH]["energy_efficiency"] for d in draws])
    summary: dict[str, Any] = {}
    for name in methods:
        ee = np.array([d["methods"][name]["energy_efficiency"] for d in draws])
        ratio = ee / best
        summary[name] = {
            "mean_energy_efficiency": float(ee.mean()),
            "ratio_mean": float(ratio.mean()),
            "ratio_ci95": bootstrap_ci(ratio),
            "ratio_worst": float(ratio.min()),
            "draws_at_least_0.99": int(np.sum(ratio >= 0.99)),
            "flights_within_a_max": int(sum(d["methods"][name].get("within_a_max", True) for d in draws)),
            "worst_acceleration_excess": max(d["methods"][name].get("acceleration_excess", 0.0) for d in draws),
            "mean_average_rate": float(np.mean([d["methods"][name]["average_rate"] for d in draws])),
            "mean_energy_total": float(np.mean([d["methods"][name]["energy_total"] for d in draws])),
        }
    record = {
        "meta": provenance(getattr(args, "command_line", None)),
        "scores": {"path": str(args.scores), "meta": scores["meta"]},
        "T": sc.T,
        "seed_range": scores["seed_range"],
        "seeds": seeds,
        "planned_draws": planned,
        "a_max": bound,
        "models": models,
        "summary": summary,
        "draws": draws,
        "first_draw_trajectories": first,
    }
    write_json(json_path, record)
    rows = [
        [
            name,
            f"{s['mean_energy_efficiency']:.4e}",
            f"{s['ratio_mean']:.4f}",
            f"[{s['ratio_ci95'][0]:.4f}, {s['ratio_ci95'][1]:.4f}]",
            f"{s['ratio_worst']:.4f}",
            f"{s['draws_at_least_0.99']} / {len(draws)}",
            f"{s['mean_average_rate']:.4f}",
            f"{s['mean_energy_total']:.0f}",
            f"{s['flights_within_a_max']} / {len(draws)}",
        ]
        for name, s in summary.items()
    ]
    lines = [
        f"# Energy efficiency at T = {sc.T:g} s: policies, Dinkelbach-SCA and heuristics",
        "",
        f"RisUav-v0, objective energy_efficiency, a_max = {bound:g} m/s^2, {len(draws)} {scores['seed_range']} draws "
        f"(seeds {seeds[0]} .. {seeds[-1]}); EE in bit/Hz/J, recomputed from each flown trajectory. Ratio: EE / EE of "
        "Dinkelbach-SCA on the same draw, its mean with a 95% percentile-bootstrap CI, and the worst draw. "
        "'within a_max': flights that meet the acceleration bound (the env's projection lets the bound yield "
        "where a UAV leaves too late for qF; such a flight is scored but breaks the physical model). "
        f"Dinkelbach-SCA beats every heuristic on {beats} of {len(draws)} draws."
        + ("" if len(draws) == planned else f" PARTIAL: {len(draws)} of the {planned} planned draws were scored."),
        "",
        *markdown_table(
            [
                "method",
                "EE, mean",
                "ratio, mean",
                "95% CI",
                "worst",
                "draws >= 0.99",
                "R-bar (bps/Hz)",
                "E (J)",
                "within a_max",
            ],
            rows,
        ),
        "",
        "Policies: " + ", ".join(f"{n} = `{m['path']}`" for n, m in models.items()) + ".",
        f"Baselines: `{args.scores}` ({scores['meta']['command']}, {scores['meta']['date_utc']}).",
        "",
        *provenance_markdown(record["meta"]),
    ]
    write_text(json_path.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines[4 : 6 + len(rows)]))
    return 0


# The "moving" family -------------------------------------------------------------------


MOVING_BASELINES = ("track", "open loop", "MPC")
"""The baselines of ``baselines.mobility`` the "moving" family flies on each draw's user path."""


def _run_moving(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    """A policy trained among moving users against ``baselines.mobility``'s track, open loop and
    MPC at each ``--speeds`` (the setting's env with ``user_speed`` set to each; at speed 0 the
    users are held still in an env of the setting's speed, so the observation keeps its user
    entries, and the open loop is SCA / BCD-SCA of the fixed users)."""
    from baselines import mobility

    if len(policies) != 1:
        raise ValueError(f"{len(policies)} --model: the moving-users evaluation scores one policy")
    json_path, md_path = claim_outputs([json_path, json_path.with_suffix(".md")], args.overwrite, "--json")
    (policy,) = policies
    (model,) = args.model
    env_id = setting.env_id
    if not policy.metadata.get("env_kwargs", {}).get("user_speed"):
        raise ValueError(f"{model} was not trained among moving users (no user_speed > 0 in its env arguments)")
    if not env_kwargs.get("user_speed"):
        raise ValueError(f"--env-kwargs {env_kwargs}: the moving-users evaluation needs a user_speed > 0")
    if min(args.speeds) < 0:
        raise ValueError(f"--speeds {' '.join(map(str, args.speeds))}: a speed is >= 0 m/s")
    seeds = scored_seeds(args.seed_range, args.episodes, args.first_draw)
    methods = {"track": mobility.track, "open loop": mobility.open_loop}
    rows = []
    for speed in args.speeds:
        env = gym.make(env_id, **{**env_kwargs, "user_speed": speed or env_kwargs["user_speed"]})
        for seed in seeds:
            value, per_decision, env = fly_moving(policy, env, seed, still=speed == 0)
            u: Any = env.unwrapped
            channel = u.channel if u.channels is None else u.channels
            row = {"speed": speed, "seed": seed, "agent": value, "agent_s_per_decision": per_decision}
            for name, method in methods.items():
                result = method(u.scenario, channel, u.user_path)
                row[name], row[f"{name}_s_per_decision"] = result.average_rate, result.time_per_decision_s
            result = mobility.mpc(u.scenario, channel, u.user_path, k=args.mpc_k)
            row["MPC"], row["MPC_s_per_decision"] = result.average_rate, result.time_per_decision_s
            rows.append(row)
            print(
                speed, seed, {k: round(v, 4) for k, v in row.items() if k in ("agent", *MOVING_BASELINES)}, flush=True
            )
    record = {
        **provenance(getattr(args, "command_line", None)),
        "model": str(model),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "mpc_k": args.mpc_k,
        "rows": rows,
    }
    write_json(json_path, record)
    table = []
    for speed in args.speeds:
        at = [r for r in rows if r["speed"] == speed]
        agent = np.array([r["agent"] for r in at])
        cells: list[Any] = [f"{speed:g}", f"{agent.mean():.4f} ± {t_half_width(agent):.4f}"]
        for name in MOVING_BASELINES:
            values = np.array([r[name] for r in at])
            cells.append(f"{values.mean():.4f} ± {t_half_width(values):.4f}")
        mpc = np.array([r["MPC"] for r in at])
        wins = agent > mpc
        cells += [
            f"{agent.mean() / np.mean([r['track'] for r in at]):.3f}",
            f"{agent.mean() / mpc.mean():.3f}",
            f"{int(wins.sum())} of {len(at)}"
            + (f" (by {np.mean(agent[wins] / mpc[wins]) - 1:.1%})" if wins.any() else ""),
        ]
        table.append(cells)
    per_decision = {
        name: float(np.mean([r[f"{key}_s_per_decision"] for r in rows]))
        for name, key in (("agent", "agent"), ("track", "track"), ("open loop", "open loop"), ("MPC", "MPC"))
    }
    lines = [
        f"# A policy among moving users ({env_id}, {json.dumps(env_kwargs)}), {args.seed_range} draws",
        "",
        *provenance_markdown(record),
        "",
        f"Model {model}; {len(seeds)} {args.seed_range} draws per speed (seeds {seeds[0]} .. {seeds[-1]}),"
        f" Gauss-Markov users, fading frozen; MPC re-plans every {args.mpc_k} slot(s). R-bar in bps/Hz, mean and"
        " 95% t half-width."
        + (
            " Speed 0: the drawn users held still (the open loop is the fixed users' SCA / BCD-SCA)."
            if 0 in args.speeds
            else ""
        ),
        "",
        *markdown_table(
            ["speed (m/s)", "agent", *MOVING_BASELINES, "agent / track", "agent / MPC", "agent above MPC"], table
        ),
        "",
        "Compute per decision (s, this shared 2-core machine): "
        + ", ".join(f"{name} {value:.2e}" for name, value in per_decision.items())
        + f"; MPC / agent = {per_decision['MPC'] / per_decision['agent']:.0f}x.",
        "",
    ]
    write_text(md_path, "\n".join(lines))
    return 0


def _run_instances(
    args: argparse.Namespace, setting: Any, policies: list[Any], env_kwargs: dict[str, Any], json_path: Path
) -> int:
    return instances.run(args, policies, env_kwargs, json_path)


for _family in (
    Family("evaluation", "rate", _plot_options, _run_rate),
    Family("evaluation", "variant", _draws_options, _run_variant),
    Family("evaluation", "schedule", _schedule_options, _run_schedule),
    Family("evaluation", "instances", instances.configure, _run_instances),
    Family("evaluation", "energy", _energy_options, _run_energy),
    Family("evaluation", "moving", _moving_options, _run_moving),
):
    register_family(_family)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.evaluate``: the same as ``ris-uav evaluate``."""
    return run_standalone("evaluate", argv)


if __name__ == "__main__":
    sys.exit(main())
