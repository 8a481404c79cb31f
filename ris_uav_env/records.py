"""Result files, written one way: provenance (command, date, machine), atomic writes, tables.

Every results file of the project records the command that made it, the UTC date and the
machine through ``provenance``, and is written through ``write_text`` / ``write_json``
(a temporary file in the same folder, flushed and fsynced, then renamed over the target),
so an interrupted run never leaves a truncated file in place of a user's result.
Standard library only: the core package may use it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any


def command_line(argv: Sequence[str] | None = None, program: str | None = None) -> str:
    """The running command as a user would type it: ``ris-uav ...``, or ``python -m MODULE ...``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if program is not None:
        return shlex.join([*shlex.split(program), *args])
    script = Path(sys.argv[0])
    if script.name == "ris-uav":
        return shlex.join(["ris-uav", *args])
    if script.suffix == ".py" and script.parent.name in ("ris_uav_env", "baselines", "agents"):
        return shlex.join(["python", "-m", f"{script.parent.name}.{script.stem}", *args])
    return shlex.join([sys.argv[0], *args])


def machine() -> dict[str, Any]:
    """``uname -a``, the core count and the versions of Python and the main libraries."""
    versions = {"python": platform.python_version()}
    for module in ("numpy", "gymnasium", "cvxpy", "clarabel", "stable_baselines3", "torch", "ray"):
        loaded = sys.modules.get(module)
        if loaded is not None:
            versions[module] = str(getattr(loaded, "__version__", "?"))
    return {"uname": " ".join(platform.uname()), "nproc": os.cpu_count(), "versions": versions}


def provenance(command: str | None = None) -> dict[str, Any]:
    """Command, UTC date and machine of the running process, the header of every record."""
    return {
        "command": command if command is not None else command_line(),
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": machine(),
    }


def provenance_markdown(record: dict[str, Any]) -> list[str]:
    """The provenance of ``record`` as markdown lines."""
    m = record["machine"]
    return [
        f"Command: `{record['command']}`  ",
        f"Date (UTC): {record['date_utc']}  ",
        f"Machine: `{m['uname']}`, {m['nproc']} CPUs, Python {m['versions'].get('python', '?')}",
    ]


def _replace_atomically(path: Path, write: Callable[[Any], None], mode: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path | str, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    _replace_atomically(Path(path), lambda f: f.write(text), "w")


def write_bytes(path: Path | str, data: bytes) -> None:
    """``write_text`` for bytes."""
    _replace_atomically(Path(path), lambda f: f.write(data), "wb")


def write_json(path: Path | str, record: Any, indent: int = 1) -> None:
    """``record`` as JSON (NumPy values as numbers, other objects as their text), atomically."""
    write_text(path, json.dumps(record, indent=indent, default=_plain) + "\n")


def save_figure(fig: Any, path: Path | str, **kwargs: Any) -> None:
    """``fig.savefig`` atomically (Matplotlib writes to the open temporary file)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    _replace_atomically(path, lambda f: fig.savefig(f, **kwargs), "wb")


def _plain(value: Any) -> Any:
    """NumPy values as lists or numbers; anything else JSON lacks (paths, classes) as text."""
    return value.tolist() if hasattr(value, "tolist") else str(value)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """A markdown table as lines: the header row, the rule, one line per row."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return lines


def standalone(
    prog: str,
    configure: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], int],
    argv: Sequence[str] | None = None,
    description: str | None = None,
) -> int:
    """``python -m MODULE [ARGS]`` of a command module: its parser and ``run``, without the
    ``ris-uav`` dispatcher (which lives in ``agents.cli``, above every library)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    configure(parser)
    args = parser.parse_args(argv)
    args.command_line = command_line(argv, program=prog)
    return int(run(args) or 0)


def fresh_run_dir(command: str, root: Path | str = "runs") -> Path:
    """``runs/<command>-<UTC timestamp>/``, a folder no earlier run wrote: where a command
    writes unless ``--out`` names a place (committed results are regenerated by naming
    ``results/...`` explicitly)."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{command}-{stamp}"
    suffix = 1
    while path.exists():
        suffix += 1
        path = Path(root) / f"{command}-{stamp}-{suffix}"
    return path


def check_writable(folder: Path | str) -> Path:
    """Create ``folder`` if needed and prove a file can be written in it, before any work.

    Raises:
        PermissionError: naming the folder, when it cannot be created or written.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise PermissionError(f"cannot write to {folder}: {exc.strerror or exc}") from exc
    return folder
