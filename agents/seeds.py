"""The seed ranges of the agents, kept disjoint so no evaluation reuses a training channel.

Training env ``i`` of a run with ``--seed S`` is seeded ``S + i`` and then draws a new
channel at every reset from that stream. The periodic evaluation during training resets
with ``EVAL_SEED_START + j``; ``ris-uav evaluate`` with ``TEST_SEED_START + j``.
"""

from __future__ import annotations

TRAIN_SEED_LIMIT = 10_000
EVAL_SEED_START = 10_000
TEST_SEED_START = 20_000
MAX_EPISODES = 10_000


def check_train_seed(seed: int, n_envs: int) -> None:
    """Raise ``ValueError`` unless the training seeds ``seed .. seed + n_envs - 1`` are disjoint
    from the evaluation seeds."""
    if seed < 0 or seed + n_envs > TRAIN_SEED_LIMIT:
        raise ValueError(f"--seed {seed} with {n_envs} envs: training seeds must lie in [0, {TRAIN_SEED_LIMIT})")


def check_episodes(episodes: int) -> None:
    """Raise ``ValueError`` unless ``episodes`` seeds fit in their range."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise ValueError(f"episodes = {episodes}: expected 1 .. {MAX_EPISODES}")


def eval_seeds(episodes: int) -> list[int]:
    """Seeds of the periodic evaluation during training."""
    check_episodes(episodes)
    return [EVAL_SEED_START + j for j in range(episodes)]


def held_out_seeds(episodes: int, first: int = 0) -> list[int]:
    """Seeds of the held-out draws of ``ris-uav evaluate``: draws ``first .. first + episodes - 1``."""
    check_episodes(episodes)
    if first < 0 or first + episodes > MAX_EPISODES:
        raise ValueError(f"held-out draws {first} .. {first + episodes - 1}: expected within 0 .. {MAX_EPISODES - 1}")
    return [TEST_SEED_START + first + j for j in range(episodes)]
