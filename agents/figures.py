"""``ris-uav figures``: a setting's report figures from committed records, with trained policies.

``--env`` picks the setting (``baselines.settings``), its ``figures`` family what is drawn:

* ``"variants"`` (``RisUav-v0``): the realistic-RIS figures of ``ris-uav compare``'s sweep
  (``--sweep variants.json``) with trained policies added, on the very draws of that sweep.
  Each ``--model`` is flown on the same draws (sub-env i of ``RisUavVectorEnv`` replays
  ``reset(seed=s_i)``, the draw the sweep scored: the channel, then the CSI error) at the
  sweep's T = 740 s levels: a policy trained on the continuous env (no ``phase_bits``/``csi_error``
  in its env arguments) at every b and every eps, a policy fine-tuned on a variant at that
  variant only. Only the T of ``--T`` (default 740 s, where the shipped policies are trained)
  gets the policies; the sweep's other T (100 s) keeps its baselines only. Writes
  ``bits_agents.png``, ``csi_agents.png`` and ``variants_agents.md``/``.json`` to ``--out``.
* ``"schedule"`` (``RisUavMultiUser-v0``, ``RisUavMultiUserRandom-v0``): the min user rate against T
  for every method, from the baselines' record of ``ris-uav compare --env ID`` (``--baselines``) and
  the records of ``ris-uav evaluate`` on its policies (``--evaluation``, each at its own T, on
  the same draws when the report ran on them), with 95% CIs. No solve, no flight.
* ``"practical"`` (``RisUav-v0``, ``phase_mode="practical"``): the practical sweep of ``ris-uav compare``
  (``--sweep practical.json``, ``baselines.practical_sweep``: R-bar against beta_min and alpha) with the
  agent's curve, on the sweep's test draws. The protocol: at every (beta_min, alpha) point the agent is the
  clone trained on training draws of that point's env at the sweep's T (``ris-uav imitate``, found among
  the ``--clones`` folders by its metadata) or an ``--also`` policy (the shipped practical clone, trained at
  the paper's fit and T = 740 s only, by default), whichever has the larger mean R-bar on
  ``--validation-draws`` validation draws; the chosen one is scored once on the sweep's draws, flying the
  point's env, its R-bar ``average_rate`` of the flown trajectory under the point's phase model (as the
  baselines', whose numbers are copied from the record). Writes ``practical.json``, ``.md`` and ``.png``.

Also the top views of one multi-user draw that ``ris-uav evaluate`` draws (``plot_schedule``).
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.cli import run_standalone
from agents.policy import load_policy
from agents.safe_io import read_json
from baselines.compare import PolicyMethod
from baselines.settings import (
    Family,
    add_family_options,
    family_arguments,
    family_for,
    family_options,
    register_family,
    setting_of,
)
from baselines.stats import t_half_width
from baselines.variants import CONTINUOUS, _figures, read_sweep, summarise
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs
from ris_uav_env.phases import average_rate, draw_flight, make_phase_model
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
from ris_uav_env.rollout import fly_batched, fly_moving
from ris_uav_env.scenario import Scenario
from ris_uav_env.seeds import TEST, test_seeds, validation_seeds

T_AGENT = 740.0
"""s: the shipped policies are trained at T = 740 s."""
COLOURS = (("tab:cyan", "-", "*"), ("tab:orange", "--", "v"), ("tab:olive", "-.", "P"), ("tab:brown", ":", "X"))
"""Colours, lines and markers of the policies: none of the baselines' (``baselines.variants._figures``)."""


MOVING_STYLES = {
    "open loop": ("tab:blue", "-", "o"),
    "track": ("tab:orange", "--", "s"),
    "MPC": ("tab:green", "-.", "^"),
    "genie": ("tab:red", ":", "D"),
}
"""Colours, lines and markers of the moving-users baselines (``baselines.mobility.METHODS``)."""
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


def _variants_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sweep", type=Path, required=True, help="variants.json of `ris-uav compare`")
    parser.add_argument("--model", type=Path, action="append", required=True, help="a policy zip (repeatable)")
    parser.add_argument("--name", action="append", required=True, help="the figure name of each --model, in order")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--T", type=float, default=T_AGENT, help="flight time the policies fly, s; a T of the sweep (default: 740)"
    )
    add_overwrite_argument(parser)


