"""BCD-SCA and the hover heuristic of ``RisUavMultiUser-v0`` under a b-bit RIS or imperfect CSI,
in its fixed layout or in random layouts (``RisUavMultiUserRandom-v0``).

``baselines.multiuser`` designs a trajectory and a TDMA schedule for the paper's RIS: phases
of eq. (12) on the true channel, the served user's rate eq. (13). With another phase model
(``ris_uav_env.phases``) the same env id serves the users with other rates, and two designs
serve as its baselines (issue 22):

* **quantised after**: the design of the continuous problem (``bcd_sca`` or
  ``hover_heuristic`` on the true channels), flown with a b-bit RIS: in every slot the
  served user gets the exact b-bit discrete optimum of eq. (5) (``phases.DiscretePhases``).
* **on the estimate**: the design made on the channels the agent observes (h + e, each
  user's estimate as ``phases.EstimatedCsiPhases`` draws it for the flight), flown with the
  phases of eq. (12) set on that estimate: the served user gets the true channel's eq. (5)
  under them.

Both are scored by flying the design through ``gym.make("RisUavMultiUser-v0", ...)`` with the
same seed (``fly``): the min rate is the env's own objective, ``info["objective"]``, so the
baseline and the env agree by construction; ``served_rates`` evaluates the same flight
again from the phase model's functions (``phases.slot_rates`` per user), a check recorded
with every draw. Rates in bps/Hz, lengths in m, times in s.

``ris-uav compare --env RisUavMultiUser-v0 --env-kwargs phase_bits=1 --draws K --T 200 --out
results/multiuser/composition`` (the "composition" compare family of ``baselines.settings``, the
report of the multi-user b-bit and CSI settings: ``phase_bits`` or ``csi_error`` in the env kwargs
picks it, and the report sweeps ``--bits`` and ``--csi-errors`` itself) scores both methods over
K validation draws (``seeds.validation_seeds``) against b and against eps and writes
``composition.json``, ``composition.md`` and ``composition.png``; ``--env
RisUavMultiUserRandom-v0`` does the same in random layouts (each draw's seed draws its users and
RIS, then the channels: every design is made for the drawn layout).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines.multiuser import Flight, MultiUserResult, bcd_sca, hover_heuristic
from baselines.stats import t_half_width
from ris_uav_env.phases import PHASE_ARGUMENTS, slot_rates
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
from ris_uav_env.seeds import validation_seeds

ENV_ID = "RisUavMultiUser-v0"
ENV_IDS: tuple[str, ...] = (ENV_ID, "RisUavMultiUserRandom-v0")
"""The settings scored: the fixed layout of users and random ones."""
METHODS: dict[str, Callable[[Flight], MultiUserResult]] = {"BCD-SCA": bcd_sca, "hover heuristic": hover_heuristic}
"""The designs compared, by the name the report and the figure give them."""
BITS: tuple[int, ...] = (1, 2, 3)
CSI_ERRORS: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2)
_OFF_DESIGN_M = 1e-6
"""How far a flown position may lie from the design's, m: 1000 times the slack of (1)."""
_AGREEMENT_RTOL = 1e-9
"""How far the env's min rate and ``served_rates``'s may differ (float rounding only)."""


