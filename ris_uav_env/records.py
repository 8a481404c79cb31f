"""Result files, written one way: provenance (command, date, machine), atomic writes, tables.

Every results file of the project records the command that made it, the UTC date and the
machine through ``provenance``, and is written through ``write_text`` / ``write_json``
(a temporary file in the same folder, flushed and fsynced, then renamed over the target),
so an interrupted run never leaves a truncated file in place of a user's result. Files get
the mode an ``open`` would give them (0666 less the umask), not ``mkstemp``'s private 0600.
Commands check their outputs before any work through ``claim_outputs``: a file of an earlier
run is replaced only with ``--overwrite``. Standard library only: the core package may use it.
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


def _umask() -> int:
    """The process's umask, read without changing it where Linux says it (/proc), else by
    setting and restoring it (a moment in which another thread's new file would get mode 0666)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _replace_atomically(path: Path, write: Callable[[Any], None], mode: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp creates 0600 whatever the umask; the result gets what open() would give it.
        os.fchmod(fd, 0o666 & ~_umask())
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


USER_ERRORS = (
    ValueError,
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    RuntimeError,
    ImportError,
)
"""The project's own errors, told as one line: bad input, missing files, refused operations, an
optional extra not installed. Anything else is a bug and keeps its traceback."""


def one_line(exc: BaseException) -> str:
    """The first line of an error's message (its type's name when it has none)."""
    return str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__


def standalone(
    prog: str,
    configure: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], int],
    argv: Sequence[str] | None = None,
    description: str | None = None,
) -> int:
    """``python -m MODULE [ARGS]`` of a command module: its parser and ``run``, without the
    ``ris-uav`` dispatcher (which lives in ``agents.cli``, above every library)."""
    parser = argparse.ArgumentParser(prog=prog, description=description, allow_abbrev=False)
    configure(parser)
    args = parser.parse_args(argv)
    args.command_line = command_line(argv, program=prog)
    try:
        return int(run(args) or 0)
    except USER_ERRORS as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2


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


def add_overwrite_argument(parser: argparse.ArgumentParser) -> None:
    """``--overwrite``: the one way to let a command replace the files of an earlier run."""
    parser.add_argument(
        "--overwrite", action="store_true", help="replace the files of an earlier run at the output paths"
    )


def claim_outputs(paths: Iterable[Path | str], overwrite: bool = False, option: str = "--out") -> list[Path]:
    """Check, before any work, every file a command is about to write: none is a folder, no two
    are the same, none exists unless ``overwrite`` (nothing of an earlier run is written over
    without being asked), and each folder can be written. Nothing is created.

    Raises:
        IsADirectoryError: an output path names a folder.
        ValueError: two outputs are the same file.
        FileExistsError: naming the first used path and how many more, unless ``overwrite``.
        PermissionError: a folder cannot be created or written.
    """
    outputs = [Path(p) for p in paths]
    for path in outputs:
        if path.is_dir():
            raise IsADirectoryError(f"{option} {path}: is a folder; the output needs a file name")
    resolved = [p.resolve() for p in outputs]
    for i, path in enumerate(resolved):
        if path in resolved[:i]:
            raise ValueError(f"{option} {outputs[i]}: two outputs of this run would be the same file")
    used = [p for p in outputs if p.exists() or p.is_symlink()]
    if used and not overwrite:
        more = f" (and {len(used) - 1} more of its outputs)" if len(used) > 1 else ""
        raise FileExistsError(
            f"{option}: {used[0]} exists{more}, from an earlier run; choose a new {option} or pass --overwrite"
        )
    for folder in dict.fromkeys(p.parent for p in outputs):
        # Proved writable, then the folders made for the proof removed: a command that fails
        # later leaves no trace (the writes make them again).
        created = [f for f in (folder, *folder.parents) if not f.exists()]
        try:
            check_writable(folder)
        finally:
            for made in created:
                if made.is_dir() and not any(made.iterdir()):
                    made.rmdir()
    return outputs