def _schedule_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--baselines", type=Path, required=True, help="baselines.json of `ris-uav compare` (a multi-user setting)"
    )
    parser.add_argument(
        "--evaluation", type=Path, action="append", default=[], help="evaluation.json of ris-uav evaluate (repeatable)"
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for min_rate_vs_T.png and .md")
    add_overwrite_argument(parser)


def _moving_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sweep", type=Path, required=True, help="sweep.json of `ris-uav compare` (moving users)")
    parser.add_argument("--model", type=Path, action="append", default=[], help="a policy zip (repeatable)")
    parser.add_argument("--name", action="append", default=[], help="the figure name of each --model, in order")
    parser.add_argument("--out", type=Path, required=True, help="folder for speed_sweep.png, .json and .md")
    add_overwrite_argument(parser)


def levels_of(policy: Any, bits: list[str], eps: list[str]) -> tuple[list[str], list[str]]:
    """The b levels ("continuous" included) and eps levels ``policy`` is flown at."""
    kwargs = policy.metadata.get("env_kwargs", {})
    if "phase_bits" in kwargs:
        return [str(kwargs["phase_bits"])], []
    if "csi_error" in kwargs:
        return [], [f"{float(kwargs['csi_error']):g}"]
    return bits, eps


def _run_variants(args: argparse.Namespace, setting: Any) -> int:
    """The realistic-RIS figures of the sweep with the policies added."""
    if len(args.name) != len(args.model):
        raise ValueError(f"{len(args.name)} --name for {len(args.model)} --model")
    sweep = read_sweep(args.sweep)
    bits_records = sweep["bits_draws"]
    csi_records = sweep["csi_draws"]
    out = args.out
    figures = [*(["bits_agents.png"] if bits_records else []), *(["csi_agents.png"] if csi_records else [])]
    claim_outputs([out / name for name in ("variants_agents.json", "variants_agents.md", *figures)], args.overwrite)
    T = args.T
    scenario = Scenario(T=T)
    single_level: set[str] = set()  # names of policies flown at one level (their own variant)
    for path, name in zip(args.model, args.name, strict=True):
        policy = load_policy(path)
        if policy.metadata.get("env_id") != setting.env_id:
            raise ValueError(
                f"{path}: a policy for {policy.metadata.get('env_id')}; this figure flies {setting.env_id}"
            )
        at_T = [r for r in bits_records if r["T"] == T]
        csi_at_T = [r for r in csi_records if r["T"] == T]
        if not at_T and not csi_at_T:
            raise ValueError(f"--T {T:g}: the sweep has no draws at that T")
        bits_levels = [k for k in at_T[0] if k not in ("T", "seed", "upper bound")] if at_T else []
        eps_levels = [k for k in csi_at_T[0] if k not in ("T", "seed", "refresh", "upper bound")] if csi_at_T else []
        own_bits, own_eps = levels_of(policy, bits_levels, eps_levels)
        if len(own_bits) + len(own_eps) == 1:
            single_level.add(name)
        for level in own_bits:
            kwargs = {} if level == CONTINUOUS else {"phase_bits": int(level)}
            rates, _ = fly_batched(policy, scenario, [r["seed"] for r in at_T], **kwargs)
            for record, value in zip(at_T, rates.tolist(), strict=True):
                record[level][name] = value
        for level in own_eps:
            refresh = csi_at_T[0].get("refresh", "flight")
            seeds = [r["seed"] for r in csi_at_T]
            rates, _ = fly_batched(policy, scenario, seeds, csi_error=float(level), csi_refresh=refresh)
            for record, value in zip(csi_at_T, rates.tolist(), strict=True):
                record[level][name] = value
    extra = tuple(dict.fromkeys(args.name))
    summary = summarise(bits_records, csi_records, extra)
    styles = {name: COLOURS[i % len(COLOURS)] for i, name in enumerate(extra)}
    # Markers only for policies of one variant each: no curve joins different policies.
    styles.update({name: (styles[name][0], "none", styles[name][2]) for name in single_level})
    written = _figures(out, summary, styles, suffix="_agents")
    record = {**provenance(getattr(args, "command_line", None)), "sweep": str(args.sweep), "summary": summary}
    record["models"] = {n: str(p) for n, p in zip(args.name, args.model, strict=True)}
    write_json(out / "variants_agents.json", record)
    text = "\n".join(
        [
            "# Realistic RIS with trained policies",
            "",
            *provenance_markdown(record),
            "",
            f"The draws, baselines and levels of `{args.sweep}` ({sweep['draws']} draws from seed {sweep['seed']}); "
            f"the policies flown at T = {T:g} s on the same draws. R-bar in bps/Hz, mean ± 95% CI; "
            "ratio: paired per draw, to the continuous JT&PB (b-bit) or to the genie JT&PB (CSI).",
            "",
            *_ratio_table(summary, extra, T),
            "",
            "Figures: " + ", ".join(p.name for p in written),
        ]
    )
    write_text(out / "variants_agents.md", text + "\n")
    print(text)
    return 0


def _ratio_table(summary: dict[str, Any], extra: tuple[str, ...], T: float) -> list[str]:
    rows = []
    for kind, key in (("bits", "ratio to continuous JT&PB"), ("csi", "ratio to the genie")):
        per = summary[kind].get(f"{T:g}", {})
        for level, entry in per.items():
            if not isinstance(entry, dict) or key not in entry:
                continue
            for name, ratio in entry[key].items():
                r = entry[name]
                label = f"b = {level}" if kind == "bits" and level != "continuous" else level
                label = f"eps = {level}" if kind == "csi" else label
                marker = " (policy)" if name in extra else ""
                rows.append(
                    [
                        label,
                        name + marker,
                        f"{r['mean']:.4f} ± {r['ci95']:.4f}",
                        f"{ratio['mean']:.4f} ± {ratio['ci95']:.4f}",
                    ]
                )
    return markdown_table(["level", "method", "R-bar (bps/Hz)", "paired ratio"], rows)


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


def _run_moving(args: argparse.Namespace, setting: Any) -> int:
    """The baselines of a moving-users sweep against the user speed, with each ``--model`` flown
    on the sweep's very draws (the sweep's env and env kwargs, ``user_speed`` each speed; at
    speed 0 the users held still in an env of the policy's training speed, as ``ris-uav
    evaluate`` does): R-bar (min rate for several users) per speed, its ratio to the genie per
    draw, and the first draw's flights at the top speed over the user's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.mobility import METHODS

    if len(args.name) != len(args.model):
        raise ValueError(f"{len(args.name)} --name for {len(args.model)} --model")
    names = [*METHODS, *args.name]
    if len(set(names)) != len(names):
        raise ValueError(f"--name {' '.join(args.name)}: each name once, none of {', '.join(METHODS)}")
    try:
        sweep = read_json(args.sweep)
        env_id = sweep["rows"][0]["env"]
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        raise ValueError(f"--sweep {args.sweep}: not a sweep record of ris-uav compare ({exc})") from None
    if env_id != setting.env_id:
        raise ValueError(f"--sweep {args.sweep}: a sweep of {env_id}; --env is {setting.env_id}")
    if args.model and "env_kwargs" not in sweep:
        raise ValueError(f"--sweep {args.sweep}: the record has no env kwargs, so its draws cannot be flown again")
    out = args.out
    png, json_path, md_path = claim_outputs(
        [out / "speed_sweep.png", out / "speed_sweep.json", out / "speed_sweep.md"], args.overwrite
    )
    rows = sweep["rows"]
    speeds = sorted({r["speed"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    value = {(r["speed"], r["seed"], r["method"]): r["average_rate"] for r in rows}
    top = speeds[-1]
    flights = {r["method"]: np.array(r["trajectory"]) for r in rows if r["speed"] == top and r["trajectory"]}
    path = np.array(next(r["user_path"] for r in rows if r["speed"] == top and r["user_path"] is not None))
    agent_rows: list[dict[str, Any]] = []
    for model, name in zip(args.model, args.name, strict=True):
        policy = load_policy(model)
        trained = policy.metadata.get("env_kwargs", {}).get("user_speed")
        if policy.metadata.get("env_id") != env_id or not trained:
            raise ValueError(f"{model}: not a policy of {env_id} among moving users; the sweep flies {env_id}")
        for speed in speeds:
            env = gym.make(env_id, **{**sweep["env_kwargs"], "user_speed": speed or trained})
            for seed in seeds:
                rate, per_decision, env = fly_moving(policy, env, seed, still=speed == 0)
                u: Any = env.unwrapped
                if seed == seeds[0] and speed == top:
                    if not np.array_equal(u.user_path.reshape(path.shape), path):
                        raise RuntimeError(f"{model}: seed {seed} at {speed:g} m/s is not the sweep's draw")
                    flights[name] = u.trajectory
                value[speed, seed, name] = rate
                agent_rows.append({"name": name, "speed": speed, "seed": seed, "average_rate": rate,
                                   "s_per_decision": per_decision})  # fmt: skip
    label = "min rate" if path.ndim == 3 and path.shape[1] > 1 else "R-bar"
    summary: dict[str, Any] = {}
    table = []
    for speed in speeds:
        at = {name: np.array([value[speed, seed, name] for seed in seeds]) for name in names}
        over_genie = {name: at[name] / at["genie"] for name in names}
        summary[f"{speed:g}"] = {
            name: {"mean": float(at[name].mean()), "over_genie": float(over_genie[name].mean()),
                   "over_genie_ci": t_half_width(over_genie[name])}
            for name in names
        }  # fmt: skip
        cells: list[Any] = [f"{speed:g}", *(f"{at[n].mean():.4f}" for n in names)]
        for name in args.name:
            for ref in ("track", "MPC"):
                wins = at[name] > at[ref]
                cells.append(f"{at[name].mean() / at[ref].mean():.3f} ({int(wins.sum())} of {len(seeds)})")
        table.append(cells)
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 14))
    styles = {**MOVING_STYLES, **{name: COLOURS[i % len(COLOURS)] for i, name in enumerate(args.name)}}
    for name in names:
        colour, line, marker = styles[name]
        means = [summary[f"{s:g}"][name]["mean"] for s in speeds]
        axes[0].plot(speeds, means, color=colour, ls=line, marker=marker, label=name)
        if name == "open loop":
            continue  # its fall would flatten the online methods' ratios into one line
        # Paired with the genie on each draw: the draws' spread in channel and geometry cancels.
        axes[1].errorbar(
            speeds,
            [summary[f"{s:g}"][name]["over_genie"] for s in speeds],
            yerr=[summary[f"{s:g}"][name]["over_genie_ci"] for s in speeds],
            color=colour, ls=line, marker=marker, capsize=3, label=name,
        )  # fmt: skip
    axes[0].set_title(f"{env_id}: mean over {len(seeds)} {sweep['seed_range']} draws a speed")
    axes[0].set_ylabel(f"{label} (bps/Hz)")
    axes[1].set_title("online methods, per draw over the genie's (mean, 95% CI)")
    axes[1].set_ylabel(f"{label} / genie's")
    for ax in axes[:2]:
        ax.set_xlabel("user speed (m/s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax = axes[2]
    for name in names:
        colour, line, _ = styles[name]
        q = flights[name]
        ax.plot(q[:, 0], q[:, 1], color=colour, ls=line, lw=1.2, label=name)
    users = path.reshape(len(path), -1, 2)
    for k in range(users.shape[1]):
        ax.plot(users[:, k, 0], users[:, k, 1], "k--", lw=1.0, label="user path" if k == 0 else None)
        ax.plot(*users[0, k], "ko", ms=4)
        ax.plot(*users[-1, k], "k^", ms=5)
    ax.set_title(f"seed {seeds[0]}, users at {top:g} m/s: the flights (o start, ^ end)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    kwargs = {k: v for k, v in sweep.get("env_kwargs", {}).items() if k != "user_speed"}
    given = " ".join(f"{k}={v}".replace(" ", "") for k, v in kwargs.items())
    title = textwrap.fill(f"Moving users, T = {sweep['T']:g} s" + (f"; env kwargs {given}" if given else ""), 70)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, png, dpi=110)
    plt.close(fig)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "sweep": str(args.sweep),
        "models": {n: str(m) for n, m in zip(args.name, args.model, strict=True)},
        "summary": summary,
        "agent_rows": agent_rows,
    }
    write_json(json_path, record)
    header = ["speed (m/s)", *names, *(f"{n} / {ref} (above on)" for n in args.name for ref in ("track", "MPC"))]
    text = "\n".join(
        [
            f"# Moving users against the user speed: {env_id}, T = {sweep['T']:g} s",
            "",
            *provenance_markdown(record),
            "",
            f"The draws and baselines of `{args.sweep}` ({len(seeds)} {sweep['seed_range']} draws a speed, seeds"
            f" {seeds[0]} .. {seeds[-1]}); each policy flown on the same draws. Mean {label}, bps/Hz; a policy's"
            " ratio to track and to MPC is of the means, with the draws on which it is above.",
            "",
            *markdown_table(header, table),
            "",
        ]
    )
    write_text(md_path, text)
    print(text)
    return 0


def _run_schedule(args: argparse.Namespace, setting: Any) -> int:
    """The min user rate against T of the baselines' record and the evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = args.out
    claim_outputs([out / "min_rate_vs_T.png", out / "min_rate_vs_T.md"], args.overwrite)
    baselines = read_json(args.baselines)
    if not isinstance(baselines, dict) or baselines.get("env_id", "RisUavMultiUser-v0") != setting.env_id:
        found = baselines.get("env_id") if isinstance(baselines, dict) else type(baselines).__name__
        raise ValueError(f"--baselines {args.baselines}: a record of {found}; --env is {setting.env_id}")
    evaluations = [read_json(p) for p in args.evaluation]
    try:
        data = curves(baselines, evaluations)
        if not baselines["draws_records"]:
            raise KeyError("draws_records is empty")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        # Another family's record (a variants sweep, say) or an empty one has not these fields.
        sources = " ".join(str(p) for p in [args.baselines, *args.evaluation])
        raise ValueError(
            f"--baselines/--evaluation {sources}: not the records of ris-uav compare / evaluate on "
            f"{setting.env_id} (no {exc})"
        ) from None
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
    ax.set_title(f"{setting.env_id}, {len(seeds)} draws (seeds {seeds[0]}-{seeds[-1]}), 95% CI", fontsize=9)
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


def plot_schedule(
    path: Path, env_id: str, env_kwargs: dict[str, Any], shown: dict[str, dict[str, Any]], seed: int
) -> None:
    """Fig. 2 style top views of one draw, one panel per method: the trajectory with each slot
    coloured by the user it serves, the users, the RIS, q0 and qF. Where the UAV hovers
    (``hover_points``) its dots would stack, so a pie of area in
    proportion to the time there, split by served user, and a label in s show how long."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Wedge

    env = gym.make(env_id, **env_kwargs).unwrapped
    env.reset(seed=seed)  # the draw's layout where the id draws one
    sc, users = env.scenario, env.users
    colours = plt.get_cmap("tab10").colors
    # Pie radius 60 m at a hover of all T: area in proportion to the hover time.
    radius_m = 60.0
    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 2.9 * len(shown) + 0.5), squeeze=False, sharex=True)
    for ax, (name, design) in zip(axes[:, 0], shown.items(), strict=True):
        q, s = np.asarray(design["trajectory"]), np.asarray(design["schedule"])
        ax.plot(q[:, 0], q[:, 1], "-", color="0.6", lw=0.8, zorder=1)
        for k in range(len(users)):
            served = s == k
            ax.scatter(q[served, 0], q[served, 1], s=6, color=colours[k], zorder=2)
            ax.plot(*users[k], "*", ms=10, color=colours[k], mec="k", zorder=5)
        for centre, seconds in hover_points(q, s, sc.D, sc.delta_t, len(users)):
            total = seconds.sum()
            radius = radius_m * np.sqrt(total / sc.T)
            theta = 90.0 + 360.0 * np.concatenate([[0.0], np.cumsum(seconds)]) / total
            for k in np.flatnonzero(seconds):
                wedge = Wedge(tuple(centre), radius, theta[k], theta[k + 1], fc=colours[k], ec="k", lw=0.5)
                ax.add_patch(wedge).set(alpha=0.75, zorder=3)
            label = f"{total:.0f} s"
            if np.count_nonzero(seconds) > 1:
                label += "\n" + ", ".join(f"u{k + 1} {seconds[k]:.0f}" for k in np.flatnonzero(seconds))
            ax.annotate(
                label, (centre[0], centre[1] - radius), xytext=(0, -2), textcoords="offset points",
                ha="center", va="top", fontsize=7, zorder=6,
            )  # fmt: skip
        ax.plot(*sc.w_R, "kD", ms=7, zorder=4)
        ax.plot(*sc.q_0, "g>", ms=8)
        ax.plot(*sc.q_F, "g<", ms=8)
        rates = ", ".join(f"{r:.3f}" for r in design["user_rates"])
        ax.set_title(f"{name}: min rate {design['min_rate']:.4f} bps/Hz (users: {rates})", fontsize=9)
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("x (m)")
    hover_label = "hover: area ~ time, a wedge per served user; label: s (uk: user k)"
    handles = [
        *(
            Line2D([], [], ls="none", marker="*", ms=10, color=colours[k], mec="k", label=f"user {k + 1}, its slots")
            for k in range(len(users))
        ),
        Line2D([], [], ls="none", marker="D", color="k", label="RIS $w_R$"),
        Line2D([], [], ls="none", marker=">", color="g", label="$q_0$"),
        Line2D([], [], ls="none", marker="<", color="g", label="$q_F$"),
        Line2D([], [], ls="none", marker="o", ms=10, mfc="w", mec="k", label=hover_label),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.suptitle(
        f"draw seed {seed}, T = {sc.T:g} s, one dot per slot ({sc.delta_t:g} s), coloured by the served user",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1))
    save_figure(fig, path, dpi=130)
    plt.close(fig)


PRACTICAL_AGENT = "DAgger, expected-rate point"
"""The agent's method name in the practical sweep's record, that of the practical clone's own records
(results/practical/clone-test)."""
AT_THE_POINT = "trained at the point"
SHIPPED_PRACTICAL = Path("agents/pretrained/ppo-RisUav-v0-practical.zip")


def trained_at(policy: Any) -> tuple[float, float, float, float]:
    """(T s, beta_min, alpha, phi rad) of the practical env a policy was trained on, from its metadata."""
    kwargs = policy.metadata.get("env_kwargs", {})
    if kwargs.get("phase_mode") != "practical":
        raise ValueError(f"trained on phase_mode = {kwargs.get('phase_mode')!r}, not the practical RIS")
    phi = make_phase_model("practical", beta_phi=kwargs.get("beta_phi")).reflection.phi
    return (
        float(kwargs.get("T", T_AGENT)),
        float(kwargs.get("beta_min", PAPER_BETA_MIN)),
        float(kwargs.get("beta_alpha", PAPER_ALPHA)),
        float(phi),
    )


def _same_env(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return bool(np.allclose(a, b, rtol=1e-12, atol=0.0))


def clones_by_point(folder: Path) -> dict[tuple[float, ...], tuple[Path, Any]]:
    """Every ``folder/*/model.zip``, keyed by ``trained_at``; two clones of one env are refused."""
    found: dict[tuple[float, ...], tuple[Path, Any]] = {}
    paths = sorted(folder.glob("*/model.zip"))
    if not paths:
        raise ValueError(f"--clones {folder}: no */model.zip there")
    for path in paths:
        policy = load_policy(path)
        try:
            key = trained_at(policy)
        except ValueError as exc:
            raise ValueError(f"--clones {path}: {exc}") from None
        for other in found:
            if _same_env(key, other):
                raise ValueError(f"--clones {path} and {found[other][0]}: two clones of one env")
        found[key] = (path, policy)
    return found


def clone_at(clones: dict[tuple[float, ...], tuple[Path, Any]], env: tuple[float, ...]) -> tuple[Path, Any]:
    """The clone trained at ``env`` (T, beta_min, alpha, phi); ``ValueError`` naming it where none is."""
    for key, clone in clones.items():
        if _same_env(key, env):
            return clone
    T, beta_min, alpha, phi = env
    raise ValueError(
        f"--clones: no clone trained at T = {T:g} s, beta_min = {beta_min:g}, alpha = {alpha:g},"
        f" phi = {phi / np.pi:g} pi (train one with ris-uav imitate --env-kwargs phase_mode=practical"
        f" T={T:g} beta_min={beta_min:g} beta_alpha={alpha:g})"
    )


def practical_rate(policy: Any, scenario: Scenario, seed: int, beta_min: float, alpha: float, phi: float) -> float:
    """R-bar (bps/Hz) of ``policy`` flown on draw ``seed`` of the practical env of (beta_min, alpha, phi):
    ``average_rate`` of the flown trajectory under that phase model, as the sweep scores its designs."""
    channel, _ = draw_flight(scenario, seed)
    method = PolicyMethod(
        policy,
        PRACTICAL_AGENT,
        env_kwargs={"T": scenario.T, "beta_min": beta_min, "beta_alpha": alpha, "beta_phi": phi},
        phase_mode="practical",
    )
    model = make_phase_model("practical", beta_min=beta_min, beta_phi=phi, beta_alpha=alpha)
    return average_rate(scenario, channel, method.trajectory(scenario, channel), model)


def _sweep_point(point: dict) -> tuple[float, float]:
    """(beta_min, alpha) of a practical sweep record's point."""
    if point["sweep"] == "beta_min":
        return float(point["value"]), PAPER_ALPHA
    return PAPER_BETA_MIN, float(point["value"])


def add_practical_agent(
    sweep: dict, candidates_at: Any, validation: list[int], log: Any = print
) -> tuple[list[dict], dict[str, Any]]:
    """The practical sweep record's draws with the agent's R-bar added at every point, and the choice.

    ``candidates_at(beta_min, alpha)`` lists the (label, path, policy) candidates of a point; each flies
    the ``validation`` draws, and the one of largest mean R-bar there is scored on the sweep's draws. A
    point that appears in both sweeps (the paper's fit) is chosen and flown once."""
    scenario = Scenario(T=float(sweep["T"]))
    phi = float(sweep["beta_phi"])
    chosen: dict[tuple[float, float], dict[str, Any]] = {}
    draws = copy.deepcopy(sweep["per_draw"])
    for i, point in enumerate(sweep["per_draw"][0]["points"]):
        beta_min, alpha = _sweep_point(point)
        if (beta_min, alpha) not in chosen:
            candidates = candidates_at(beta_min, alpha)
            scores = []
            for label, path, policy in candidates:
                rates = [practical_rate(policy, scenario, s, beta_min, alpha, phi) for s in validation]
                mean = float(np.mean(rates))
                scores.append({"candidate": label, "model": str(path), "mean": mean, "per_draw": rates})
                log(f"beta_min {beta_min:g}, alpha {alpha:g}: {label} {mean:.4f} on validation")
            best = max(range(len(scores)), key=lambda k: scores[k]["mean"])
            policy = candidates[best][2]
            test = [practical_rate(policy, scenario, d["seed"], beta_min, alpha, phi) for d in draws]
            chosen[(beta_min, alpha)] = {
                "beta_min": beta_min,
                "alpha": alpha,
                "validation": scores,
                "chosen": scores[best]["candidate"],
                "model": scores[best]["model"],
                "test": test,
            }
            log(f"beta_min {beta_min:g}, alpha {alpha:g}: {scores[best]['candidate']} {np.mean(test):.4f} on test")
        for k, d in enumerate(draws):
            d["points"][i][PRACTICAL_AGENT] = chosen[(beta_min, alpha)]["test"][k]
    return draws, {f"beta_min={b:g},alpha={a:g}": v for (b, a), v in chosen.items()}


def _practical_notes(record: dict) -> list[str]:
    """The protocol and the validation choice, markdown lines of the record's practical.md."""
    sweep = record["sweep_record"]
    rows = []
    for entry in record["validation"].values():
        for score in entry["validation"]:
            rows.append(
                [
                    f"{entry['beta_min']:g}",
                    f"{entry['alpha']:g}",
                    score["candidate"],
                    f"`{score['model']}`",
                    f"{score['mean']:.4f}",
                    "yes" if score["candidate"] == entry["chosen"] else "",
                ]
            )
    header = ["beta_min", "alpha", "candidate", "model", "R-bar, validation (bps/Hz)", "chosen"]
    return [
        f"The baselines' numbers are copied from `{record['sweep_path']}`, written by `{sweep['command']}`"
        f" ({sweep['date_utc']}, `{sweep['machine']['uname']}`, {sweep['machine']['nproc']} CPUs).",
        "",
        f"{PRACTICAL_AGENT}: at every point, the clone trained on training draws of that point's env at"
        f" T = {record['T']:g} s (`ris-uav imitate`, expected-rate target; its run.json) or another candidate"
        f" below, whichever has the larger mean R-bar on {len(record['validation_seeds'])} validation draws"
        f" (seeds {record['validation_seeds'][0]}..{record['validation_seeds'][-1]}); the chosen one scored once"
        " on the test draws above. Every policy flies the point's practical env.",
        "",
        "### The validation choice",
        "",
        *markdown_table(header, rows),
        "",
    ]


def _practical_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sweep", type=Path, required=True, help="practical.json of `ris-uav compare`")
    parser.add_argument("--clones", type=Path, required=True, help="folder of one clone folder per sweep point")
    parser.add_argument(
        "--also",
        type=Path,
        action="append",
        default=None,
        help=f"a policy zip flown at every point as a candidate (repeatable; default {SHIPPED_PRACTICAL})",
    )
    parser.add_argument("--validation-draws", type=int, default=8, help="validation draws of the choice (default 8)")
    parser.add_argument("--out", type=Path, required=True, help="folder for practical.json, .md and .png")
    add_overwrite_argument(parser)


def _run_practical(args: argparse.Namespace, setting: Any) -> int:
    """The practical sweep's figure and tables (``baselines.practical_sweep``) with the agent's curve:
    at every point the ``--clones`` clone trained there or an ``--also`` policy, chosen on validation draws,
    scored once on the sweep's test draws (``add_practical_agent``)."""
    from baselines import practical_sweep

    if set(args.env_kwargs) - {"phase_mode"}:
        raise ValueError(f"--env-kwargs {args.env_kwargs}: the practical sweep's record sets beta_min and alpha")
    sweep = read_json(args.sweep)
    if tuple(sweep.get("curves", practical_sweep.CURVES)) != practical_sweep.CURVES:
        raise ValueError(f"--sweep {args.sweep}: expected the baselines' record, it has curves {sweep['curves']}")
    if sweep["seed_range"] != "test" or sweep["seeds"] != test_seeds(sweep["draws"], sweep["seeds"][0] - TEST.start):
        raise ValueError(f"--sweep {args.sweep}: expected a record of test draws (the agent is scored once, there)")
    if args.validation_draws < 1:
        raise ValueError(f"--validation-draws {args.validation_draws}: expected >= 1")
    clones = clones_by_point(args.clones)
    also = []
    for path in args.also if args.also is not None else [SHIPPED_PRACTICAL]:
        policy = load_policy(path)
        try:
            T_s, beta_min, alpha, _ = trained_at(policy)
        except ValueError as exc:
            raise ValueError(f"--also {path}: {exc}") from None
        also.append((f"trained at T = {T_s:g} s, beta_min = {beta_min:g}, alpha = {alpha:g}", path, policy))
    T, phi = float(sweep["T"]), float(sweep["beta_phi"])

    def candidates_at(beta_min: float, alpha: float) -> list[tuple[str, Path, Any]]:
        return [(AT_THE_POINT, *clone_at(clones, (T, beta_min, alpha, phi))), *also]

    for point in sweep["per_draw"][0]["points"]:
        candidates_at(*_sweep_point(point))  # every clone there before anything is flown
    outputs = claim_outputs([args.out / f"practical.{ext}" for ext in ("json", "md", "png")], args.overwrite)
    validation = validation_seeds(args.validation_draws)
    began, load_start = time.perf_counter(), os.getloadavg()
    draws, chosen = add_practical_agent(sweep, candidates_at, validation)
    curves = (*practical_sweep.CURVES, PRACTICAL_AGENT)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "sweep_path": str(args.sweep),
        "sweep_record": {k: sweep[k] for k in ("command", "date_utc", "machine")},
        "curves": list(curves),
        **{k: sweep[k] for k in ("draws", "seed_range", "seeds", "T", "M", "beta_phi")},
        "validation_seeds": validation,
        "validation": chosen,
        "wall_s": time.perf_counter() - began,
        "load_average": {"start": list(load_start), "end": list(os.getloadavg())},
        "summary": practical_sweep.summary(draws, curves),
        "per_draw": draws,
    }
    record["notes"] = _practical_notes(record)
    write_json(outputs[0], record)
    write_text(outputs[1], practical_sweep.markdown(record))
    practical_sweep.figure(record, outputs[2])
    print(f"wrote {', '.join(str(p) for p in outputs)}")
    return 0


