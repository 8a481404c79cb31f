"""Name -> object tables (phase models, variants) with one lookup and one error message, and
the check of the keys of a mapping of named options."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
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
        raise ValueError(f"{kind} = {key!r}: expected one of {', '.join(table)}{did_you_mean(key, table)}")
    return found


def unknown_keys(mapping: Iterable[Any], known: Iterable[str], what: str) -> list[str]:
    """The keys of ``mapping`` that are not ``known``, sorted.

    Raises:
        ValueError: ``"{what}: key ... is not a string"`` for a key of another type (sorting
            and joining mixed keys would fail with a TypeError that names nothing).
    """
    known = tuple(known)
    for key in mapping:
        if not isinstance(key, str):
            raise ValueError(
                f"{what}: key {key!r} ({type(key).__name__}) is not a string; expected one of {', '.join(known)}"
            )
    return sorted(set(mapping) - set(known))


def did_you_mean(key: Any, known: Iterable[str]) -> str:
    """``" (did you mean 'X'?)"`` for the closest of ``known`` to ``key`` (``difflib``), else ``""``."""
    close = difflib.get_close_matches(str(key), [str(k) for k in known], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
