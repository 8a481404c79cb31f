"""``python results/test-range/summarise.py``: one table of every shipped agent on the test range.

Reads the records ``results/test-range/run.sh`` wrote (no solve, no flight) and writes
``summary.md`` and ``summary.json`` beside this file: per agent its ratio to its reference
(SCA, the best SCA of its variant, per-instance SCA, BCD-SCA) per draw, with a 95% percentile
bootstrap CI of the mean (``baselines.stats.bootstrap_ci``), beside the heuristic's ratio on the
same draws and the paired agent / heuristic ratio, and the target met or the shortfall in
points (hundredths of the reference).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from baselines.stats import bootstrap_ci  # noqa: E402
from baselines.variants import CSI_HEURISTIC, HEURISTIC  # noqa: E402
from ris_uav_env.records import markdown_table, provenance, write_json, write_text  # noqa: E402
from ris_uav_env.seeds import TEST  # noqa: E402

VARIANT_TARGET = 0.99
"""Mean ratio to the variant's best SCA that every realistic-RIS agent is to reach."""
GENERALIST_MEAN, GENERALIST_WORST = 0.98, 0.90
"""The generalist's targets: mean ratio to per-instance SCA, and no instance below."""


def _load(name: str) -> dict[str, Any]:
    return json.loads((HERE / name).read_text())


def _ratio(values: np.ndarray) -> dict[str, Any]:
    return {"mean": float(values.mean()), "ci95": bootstrap_ci(values), "worst": float(values.min())}


def _test_draws(source: str, seeds: list[int]) -> None:
    """Refuse a record scored on anything but test draws."""
    if not seeds or any(seed not in TEST for seed in seeds):
        raise ValueError(f"{source}: scored on seeds {seeds[:1]}..{seeds[-1:]}, not on the test range {TEST}")


def _row(agent: str, setting: str, reference: str, heuristic: str, rates: Any, ref: Any, heur: Any, source: str):
    rates, ref, heur = (np.asarray(x, dtype=float) for x in (rates, ref, heur))
    return {
        "agent": agent,
        "setting": setting,
        "reference": reference,
        "heuristic": heuristic,
        "draws": int(rates.size),
        "source": source,
        "ratio": _ratio(rates / ref),
        "heuristic_ratio": _ratio(heur / ref),
        "over_heuristic": _ratio(rates / heur),
        "draws_at_least_heuristic": int(np.sum(rates >= heur)),
    }


def rows() -> list[dict[str, Any]]:
    out = []
    doc = _load("paper/evaluation.json")
    _test_draws("paper/evaluation.json", doc["seeds"])
    for name in doc["models"]:
        row = _row(
            Path(doc["models"][name]).stem,
            "RisUav-v0 (paper scenario, T = 740 s)",
            "SCA (JT&PB)",
            "HT/PB",
            doc["average_rate"][name],
            doc["average_rate"]["JT&PB"],
            doc["average_rate"]["HT/PB"],
            "paper/evaluation.json",
        )
        row["target"] = None
        out.append(row)
    for name in ("agent-bits1.json", "agent-bits2.json", "agent-csi0.1.json"):
        doc = _load(f"variants/{name}")
        _test_draws(f"variants/{name}", list(range(doc["seeds"][0], doc["seeds"][1] + 1)))
        best = np.max([doc["average_rate"][b] for b in doc["best_sca"]], axis=0)
        heuristic = CSI_HEURISTIC if doc["csi_error"] is not None else HEURISTIC
        for label, path in doc["models"].items():
            # The continuous paper-env policy flown on the variant is a reference, not the variant's agent.
            agent = Path(path).stem + (" (continuous, flown as it is)" if Path(path).stem == "ppo-RisUav-v0" else "")
            row = _row(
                agent,
                f"RisUav-v0, {doc['variant']}",
                "best SCA of the variant",
                heuristic,
                doc["average_rate"][label],
                best,
                doc["average_rate"][heuristic],
                f"variants/{name}",
            )
            assert abs(row["ratio"]["mean"] - doc["summary"][label]["ratio_to_best_sca_mean"]) < 1e-12
            row["target"] = {"kind": "mean ratio", "value": VARIANT_TARGET}
            out.append(row)
    doc = _load("generalist/evaluation.json")
    instances = doc["instances"]
    _test_draws("generalist/evaluation.json", [r["seed"] for r in instances])
    row = _row(
        Path(doc["meta"]["model"]).stem,
        "RisUavRandom-v0 (random T, user, RIS, channel)",
        "per-instance SCA (JT&PB)",
        "HT/PB",
        [r["generalist_rate"] for r in instances],
        [r["sca_rate"] for r in instances],
        [r["heuristic_rate"] for r in instances],
        "generalist/evaluation.json",
    )
    row["target"] = {"kind": "mean and worst", "value": GENERALIST_MEAN, "worst": GENERALIST_WORST}
    out.append(row)
    # Every multi-user record of ``ris-uav evaluate`` in the folder: the shipped agents' and any
    # new zip's scored later on the same test draws (README.md has the command).
    seeds_at: dict[float, list[int]] = {}
    for record in sorted(
        (HERE / "multiuser").glob("*.json"), key=lambda p: (_load(f"multiuser/{p.name}")["env_kwargs"]["T"], p.name)
    ):
        doc = _load(f"multiuser/{record.name}")
        T = doc["env_kwargs"]["T"]
        _test_draws(f"multiuser/{record.name}", doc["seeds"])
        if seeds_at.setdefault(T, doc["seeds"]) != doc["seeds"]:
            raise ValueError(f"multiuser/{record.name}: other draws than the other records at T = {T:g} s")
        draws = doc["per_draw"]
        for name, zip_path in doc["models"].items():
            row = _row(
                Path(zip_path).stem,
                f"RisUavMultiUser-v0 (4 users, max-min), T = {T:g} s",
                "BCD-SCA",
                "cyclic hover heuristic",
                draws[name]["min_rate"],
                draws["BCD-SCA"]["min_rate"],
                draws["heuristic"]["min_rate"],
                f"multiuser/{record.name}",
            )
            row["target"] = {"kind": "at least the heuristic"}
            out.append(row)
    for row in out:
        row["verdict"] = verdict(row)
    return out