def _energy_options(parser: argparse.ArgumentParser) -> None:
    from baselines.energy.figures import configure as energy_configure

    energy_configure(parser)


def _run_energy(args: argparse.Namespace, setting: Any) -> int:
    """The energy-efficiency figures of ``baselines.energy.figures`` (their ``--agents`` the
    records of ``ris-uav evaluate``)."""
    from baselines.energy.figures import run as energy_run

    if set(args.env_kwargs) - {"objective"}:
        raise ValueError(f"--env-kwargs {args.env_kwargs}: the energy figures take objective only (the paper scenario)")
    return int(energy_run(args) or 0)


for _family in (
    Family("figures", "variants", _variants_options, _run_variants),
    Family("figures", "schedule", _schedule_options, _run_schedule),
    Family("figures", "moving", _moving_options, _run_moving),
    Family("figures", "energy", _energy_options, _run_energy),
    Family("figures", "practical", _practical_options, _run_practical),
):
    register_family(_family)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", default="RisUav-v0", help="the setting's Gymnasium id (default: %(default)s)")
    add_env_kwargs_argument(parser, "the setting's env arguments (KEY=VALUE items or one JSON object)")
    add_family_options(parser, family_options("figures"))


def run(args: argparse.Namespace) -> int:
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    setting = setting_of(args.env, env_kwargs)
    family = family_for(setting, "figures")
    chosen = family_arguments(args, family_options("figures"), family.name, f"{args.env} ({setting.name})")
    chosen.env_kwargs = env_kwargs
    # Every family, also those whose figures fly no env: an unknown or bad env argument is refused.
    gym.make(setting.env_id, **chosen.env_kwargs).close()
    return int(family.run(chosen, setting) or 0)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.figures``: the same as ``ris-uav figures``."""
    return run_standalone("figures", argv)


if __name__ == "__main__":
    sys.exit(main())
