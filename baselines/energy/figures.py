"""``ris-uav figures --env RisUav-v0 --env-kwargs objective=energy_efficiency``: the
energy-efficiency figures (the "energy" figures family of ``baselines.settings``).

``--figure flight`` (default): one draw's energy-efficient flights, with and without the
acceleration bound: top views coloured by speed, and speed against slot. Solves
``dinkelbach_sca`` with ``a_max = 5 m/s^2`` and with no bound on the paper's scenario at
``--T`` (s) and the channel of ``draw_flight(--seed)``, and flies the fly-loiter-fly
heuristic. Writes ``flight_T<T>_seed<seed>.png`` and ``.json``.

``--figure ee-vs-T``: EE against T for every method, one point per draw, from records of
``ris-uav compare`` (``--scores``, one per T) and, with ``--agents``, the
trained policies of an energy record of ``ris-uav evaluate`` on draws of the same range
(at their T). Writes ``ee_vs_T.png``, ``.json`` and ``.md`` (the table, and on how many draws
Dinkelbach-SCA beats every heuristic).

``--figure draw``: one draw at ``--T`` (``--seed``, a validation draw by default): (1) the
flights of every method coloured by speed and their speed against slot, and (2) the Pareto
curve of R-bar against total energy traced by ``weighted_sca`` (maximise
``sum R delta_t - lambda E``, i.e. R-bar - (lambda / T) E) over ``--prices`` (multiples of
Dinkelbach-SCA's EE), with Dinkelbach-SCA's point, the heuristics' and, with ``--agents``
(whose first draw must be ``--seed``), the policies'. Writes ``draw_T<T>_seed<seed>_flights.png``,
``_pareto.png`` and ``.json``.

Every file records the command, date and machine; outputs go under ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ris_uav_env.energy import slot_speeds
from ris_uav_env.phases import draw_flight
from ris_uav_env.records import (
    add_overwrite_argument,
    check_writable,
    claim_outputs,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.scenario import Scenario
from ris_uav_env.seeds import validation_seeds

FIGURES = ("flight", "ee-vs-T", "draw")
DEFAULT_PRICES = (0.0, 0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0)
"""Prices lambda of the Pareto curve, as multiples of Dinkelbach-SCA's EE (1: its own point)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--figure", choices=FIGURES, default="flight", help="which figure (default: flight)")
    parser.add_argument("--T", type=float, default=None, help="flight time, s (default 120; draw: 740)")
    parser.add_argument("--seed", type=int, default=None, help="channel draw (default 0; draw: 10000, validation)")
    parser.add_argument("--scores", type=Path, nargs="+", default=[], help="ee-vs-T: score records of ris-uav compare")
    parser.add_argument("--agents", type=Path, default=None, help="ee-vs-T, draw: an energy record of ris-uav evaluate")
    parser.add_argument(
        "--prices", type=float, nargs="+", default=list(DEFAULT_PRICES), help="draw: lambda / EE* of the Pareto points"
    )
    parser.add_argument(
        "--reuse",
        type=Path,
        default=None,
        help="draw: an earlier draw record; its optimised flights and curve are kept",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/energy-figures-<timestamp>/)"
    )
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    if args.figure == "ee-vs-T":
        return ee_vs_T(args)
    if args.figure == "draw":
        return one_draw(args)
    args.T = 120.0 if args.T is None else args.T
    args.seed = 0 if args.seed is None else args.seed
    return flight(args)


