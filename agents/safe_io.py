"""Bounded readers for the files a user points at: zip members, JSON and ``.npz`` arrays.

Every reader checks a size before it reads, so no file can drive the process out of memory:
a zip member's declared size against ``MAX_MEMBER_BYTES`` (and its actual bytes, read at most
one past the cap, in case the header lies), the members of a zip nested in a member (a torch
``.pth`` is one), and the nesting depth of JSON against ``MAX_JSON_DEPTH`` (Python's parser
recurses, and a deeply nested document ends in ``RecursionError``). A refusal is a
``ValueError`` of one line naming the file and the member. Nothing here unpickles.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

MAX_MEMBER_BYTES = 256 * 2**20
"""The most bytes one member of a model or checkpoint zip may hold once inflated (256 MiB): a
trained policy's weights are kilobytes, a SAC replay buffer of a million transitions tens of MB."""
MAX_ARCHIVE_BYTES = 4 * MAX_MEMBER_BYTES
"""The most bytes all members of one zip may hold together once inflated."""
MAX_JSON_DEPTH = 64
"""The deepest nesting of lists and objects a JSON file may have; the project's own are under 10 deep."""

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def _check_sizes(path: str | Path, archive: zipfile.ZipFile, outer: str = "") -> None:
    """Every member's declared size within ``MAX_MEMBER_BYTES``, all within ``MAX_ARCHIVE_BYTES``;
    ``outer`` names the member of ``path`` that ``archive`` is, when it is nested."""
    total = 0
    for info in archive.infolist():
        if info.file_size > MAX_MEMBER_BYTES:
            raise ValueError(
                f"{path}: {outer}{info.filename} inflates to {info.file_size} bytes, over the cap of "
                f"{MAX_MEMBER_BYTES} (agents.safe_io.MAX_MEMBER_BYTES): refused"
            )
        total += info.file_size
    if total > MAX_ARCHIVE_BYTES:
        raise ValueError(
            f"{path}: {outer or 'the members'} inflate to {total} bytes together, over the cap of "
            f"{MAX_ARCHIVE_BYTES} (agents.safe_io.MAX_ARCHIVE_BYTES): refused"
        )


def zip_member(path: str | Path, name: str) -> bytes:
    """The bytes of member ``name`` of the zip at ``path``, its size checked before it is read.

    Raises:
        ValueError: naming ``path`` and ``name``, when the member is absent, corrupt, or over the cap.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            _check_sizes(path, archive)
            if name not in archive.namelist():
                raise ValueError(f"{path}: no {name} inside: not a model zip of ris-uav train")
            with archive.open(name) as member:
                raw = member.read(MAX_MEMBER_BYTES + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError) as exc:
        raise ValueError(f"{path}: {name} unreadable ({type(exc).__name__}: {exc})") from exc
    if len(raw) > MAX_MEMBER_BYTES:
        raise ValueError(f"{path}: {name} inflates past the cap of {MAX_MEMBER_BYTES} bytes: refused")
    return raw


def check_nested_zip(path: str | Path, name: str, raw: bytes) -> None:
    """Member ``name`` of ``path`` is a zip (a torch ``.pth``) whose own members are within the caps.

    Raises:
        ValueError: naming ``path`` and ``name``, when it is no zip or a member is over a cap.
    """
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as inner:
            _check_sizes(path, inner, f"{name}/")
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: {name} is not a weights-only torch file, refused (not torch's zip format)") from exc


def json_depth(raw: bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` in the JSON text ``raw`` (brackets inside strings not counted)."""
    text = np.frombuffer(_STRING.sub(b'""', raw), dtype=np.uint8)
    steps = (text == ord("[")).astype(np.int64) + (text == ord("{")) - (text == ord("]")) - (text == ord("}"))
    return int(np.cumsum(steps).max(initial=0))


def loads_json(raw: bytes | str, where: str) -> Any:
    """``json.loads(raw)`` once its nesting is within ``MAX_JSON_DEPTH``.

    Raises:
        ValueError: naming ``where``, when ``raw`` is not JSON or nests deeper.
    """
    data = raw.encode() if isinstance(raw, str) else raw
    if len(data) > MAX_MEMBER_BYTES:
        raise ValueError(f"{where}: {len(data)} bytes of JSON, over the cap of {MAX_MEMBER_BYTES}: refused")
    depth = json_depth(data)
    if depth > MAX_JSON_DEPTH:
        raise ValueError(f"{where}: JSON nested {depth} deep, deeper than {MAX_JSON_DEPTH}: refused")
    try:
        return json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where} is not JSON ({exc})") from exc


def read_json(path: str | Path) -> Any:
    """The JSON file at ``path``, its size and depth bounded (``loads_json``).

    Raises:
        ValueError: naming ``path``, when it is too large, too deep or not JSON.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_MEMBER_BYTES:
            raise ValueError(f"{path}: {size} bytes, over the cap of {MAX_MEMBER_BYTES} for a JSON file: refused")
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: unreadable ({exc.strerror or exc})") from exc
    return loads_json(raw, str(path))


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` at ``path``, read with ``allow_pickle=False`` once every member is within the caps.

    Raises:
        ValueError: naming ``path``, when it is no ``.npz``, a member is over a cap, or holds objects.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            _check_sizes(path, archive)
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise ValueError(f"{path}: not an .npz of arrays ({type(exc).__name__}: {exc})") from exc
    except ValueError as exc:  # numpy's refusal of an object array (a pickle) among them
        raise ValueError(f"{path}: not an .npz of plain arrays, refused ({exc})") from exc
