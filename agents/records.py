"""What every result file records: the command that made it, the date and the machine."""

from __future__ import annotations

import os
import platform
import shlex
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any


def command_line() -> str:
    """The running command as a user would type it (``ris-uav ...`` or ``python -m agents....``)."""
    program = Path(sys.argv[0])
    if program.name == "ris-uav":
        return shlex.join(["ris-uav", *sys.argv[1:]])
    if program.parent.name == "agents" and program.suffix == ".py":
        return shlex.join(["python", "-m", f"agents.{program.stem}", *sys.argv[1:]])
    return shlex.join(sys.argv)


def provenance() -> dict[str, Any]:
    """Command, UTC date and machine (``uname -a``, ``nproc``) of the running process."""
    return {
        "command": command_line(),
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {"uname": " ".join(platform.uname()), "nproc": os.cpu_count(), "python": sys.version.split()[0]},
    }
