"""``ris-uav variants-figures``: the realistic-RIS figures of ``ris-uav variants`` with trained
policies added, on the very draws of that sweep.

Reads the sweep's record (``results/variants/variants.json``: every baseline's R-bar per draw)
and flies each ``--model`` on the same draws (sub-env i of ``RisUavVectorEnv`` replays
``reset(seed=s_i)``, the draw the sweep scored: the channel, then the CSI error) at the sweep's
T = 740 s levels: a policy trained on the continuous env (no ``phase_bits``/``csi_error`` in its
env arguments) at every b and every eps, a policy fine-tuned on a variant at that variant only.
Only the T of ``--T`` (default 740 s, where the shipped policies are trained) gets the
policies; the sweep's other T (100 s) keeps its baselines only. Writes
``bits_agents.png``, ``csi_agents.png`` and ``variants_agents.md``/``.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

T_AGENT = 740.0
"""s: the shipped policies are trained at T = 740 s."""
COLOURS = (("tab:cyan", "-", "*"), ("tab:orange", "--", "v"), ("tab:olive", "-.", "P"), ("tab:brown", ":", "X"))
"""Colours, lines and markers of the policies: none of the baselines' (``baselines.variants._figures``)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sweep", type=Path, required=True, help="variants.json of `ris-uav variants`")
    parser.add_argument("--model", type=Path, action="append", required=True, help="a policy zip (repeatable)")
    parser.add_argument("--name", action="append", required=True, help="the figure name of each --model, in order")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--T", type=float, default=T_AGENT, help="flight time the policies fly, s; a T of the sweep (default: 740)"
    )
    add_overwrite_argument(parser)


def levels_of(policy: Any, bits: list[str], eps: list[str]) -> tuple[list[str], list[str]]:
    """The b levels ("continuous" included) and eps levels ``policy`` is flown at."""
    kwargs = policy.metadata.get("env_kwargs", {})
    if "phase_bits" in kwargs:
        return [str(kwargs["phase_bits"])], []
    if "csi_error" in kwargs:
        return [], [f"{float(kwargs['csi_error']):g}"]
    return bits, eps


def run(args: argparse.Namespace) -> int:
    from agents.evaluate import fly_batched
    from agents.policy import load_policy
    from baselines.variants import CONTINUOUS, _figures, read_sweep, summarise
    from ris_uav_env.scenario import Scenario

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
        if policy.metadata.get("env_id") != "RisUav-v0":
            raise ValueError(f"{path}: a policy for {policy.metadata.get('env_id')}; this figure flies RisUav-v0")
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


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.variants_figures``: the same as ``ris-uav variants-figures``."""
    from agents.cli import run_standalone

    return run_standalone("variants-figures", argv)


if __name__ == "__main__":
    sys.exit(main())
