"""``ris-uav variants-agent``: policies on a realistic-RIS ``RisUav-v0`` against that variant's baselines.

On test channel draws (``ris_uav_env.seeds.TEST``, disjoint from the training and validation
seeds; ``--seed-range validation`` for draws to choose on) every method flies ``RisUav-v0`` and is scored
by ``baselines.compare`` under the variant's phase model. Each ``--model`` is flown as
``PolicyMethod``; several (a fine-tuned policy and the policy it started from, say) share one
table.

* ``--phase-bits b``: scored with the b-bit phases (optimal rule), against the continuous
  SCA trajectory flown with b-bit phases ("SCA, quantise after"), the quantisation-aware SCA
  (``baselines.discrete``) and the heuristic; "best SCA" is the better of the two SCA
  baselines on each draw. Writes ``OUT/agent-bits{b}.md`` and ``.json``.
* ``--csi-error eps``: every method knows only the estimate ``h + e`` of the flight
  (``draw_flight`` with the CSI model: the draw of ``env.reset(seed=...)``), its phases are
  eq. (12) on the estimate and R-bar is the true channel's. The policy sees the estimate's
  observation, as in the CSI env; "best SCA" is SCA designed on the estimate (the best
  baseline with the same knowledge). The perfect-CSI JT&PB (a genie that knows h) is a
  reference only, as is the continuous upper bound. Writes ``OUT/agent-csi{eps}.md``, ``.json``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        type=Path,
        action="append",
        required=True,
        help="a model zip of `ris-uav train`; repeat to compare several in one table",
    )
    variant = parser.add_mutually_exclusive_group(required=True)
    variant.add_argument("--phase-bits", type=int, help="the b-bit variant the policies fly")
    variant.add_argument("--csi-error", type=float, help="the imperfect-CSI variant (NMSE eps > 0) the policies fly")
    parser.add_argument("--episodes", type=int, default=50, help="channel draws (default: %(default)s)")
    add_seed_range_argument(parser)
    parser.add_argument("--T", type=float, default=740.0, help="flight time, s (default: %(default)s)")
    parser.add_argument(
        "--name", action="append", default=None, help="table name of each --model, in order (default: PPO, PPO 2, ...)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/variants-agent-<timestamp>/)"
    )
    add_overwrite_argument(parser)


@dataclass
class EstimatePolicy:
    """A policy under imperfect CSI: ``compare`` hands it the estimate, which the perfect-CSI
    env installs as its channel, so the policy sees the observation the CSI env builds from the
    estimate (``tests/test_variants_agent.py`` checks the trajectory against the CSI env's);
    ``phase_mode`` is the CSI model's, so the flight is scored on the true channel."""

    inner: Any
    name: str
    phase_mode: str

    def trajectory(self, scenario: Any, channel: Any) -> NDArray[np.float64]:
        return np.asarray(self.inner.trajectory(scenario, channel), dtype=float)


def _names(args: argparse.Namespace) -> list[str]:
    names = list(args.name or [])
    if len(names) > len(args.model):
        raise ValueError(f"{len(names)} --name for {len(args.model)} --model")
    names += ["PPO" if k == 0 else f"PPO {k + 1}" for k in range(len(names), len(args.model))]
    if len(set(names)) != len(names):
        raise ValueError(f"--name: every model needs its own name, got {names}")
    return names


def run(args: argparse.Namespace) -> int:
    from agents.policy import load_policy
    from baselines.bounds import upper_bound
    from baselines.compare import HeuristicMethod, PolicyMethod, ScaMethod, compare
    from baselines.stats import bootstrap_ci
    from baselines.variants import (
        CSI_HEURISTIC,
        GENIE,
        HEURISTIC,
        ON_ESTIMATE,
        QUANT_AWARE,
        QUANTISE_AFTER,
        FixedTrajectory,
    )
    from ris_uav_env.phases import draw_flight, make_phase_model
    from ris_uav_env.scenario import Scenario

    if args.episodes < 2:
        raise ValueError(f"--episodes {args.episodes}: need at least 2 draws")
    seeds = scored_seeds(args.seed_range, args.episodes)
    csi = args.csi_error is not None
    if csi and not args.csi_error > 0:
        raise ValueError(f"--csi-error {args.csi_error}: must be > 0 (0 is the perfect-CSI env)")
    model = make_phase_model(csi_error=args.csi_error) if csi else make_phase_model(phase_bits=args.phase_bits)
    policy_names = _names(args)
    args.out = args.out if args.out is not None else fresh_run_dir("variants-agent")
    stem = f"agent-csi{args.csi_error:g}" if csi else f"agent-bits{args.phase_bits}"
    json_path, md_path = args.out / f"{stem}.json", args.out / f"{stem}.md"
    policies = [load_policy(path) for path in args.model]
    claim_outputs([json_path, md_path], args.overwrite)
    sc = Scenario(T=args.T)
    env_kwargs = {"T": args.T} if args.T != Scenario().T else {}
    baselines = (ON_ESTIMATE, GENIE, CSI_HEURISTIC) if csi else (QUANTISE_AFTER, QUANT_AWARE, HEURISTIC)
    # The baselines no method with the variant's knowledge can be expected to beat.
    best_of = (ON_ESTIMATE,) if csi else (QUANTISE_AFTER, QUANT_AWARE)
    names = (*policy_names, *baselines)
    rates: dict[str, list[float]] = {name: [] for name in names}
    times: dict[str, list[float]] = {name: [] for name in names}
    bounds = []
    began = time.perf_counter()
    for seed in seeds:
        channel, state = draw_flight(sc, seed, model)
        methods: list[Any] = []
        for policy, name in zip(policies, policy_names, strict=True):
            if csi:
                methods.append(EstimatePolicy(PolicyMethod(policy, name, env_kwargs=env_kwargs), name, model.name))
            else:
                methods.append(PolicyMethod(policy, name, env_kwargs=env_kwargs, phase_mode=model.name))
        designed: dict[str, ScaMethod] = {}
        if csi:
            designed[GENIE] = ScaMethod(GENIE, options={"dpp": True})
            q_g = designed[GENIE].trajectory(sc, channel)
            methods += [
                ScaMethod(ON_ESTIMATE, model.name, options={"dpp": True}),
                FixedTrajectory(GENIE, "optimal", q_g),
                HeuristicMethod(CSI_HEURISTIC, model.name),
            ]
        else:
            designed[QUANTISE_AFTER] = ScaMethod(options={"dpp": True})
            q_c = designed[QUANTISE_AFTER].trajectory(sc, channel)
            methods += [
                FixedTrajectory(QUANTISE_AFTER, model.name, q_c),
                ScaMethod(QUANT_AWARE, model.name, solver="discrete", options={"bits": args.phase_bits, "dpp": True}),
                HeuristicMethod(HEURISTIC, model.name),
            ]
        for name, result in compare(sc, channel, methods, theta=state).items():
            rates[name].append(result.average_rate)
            # A trajectory designed above: its time is that SCA solve's.
            times[name].append(designed[name].last_result.wall_time_s if name in designed else result.wall_time_s)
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
    command = getattr(args, "command_line", None)
    variant = f"csi_error={args.csi_error:g}" if csi else f"phase_bits={args.phase_bits}"
    record = {
        **provenance(command),
        "models": {name: str(path) for name, path in zip(policy_names, args.model, strict=True)},
        "variant": variant,
        "phase_bits": args.phase_bits,
        "csi_error": args.csi_error,
        "phase_mode": model.name,
        "best_sca": list(best_of),
        "T": args.T,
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
    if csi:
        scoring = (
            f"every method designed on the flight's estimate (NMSE {args.csi_error:g}) with eq. (12) phases on the "
            f"estimate and scored on the true channel, except the reference {GENIE!r}, which knows the true channel; "
            f"best SCA = {ON_ESTIMATE}"
        )
    else:
        scoring = (
            f"every method scored with {args.phase_bits}-bit phases (optimal rule); best SCA = the better of the two "
            "SCA baselines on each draw"
        )
    lines = [
        f"# {', '.join(policy_names)} on `RisUav-v0` with {variant} against that variant's baselines",
        "",
        *provenance_markdown(record),
        "",
        *(f"Model {name}: `{path}`  " for name, path in record["models"].items()),
        "",
        f"{args.episodes} {args.seed_range} draws (seeds {seeds[0]}-{seeds[-1]}), T = {args.T:g} s, "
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


if __name__ == "__main__":
    from agents.cli import run_standalone

    raise SystemExit(run_standalone("variants-agent"))