def make_env(env_id: str = ENV_ID, **env_kwargs: Any) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)``: T, the users and the phase arguments as the env takes them."""
    if env_id not in ENV_IDS:
        raise ValueError(f"--env {env_id}: expected one of {', '.join(ENV_IDS)}")
    return gym.make(env_id, **env_kwargs)


def flight_of(env: gym.Env, seed: int, estimate: bool = False) -> Flight:
    """The ``Flight`` of ``env.reset(seed=seed)``: the env's scenario and users (the drawn
    layout's in random layouts) with its true
    channels, or (``estimate``) with the channel each user's link lets the agent observe
    (``PhaseModel.observed``: h + e under imperfect CSI, the first slot's estimate where it is
    refreshed every slot; the true channel otherwise)."""
    env.reset(seed=seed)
    u = env.unwrapped
    channels = u.channels
    if estimate:
        channels = tuple(u.phase_model.observed(c, state) for c, state in zip(u.channels, u.theta, strict=True))
    return Flight(u.scenario, u.users, channels)


@dataclass(frozen=True)
class Flown:
    """A design flown through the env.

    Attributes:
        min_rate: the env's ``info["objective"]``, min_k Rbar_k, bps/Hz.
        user_rates: the env's Rbar_k (U,), bps/Hz.
        rates: the served user's rate per slot (N,), bps/Hz.
        trajectory: the flown q (N, 2) m, the design's.
        schedule: the served user per slot (N,).
    """

    min_rate: float
    user_rates: NDArray[np.float64]
    rates: NDArray[np.float64]
    trajectory: NDArray[np.float64]
    schedule: NDArray[np.int64]


def fly(env: gym.Env, seed: int, design: MultiUserResult) -> Flown:
    """Fly ``design``'s trajectory and schedule through ``env`` from ``reset(seed=seed)``.

    Each step moves to the design's next position ((q[n+1] - q[n]) / D from where the env is)
    and serves the design's user (a one-hot score). A design meets constraint (1) within
    ``feasibility.TOLERANCE_M`` (1 nm), so the env may project a move by that much; raises
    ``RuntimeError`` when a flown position is off the design's by more than ``_OFF_DESIGN_M``:
    its rates would then not be the design's."""
    env.reset(seed=seed)
    u = env.unwrapped
    sc = u.scenario
    q, schedule = design.trajectory, design.schedule
    if q.shape != (sc.N, 2) or schedule.shape != (sc.N,):
        raise ValueError(f"a design of {len(q)} slots for a flight of N = {sc.N}")
    scores = np.eye(u.U)
    rates = np.empty(sc.N)
    info: dict[str, Any] = {}
    terminated = False
    for n in range(sc.N):
        move = (q[n + 1] - u.trajectory[-1]) / sc.D if n + 1 < sc.N else np.zeros(2)
        _, _, terminated, _, info = env.step(np.concatenate([move, scores[schedule[n]]]))
        flown = u.trajectory[-1]
        if n + 1 < sc.N and np.abs(flown - q[n + 1]).max() > _OFF_DESIGN_M:
            raise RuntimeError(f"slot {n + 1}: the env moved the UAV off the design, to {flown} m, not {q[n + 1]} m")
        rates[n] = info["rate"]
    if not terminated:
        raise RuntimeError("the env did not end the flight after the design's N slots")
    return Flown(float(info["objective"]), info["user_rates"], rates, info["trajectory"], info["schedule"])


def served_rates(env: gym.Env, flown: Flown) -> NDArray[np.float64]:
    """Rbar_k (U,) bps/Hz of ``flown`` recomputed outside the env's step: each user's rate in
    every slot from its own scenario, channel and phase state (``phases.slot_rates``: the b-bit
    optimum, or the true channel under phases set on the estimate), taken where it is served.
    Call right after ``fly`` (the env's flight holds the channels and the states)."""
    u = env.unwrapped
    N = u.scenario.N
    per_user = np.stack(
        [
            slot_rates(sc, channel, flown.trajectory, u.phase_model, state)
            for sc, channel, state in zip(u.user_scenarios, u.channels, u.theta, strict=True)
        ],
        axis=1,
    )
    return np.bincount(flown.schedule, weights=per_user[np.arange(N), flown.schedule], minlength=u.U) / N


def _score(env: gym.Env, seed: int, design: MultiUserResult) -> dict[str, Any]:
    """The flight's record: the env's min rate and the recomputed one."""
    flown = fly(env, seed, design)
    check = float(served_rates(env, flown).min())
    if not abs(check - flown.min_rate) <= _AGREEMENT_RTOL * abs(flown.min_rate):
        raise RuntimeError(f"seed {seed}: the env's min rate {flown.min_rate!r} and the phase model's {check!r} differ")
    return {"min_rate": flown.min_rate, "user_rates": flown.user_rates, "recomputed min_rate": check}


def quantised_after(seed: int, bits: int, method: str = "BCD-SCA", **env_kwargs: Any) -> float:
    """The min rate (bps/Hz) of ``method``'s continuous design flown with a ``bits``-bit RIS."""
    design = METHODS[method](flight_of(make_env(**env_kwargs), seed))
    return fly(make_env(phase_bits=bits, **env_kwargs), seed, design).min_rate


def on_estimate(
    seed: int, csi_error: float, method: str = "BCD-SCA", csi_refresh: str = "flight", **env_kwargs: Any
) -> float:
    """The min rate (bps/Hz) of ``method``'s design on the estimated channels, flown on the true
    channel with the phases of eq. (12) set on the estimate (``csi_error`` the NMSE eps)."""
    env = make_env(csi_error=csi_error, csi_refresh=csi_refresh, **env_kwargs)
    design = METHODS[method](flight_of(env, seed, estimate=True))
    return fly(env, seed, design).min_rate


