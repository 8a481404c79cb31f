"""Stable-Baselines3 agents for ``RisUav-v0``: training, loading and evaluation.

``load_policy(path)`` returns a ``Policy`` that acts on the raw observations of
``gym.make("RisUav-v0")``; the observation-normalisation statistics travel inside the zip.
"""

from __future__ import annotations

from agents.policy import Policy, load_policy

__all__ = ["Policy", "load_policy"]
