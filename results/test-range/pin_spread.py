"""How far learned-policy rollouts move between CPU kernels: the tolerance of the pinned tests.

``python results/test-range/pin_spread.py --out results/test-range/pin_spread`` re-flies every
shipped policy on the first ``--draws`` draws of the committed records that ``tests/test_pinned_results.py``
and its neighbours pin (policy flights only, no solver), once per kernel setting, each in a
fresh process: this machine as it is, ``ATEN_CPU_CAPABILITY=default`` (torch without its
vector kernels) and OpenBLAS forced to other core types (``OPENBLAS_CORETYPE``: numpy's
float32 matmuls of ``agents.policy.NumpyActor`` run in OpenBLAS, whose kernels differ
between CPUs). For each record it writes the largest relative difference of R-bar (or min
rate) from the committed value, and from this machine's default setting, to ``OUT.md`` and
``OUT.json``. The committed records under ``results/{agents,generalist,variants,multiuser}``
and ``results/fig3.json`` were made on another machine (``machine`` in each record); those
under ``results/test-range`` on this one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
SETTINGS: dict[str, dict[str, str]] = {
    "as is": {},
    "ATEN_CPU_CAPABILITY=default": {"ATEN_CPU_CAPABILITY": "default"},
    "OPENBLAS_CORETYPE=Haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "OPENBLAS_CORETYPE=Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "OPENBLAS_CORETYPE=Nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
}
VARIANTS = ("agent-bits1.json", "agent-bits2.json", "agent-csi0.1.json")


def _pairs_fig3(path: Path, draws: int) -> list[tuple[float, float]]:
    from agents.policy import generalist_method
    from baselines.compare import compare
    from ris_uav_env import Scenario, draw_flight

    name = "learned (generalist)"
    method = generalist_method(str(ROOT / "agents/pretrained/ppo-RisUavRandom-v0.zip"), name)
    out = []
    by_T: dict[float, list[dict[str, Any]]] = {}
    for record in json.loads(path.read_text())["draws"]:
        by_T.setdefault(record["T"], []).append(record)
    for record in (r for rows in by_T.values() for r in rows[:draws]):
        scenario = Scenario(T=float(record["T"]))
        channel, _ = draw_flight(scenario, record["seed"])
        out.append((compare(scenario, channel, [method])[name].average_rate, record[name]))
    return out


def _pairs_evaluate(path: Path, draws: int) -> list[tuple[float, float]]:
    from agents.policy import load_policy
    from baselines.compare import PolicyMethod, compare
    from ris_uav_env import Scenario, draw_flight

    doc = json.loads(path.read_text())
    sc = Scenario(**doc["env_kwargs"])
    out = []
    for name, model in doc["models"].items():
        method = PolicyMethod(load_policy(ROOT / model), name)
        for j, seed in enumerate(doc["seeds"][:draws]):
            channel, _ = draw_flight(sc, seed)
            out.append((compare(sc, channel, [method])[name].average_rate, doc["average_rate"][name][j]))
    return out


def _pairs_generalist(path: Path, draws: int) -> list[tuple[float, float]]:
    from agents.policy import generalist_method
    from baselines.compare import compare
    from ris_uav_env.variants import draw_instance

    doc = json.loads(path.read_text())
    method = generalist_method(str(ROOT / doc["meta"]["model"]), "generalist")
    out = []
    for record in doc["instances"][:draws]:
        scenario, channel = draw_instance(record["seed"])
        out.append((compare(scenario, channel, [method])["generalist"].average_rate, record["generalist_rate"]))
    return out


def _pairs_variant(path: Path, draws: int) -> list[tuple[float, float]]:
    from agents.evaluate import EstimatePolicy
    from agents.policy import load_policy
    from baselines.compare import PolicyMethod, compare
    from ris_uav_env import Scenario
    from ris_uav_env.phases import draw_flight, make_phase_model

    doc = json.loads(path.read_text())
    csi = doc["csi_error"] is not None
    model = make_phase_model(csi_error=doc["csi_error"]) if csi else make_phase_model(phase_bits=doc["phase_bits"])
    sc = Scenario(T=doc["T"])
    env_kwargs = {"T": doc["T"]} if doc["T"] != Scenario().T else {}
    out = []
    for label, zip_path in doc["models"].items():
        policy = load_policy(ROOT / zip_path)
        if csi:
            method: Any = EstimatePolicy(PolicyMethod(policy, label, env_kwargs=env_kwargs), label, model.name)
        else:
            method = PolicyMethod(policy, label, env_kwargs=env_kwargs, phase_mode=model.name)
        for j, seed in enumerate(range(doc["seeds"][0], doc["seeds"][1] + 1)[:draws]):
            channel, state = draw_flight(sc, seed, model)
            rate = compare(sc, channel, [method], theta=state)[label].average_rate
            out.append((rate, doc["average_rate"][label][j]))
    return out


def _pairs_multiuser(path: Path, draws: int) -> list[tuple[float, float]]:
    from agents.evaluate import fly_schedule
    from agents.policy import load_policy

    doc = json.loads(path.read_text())
    out = []
    for name, model in doc["models"].items():
        # All draws in one batch, as the evaluation flew them (the batch size rounds float32 matmuls).
        info, _ = fly_schedule(load_policy(ROOT / model), doc["env_id"], doc["env_kwargs"], doc["seeds"])
        out += list(zip(map(float, info["objective"]), doc["per_draw"][name]["min_rate"], strict=True))[:draws]
    return out


def records() -> dict[str, tuple[Any, Path]]:
    """Every pinned record: (the function that re-flies it, its path), where the file exists."""
    found: dict[str, tuple[Any, Path]] = {}
    for folder in ("results", "results/test-range"):
        base = ROOT / folder
        tag = "" if folder == "results" else "test-range/"
        candidates = {
            f"{tag}fig3.json": (_pairs_fig3, base / "fig3.json"),
            f"{tag}evaluation (RisUav-v0)": (
                _pairs_evaluate,
                base / ("agents/evaluation.json" if folder == "results" else "paper/evaluation.json"),
            ),
            f"{tag}generalist": (_pairs_generalist, base / "generalist/evaluation.json"),
            **{f"{tag}{v}": (_pairs_variant, base / "variants" / v) for v in VARIANTS},
            **{f"{tag}multiuser T={T}": (_pairs_multiuser, base / f"multiuser/agents-T{T}.json") for T in (200, 740)},
        }
        found.update({key: value for key, value in candidates.items() if value[1].is_file()})
    return found


def measure(draws: int) -> dict[str, list[list[float]]]:
    """Per record: [recomputed, committed] per policy and its first ``draws`` draws (per T for
    Fig. 3), in this process's kernels."""
    import torch

    torch.set_num_threads(1)
    return {key: [list(p) for p in function(path, draws)] for key, (function, path) in records().items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="OUT.md and OUT.json")
    parser.add_argument("--draws", type=int, default=10, help="first draws per record and policy (default: 10)")
    parser.add_argument(
        "--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS), help="kernel settings (default: all)"
    )
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        json.dump(measure(args.draws), sys.stdout)
        return 0
    if "as is" not in args.settings:
        parser.error("--settings must include 'as is' (the reference)")
    if args.out is None:
        parser.error("--out is required")
    sys.path.insert(0, str(ROOT))
    from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text

    runs: dict[str, dict[str, list[list[float]]]] = {}
    for setting in args.settings:
        print(f"pin_spread: {setting}", flush=True)
        done = subprocess.run(
            [sys.executable, __file__, "--measure", "--draws", str(args.draws)],
            env={**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", **SETTINGS[setting]},
            capture_output=True,
            text=True,
            check=True,
        )
        runs[setting] = json.loads(done.stdout)
    reference = runs["as is"]
    rows, table = [], {}
    for key in reference:
        row = [key, str(len(reference[key]))]
        for setting, run in runs.items():
            vs_committed = max(abs(a - b) / abs(b) for a, b in run[key])
            vs_here = max(abs(a - r[0]) / abs(r[0]) for (a, _), r in zip(run[key], reference[key], strict=True))
            table.setdefault(key, {})[setting] = {"vs_committed": vs_committed, "vs_as_is": vs_here}
            row.append(f"{vs_committed:.1e} / {vs_here:.1e}")
        rows.append(row)
    settings = {name: SETTINGS[name] for name in args.settings}
    record = {
        **provenance(),
        "draws": args.draws,
        "settings": settings,
        "max_relative_difference": table,
        "rates": runs,
    }
    lines = [
        "# Cross-kernel spread of the learned-policy rollouts the pinned tests read",
        "",
        *provenance_markdown(record),
        "",
        f"Largest relative difference of R-bar (multi-user: min rate) over every policy and the first {args.draws} "
        "draws of each record (per T for Fig. 3): "
        "from the committed value / from this machine's default kernels. The records outside `test-range/` were "
        "made on another machine, those in `test-range/` on this one.",
        "",
        *markdown_table(["record", "flights", *args.settings], rows),
        "",
    ]
    write_json(args.out.with_suffix(".json"), record)
    write_text(args.out.with_suffix(".md"), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
