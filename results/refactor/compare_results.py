"""Regenerate a CI-sized subset of every committed agent and baseline result by its recorded
command, mapped to the generic commands of ``baselines.settings``, and compare field by field.

    python results/refactor/compare_results.py --before d4b0517 --out results/refactor

Every committed record under results/ names the command that made it; many name commands that
are gone (``variants-agent``, ``generalist``, ``variants``, ``variants-figures``,
``imitate-multiuser``, ``python -m baselines.multiuser_report``, ``python -m agents.multiuser_figures``).
``new_command`` maps each to its generic form (``evaluate``, ``compare``, ``figures``,
``imitate`` with ``--env`` and ``--env-kwargs``); the table of every record's mapping is
written with the report. Each result of a shipped policy or of the baselines is then rerun on
its first draws (``SUBSETS``: the same command with fewer draws and outputs under a temporary
folder) and compared with

* the committed record, on the draws both hold (same seeds, same T): values compared, values
  that differ, the largest relative difference;
* the old command run on the same subset in a copy of ``--before`` (``git archive``: the code
  before the generic commands), where that revision draws the same seeds: the refactor itself
  must leave every number bit-identical.

Wall times and provenance are skipped. Records of models that are not committed (``runs/...``)
are rerun with the committed models only (their baselines, the shipped policies) or listed as
not rerun; training records (``train``, ``imitate``) are mapped, not rerun.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tarfile
import tempfile
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
SKIP = ("time", "wall", "stats", "iterations", "date", "command", "machine", "history", "_s", "speedup", "batched")
"""Leaves whose name holds one of these are not compared (times, provenance, solver traces)."""

PREFIXES = {
    "ris-uav": None,
    "python -m agents.cli": None,
    "python -m baselines.multiuser_report": "multiuser-report",
    "python -m agents.multiuser_figures": "multiuser-figures",
    "python -m agents.imitation": "imitate",
    "python -m baselines.variants": "variants",
    "python -m agents.energy_eval": "energy-eval",
    "python -m agents.mobility_eval": "mobility-eval",
    "python -m baselines.energy_scores": "energy-scores",
    "python -m baselines.mobility sweep": "mobility-sweep",
    "python -m baselines.composition": "composition",
    "python -m baselines.energy_figures": "energy-figures",
}
"""How a recorded command starts -> the old subcommand it runs (None: the next word)."""


def _pop(argv: list[str], flag: str, nargs: int = 1) -> list[str] | None:
    """Remove ``flag`` and its values from ``argv``; the values (None where absent)."""
    if flag not in argv:
        return None
    i = argv.index(flag)
    if nargs == -1:  # nargs="+" / "*": values up to the next option
        j = i + 1
        while j < len(argv) and not argv[j].startswith("--"):
            j += 1
    else:
        j = i + 1 + nargs
    values = argv[i + 1 : j]
    del argv[i:j]
    return values


def split_command(command: str) -> tuple[str, list[str]]:
    """A recorded command line -> (old subcommand, its arguments)."""
    words = shlex.split(command)
    for prefix, name in PREFIXES.items():
        head = shlex.split(prefix)
        if words[: len(head)] == head:
            rest = words[len(head) :]
            return (rest[0], rest[1:]) if name is None else (name, rest)
    raise ValueError(f"not a command of the package: {command}")


def new_command(command: str) -> list[str]:
    """The generic ``ris-uav`` command (argv after ``ris-uav``) of a recorded command."""
    old, argv = split_command(command)
    argv = list(argv)
    if old == "variants-agent":
        kwargs = []
        bits, csi, T, out = (
            _pop(argv, "--phase-bits"),
            _pop(argv, "--csi-error"),
            _pop(argv, "--T"),
            _pop(argv, "--out"),
        )
        kwargs += [f"phase_bits={bits[0]}"] if bits else [f"csi_error={csi[0]}"] if csi else []
        kwargs += [f"T={T[0]}"] if T else []
        stem = f"agent-bits{bits[0]}" if bits else f"agent-csi{float(csi[0]):g}" if csi else "evaluation"
        json_path = f"{out[0]}/{stem}.json" if out else None
        return ["evaluate", *argv, "--env", "RisUav-v0", "--env-kwargs", *kwargs, *(["--json", json_path] * bool(out))]
    if old == "generalist":
        for before, after in (("--instances", "--episodes"), ("--first-instance", "--first-draw")):
            argv = [after if word == before else word for word in argv]
        out = _pop(argv, "--out")
        return ["evaluate", *argv, *(["--json", f"{out[0]}/evaluation.json"] if out else [])]
    if old in ("variants", "multiuser-report"):
        env = "RisUav-v0" if old == "variants" else "RisUavMultiUser-v0"
        return ["compare", "--env", env, *argv]
    if old in ("variants-figures", "multiuser-figures"):
        env = "RisUav-v0" if old == "variants-figures" else "RisUavMultiUser-v0"
        return ["figures", "--env", env, *argv]
    if old == "energy-eval":
        out = _pop(argv, "--out")
        kwargs = ["--env", "RisUav-v0", "--env-kwargs", "objective=energy_efficiency"]
        return ["evaluate", *kwargs, *argv, *(["--json", f"{out[0]}.json"] if out else [])]
    if old == "mobility-eval":
        out, draws = _pop(argv, "--out"), _pop(argv, "--draws")
        return [
            "evaluate",
            *argv,
            *(["--episodes", draws[0]] if draws else []),
            *(["--json", f"{out[0]}/agent.json"] * bool(out)),
        ]
    if old == "energy-scores":
        episodes, out, a_max = _pop(argv, "--episodes"), _pop(argv, "--out"), _pop(argv, "--a-max")
        _pop(argv, "--resume", 0)
        kwargs = ["objective=energy_efficiency", *([f"a_max={a_max[0]}"] if a_max else [])]
        return [
            "compare",
            "--env",
            "RisUav-v0",
            "--env-kwargs",
            *kwargs,
            *argv,
            *(["--draws", episodes[0]] if episodes else []),
            *(["--out", str(Path(out[0]).parent)] if out else []),
        ]
    if old == "mobility-sweep":
        (setting,), T = _pop(argv, "--settings", -1) or ["paper"], (_pop(argv, "--T") or ["100"])[0]
        env, length = {"paper": ("RisUav-v0", f"T={T}"), "four-users": ("RisUavMultiUser-v0", f"T={T}"),
                       "random": ("RisUavRandom-v0", f"T_range=({T},{T})")}[setting]  # fmt: skip
        return ["compare", "--env", env, "--env-kwargs", length, "user_speed=1", *argv]
    if old == "energy-figures":
        return ["figures", "--env", "RisUav-v0", "--env-kwargs", "objective=energy_efficiency", *argv]
    if old == "composition":
        env = _pop(argv, "--env") or ["RisUavMultiUser-v0"]
        return ["compare", "--env", env[0], "--env-kwargs", "phase_bits=1", *argv]
    if old == "imitate-multiuser":
        T = _pop(argv, "--T")
        return ["imitate", "--env", "RisUavMultiUser-v0", *argv, *(["--env-kwargs", f"T={T[0]}"] if T else [])]
    if old == "imitate":
        bits = _pop(argv, "--phase-bits")
        return ["imitate", *argv, *(["--env-kwargs", f"phase_bits={bits[0]}"] if bits else [])]
    return [old, *argv]


def old_argv(command: str) -> list[str]:
    """The recorded command as ``python -m agents.cli`` arguments of the old revision (the
    standalone modules' prefix kept as it is)."""
    old, argv = split_command(command)
    if old == "multiuser-report":
        return ["-m", "baselines.multiuser_report", *argv]
    if old == "multiuser-figures":
        return ["-m", "agents.multiuser_figures", *argv]
    if old in ("energy-eval", "mobility-eval"):
        return ["-m", f"agents.{old.replace('-', '_')}", *argv]
    if old == "energy-scores":
        return ["-m", "baselines.energy_scores", *argv]
    if old == "mobility-sweep":
        return ["-m", "baselines.mobility", "sweep", *argv]
    if old == "composition":
        return ["-m", "baselines.composition", *argv]
    if old == "energy-figures":
        return ["-m", "baselines.energy_figures", *argv]
    return ["-m", "agents.cli", old, *argv]


def _set(argv: list[str], flag: str, *values: str) -> list[str]:
    """``argv`` with ``flag`` given ``values`` (replaced where present; none: removed)."""
    argv = list(argv)
    _pop(argv, flag, -1)
    return [*argv, flag, *values] if values else argv


def _models_present(argv: list[str]) -> list[str] | None:
    """``argv`` without the ``--model`` (and its ``--name``) whose file is not committed; None
    when none is left."""
    models, names, rest = [], [], []
    i = 0
    while i < len(argv):
        if argv[i] in ("--model", "--name"):
            (models if argv[i] == "--model" else names).append(argv[i + 1])
            i += 2
        else:
            rest.append(argv[i])
            i += 1
    if not models:
        return list(argv)
    keep = [k for k, m in enumerate(models) if (ROOT / m).is_file()]
    if not keep:
        return None
    out = list(rest)
    for k in keep:
        out += ["--model", models[k]] + (["--name", names[k]] if k < len(names) else [])
    return out


def _draw_flags(first_seed: int) -> list[str]:
    """``--seed-range`` and ``--first-draw`` of the draws from ``first_seed`` (``ris_uav_env.seeds``)."""
    from ris_uav_env.seeds import TEST, VALIDATION

    if first_seed in TEST:
        return ["--seed-range", "test", "--first-draw", str(first_seed - TEST.start)]
    if first_seed in VALIDATION:
        return ["--seed-range", "validation", "--first-draw", str(first_seed - VALIDATION.start)]
    raise ValueError(f"seed {first_seed}: in no scoring range")


# Numbers of a record by draw ------------------------------------------------------------


def _leaves(record: Any, prefix: str = "") -> dict[str, float]:
    """The numeric leaves of ``record`` by dotted name, without times and provenance."""
    out: dict[str, float] = {}
    if isinstance(record, dict):
        for key, value in record.items():
            if not any(word in str(key) for word in SKIP):
                out.update(_leaves(value, f"{prefix}{key}."))
    elif isinstance(record, list):
        for i, value in enumerate(record):
            out.update(_leaves(value, f"{prefix}{i}."))
    elif isinstance(record, (int, float)) and not isinstance(record, bool):
        out[prefix.rstrip(".")] = float(record)
    return out


def _per_seed(doc: dict[str, Any], seeds: list[int], sections: dict[str, Any]) -> dict[tuple[str, int], float]:
    out: dict[tuple[str, int], float] = {}
    for section, per_method in sections.items():
        for name, values in per_method.items():
            for seed, value in zip(seeds, values, strict=False):
                for leaf, number in _leaves(value).items():
                    out[(f"{section}.{name}{'.' + leaf if leaf else ''}", seed)] = number
    return out


def by_draw_rate(doc: dict[str, Any]) -> dict[tuple[str, Any], float]:
    """``evaluate`` records of the "rate" and "variant" families."""
    seeds = doc["seeds"] if len(doc["seeds"]) != 2 or "variant" not in doc else list(range(doc["seeds"][0], 10**7))
    return _per_seed(doc, seeds, {"average_rate": doc["average_rate"], "bound": {"upper_bound": doc["upper_bound"]}})


def by_draw_schedule(doc: dict[str, Any]) -> dict[tuple[str, Any], float]:
    """``evaluate`` records of the "schedule" family."""
    return _per_seed(doc, doc["seeds"], {**doc["per_draw"], "bound": {"upper_bound": doc["upper_bound"]}})


def _keyed(rows: list[dict[str, Any]], key: Callable[[dict[str, Any]], Any], section: str) -> dict[Any, float]:
    out = {}
    for row in rows:
        for leaf, number in _leaves(row).items():
            out[(f"{section}.{leaf}", key(row))] = number
    return out


def by_draw_instances(doc: dict[str, Any]) -> dict[tuple[str, Any], float]:
    """``evaluate`` records of the "instances" family: instances by seed, paper draws by (T, seed)."""
    out = _keyed(doc["instances"], lambda r: r["seed"], "instances")
    out.update(_keyed(doc["paper"], lambda r: (r["T"], r["seed"]), "paper"))
    seeds = [r["seed"] for r in doc["instances"]]
    out.update({("batch_average_rate", s): v for s, v in zip(seeds, doc["batch_average_rate"], strict=True)})
    return out


def by_draw_records(section: str) -> Callable[[dict[str, Any]], dict[tuple[str, Any], float]]:
    """Records with a list of draws keyed by (T, seed[, refresh]): the baselines' reports, fig3."""

    def extract(doc: dict[str, Any]) -> dict[tuple[str, Any], float]:
        out: dict[tuple[str, Any], float] = {}
        for name in section.split(","):
            out.update(_keyed(doc[name], lambda r: (r.get("T"), r["seed"], r.get("refresh")), name))
        return out

    return extract


def whole(section: str) -> Callable[[dict[str, Any]], dict[tuple[str, Any], float]]:
    """Records compared as a whole (a rerun of every draw): the numeric leaves of ``section``."""
    return lambda doc: {(leaf, None): v for leaf, v in _leaves(doc[section]).items()}


def table_rows(text: str) -> dict[tuple[str, Any], float]:
    """A markdown report's table rows (after its provenance), each row one value: its text's hash."""
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| method")]
    return {(" | ".join(row.split(" | ")[:2]), None): float(zlib.crc32(row.encode())) for row in rows}


# What is rerun ----------------------------------------------------------------------------

SUBSETS: list[dict[str, Any]] = [
    # evaluate, "rate": the shipped PPO and SAC of RisUav-v0
    {"record": "results/test-range/paper/evaluation.json", "set": {"--episodes": ["2"]}, "kind": by_draw_rate},
    {"record": "results/agents/evaluation.json", "set": {"--episodes": ["2"]}, "kind": by_draw_rate},
    # evaluate, "variant": the shipped b-bit and CSI policies
    *(
        {"record": f"results/{where}/agent-{stem}.json", "set": {"--episodes": ["2"]}, "kind": by_draw_rate}
        for where in ("test-range/variants", "variants")
        for stem in ("bits1", "bits2", "csi0.1")
    ),
    {"record": "results/variants/bits2-selection/agent-bits2.json", "set": {"--episodes": ["2"]}, "kind": by_draw_rate},
    # evaluate, "schedule": the shipped multi-user policies
    *(
        {"record": f"results/{where}/agents-T{T}.json", "set": {"--episodes": ["2"]}, "kind": by_draw_schedule}
        for where in ("test-range/multiuser", "multiuser")
        for T in (200, 740)
    ),
    {"record": "results/multiuser/stages/T200-stage1.json", "set": {"--episodes": ["2"]}, "kind": by_draw_schedule},
    # evaluate, "instances": the shipped generalist
    *(
        {
            "record": f"results/{where}/evaluation.json",
            "set": {"--instances": ["2"], "--paper-draws": ["1"], "--paper-T": ["60"], "--jobs": ["1"]},
            "kind": by_draw_instances,
        }
        for where in ("test-range/generalist", "generalist", "generalist/confirm")
    ),
    # compare: the baselines' reports
    {
        "record": "results/multiuser/baselines.json",
        "set": {"--draws": ["2"], "--T": ["200"], "--jobs": ["1"]},
        "kind": by_draw_records("draws_records"),
    },
    {
        "record": "results/multiuser/timing-T740/baselines.json",
        "set": {"--draws": ["2"], "--jobs": ["1"]},
        "kind": by_draw_records("draws_records"),
    },
    {
        "record": "results/variants/variants.json",
        "set": {"--draws": ["2"], "--jobs": ["1"], "--bits-T": ["100"], "--eps": ["0.1"]},
        "kind": by_draw_records("bits_draws,csi_draws"),
    },
    {
        "record": "results/variants/slot-refresh/variants.json",
        "set": {"--draws": ["2"], "--jobs": ["1"], "--eps": ["0.1"]},
        "kind": by_draw_records("csi_draws"),
    },
    # figures: every draw of the committed sweeps and evaluations (no solve)
    {"record": "results/variants/variants_agents.json", "set": {}, "kind": whole("summary")},
    {"record": "results/variants/slot-refresh/variants_agents.json", "set": {}, "kind": whole("summary")},
    {"record": "results/multiuser/min_rate_vs_T.md", "set": {}, "kind": table_rows},
    # evaluate, "energy": the shipped EE policy on every draw of its baselines' record (the old
    # command came after the code before the generic commands: its own "before")
    {
        "record": "results/energy/agents_T740_validation.json",
        "set": {},
        "kind": whole("summary"),
        "before": "396084f",
    },
    # compare, "energy" and "moving": the baselines' records of the energy and moving-users
    # settings (their old commands came after the code before the generic commands)
    {
        "record": "results/energy/scores_T120_validation.json",
        "set": {"--episodes": ["2"]},
        "kind": by_draw_records("draws"),
        "before": "0b3d7c7",
    },
    *(
        {
            "record": f"results/mobility/{setting}/sweep.json",
            "set": {"--speeds": ["0", "2"], "--draws": ["2"]},
            "kind": lambda doc: _keyed(doc["rows"], lambda r: (r["method"], r["speed"], r["seed"]), "rows"),
            "before": "0b3d7c7",
        }
        for setting in ("paper", "four-users")
    ),
    # compare, "composition": the multi-user b-bit and CSI reports
    *(
        {
            "record": f"results/multiuser/composition/{where}composition.json",
            "set": {"--draws": ["2"], "--bits": ["1"], "--csi-errors": ["0.1"]},
            "kind": by_draw_records("draws_records"),
            "before": "0b3d7c7",
        }
        for where in ("", "random_layouts/")
    ),
    # figures, "energy": EE against T from the committed score records (no solve)
    {
        "record": "results/energy/ee_vs_T.json",
        "set": {},
        "kind": lambda doc: {(leaf, None): v for leaf, v in _leaves({k: doc[k] for k in doc if k != "meta"}).items()},
        "before": "0b3d7c7",
    },
    # reproduce: the paper's Fig. 3 with the generalist
    {
        "record": "results/fig3.json",
        "set": {"--draws": ["2"], "--T": ["60"], "--jobs": ["1"]},
        "kind": by_draw_records("draws"),
    },
]
"""The reruns: a committed record, the options its command gets for the CI-sized subset, and how
its numbers are keyed by draw."""


def recorded_command(path: Path) -> str:
    """The command a record (JSON, or a markdown report's ``Command:`` line) names."""
    if path.suffix == ".md":
        line = next(line for line in path.read_text().splitlines() if line.startswith("Command: `"))
        return line.split("`")[1]
    doc = json.loads(path.read_text())
    return doc.get("command") or doc.get("meta", {}).get("command") or doc.get("provenance", {}).get("command")


def _outputs(argv: list[str], tmp: Path, record: str) -> list[str]:
    """``argv`` writing under ``tmp`` (no trajectory figure: the numbers are compared)."""
    if "--json" not in argv:
        return _set(argv, "--out", str(tmp))
    argv = _set(argv, "--json", str(tmp / Path(record).name))
    if "--plot" in argv or "--plot-draws" in argv:
        _pop(argv, "--plot")
        argv = _set(argv, "--plot-draws", "0")
    return argv


def _run(python_args: list[str], cwd: Path, log: Path) -> float:
    began = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(cwd), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    with log.open("w") as f:
        done = subprocess.run([PYTHON, *python_args], cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        tail = log.read_text().splitlines()[-3:]
        raise RuntimeError(f"{shlex.join(python_args)} failed ({done.returncode}): {' / '.join(tail)}")
    return time.perf_counter() - began


def _load(path: Path) -> Any:
    return path.read_text() if path.suffix == ".md" else json.loads(path.read_text())


def compare_numbers(a: dict[Any, float], b: dict[Any, float]) -> dict[str, dict[str, Any]]:
    """Per field, over the draws both hold: values compared, values that differ, largest
    relative difference."""
    fields: dict[str, dict[str, Any]] = {}
    for key in sorted(set(a) & set(b), key=str):
        name = ".".join(part for part in key[0].split(".") if not part.isdigit())
        entry = fields.setdefault(name, {"values": 0, "differ": 0, "max_rel_diff": 0.0})
        entry["values"] += 1
        if a[key] != b[key]:
            entry["differ"] += 1
            scale = max(abs(a[key]), abs(b[key]), 1e-300)
            entry["max_rel_diff"] = max(entry["max_rel_diff"], abs(a[key] - b[key]) / scale)
    return fields


def _summary(fields: dict[str, dict[str, Any]]) -> str:
    if not fields:
        return "no common draws"
    values = sum(f["values"] for f in fields.values())
    differ = sum(f["differ"] for f in fields.values())
    worst = max(f["max_rel_diff"] for f in fields.values())
    return f"{values} values, {differ} differ, max rel. {worst:.1e}"


def rerun(entry: dict[str, Any], before: Path | None, tmp: Path) -> dict[str, Any]:
    if before is not None and "before" in entry and not SAME_COMMAND:
        before = extract_before(entry["before"], tmp / f"before-{entry['before']}")
    """One subset: the new command, against the committed record and the old revision."""
    record = ROOT / entry["record"]
    command = recorded_command(record)
    new = new_command(command)
    old_name, old = split_command(command)
    kept = _models_present(new)
    if kept is None:
        return {"record": entry["record"], "command": command, "new": shlex.join(new), "skipped": "no model committed"}
    new = kept
    old = _models_present(old) or old
    for flag, values in entry["set"].items():
        renamed = {"--instances": "--episodes", **({"--episodes": "--draws"} if old_name == "energy-scores" else {})}
        new = _set(new, renamed.get(flag, flag), *values)
        old = _set(old, flag, *values)
    committed = _load(record)
    result: dict[str, Any] = {"record": entry["record"], "command": command}
    # The old revision draws only from the start of a range; records of the old held-out
    # draws (seeds 20000..., validation draws now) are compared with the committed record.
    old_draws = True
    if old_name in ("evaluate", "variants-agent", "generalist") and "--seed-range" not in new:
        flags = _draw_flags(_first_seed(committed))
        for k in range(0, len(flags), 2):
            new = _set(new, flags[k], flags[k + 1])
        old_draws = flags[1] == "test" and _first_seed(committed) == _draw_start(committed)
    new_dir = tmp / "new" / entry["record"].replace("/", "_")
    new_dir.mkdir(parents=True)
    generic = list(new)
    new = _outputs(new, new_dir, entry["record"])
    result["new"] = shlex.join(["ris-uav", *new])
    result["new_s"] = _run(["-m", "agents.cli", *new], ROOT, new_dir / "log.txt")
    ours = entry["kind"](_load(new_dir / Path(entry["record"]).name))
    result["vs_committed"] = compare_numbers(entry["kind"](committed), ours)
    if before is None:
        return result
    old_dir = tmp / "old" / entry["record"].replace("/", "_")
    old_dir.mkdir(parents=True)
    if SAME_COMMAND:
        # The revision runs the same generic command: a refactor of the code below it must leave
        # every number as it was.
        same = _outputs(generic, old_dir, entry["record"])
        result["old"] = shlex.join(same)
        try:
            result["old_s"] = _run(["-m", "agents.cli", *same], before, old_dir / "log.txt")
        except RuntimeError as exc:
            result["vs_before_error"] = str(exc)
            return result
        result["vs_before"] = compare_numbers(entry["kind"](_load(old_dir / Path(record).name)), ours)
        return result
    stem = ["--out", str(old_dir / Path(record).stem)]  # the old energy evaluation's --out is a stem
    old_args = [
        "ris-uav",
        old_name,
        *(
            _set(old, *stem)
            if old_name == "energy-eval"
            else _set(old, "--out", str(old_dir / record.name))
            if old_name == "energy-scores"
            else _outputs(old, old_dir, record)
        ),
    ]
    python_args = old_argv(shlex.join(old_args))
    if not old_draws:
        # The old revision scores from the start of its ranges only: its seed function is
        # shifted to the record's first seed (``SHIFTED``), the command itself runs as it is.
        python_args = ["-c", SHIFTED.format(start=_first_seed(committed) - _offset(old)), *python_args[2:]]
    result["old"] = shlex.join(old_args[1:]) + ("" if old_draws else f" (draws from seed {_first_seed(committed)})")
    try:
        result["old_s"] = _run(python_args, before, old_dir / "log.txt")
    except RuntimeError as exc:
        result["vs_before_error"] = str(exc)
        return result
    found = sorted(old_dir.glob("agent-*.json")) if old_name == "variants-agent" else [old_dir / Path(record).name]
    result["vs_before"] = compare_numbers(entry["kind"](_load(found[0])), ours)
    return result


SAME_COMMAND = False
"""Whether ``--before`` runs the same generic command (``--same-command``) rather than the old one."""

SHIFTED = (
    "import sys; import ris_uav_env.seeds as s; "
    "s._draws = lambda span, name, count, first: list(range({start} + first, {start} + first + count)); "
    "from agents.cli import main; sys.exit(main(sys.argv[1:]))"
)
"""``python -c`` of the old CLI with its scoring draws starting at seed ``start`` (``sys.argv[1:]``:
the subcommand and its arguments)."""


def _offset(argv: list[str]) -> int:
    """The first-draw index an old command asks for itself (``--first-instance`` of ``generalist``)."""
    return int(argv[argv.index("--first-instance") + 1]) if "--first-instance" in argv else 0


def _draw_start(doc: dict[str, Any]) -> int:
    """The seed the old revision's evaluation starts its draws at for this record: the
    start of its range, plus ``--first-instance`` of the old generalist."""
    from ris_uav_env.seeds import TEST

    command = recorded_command_text(doc)
    words = shlex.split(command)
    first = int(words[words.index("--first-instance") + 1]) if "--first-instance" in words else 0
    return TEST.start + first


def recorded_command_text(doc: dict[str, Any]) -> str:
    return doc.get("command") or doc.get("meta", {}).get("command") or ""


def _first_seed(doc: dict[str, Any]) -> int:
    if "instances" in doc:
        return int(doc["instances"][0]["seed"])
    return int(doc["seeds"][0])


def extract_before(revision: str, into: Path) -> Path:
    """The tree of ``revision`` under ``into`` (``git archive``; nothing in the checkout changes)."""
    into.mkdir(parents=True, exist_ok=True)
    if (into / "before").is_dir():
        return into / "before"
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision], capture_output=True, check=True).stdout
    tar_path = into / "before.tar"
    tar_path.write_bytes(archive)
    with tarfile.open(tar_path) as tar:
        tar.extractall(into / "before", filter="data")
    return into / "before"