def flight(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines import energy

    out = check_writable(args.out if args.out is not None else fresh_run_dir("energy-figures"))
    sc = Scenario(T=args.T)
    stem = f"flight_T{sc.T:g}_seed{args.seed}"
    claim_outputs([out / f"{stem}.png", out / f"{stem}.json"], args.overwrite)
    channel, _ = draw_flight(sc, args.seed)
    flights = {
        f"Dinkelbach-SCA, a_max = {energy.acceleration_bound(sc):g} m/s^2": energy.dinkelbach_sca(sc, channel),
        "Dinkelbach-SCA, no bound": energy.dinkelbach_sca(sc, channel, a_max=None),
        f"fly-loiter-fly, a_max = {energy.acceleration_bound(sc):g} m/s^2": energy.fly_loiter_fly(sc, channel),
    }
    V_power = energy.minimum_power_speed(energy.TABLE_I, sc.v_max)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    speeds: dict[str, Any] = {}
    bounded, free = list(flights.values())[:2]
    centre = bounded.trajectory[sc.N // 2]
    for ax, zoom in zip(axes[:2], (False, True), strict=True):
        for result, marker, lw in ((bounded, "o", 0.6), (free, "x", 0.8)):
            q = result.trajectory
            V = slot_speeds(q, sc.q_F, sc.delta_t)
            path = np.vstack([q, np.asarray(sc.q_F)[None, :]])
            ax.plot(path[:, 0], path[:, 1], color="0.6" if marker == "o" else "tab:orange", lw=lw, zorder=2)
            points = ax.scatter(
                q[:, 0], q[:, 1], c=V, cmap="viridis", vmin=0, vmax=sc.v_max, s=12, marker=marker, zorder=3
            )
        ax.plot(*sc.w_G, "r^", ms=9, label="user w_G")
        ax.plot(*sc.w_R, "ks", ms=8, label="RIS w_R")
        if zoom:
            ax.set_xlim(centre[0] - 45, centre[0] + 45)
            ax.set_ylim(centre[1] - 30, centre[1] + 80)
            ax.set_title("zoom: o = a_max bounded, x (orange path) = no bound", fontsize=9)
        else:
            ax.set_title(
                f"top view (axes not to scale), T = {sc.T:g} s, seed {args.seed}\n"
                f"o = a_max = {energy.acceleration_bound(sc):g} m/s^2, x = no bound",
                fontsize=9,
            )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal" if zoom else "auto", adjustable="box")
        ax.legend(fontsize=7, loc="upper right")
        fig.colorbar(points, ax=ax, label="speed V[n] (m/s)")
    for label, result in flights.items():
        V = slot_speeds(result.trajectory, sc.q_F, sc.delta_t)
        speeds[label] = V
        axes[2].plot(np.arange(1, sc.N + 1), V, lw=1, label=f"{label} (EE {result.energy_efficiency:.3e})")
    axes[2].axhline(V_power, color="k", ls=":", lw=1, label=f"least power P(V), {V_power:.2f} m/s")
    axes[2].set_xlabel("slot n")
    axes[2].set_ylabel("speed V[n] (m/s)")
    axes[2].set_title(f"speed against slot, T = {sc.T:g} s, seed {args.seed}", fontsize=9)
    axes[2].legend(fontsize=6.5, loc="center")
    fig.tight_layout()
    save_figure(fig, out / f"{stem}.png", dpi=120)
    plt.close(fig)
    record = {
        "meta": provenance(args.command_line),
        "T": sc.T,
        "seed": args.seed,
        "minimum_power_speed": V_power,
        "flights": {
            label: {
                "energy_efficiency": r.energy_efficiency,
                "average_rate": r.average_rate,
                "energy_total": r.energy_total,
                "a_max": r.a_max,
                "status": r.status,
                "speeds": speeds[label],
            }
            for label, r in flights.items()
        },
    }
    write_json(out / f"{stem}.json", record)
    print(f"wrote {out / stem}.png")
    return 0


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


SCORE_KEYS = ("T", "seed_range", "seeds", "draws", "summary")
"""What ``ee-vs-T`` reads of a score record of ``ris-uav compare`` (the energy setting)."""
AGENT_KEYS = ("T", "seed_range", "seeds", "models", "draws")
"""What the figures read of an energy record of ``ris-uav evaluate``."""
DRAW_KEYS = ("T", "seed", "a_max", "baselines", "pareto", "meta")
"""What ``--reuse`` reads of an earlier draw record."""


def _read(path: Path, what: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """A complete JSON record with ``keys``, or a one-line ``ValueError`` naming ``path`` (another
    family's record, an empty one)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such {what} record")
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    missing = [k for k in keys if k not in record] if isinstance(record, dict) else list(keys)
    if missing:
        raise ValueError(f"{path}: not a {what} record (no {', '.join(missing)})")
    if record.get("complete") is False:
        raise ValueError(f"{path}: the run is not complete")
    return record


def ee_vs_T(args: argparse.Namespace) -> int:
    from baselines.energy.scores import DINKELBACH

    if not args.scores:
        raise ValueError("--figure ee-vs-T needs --scores (score records of ris-uav compare)")
    out = check_writable(args.out if args.out is not None else fresh_run_dir("energy-figures"))
    claim_outputs([out / f"ee_vs_T{suffix}" for suffix in (".png", ".json", ".md")], args.overwrite)
    records = sorted((_read(p, "score", SCORE_KEYS) for p in args.scores), key=lambda r: r["T"])
    ranges = {r["seed_range"] for r in records}
    if len(ranges) != 1 or len({r["T"] for r in records}) != len(records):
        raise ValueError(f"--scores: expected one record per T, all of one seed range; got {sorted(ranges)}")
    agents = _read(args.agents, "ris-uav evaluate (energy)", AGENT_KEYS) if args.agents is not None else None
    if agents is not None and agents["seed_range"] not in ranges:
        raise ValueError(f"--agents: {agents['seed_range']} draws; the scores are {ranges.pop()} draws")
    names = list(records[0]["draws"][0]["methods"])
    plt = _pyplot()
    fig, (ax_ee, ax_ratio) = plt.subplots(1, 2, figsize=(12, 4.6))
    table: list[dict[str, Any]] = []
    colours = {name: f"C{i}" for i, name in enumerate(names)}

    def plot(name: str, T: float, ee: Any, best: Any, marker: str, colour: str, label: bool) -> None:
        x = np.full(len(ee), T) * (1 + 0.012 * (np.linspace(-1, 1, len(ee)) if len(ee) > 1 else 0))
        kw = {"color": colour, "marker": marker, "s": 16, "alpha": 0.7}
        ax_ee.scatter(x, ee, label=name if label else None, **kw)
        ax_ratio.scatter(x, ee / best, **kw)

    for r in records:
        best = np.array([d["methods"][DINKELBACH]["energy_efficiency"] for d in r["draws"]])
        row = {"T": r["T"], "draws": len(best), "beats_all": r["summary"]["beats_all"], "methods": {}}
        for name in names:
            ee = np.array([d["methods"][name]["energy_efficiency"] for d in r["draws"]])
            plot(name, r["T"], ee, best, "o", colours[name], r is records[0])
            row["methods"][name] = {"mean": float(ee.mean()), "ratio_min": float((ee / best).min())}
        table.append(row)
    for name in names:
        means = [row["methods"][name]["mean"] for row in table]
        ax_ee.plot([row["T"] for row in table], means, color=colours[name], lw=1)
    if agents is not None:
        by_T = {row["T"]: row for row in table}
        scored = next((r for r in records if r["T"] == agents["T"]), None)
        if scored is None or scored["seeds"][: len(agents["seeds"])] != agents["seeds"][: len(scored["seeds"])]:
            raise ValueError(f"--agents: no --scores record at T = {agents['T']:g} s on the same draws")
        k = min(len(agents["seeds"]), len(scored["seeds"]))
        best = np.array([d["methods"][DINKELBACH]["energy_efficiency"] for d in scored["draws"][:k]])
        for j, name in enumerate(agents["models"]):
            ee = np.array([d["methods"][name]["energy_efficiency"] for d in agents["draws"][:k]])
            within = sum(d["methods"][name].get("within_a_max", True) for d in agents["draws"][:k])
            label = name if within == k else f"{name} ({k - within} of {k} flights break a_max)"
            plot(label, agents["T"], ee, best, "^v"[j % 2], f"C{len(names) + j}", True)
            by_T[agents["T"]]["methods"][name] = {"mean": float(ee.mean()), "ratio_min": float((ee / best).min())}
    ax_ee.set_xlabel("flight time T (s)")
    ax_ee.set_ylabel("energy efficiency EE (bit/Hz/J)")
    ax_ee.set_title(f"EE against T, one point per {records[0]['seed_range']} draw; lines: means", fontsize=9)
    ax_ee.legend(fontsize=7)
    ax_ratio.set_xlabel("flight time T (s)")
    ax_ratio.set_ylabel("EE / EE of Dinkelbach-SCA, same draw (-)")
    ax_ratio.set_title("ratio to Dinkelbach-SCA per draw", fontsize=9)
    ax_ratio.axhline(1.0, color="k", lw=0.6)
    fig.tight_layout()
    save_figure(fig, out / "ee_vs_T.png", dpi=120)
    plt.close(fig)
    a_max = records[0]["draws"][0]["a_max"]
    record = {
        "meta": provenance(args.command_line),
        "a_max": a_max,
        "seed_range": records[0]["seed_range"],
        "scores": [{"T": r["T"], "seeds": r["seeds"], "meta": r["meta"]} for r in records],
        "agents": None if agents is None else {"models": agents["models"], "meta": agents["meta"]},
        "table": table,
        "beats_all_every_draw": all(row["beats_all"] == row["draws"] for row in table),
    }
    write_json(out / "ee_vs_T.json", record)
    columns = [n for n in table[-1]["methods"]]
    rows = [
        [f"{row['T']:g}", row["draws"], f"{row['beats_all']} / {row['draws']}"]
        + [
            f"{row['methods'][n]['mean']:.4e} ({row['methods'][n]['ratio_min']:.3f})" if n in row["methods"] else "-"
            for n in columns
        ]
        for row in table
    ]
    lines = [
        "# Energy efficiency against T",
        "",
        f"Paper scenario, a_max = {a_max:g} m/s^2, {record['seed_range']} draws (the same seeds at every T). "
        "Per method: the mean EE in bit/Hz/J and, in brackets, the worst ratio to Dinkelbach-SCA on a draw. "
        "'beats all': draws on which Dinkelbach-SCA's EE exceeds every heuristic's "
        f"({'every draw' if record['beats_all_every_draw'] else 'NOT every draw'}). "
        "The policies are trained at T = 740 s only.",
        "",
        *markdown_table(["T (s)", "draws", "beats all", *columns], rows),
        "",
        "Baseline records: "
        + ", ".join(f"`{p}`" for p in args.scores)
        + "; policies: "
        + (f"`{args.agents}`" if args.agents is not None else "none")
        + ".",
        "",
        *provenance_markdown(record["meta"]),
    ]
    write_text(out / "ee_vs_T.md", "\n".join(lines) + "\n")
    print(f"wrote {out / 'ee_vs_T'}.png, .json, .md")
    return 0


def _pareto(sc: Any, channel: Any, q_best: Any, best: float, prices: list[float], a_max: float | None) -> list[Any]:
    """``weighted_sca`` at lambda = f EE* for each f of ``prices``: a homotopy in the price from
    Dinkelbach's optimum (the weighted optimum at lambda = EE*), up the prices above 1 and down
    those below, each solve started at its neighbour's optimum."""
    from baselines import energy

    curve = []
    above = sorted(f for f in prices if f >= 1.0)
    below = sorted((f for f in prices if f < 1.0), reverse=True)
    for sweep in (above, below):
        q = q_best
        for f in sweep:
            result = energy.weighted_sca(sc, channel, f * best, initial=q)
            if not energy.is_flyable(sc, result.trajectory, a_max):
                raise RuntimeError(f"weighted_sca at lambda = {f:g} EE*: the flight leaves constraint (1) or a_max")
            q = result.trajectory
            curve.append((f, result))
    return [
        {
            "price_over_ee": f,
            "price": f * best,
            "energy_efficiency": result.energy_efficiency,
            "average_rate": result.average_rate,
            "energy_total": result.energy_total,
            "status": result.status,
            "iterations": result.iterations,
        }
        for f, result in sorted(curve, key=lambda c: c[0])
    ]


def one_draw(args: argparse.Namespace) -> int:
    from baselines import energy
    from baselines.energy.scores import DINKELBACH, METHOD_NAMES

    out = check_writable(args.out if args.out is not None else fresh_run_dir("energy-figures"))
    sc = Scenario(T=740.0 if args.T is None else args.T)
    seed = validation_seeds(1)[0] if args.seed is None else args.seed
    stem = f"draw_T{sc.T:g}_seed{seed}"
    claim_outputs([out / f"{stem}{suffix}" for suffix in ("_flights.png", "_pareto.png", ".json")], args.overwrite)
    prices = [float(f) for f in args.prices]
    if not prices or any(not (np.isfinite(f) and f >= 0) for f in prices):
        raise ValueError(f"--prices {args.prices}: expected finite multiples >= 0")
    agents = _read(args.agents, "ris-uav evaluate (energy)", AGENT_KEYS) if args.agents is not None else None
    if agents is not None and (agents["seeds"][0] != seed or agents["T"] != sc.T):
        raise ValueError(f"--agents: its first draw is seed {agents['seeds'][0]} at T = {agents['T']:g} s")
    channel, _ = draw_flight(sc, seed)
    a_max = energy.acceleration_bound(sc)
    earlier = _read(args.reuse, "draw", DRAW_KEYS) if args.reuse is not None else None
    if earlier is not None and (earlier["T"], earlier["seed"], earlier["a_max"]) != (sc.T, seed, a_max):
        raise ValueError(
            f"--reuse: a record of T = {earlier['T']:g} s, seed {earlier['seed']}, a_max {earlier['a_max']}"
        )
    if earlier is None:
        flights: dict[str, Any] = {DINKELBACH: energy.dinkelbach_sca(sc, channel).trajectory}
        for key, method in energy.HEURISTICS.items():
            flights[METHOD_NAMES[key]] = method(sc, channel).trajectory
    else:
        flights = {name: np.asarray(m["trajectory"], dtype=float) for name, m in earlier["baselines"].items()}
    baselines = dict(flights)
    for name, q in flights.items():
        if not energy.is_flyable(sc, q, a_max):
            raise RuntimeError(f"{name}: the flight leaves constraint (1) or a_max = {a_max:g} m/s^2")
    for name in [] if agents is None else agents["models"]:
        q = np.asarray(agents["first_draw_trajectories"][name], dtype=float)
        # A policy's flight may break the bound where the env's projection let it yield: shown, and said.
        flights[name if energy.is_flyable(sc, q, a_max) else f"{name} (breaks a_max)"] = q
    points: dict[str, Any] = {}
    for name, q in flights.items():
        ee, rate, total = energy.efficiency(sc, channel, q)
        points[name] = {"energy_efficiency": ee, "average_rate": rate, "energy_total": total}
    best = points[DINKELBACH]["energy_efficiency"]
    if earlier is not None:
        curve = earlier["pareto"]
    else:
        curve = _pareto(sc, channel, flights[DINKELBACH], best, prices, a_max)
    V_power = energy.minimum_power_speed(energy.TABLE_I, sc.v_max)
    speeds = {name: slot_speeds(q, sc.q_F, sc.delta_t) for name, q in flights.items()}
    plt = _pyplot()
    # (1) the flights: a zoomed top view per method coloured by speed, then speed against slot.
    fig = plt.figure(figsize=(3.3 * len(flights) + 1, 8.2))
    grid = fig.add_gridspec(2, len(flights) + 1, width_ratios=[1] * len(flights) + [0.06], height_ratios=[1, 0.9])
    hover = np.asarray(flights[DINKELBACH][sc.N // 2])
    points_artist = None
    for j, (name, q) in enumerate(flights.items()):
        ax = fig.add_subplot(grid[0, j])
        path = np.vstack([q, np.asarray(sc.q_F)[None, :]])
        ax.plot(path[:, 0], path[:, 1], color="0.75", lw=0.5, zorder=1)
        points_artist = ax.scatter(q[:, 0], q[:, 1], c=speeds[name], cmap="viridis", vmin=0, vmax=sc.v_max, s=5)
        ax.plot(*sc.w_G, "r^", ms=8, label="user w_G")
        ax.plot(*sc.w_R, "ks", ms=7, label="RIS w_R")
        ax.set_xlim(hover[0] - 60, hover[0] + 60)
        ax.set_ylim(hover[1] - 40, hover[1] + 80)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        if j == 0:
            ax.set_ylabel("y (m)")
            ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"{name}\nEE {points[name]['energy_efficiency']:.4e} bit/Hz/J", fontsize=9)
    fig.colorbar(points_artist, cax=fig.add_subplot(grid[0, -1]), label="speed V[n] (m/s)")
    ax = fig.add_subplot(grid[1, :-1])
    for name, V in speeds.items():
        ax.plot(np.arange(1, sc.N + 1), V, lw=0.9, label=name)
    ax.axhline(V_power, color="k", ls=":", lw=1, label=f"least-power speed of P(V), {V_power:.2f} m/s")
    ax.set_xlabel("slot n")
    ax.set_ylabel("speed V[n] (m/s)")
    ax.set_ylim(0, sc.v_max * 1.05)
    ax.legend(fontsize=7, ncol=4, loc="lower center")
    fig.suptitle(
        f"T = {sc.T:g} s, validation draw seed {seed}, a_max = {a_max:g} m/s^2: top views zoomed on the loiter "
        "(120 m x 120 m), then speed against slot",
        fontsize=10,
    )
    fig.tight_layout()
    save_figure(fig, out / f"{stem}_flights.png", dpi=110)
    plt.close(fig)
    # (2) the Pareto curve of R-bar against E.
    fig, ax = plt.subplots(figsize=(7.5, 5))
    order = sorted(curve, key=lambda c: c["energy_total"])
    ax.plot(
        [c["energy_total"] / 1e3 for c in order],
        [c["average_rate"] for c in order],
        "-o",
        color="0.3",
        ms=4,
        label="weighted SCA: max R-bar - (lambda / T) E",
    )
    for c in curve:
        ax.annotate(
            f"{c['price_over_ee']:g}",
            (c["energy_total"] / 1e3, c["average_rate"]),
            fontsize=6,
            xytext=(3, -8),
            textcoords="offset points",
        )
    E_line = np.array([min(c["energy_total"] for c in curve), max(p["energy_total"] for p in points.values())])
    ax.plot(E_line / 1e3, best * E_line / sc.T, "k:", lw=0.8, label=f"EE = EE* = {best:.4e} bit/Hz/J")
    markers = "*sDPv^<>"
    for j, (name, p) in enumerate(points.items()):
        ax.plot(
            p["energy_total"] / 1e3,
            p["average_rate"],
            markers[j % len(markers)],
            ms=10 if j == 0 else 7,
            label=name,
            color=f"C{j}",
        )
    ax.set_xlabel("total propulsion energy E (kJ)")
    ax.set_ylabel("average rate R-bar (bps/Hz)")
    ax.set_title(
        f"rate-energy trade-off, T = {sc.T:g} s, seed {seed}, a_max = {a_max:g} m/s^2\n"
        "labels: lambda / EE*; at 1 the weighted optimum is Dinkelbach's",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / f"{stem}_pareto.png", dpi=120)
    plt.close(fig)
    record = {
        "meta": provenance(args.command_line),
        "T": sc.T,
        "seed": seed,
        "a_max": a_max,
        "minimum_power_speed": V_power,
        "weighted_objective": "maximise sum_n R[n] delta_t - lambda sum_n E[n] (bit/Hz), = T (R-bar - (lambda / T) E)",
        "agents": None if agents is None else {"models": agents["models"], "meta": agents["meta"]},
        "reused": None if earlier is None else {"path": str(args.reuse), "meta": earlier["meta"]},
        "methods": {name: {**p, "speeds": speeds[name]} for name, p in points.items()},
        "baselines": {name: {"trajectory": q} for name, q in baselines.items()},
        "pareto": curve,
    }
    write_json(out / f"{stem}.json", record)
    print(f"wrote {out / stem}_flights.png, _pareto.png, .json")
    return 0
