"""Name -> object tables (phase models, variants) with one lookup and one error message."""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def lookup(table: dict[str, T], key: Any, kind: str, cls: type[T]) -> T:
    """``key`` itself when it is a ``cls``, else ``table[key]``.

    Raises:
        ValueError: ``"{kind} = {key!r}: expected one of ..."`` when ``key`` is not registered.
    """
    if isinstance(key, cls):
        return key
    found = table.get(key) if isinstance(key, str) else None
    if found is None:
        raise ValueError(f"{kind} = {key!r}: expected one of {', '.join(table)}")
    return found