def mapping_rows() -> list[list[str]]:
    """Every committed record whose command changed: its command, and the generic one."""
    rows = []
    for path in sorted(ROOT.glob("results/**/*.json")) + sorted(ROOT.glob("results/**/*.md")):
        try:
            command = recorded_command(path)
            if not command:
                continue
            new = shlex.join(["ris-uav", *new_command(command)])
        except (ValueError, StopIteration, json.JSONDecodeError, AttributeError):
            continue
        old_name, argv = split_command(command)
        if new_command(command) != [old_name, *argv] or not command.startswith(("ris-uav", "python -m agents.cli")):
            rows.append([str(path.relative_to(ROOT)), f"`{command}`", f"`{new}`"])
    return rows


NOTES = [
    "Where a value differs from the committed record but not from `before`, the record predates the code",
    "before the generic commands, and the rerun shows what that code gives now:",
    "",
    '- learned policies of the "schedule" family (the multi-user agents, 1e-8 to 1e-7 relative): the committed',
    "  evaluations flew 50 or 100 draws in one vector env, the subset 2; float32 matrix products of another",
    "  batch size round the actions in their last bits (`LEARNED_REL` of `tests/test_pinned_results.py`);",
    "- records made before the flight-core refactor (`results/agents`, `results/variants`, `results/generalist`,",
    "  the sweeps; 1e-11 to 1e-8 relative): the same physics in another order of floating-point operations",
    "  (`results/refactor/rollouts.md`);",
    "- `results/variants/agent-bits2.json`, the 2-bit curve of `results/variants/variants_agents.json` and the",
    '  "shipped" row of `results/variants/bits2-selection` scored the earlier `ppo-RisUav-v0-bits2.zip` (PPO',
    "  fine-tuned), which the DAgger clone replaced (`results/variants/bits2-selection/README.md`), and",
    "  `results/multiuser/stages/T200-stage1.json` the T = 200 s clone before its later stages: their policy",
    "  values are another policy's;",
    "- `results/multiuser/baselines.json` and `timing-T740` (BCD-SCA and the heuristic, up to 4e-3 relative) were",
    "  made before later changes to `baselines.multiuser` (users per slot, the refined heuristic): the rerun",
    "  gives today's BCD-SCA, the same with the old command.",
    "",
    "Against `before`, every value is bit-identical (the differ column is 0) unless the table says otherwise.",
]
"""What the differences from the committed records are (written with the tables)."""


