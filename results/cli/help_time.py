"""How long ``ris-uav --help`` takes: the median wall time of several runs, each in a fresh
interpreter, and which heavy modules it loads (none of torch, cvxpy, stable_baselines3: the
top-level help imports no command's module, ``agents.cli.build_parser``).

Run from the repository root::

    python results/cli/help_time.py --runs 9 --out results/cli

It writes ``help_time.json`` and ``help_time.md`` under ``--out`` with the command, the date and
the machine (``platform`` and the CPU model of /proc/cpuinfo). ``tests/test_cli_help.py`` runs
``probe`` (the measured run, without the timing budget: a speed is no test).
"""

from __future__ import annotations

import argparse
import platform
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from ris_uav_env.records import provenance, provenance_markdown, write_json, write_text

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "cvxpy", "stable_baselines3", "jax", "scipy", "matplotlib")
BUDGET_S = 1.5
"""The target of issue 32: ``ris-uav --help`` in under 1.5 s."""

PROBE = f"""
import sys
from agents.cli import main
try:
    main(["--help"])
except SystemExit as exit:
    assert exit.code == 0, exit.code
print("LOADED", ",".join(m for m in {HEAVY!r} if m in sys.modules))
"""


def probe(python: str = sys.executable) -> tuple[float, str, list[str]]:
    """One ``ris-uav --help`` in a fresh interpreter: its wall time (s, process start to exit),
    its help text and the heavy modules it had loaded."""
    start = time.perf_counter()
    done = subprocess.run([python, "-c", PROBE], capture_output=True, text=True, cwd=ROOT, check=True)
    elapsed = time.perf_counter() - start
    text, _, loaded = done.stdout.rpartition("LOADED")
    return elapsed, text, [m for m in loaded.strip().split(",") if m]


def cpu_model() -> str:
    """The CPU model line of /proc/cpuinfo (``platform.processor()`` where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def measure(runs: int, python: str = sys.executable) -> dict[str, Any]:
    """``runs`` probes after one warm-up (the file cache): the median and every time, s."""
    probe(python)
    times = []
    loaded: set[str] = set()
    for _ in range(runs):
        elapsed, _, heavy = probe(python)
        times.append(elapsed)
        loaded.update(heavy)
    return {
        "what": "wall time of `ris-uav --help` (python -c 'agents.cli.main([\"--help\"])'), fresh interpreter each",
        "runs": runs,
        "median_s": statistics.median(times),
        "times_s": times,
        "budget_s": BUDGET_S,
        "heavy_modules_loaded": sorted(loaded),
        "platform": platform.platform(),
        "cpu_model": cpu_model(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9, help="timed runs (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent, help="folder of the record")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs {args.runs}: must be >= 1")
    command = shlex.join(["python", "results/cli/help_time.py", *(sys.argv[1:] if argv is None else argv)])
    record = {**provenance(command), **measure(args.runs)}
    write_json(args.out / "help_time.json", record)
    lines = [
        "# `ris-uav --help`: wall time",
        "",
        *provenance_markdown(record),
        f"CPU: {record['cpu_model']} ({record['platform']})",
        "",
        f"Median of {record['runs']} runs, each in a fresh interpreter: **{record['median_s']:.3f} s** "
        f"(budget {BUDGET_S} s; every run: {', '.join(f'{t:.3f}' for t in record['times_s'])} s).",
        f"Heavy modules loaded: {', '.join(record['heavy_modules_loaded']) or 'none'} (of {', '.join(HEAVY)}).",
        "",
    ]
    write_text(args.out / "help_time.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
