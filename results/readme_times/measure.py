"""The times the README quotes, measured: each command in a fresh process, wall time from start to exit.

The README's main command (its first bash block, after the install), ``ris-uav reproduce --quick`` and the
README's test command (``pytest -q``, the fast tier), run from the checkout's root, with the load average
before and after each (the machine is shared; a loaded machine is slower). Writes ``times.json`` and
``times.md`` under ``--out``, with the command, the date and the machine. The ``ris-uav`` commands run as
``python -m agents.cli`` of this interpreter, writing to a temporary folder.

    python results/readme_times/measure.py --out results/readme_times
    python results/readme_times/measure.py --only fast-tier --out results/readme_times
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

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

README = ROOT / "README.md"


def readme_commands() -> dict[str, str]:
    """The commands the README quotes a time for, as it writes them."""
    bash = re.findall(r"^```bash\n(.*?)^```$", README.read_text(), flags=re.DOTALL | re.MULTILINE)
    return {
        "evaluate": bash[0].strip().rpartition(" && ")[2],
        "reproduce-quick": "ris-uav reproduce --quick",
        "fast-tier": bash[1].strip().rpartition(" && ")[2],
    }


def _argv(command: str, out: Path) -> list[str]:
    """``command`` as this interpreter runs it: ``ris-uav X`` is ``python -m agents.cli X``, writing under ``out``
    (``evaluate`` names its JSON record, the other commands their folder)."""
    words = shlex.split(command)
    if words[0] == "ris-uav":
        where = ["--json", str(out / "evaluation.json")] if words[1] == "evaluate" else ["--out", str(out)]
        return [sys.executable, "-m", "agents.cli", *words[1:], *where]
    if words[0] == "pytest":
        return [sys.executable, "-m", "pytest", *words[1:], "-p", "no:cacheprovider"]
    raise ValueError(f"no way to run {command!r}")


def measure(name: str, command: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        argv = _argv(command, Path(tmp) / "out")
        env = os.environ | {"PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
        load_before = os.getloadavg()
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
        wall_s = time.perf_counter() - start
        load_after = os.getloadavg()
    if done.returncode != 0:
        raise SystemExit(f"{command} exited {done.returncode}:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return {
        "name": name,
        "command": command,
        "wall_s": round(wall_s, 1),
        "load_average_1min_before_after": [round(load_before[0], 2), round(load_after[0], 2)],
        "niceness": os.nice(0),
        "last_line": done.stdout.strip().splitlines()[-1] if done.stdout.strip() else "",
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--only", nargs="+", choices=list(readme_commands()), help="measure these (default: all)")
    args = parser.parse_args(argv)
    commands = readme_commands()
    path = args.out / "times.json"
    # Each row is the latest measurement of its command; --only keeps the other rows as they were.
    rows = {r["name"]: r for r in json.loads(path.read_text())["rows"]} if path.exists() else {}
    for name in args.only or list(commands):
        rows[name] = measure(name, commands[name]) | {"date_utc": provenance()["date_utc"]}
        print(f"{name}: {rows[name]['wall_s']} s ({commands[name]})", flush=True)
    record = provenance(command_line(program=f"python {Path(__file__).relative_to(ROOT)}"))
    record["rows"] = [rows[n] for n in commands if n in rows]
    write_json(path, record)
    table = markdown_table(
        ["what", "command", "wall time (s)", "1-min load average before / after", "date (UTC)"],
        [
            [
                r["name"],
                f"`{r['command']}`",
                f"{r['wall_s']:.1f}",
                "{} / {}".format(*r["load_average_1min_before_after"]),
                r["date_utc"],
            ]
            for r in record["rows"]
        ],
    )
    lines = ["# The times the README quotes", "", *provenance_markdown(record), "", *table, ""]
    lines += [
        f"Each command in a fresh process from the checkout's root, wall time from start to exit, on {os.cpu_count()}"
        " CPUs shared with other jobs (the load average is the number of runnable processes; above the CPU count"
        " the machine is loaded and the times are longer than on an idle one).",
        "",
    ]
    write_text(args.out / "times.md", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
