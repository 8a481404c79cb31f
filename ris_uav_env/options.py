"""The options every command shares, parsed one way: ``--env-kwargs`` (and ``--params``), a JSON
object or ``KEY=VALUE`` items, and the check of a count. Standard library only: the core may use it."""

from __future__ import annotations

import argparse
import ast
import json
from collections.abc import Iterable
from typing import Any


def parse_env_kwargs(items: str | Iterable[str] | None, option: str = "--env-kwargs") -> dict[str, Any]:
    """``--env-kwargs`` (or ``--params``): a JSON object (``'{"phase_bits": 1}'``) or ``KEY=VALUE``
    items (``["T=200", "phase_bits=1"]``; a value that is not a Python literal stays a string).

    Raises:
        ValueError: one line naming ``option`` and the item that is neither.
    """
    words = [items] if isinstance(items, str) else list(items or [])
    if len(words) == 1 and words[0].lstrip().startswith("{"):
        try:
            value = json.loads(words[0])
        except json.JSONDecodeError as exc:
            raise ValueError(f"{option} {words[0]!r}: not a JSON object ({exc.msg})") from None
        if not isinstance(value, dict):
            raise ValueError(f"{option} {words[0]!r}: not a JSON object")
        return value
    kwargs: dict[str, Any] = {}
    for item in words:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"{option} {item!r}: expected KEY=VALUE or one JSON object")
        try:
            kwargs[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key] = value
    return kwargs


def add_env_kwargs_argument(parser: argparse.ArgumentParser, help: str, default: Any = ()) -> None:
    """``--env-kwargs KEY=VALUE ... | JSON``: the one declaration of the option that ``parse_env_kwargs``
    reads, for every command (``help`` says what the command does with them)."""
    parser.add_argument(
        "--env-kwargs", nargs="*", default=None if default is None else list(default), metavar="KEY=VALUE", help=help
    )


def check_count(value: int, option: str, least: int = 1) -> int:
    """``value`` when it is at least ``least``; else ``ValueError``: ``"{option} {value}: must be >= {least}"``."""
    if value < least:
        raise ValueError(f"{option} {value}: must be >= {least}")
    return value


def positive_int(text: str) -> int:
    """An argparse ``type`` of a count >= 1, so that the parser names the option in its error
    (``argument --episodes: -3: must be >= 1``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: must be >= 1")
    return value