def markdown(report: dict[str, Any]) -> str:
    """The report's tables: per record, per field, and the map of recorded commands."""
    import re

    from ris_uav_env.records import markdown_table, provenance_markdown

    def plain(command: str) -> str:
        return re.sub(r"/tmp/tmp[^/\s]+/(new|old)/[^/\s]+", "$TMP", command)

    rows, field_rows = [], []
    for r in report["reruns"]:
        if "skipped" in r:
            rows.append([r["record"], f"`{plain(r['new'])}`", r["skipped"], ""])
            continue
        before_text = _summary(r["vs_before"]) if "vs_before" in r else r.get("vs_before_error", "not run")
        if r.get("before", report["before"]) != report["before"]:
            before_text += f" (before = {r['before']})"
        rows.append([r["record"], f"`{plain(r['new'])}`", _summary(r["vs_committed"]), before_text])
        for field, e in r["vs_committed"].items():
            b = r.get("vs_before", {}).get(field)
            field_rows.append(
                [
                    r["record"],
                    field,
                    e["values"],
                    e["differ"],
                    f"{e['max_rel_diff']:.1e}",
                    "" if b is None else f"{b['values']} / {b['differ']} / {b['max_rel_diff']:.1e}",
                ]
            )
    parts = [f"`{p['command']}` ({p['date_utc']})" for p in report.get("parts", [])]
    lines = [
        "# Committed results: the generic commands against the records and the code before them",
        "",
        *provenance_markdown(report),
        "",
        *(["The reruns of " + " and ".join(parts) + ", run side by side and joined here.", ""] if parts else []),
        *(
            [
                "Records rerun later and put in the table in place of their earlier rows: "
                + "; ".join(f"`{a['command']}` ({a['date_utc']})" for a in report["appended"])
                + ".",
                "",
            ]
            if report.get("appended")
            else []
        ),
        "Each committed record's command, mapped to the generic commands (`new_command`), rerun on a CI-sized",
        "subset of its draws (the first ones: `SUBSETS`; `$TMP`: a temporary folder), and compared on the draws",
        f"both hold with the committed record and with the old command run on the same subset at {report['before']}",
        "(`before`, a `git archive` of the code before the generic commands). Values: numbers compared (wall",
        "times and provenance skipped); differ: how many are not bit-identical.",
        "",
        *markdown_table(["record", "rerun (CI-sized)", "against the committed record", "against before"], rows),
        "",
        *NOTES,
        "",
        "## Per field",
        "",
        *markdown_table(
            ["record", "field", "values", "differ", "max relative difference", "before: values / differ / max"],
            field_rows,
        ),
        "",
        "## Recorded commands and their generic form",
        "",
        *markdown_table(["record", "recorded command", "generic command"], report["mapping"]),
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=None, help="revision whose old commands rerun the subsets (none: skip)")
    parser.add_argument("--only", nargs="*", default=None, help="records to rerun (default: every SUBSETS entry)")
    parser.add_argument(
        "--rewrite", action="store_true", help="only rewrite OUT/compare_results.md from OUT/compare_results.json"
    )
    parser.add_argument(
        "--append", action="store_true", help="rerun --only into OUT/compare_results.json, replacing those records"
    )
    parser.add_argument(
        "--merge", type=Path, nargs="+", default=None, help="join the records of runs on parts of SUBSETS into OUT"
    )
    parser.add_argument(
        "--same-command",
        action="store_true",
        help="--before runs the same generic command as the new code (a refactor below the commands)",
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    global SAME_COMMAND
    SAME_COMMAND = args.same_command
    sys.path.insert(0, str(ROOT))
    from ris_uav_env.records import provenance, write_json, write_text

    if args.merge:
        if args.out is None:
            parser.error("--merge needs --out")
        parts = [json.loads(p.read_text()) for p in args.merge]
        order = [e["record"] for e in SUBSETS]
        reruns = sorted((r for part in parts for r in part["reruns"]), key=lambda r: order.index(r["record"]))
        header = {k: parts[0][k] for k in ("before",)}
        merged = {**provenance(), **header, "parts": [{k: part[k] for k in ("command", "date_utc")} for part in parts]}
        merged.update(reruns=reruns, mapping=mapping_rows())
        write_json(args.out / "compare_results.json", merged)
        write_text(args.out / "compare_results.md", markdown(merged))
        return 0
    if args.rewrite:
        if args.out is None:
            parser.error("--rewrite needs --out")
        report = json.loads((args.out / "compare_results.json").read_text())
        report["mapping"] = report.get("mapping") or mapping_rows()
        write_text(args.out / "compare_results.md", markdown(report))
        return 0
    report: dict[str, Any] = {**provenance(), "before": args.before, "reruns": []}
    if args.append:
        if args.out is None or args.only is None:
            parser.error("--append needs --out and --only")
        earlier = json.loads((args.out / "compare_results.json").read_text())
        earlier["reruns"] = [r for r in earlier["reruns"] if r["record"] not in args.only]
        earlier.setdefault("appended", []).append({k: report[k] for k in ("command", "date_utc", "machine")})
        report = {**earlier, "reruns": earlier["reruns"]}
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        before = extract_before(args.before, tmp) if args.before else None
        for entry in SUBSETS:
            if args.only is not None and entry["record"] not in args.only:
                continue
            print(f"{entry['record']} ...", flush=True)
            try:
                result = rerun(entry, before, tmp)
            except RuntimeError as exc:  # a failed rerun is a row of the table, not the end of the others
                result = {"record": entry["record"], "new": "", "skipped": f"failed: {exc}"}
            result["before"] = args.before if SAME_COMMAND else entry.get("before", args.before)
            report["reruns"].append(result)
            if args.out is not None:  # every record as it is done: a long run keeps what it did
                write_json(args.out / "compare_results.json", {**report, "mapping": []})
            against = _summary(result["vs_before"]) if "vs_before" in result else result.get("vs_before_error")
            print(f"  committed: {_summary(result.get('vs_committed', {}))}; before: {against}", flush=True)
    order = [e["record"] for e in SUBSETS]
    report["reruns"].sort(key=lambda r: order.index(r["record"]) if r["record"] in order else len(order))
    report["mapping"] = mapping_rows()
    text = markdown(report)
    print(text)
    if args.out is not None:
        write_json(args.out / "compare_results.json", report)
        write_text(args.out / "compare_results.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