def draw_task(
    seed: int, T: float, bits: Sequence[int], csi_errors: Sequence[float], env_id: str = ENV_ID
) -> dict[str, Any]:
    """One validation draw: each method's continuous design flown at every b (and continuous),
    and its design on the estimate flown at every eps; also the continuous design flown
    under imperfect CSI ("true-channel design"), what the estimate costs the trajectory."""
    record: dict[str, Any] = {"seed": seed, "T": T, "bits": {}, "csi": {}}
    began = time.perf_counter()
    continuous = make_env(env_id, T=T)
    flight = flight_of(continuous, seed)
    designs = {name: method(flight) for name, method in METHODS.items()}
    record["continuous"] = {name: _score(continuous, seed, d) for name, d in designs.items()}
    for b in bits:
        env = make_env(env_id, T=T, phase_bits=b)
        record["bits"][str(b)] = {name: _score(env, seed, d) for name, d in designs.items()}
    for eps in csi_errors:
        env = make_env(env_id, T=T, csi_error=eps)
        estimated = designs if eps == 0 else {n: m(flight_of(env, seed, estimate=True)) for n, m in METHODS.items()}
        record["csi"][f"{eps:g}"] = {
            **{name: _score(env, seed, d) for name, d in estimated.items()},
            "BCD-SCA, true-channel design": _score(env, seed, designs["BCD-SCA"]),
        }
    record["wall_time_s"] = time.perf_counter() - began
    return record


def _stats(values: list[float]) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    return {"mean": float(x.mean()), "ci95": t_half_width(x), "min": float(x.min()), "max": float(x.max())}


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean and 95% CI of each method's min rate per b (with "continuous") and per eps."""
    names = [*METHODS]
    by_bits = {
        key: {m: _stats([r["bits"][key][m]["min_rate"] for r in records]) for m in names} for key in records[0]["bits"]
    }
    by_bits["continuous"] = {m: _stats([r["continuous"][m]["min_rate"] for r in records]) for m in names}
    columns = [*names, "BCD-SCA, true-channel design"]
    by_csi = {
        key: {m: _stats([r["csi"][key][m]["min_rate"] for r in records]) for m in columns} for key in records[0]["csi"]
    }
    gap = max(
        abs(s["min_rate"] - s["recomputed min_rate"]) / s["min_rate"]
        for r in records
        for part in (r["bits"], r["csi"], {"": r["continuous"]})
        for entries in part.values()
        for s in entries.values()
    )
    return {"bits": by_bits, "csi": by_csi, "largest relative gap env vs recomputed": gap}


def _cell(s: dict[str, float]) -> str:
    return f"{s['mean']:.4f} ± {s['ci95']:.4f}"


def _setting(meta: dict[str, Any]) -> str:
    """The setting a record scored, in words (records before ``--env`` scored the fixed layout)."""
    env_id = meta.get("env_id", ENV_ID)
    if env_id == ENV_ID:
        return f"`{env_id}`, T = {meta['T']:g} s, the 4 default users"
    return (
        f"`{env_id}`, T = {meta['T']:g} s, 4 users and the RIS drawn with each draw's seed (users uniform in"
        " [-400, 400] x [-100, 150] m, x_R in [-400, 400] m, z_R in [20, 60] m; each design made for its layout)"
    )


def report_markdown(summary: dict[str, Any], meta: dict[str, Any]) -> str:
    seeds = meta["seeds"]
    lines = [
        "# Max-min baselines under a b-bit RIS and imperfect CSI (issue 22)",
        "",
        *provenance_markdown(meta),
        "",
        f"{_setting(meta)}, K = {len(seeds)} validation draws "
        f"(seeds {seeds[0]}..{seeds[-1]}). Min rate min_k Rbar_k in bps/Hz, mean ± 95% CI (Student t over the "
        "draws), each the env's own objective of the design flown through it with the draw's seed "
        f"(recomputed from `phases.slot_rates`: largest relative gap "
        f"{summary['largest relative gap env vs recomputed']:.1e}). Whole run {meta['wall_time_s']:.0f} s.",
        "",
        "## Against b: the continuous design, quantised after",
        "",
        "Each design is made on the true channels for continuous phases (eq. 12) and flown with a b-bit RIS, "
        "the served user taking the exact b-bit optimum of eq. (5) in every slot.",
        "",
    ]
    names = [*METHODS]
    lines += markdown_table(
        ["b (bits)", *names], [[k, *(_cell(v[m]) for m in names)] for k, v in summary["bits"].items()]
    )
    columns = [*names, "BCD-SCA, true-channel design"]
    lines += [
        "",
        "## Against eps: designed on the estimate",
        "",
        "Each design is made on the estimated channels h + e (NMSE eps, one estimate per flight) and flown with "
        "the phases of eq. (12) set on the estimate; the rates are the true channel's eq. (5). Last column: "
        "BCD-SCA's design on the true channels flown the same way (the phases still set on the estimate), "
        "what a trajectory that knows the channel would add.",
        "",
    ]
    lines += markdown_table(
        ["eps (NMSE)", *columns], [[k, *(_cell(v[m]) for m in columns)] for k, v in summary["csi"].items()]
    )
    lines += ["", "![min rate against b and eps](composition.png)", ""]
    return "\n".join(lines)


