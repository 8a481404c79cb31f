"""How long each test tier takes, from the per-test durations of one full run of the suite.

``durations.txt`` holds the duration lines (setup, call, teardown of every test) of

    pytest -q -p no:cacheprovider --durations=0 -rA -m ""

and this script sums them by tier, the tiers read from pytest's own selection (``--collect-only -m "not
slow"`` and ``-m slow``): ``tiers.json`` and ``tiers.md`` with the slowest tests of each tier. Collection
and start-up are not in the durations, so a tier's wall time is longer than its sum.

    python results/readme_times/tiers.py --durations results/readme_times/durations.txt --out results/readme_times
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from ris_uav_env.records import (  # noqa: E402  (the checkout, run as a script)
    command_line,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

DURATION = re.compile(r"^([\d.]+)s (setup|call|teardown) +(.+)$", flags=re.MULTILINE)
TIERS = {"fast": "not slow", "slow": "slow"}
SHOWN = 15


def collected(marker: str) -> set[str]:
    """The node ids pytest selects with ``-m marker``."""
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    argv = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-m", marker]
    done = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    return {line for line in done.stdout.splitlines() if "::" in line}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=Path, required=True, help="the duration lines of one full run")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    args = parser.parse_args(argv)
    seconds: dict[str, float] = defaultdict(float)
    for match in DURATION.finditer(args.durations.read_text()):
        seconds[match.group(3)] += float(match.group(1))
    record = provenance(command_line(program=f"python {Path(__file__).relative_to(ROOT)}")) | {"tiers": {}}
    lines = ["# The test tiers: the sum of their tests' durations in one full run", ""]
    for tier, marker in TIERS.items():
        nodes = collected(marker)
        timed = {node: seconds[node] for node in nodes if node in seconds}
        slowest = sorted(timed.items(), key=lambda item: -item[1])[:SHOWN]
        record["tiers"][tier] = {
            "marker": marker,
            "tests": len(nodes),
            "timed": len(timed),
            "sum_s": round(sum(timed.values()), 1),
            "slowest": [{"test": node, "s": round(s, 2)} for node, s in slowest],
        }
        lines += [f"## `pytest -q -m '{marker}'`: {len(nodes)} tests, {sum(timed.values()):.0f} s", ""]
        lines += [*markdown_table(["test", "s"], [[f"`{node}`", f"{s:.1f}"] for node, s in slowest]), ""]
    write_json(args.out / "tiers.json", record)
    head = [*provenance_markdown(record), ""]
    head += [
        f"From `{args.durations.relative_to(ROOT) if args.durations.is_relative_to(ROOT) else args.durations}`;"
        " collection and start-up are not in the sums.",
        "",
    ]
    write_text(args.out / "tiers.md", "\n".join([*lines[:2], *head, *lines[2:]]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