def verdict(row: dict[str, Any]) -> str:
    """'met', or 'missed by X points' (X in hundredths of the reference), or 'no target set'."""
    target, mean = row["target"], row["ratio"]["mean"]
    if target is None:
        return "no target set"
    if target["kind"] == "at least the heuristic":
        gap = row["heuristic_ratio"]["mean"] - mean
        return (
            "met" if gap <= 0 else f"missed by {100 * gap:.2f} points (heuristic {row['heuristic_ratio']['mean']:.4f})"
        )
    shortfalls = []
    if mean < target["value"]:
        shortfalls.append(f"mean {100 * (target['value'] - mean):.2f} points below {target['value']}")
    if "worst" in target and row["ratio"]["worst"] < target["worst"]:
        shortfalls.append(f"worst {100 * (target['worst'] - row['ratio']['worst']):.2f} points below {target['worst']}")
    return "met" if not shortfalls else "missed: " + "; ".join(shortfalls)


def _target_text(row: dict[str, Any]) -> str:
    target = row["target"]
    if target is None:
        return "none"
    if target["kind"] == "at least the heuristic":
        return ">= heuristic"
    return f"mean >= {target['value']}" + (f", none < {target['worst']}" if "worst" in target else "")


def _ci(stats: dict[str, Any]) -> str:
    low, high = stats["ci95"]
    return f"{stats['mean']:.4f} ({low:.4f}-{high:.4f})"


def main() -> int:
    table = rows()
    sources = sorted({row["source"] for row in table})
    records = {}
    for source in sources:
        doc = _load(source)
        meta = doc.get("meta", doc)
        records[source] = {k: meta[k] for k in ("command", "date_utc", "machine")}
    record = {**provenance("python results/test-range/summarise.py"), "rows": table, "sources": records}
    lines = [
        "# Every shipped agent on the test range",
        "",
        "Test draws: `ris_uav_env.seeds.TEST`, seeds 1000000-1000099 (100 draws per setting), never read by any "
        "training, validation or choice before this scoring. Ratio = agent / reference per draw, mean and 95% "
        "percentile-bootstrap CI; the heuristic is scored on the same draws; 'agent / heuristic' is the paired "
        "per-draw ratio. Shortfalls are in points (hundredths of the reference's rate).",
        "",
        *markdown_table(
            [
                "agent",
                "setting",
                "reference",
                "ratio (95% CI)",
                "worst",
                "heuristic's ratio (95% CI)",
                "agent / heuristic (95% CI), draws agent >= heuristic",
                "target",
                "verdict",
            ],
            [
                [
                    f"`{row['agent']}`",
                    row["setting"],
                    row["reference"],
                    _ci(row["ratio"]),
                    f"{row['ratio']['worst']:.4f}",
                    f"{row['heuristic']}: {_ci(row['heuristic_ratio'])}",
                    f"{_ci(row['over_heuristic'])}, {row['draws_at_least_heuristic']} of {row['draws']}",
                    _target_text(row),
                    row["verdict"],
                ]
                for row in table
            ],
        ),
        "",
        "Made by `python results/test-range/summarise.py` from these records (`bash results/test-range/run.sh` "
        "ran each command):",
        "",
        *(
            f"- `{source}`: `{r['command']}`, {r['date_utc']}, `{r['machine']['uname']}`, {r['machine']['nproc']} CPUs"
            for source, r in records.items()
        ),
        "",
        f"Summary written {record['date_utc']} on `{record['machine']['uname']}`.",
        "",
    ]
    write_json(HERE / "summary.json", record)
    write_text(HERE / "summary.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