def plot(summary: dict[str, Any], meta: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_b, ax_e) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    styles = {"BCD-SCA": ("C0", "o", "-"), "hover heuristic": ("C1", "s", "--")}
    keys = list(summary["bits"])
    for name, (color, marker, line) in styles.items():
        mean = [summary["bits"][k][name]["mean"] for k in keys]
        ci = [summary["bits"][k][name]["ci95"] for k in keys]
        ax_b.errorbar(
            range(len(keys)),
            mean,
            yerr=ci,
            color=color,
            marker=marker,
            ls=line,
            capsize=3,
            label=f"{name}, quantised after",
        )
    ax_b.set_xticks(range(len(keys)), keys)
    ax_b.set_xlabel("RIS phase resolution b (bits)")
    ax_b.set_ylabel("min rate min_k Rbar_k (bps/Hz)")
    ax_b.set_title("b-bit RIS")
    eps = [float(k) for k in summary["csi"]]
    for name, (color, marker, line) in styles.items():
        mean = [v[name]["mean"] for v in summary["csi"].values()]
        ci = [v[name]["ci95"] for v in summary["csi"].values()]
        ax_e.errorbar(
            eps, mean, yerr=ci, color=color, marker=marker, ls=line, capsize=3, label=f"{name}, on the estimate"
        )
    ax_e.set_xlabel("CSI error eps (NMSE of the estimate)")
    ax_e.set_ylabel("min rate min_k Rbar_k (bps/Hz)")
    ax_e.set_title("imperfect CSI")
    for ax in (ax_b, ax_e):
        ax.grid(alpha=0.3)
        ax.legend()
    seeds = meta["seeds"]
    env_id = meta.get("env_id", ENV_ID)
    fig.suptitle(f"{env_id}, T = {meta['T']:g} s, mean ± 95% CI over K = {len(seeds)} validation draws")
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=20, help="validation draws K (default 20)")
    parser.add_argument("--first", type=int, default=0, help="first validation draw: seed 10000 + FIRST (default 0)")
    parser.add_argument("--T", type=float, nargs="+", default=[200.0], help="flight time, s, one (default 200)")
    parser.add_argument("--bits", type=int, nargs="+", default=list(BITS), help=f"phase bits b (default {BITS})")
    parser.add_argument(
        "--csi-errors", type=float, nargs="+", default=list(CSI_ERRORS), help=f"NMSE eps (default {CSI_ERRORS})"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default runs/composition-DATE; results/... to commit)"
    )
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    """The report of ``args.env`` (one of ``ENV_IDS``); its env kwargs only pick the setting
    (phase arguments: the report sweeps b and eps itself)."""
    other = sorted(set(args.env_kwargs) - set(PHASE_ARGUMENTS))
    if other:
        raise ValueError(
            f"--env-kwargs {', '.join(other)}: the composition report sweeps --bits and --csi-errors"
            " and takes --T; its env kwargs only pick it (phase_bits, csi_error)"
        )
    if args.env not in ENV_IDS:
        raise ValueError(f"--env {args.env}: the composition report serves {', '.join(ENV_IDS)}")
    if len(args.T) != 1:
        raise ValueError(f"--T {' '.join(f'{T:g}' for T in args.T)}: the composition report takes one flight time")
    args = argparse.Namespace(**{**vars(args), "T": args.T[0]})
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    if not args.T > 0:
        raise ValueError(f"--T {args.T}: expected a positive flight time in s")
    seeds = validation_seeds(args.draws, args.first)
    # The phase arguments checked by the env itself before any work (a bad b or eps is one line).
    for b in args.bits:
        make_env(args.env, T=args.T, phase_bits=b)
    for eps in args.csi_errors:
        make_env(args.env, T=args.T, csi_error=eps)
    out = args.out if args.out is not None else fresh_run_dir("composition")
    paths = claim_outputs([out / "composition.json", out / "composition.md", out / "composition.png"], args.overwrite)
    began = time.perf_counter()
    records = []
    for j, seed in enumerate(seeds):
        records.append(draw_task(seed, args.T, args.bits, args.csi_errors, args.env))
        print(f"{j + 1}/{len(seeds)} draws, {time.perf_counter() - began:.0f} s", flush=True)
    meta = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": args.env,
        "seeds": seeds,
        "T": args.T,
        "bits": args.bits,
        "csi_errors": args.csi_errors,
        "wall_time_s": time.perf_counter() - began,
    }
    summary = summarise(records)
    write_json(paths[0], {**meta, "summary": summary, "draws_records": records})
    write_text(paths[1], report_markdown(summary, meta))
    plot(summary, meta, paths[2])
    print(f"wrote {out}/composition.json, composition.md, composition.png")
    return 0
