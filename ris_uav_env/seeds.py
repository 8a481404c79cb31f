"""The three disjoint seed ranges of every setting: training, validation, test.

A seed is an ``env.reset(seed=...)`` of any env of the package (``RisUav-v0`` and its
variants, ``RisUavRandom-v0``, ``RisUavMultiUser-v0``) or a draw of ``baselines``' experts;
the same three ranges serve every setting, so a claim about one setting never rests on a
draw that informed a choice in it.

* ``TRAINING``: the draws a learner sees (training env ``i`` of ``--seed S`` is seeded
  ``S + i``; imitation's expert labels).
* ``VALIDATION``: every choice: periodic evaluation during training, early stopping and the
  best checkpoint, the DAgger stage to keep, hyperparameters. It holds 10000-29999: the old
  training-time evaluation draws (10000+) and the old "held-out" draws (20000+), which
  informed stage and run choices, so they are validation draws now, not test draws.
* ``TEST``: scored once, at the end (``ris-uav evaluate``, for every setting).
  No training or selection code reads it: those paths call
  ``check_not_test``, and ``tests/test_seeds.py`` checks that they do.

Standard library only: the core package may use it, and so may ``baselines``.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable

TRAINING = range(0, 10_000)
VALIDATION = range(10_000, 30_000)
TEST = range(1_000_000, 1_010_000)


def _draws(span: range, name: str, count: int, first: int) -> list[int]:
    """Seeds ``span[first] .. span[first + count - 1]``; ``ValueError`` where they leave ``span``."""
    if count < 1:
        raise ValueError(f"{count} {name} draws: expected >= 1")
    if first < 0 or first + count > len(span):
        raise ValueError(
            f"{name} draws {first} .. {first + count - 1}: expected within 0 .. {len(span) - 1} "
            f"(seeds {span.start} .. {span.stop - 1})"
        )
    return list(span[first : first + count])


def check_training_seeds(first: int, count: int) -> None:
    """Raise ``ValueError`` unless the training seeds ``first .. first + count - 1`` lie in ``TRAINING``."""
    if count < 1 or first < TRAINING.start or first + count > TRAINING.stop:
        raise ValueError(
            f"seed {first} with {count} draws: training seeds must lie in [{TRAINING.start}, {TRAINING.stop})"
        )


def validation_seeds(count: int, first: int = 0) -> list[int]:
    """Validation draws ``first .. first + count - 1``: seeds ``10000 + first + j``."""
    return _draws(VALIDATION, "validation", count, first)


def test_seeds(count: int, first: int = 0) -> list[int]:
    """Test draws ``first .. first + count - 1``: seeds ``1000000 + first + j``, scored once at the end."""
    return _draws(TEST, "test", count, first)


SCORED_RANGES = ("test", "validation")
"""What a scoring command (``ris-uav evaluate``) may draw from: the test
range for the final score, the validation range to choose on."""


def scored_seeds(seed_range: str, count: int, first: int = 0) -> list[int]:
    """``test_seeds`` or ``validation_seeds`` by the name ``seed_range`` (one of ``SCORED_RANGES``)."""
    if seed_range not in SCORED_RANGES:
        raise ValueError(f"seed range {seed_range!r}: expected one of {SCORED_RANGES}")
    return (test_seeds if seed_range == "test" else validation_seeds)(count, first)


def check_not_test(seeds: Iterable[int], purpose: str) -> None:
    """Raise ``ValueError`` if any of ``seeds`` is a test seed: ``purpose`` (training, early
    stopping, a stage choice) must never read the test range."""
    read = sorted(int(s) for s in seeds if int(s) in TEST)
    if read:
        raise ValueError(
            f"{purpose} would read the test seeds {read[0]} .. {read[-1]} "
            f"([{TEST.start}, {TEST.stop}) is scored once, at the end); use validation seeds"
        )


test_seeds.__test__ = False  # type: ignore[attr-defined]  # a seed function, not a pytest test where imported


def add_seed_range_argument(parser: argparse.ArgumentParser) -> None:
    """``--seed-range test|validation`` of a scoring command: the final score, or draws to choose on."""
    parser.add_argument(
        "--seed-range",
        choices=SCORED_RANGES,
        default="test",
        help=f"test: the final score (seeds from {TEST.start}); validation: draws to choose on (seeds from "
        f"{VALIDATION.start}) (default: %(default)s)",
    )
