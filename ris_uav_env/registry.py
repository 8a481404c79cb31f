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


BACKENDS = ("numpy", "jax")
"""The array backends a setting's parts may run on: NumPy (the single and vector envs) and JAX
(``ris_uav_env.functional``, under ``jax.jit`` and ``jax.vmap``)."""


def backends_of(part: Any) -> tuple[str, ...]:
    """The backends ``part`` (a sampler, action model, phase model, objective or observation
    model) runs on: an instance's own ``backends`` attribute (``Objective(..., backends=...)``),
    else what its class declares in its own body; ("numpy",) when it declares nothing.

    A subclass declares again: one that overrides a method of a JAX-ready part may no longer
    trace under ``jax.jit``, so it does not inherit the claim.
    """
    own = getattr(part, "__dict__", {}).get("backends")
    if own is None:
        own = type(part).__dict__.get("backends", ("numpy",))
    return tuple(own)


def require_backend(part: Any, kind: str, backend: str, setting: str) -> None:
    """Raise ``ValueError`` (one line naming the part) unless ``part`` runs on ``backend``."""
    backends = backends_of(part)
    if backend not in backends:
        name = getattr(part, "name", None) or type(part).__name__
        raise ValueError(
            f"{setting}: the {kind} {name!r} ({type(part).__name__}) runs on {', '.join(backends)} only, not on"
            f' {backend}: a part runs there when it declares backends = ("numpy", "{backend}") and computes'
            " over the array namespace of its inputs"
        )


def register_factory(table: dict[str, Any], name: str, factory: Any, kind: str) -> Any:
    """Add ``factory`` to ``table`` under ``name`` (the sampler and observation registries); a
    name taken by another factory raises ``ValueError``."""
    existing = table.get(name)
    if existing is not None and existing is not factory:
        raise ValueError(f"{kind} {name!r} is already registered")
    table[name] = factory
    return factory


def get_factory(table: dict[str, Any], key: Any, kind: str) -> Any:
    """``key`` itself when it is callable (a factory, or a class), else ``table[key]``."""
    return key if callable(key) else lookup(table, key, kind, type)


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
