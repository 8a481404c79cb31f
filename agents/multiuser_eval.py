"""``ris-uav evaluate`` for ``RisUavMultiUser-v0`` policies: max-min rate against BCD-SCA, the
cyclic hover heuristic and the upper bound of ``baselines.multiuser``, on test draws.

Draw j is the users' channels of ``env.reset(seed=seeds[j])``, test seeds unless
``ris-uav evaluate --seed-range validation`` (``ris_uav_env.seeds``); the policies fly all
draws at once in the native vector env of ``RisUavMultiUser-v0`` (the same numbers as the single env), the
baselines solve each draw's ``baselines.multiuser.Flight``. Every method is scored by the same
function (``multiuser.schedule_rates``: the env's return equals it, a test checks).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.stats import bootstrap_ci
from ris_uav_env.records import save_figure

BCD = "BCD-SCA"
HEURISTIC = "heuristic"


def fly(policy: Any, env_kwargs: dict[str, Any], seeds: list[int]) -> tuple[dict[str, Any], float]:
    """Fly ``policy`` (deterministic) on every seed at once; the last step's info (objective,
    trajectory, schedule, user_rates as arrays over the seeds) and the wall time, s."""
    from ris_uav_env.vector import RisUavVectorEnv

    envs = RisUavVectorEnv(num_envs=len(seeds), variant="multiuser", **env_kwargs)
    start = time.perf_counter()
    obs, _ = envs.reset(seed=list(seeds))
    terminated = np.zeros(len(seeds), dtype=bool)
    info: dict[str, Any] = {}
    while not terminated.all():
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, _, info = envs.step(action)
    return info, time.perf_counter() - start


def solve_draw(env_kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """BCD-SCA, the heuristic and the upper bound on the draw of ``seed`` (picklable for joblib)."""
    import gymnasium as gym

    import ris_uav_env  # noqa: F401  (registers the ids)
    from baselines.multiuser import Flight, bcd_sca, draw, hover_heuristic, upper_bound

    env = gym.make("RisUavMultiUser-v0", **env_kwargs).unwrapped
    flight = Flight(env.scenario, env.users, draw(seed, env.scenario, env.users))
    out: dict[str, Any] = {"seed": seed}
    for name, result in ((BCD, bcd_sca(flight)), (HEURISTIC, hover_heuristic(flight))):
        out[name] = {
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


def summarise(min_rates: dict[str, NDArray], times: dict[str, float], bound: NDArray) -> dict[str, Any]:
    """Per method: mean min rate, ratio to BCD-SCA per draw (mean, 95% CI, worst), the draws
    where it beats BCD-SCA and by how much, and its wall time per flight."""
    reference = min_rates[BCD]
    summary: dict[str, Any] = {}
    for name, values in min_rates.items():
        ratio = values / reference
        above = values > reference
        summary[name] = {
            "mean_min_rate": float(values.mean()),
            "ratio_to_bcd_mean": float(ratio.mean()),
            "ratio_to_bcd_ci95": bootstrap_ci(ratio),
            "ratio_to_bcd_worst": float(ratio.min()),
            "draws_above_bcd": int(above.sum()),
            "mean_gain_where_above_bcd": float((values - reference)[above].mean()) if above.any() else 0.0,
            "ratio_to_bound_mean": float((values / bound).mean()),
            "at_most_bound": bool(np.all(values <= bound * (1 + 1e-9))),
            "wall_time_s_per_flight": times[name],
        }
    return summary


def table(summary: dict[str, Any], bound: NDArray, seeds: list[int], T: float) -> str:
    lines = [
        f"Min user rate min_k R-bar_k (bps/Hz) on {len(seeds)} draws (seeds {seeds[0]}-{seeds[-1]}), T = {T:g} s; "
        f"ratio = method / BCD-SCA per draw; mean upper bound {bound.mean():.4f}.",
        "",
        "| method | mean min rate | ratio to BCD-SCA (95% CI) | worst ratio | draws above BCD-SCA "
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


def plot(path: Path, env_kwargs: dict[str, Any], shown: dict[str, dict[str, Any]], seed: int) -> None:
    """Fig. 2 style top views of one draw, one panel per method: the trajectory with each slot
    coloured by the user it serves, the users, the RIS, q0 and qF. Where the UAV hovers
    (``agents.multiuser_figures.hover_points``) its dots would stack, so a pie of area in
    proportion to the time there, split by served user, and a label in s show how long."""
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Wedge

    import ris_uav_env  # noqa: F401  (registers the ids)
    from agents.multiuser_figures import hover_points

    env = gym.make("RisUavMultiUser-v0", **env_kwargs).unwrapped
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


def evaluate(
    policies: list[Any], names: list[str], env_kwargs: dict[str, Any], seeds: list[int], jobs: int, progress: bool
) -> tuple[dict[str, Any], str, dict[str, dict[str, Any]]]:
    """The record, the markdown table, and the designs of the first draw (for ``plot``)."""
    from joblib import Parallel, delayed
    from tqdm import tqdm

    solved = Parallel(n_jobs=jobs)(
        delayed(solve_draw)(env_kwargs, seed) for seed in tqdm(seeds, desc="baselines", disable=not progress)
    )
    min_rates: dict[str, NDArray] = {}
    times: dict[str, float] = {}
    first: dict[str, dict[str, Any]] = {}
    per_draw: dict[str, Any] = {}
    for policy, name in zip(policies, names, strict=True):
        info, elapsed = fly(policy, env_kwargs, seeds)
        min_rates[name] = np.asarray(info["objective"], dtype=float)
        times[name] = elapsed / len(seeds)
        per_draw[name] = {"min_rate": min_rates[name].tolist(), "user_rates": np.asarray(info["user_rates"]).tolist()}
        first[name] = {
            "trajectory": info["trajectory"][0],
            "schedule": info["schedule"][0],
            "user_rates": info["user_rates"][0].tolist(),
            "min_rate": float(info["objective"][0]),
        }
    for name in (BCD, HEURISTIC):
        min_rates[name] = np.array([d[name]["min_rate"] for d in solved])
        times[name] = float(np.mean([d[name]["wall_time_s"] for d in solved]))
        per_draw[name] = {
            "min_rate": min_rates[name].tolist(),
            "user_rates": [d[name]["user_rates"] for d in solved],
            "relaxed_min_rate": [d[name]["relaxed_min_rate"] for d in solved],
        }
        first[name] = {key: solved[0][name][key] for key in ("trajectory", "schedule", "user_rates", "min_rate")}
    bound = np.array([d["upper_bound"] for d in solved])
    summary = summarise(min_rates, times, bound)
    T = float(env_kwargs.get("T", 740.0))
    record = {"seeds": seeds, "summary": summary, "per_draw": per_draw, "upper_bound": bound.tolist()}
    order = [BCD, *names, HEURISTIC]
    return record, table({n: summary[n] for n in order}, bound, seeds, T), {n: first[n] for n in order}
