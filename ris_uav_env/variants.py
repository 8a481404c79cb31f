"""Variants (settings): five parts, each from its registry, in one place.

A setting is an instance sampler (``instances.py``; users in ``multiuser.py``), an action
model (``actions.ACTION_MODELS``), a phase model (``phases.PHASE_MODELS`` and
``phases.make_phase_model``), an objective (``objectives.OBJECTIVES``) and an observation
model (``observation.py``). The single env (``env.RisUavEnv``) and the vector env
(``vector.RisUavVectorEnv``) are shells over a ``Variant`` for every registered id;
nothing else distinguishes ``RisUav-v0`` from ``RisUavRandom-v0`` or ``RisUavMultiUser-v0``.
Env keyword arguments swap a part: the phase arguments (``phase_bits=1``, ``csi_error=0.1``)
the phase model, ``objective="sum"`` the objective.
``register_variant`` adds one to ``VARIANTS`` and registers its Gymnasium id with both entry
points, so ``gym.make``, the native ``gym.make_vec``, ``baselines.compare`` and the bench work
on it at once::

    register_variant(Variant("toy", sampler=MySampler, observation=MyObservation), env_id="Toy-v0")
    env = gym.make("Toy-v0", my_sampler_argument=3)

Keyword arguments of an env are routed by name: those of the variant's ``sampler`` factory
go to it, the rest must be ``Scenario`` fields that the sampler does not set in every flight
itself (``InstanceSampler.set_per_flight``); anything else raises ``ValueError`` naming it.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from gymnasium.envs.registration import register, registry

import ris_uav_env.multiuser  # noqa: F401  (registers the "users" and "random-users" parts)
from ris_uav_env.actions import ActionModel, get_action_model
from ris_uav_env.channel import Channel, draw_channel
from ris_uav_env.instances import InstanceSampler, SamplerFactory, get_sampler
from ris_uav_env.objectives import Objective, get_objective
from ris_uav_env.observation import ObservationFactory, ObservationModel, get_observation
from ris_uav_env.phases import PHASE_ARGUMENTS, PhaseModel, make_phase_model
from ris_uav_env.registry import lookup, unknown_keys
from ris_uav_env.scenario import Scenario, field_names, make_scenario


class Parts(NamedTuple):
    """The five parts of one env, built by ``Variant.build``."""

    sampler: InstanceSampler
    action: ActionModel
    phase: PhaseModel
    objective: Objective
    observation: ObservationModel


@dataclass(frozen=True)
class Variant:
    """One research setting of the environment: a sampler, an action model, a phase model,
    an objective and an observation.

    Attributes:
        name: the key in ``VARIANTS``.
        sampler: a name in ``instances.SAMPLERS`` (``"paper"``, ``"random"``, ``"users"``,
            ``"random-users"``), or a factory ``sampler(base, **kwargs) -> InstanceSampler``; its
            keyword arguments are the variant's own env arguments (e.g. ``T_range``).
        observation: a name in ``observation.OBSERVATIONS`` (``"paper"``, ``"instance"``,
            ``"users"``, ``"random-users"``), or a factory ``observation(sampler) -> ObservationModel``.
        phase_mode: the phase model used when the env is not given one.
        action: the action model (a name in ``actions.ACTION_MODELS``, or one).
        objective: the objective used when the env is not given one (a name in
            ``objectives.OBJECTIVES``, or one).
    """

    name: str
    sampler: str | SamplerFactory
    observation: str | ObservationFactory
    phase_mode: str | PhaseModel = "optimal"
    action: str | ActionModel = "move"
    objective: str | Objective = "rate"

    def argument_names(self) -> tuple[str, ...]:
        """The keyword arguments of ``sampler`` after the base scenario."""
        parameters = list(inspect.signature(get_sampler(self.sampler)).parameters.values())[1:]
        return tuple(p.name for p in parameters if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))

    def build(
        self,
        scenario: Scenario | None,
        kwargs: Mapping[str, Any],
        phase_mode: str | PhaseModel | None = None,
        objective: str | Objective | None = None,
    ) -> Parts:
        """The five parts of an env made with ``kwargs``: the phase arguments
        (``phases.PHASE_ARGUMENTS``: ``phase_bits``, ``phase_rule``, ``csi_error``,
        ``csi_refresh``) go to ``phases.make_phase_model``, the sampler's arguments by name to
        it, ``Scenario`` fields for the rest (``ValueError`` names any other); ``phase_mode``
        and ``objective`` replace the variant's. An objective with its own ``a_max`` (energy
        efficiency) sets that field unless ``kwargs`` has it or ``scenario`` bounds it."""
        phase_kwargs = {k: v for k, v in kwargs.items() if k in PHASE_ARGUMENTS}
        model = make_phase_model(self.phase_mode if phase_mode is None else phase_mode, **phase_kwargs)
        goal = get_objective(self.objective if objective is None else objective)
        action = get_action_model(self.action)
        fields = {k: v for k, v in kwargs.items() if k not in PHASE_ARGUMENTS}
        if goal.a_max is not None and "a_max" not in fields and (scenario is None or scenario.a_max is None):
            fields["a_max"] = goal.a_max
        sampler = self.make_sampler(scenario, fields)
        users = 1 if sampler.U is None else sampler.U
        if goal.per_joule and sampler.U is not None:
            raise ValueError(
                f"objective {goal.name!r} is defined for one user (EE = sum R delta_t / sum E); variant"
                f" {self.name!r} serves {users} users: use 'maxmin' or 'sum'"
            )
        action.size(users)  # an action model that cannot serve these users raises here
        return Parts(sampler, action, model, goal, get_observation(self.observation)(sampler))

    def make_sampler(self, scenario: Scenario | None, kwargs: Mapping[str, Any]) -> InstanceSampler:
        """The instance sampler of an env made with ``kwargs`` (see ``build``).

        Raises:
            ValueError: naming a keyword that is neither the sampler's nor a ``Scenario``
                field, or a field the sampler sets in every instance (``set_per_flight``:
                e.g. ``T`` of ``RisUavRandom-v0``, drawn at every reset), which would be ignored.
        """
        own = self.argument_names()
        unknown = unknown_keys(kwargs, (*own, *field_names()), "env keyword arguments")
        if unknown:
            raise ValueError(
                f"unknown Scenario field(s): {', '.join(unknown)}; variant {self.name!r} takes"
                f" {', '.join(own) or 'no arguments of its own'}, the phase arguments {', '.join(PHASE_ARGUMENTS)}"
                f" and the Scenario fields {', '.join(field_names())}"
            )
        base = make_scenario(scenario, {k: v for k, v in kwargs.items() if k not in own})
        sampler = get_sampler(self.sampler)(base, **{k: v for k, v in kwargs.items() if k in own})
        for name in kwargs:
            if name in sampler.set_per_flight:
                how = f"its arguments ({', '.join(own)})" if own else "its own arguments"
                if name in sampler.pinnable:
                    how += f' or reset(options={{"scenario": {{"{name}": ...}}}})'
                raise ValueError(
                    f"{name} = {kwargs[name]!r}: variant {self.name!r} sets {name} in every flight itself, so this"
                    f" keyword would be ignored; use {how}"
                )
        return sampler


VARIANTS: dict[str, Variant] = {}
"""The registry: variant name -> ``Variant``."""


def register_variant(
    variant: Variant,
    env_id: str | None = None,
    entry_point: str = "ris_uav_env.env:RisUavEnv",
    vector_entry_point: str = "ris_uav_env.vector:RisUavVectorEnv",
) -> Variant:
    """Add ``variant`` to ``VARIANTS`` and, with ``env_id``, register it with Gymnasium
    (both entry points get ``variant=variant.name``). Registering the same id again is a no-op."""
    VARIANTS[variant.name] = variant
    if env_id is not None and env_id not in registry:
        register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            kwargs={"variant": variant.name},
        )
    return variant


def get_variant(variant: str | Variant) -> Variant:
    """The registered variant of that name (a ``Variant`` is returned as it is)."""
    return lookup(VARIANTS, variant, "variant", Variant)


def draw_instance(seed: int | None, variant: str | Variant = "random", **env_kwargs: Any) -> tuple[Scenario, Channel]:
    """The instance and channel that ``reset(seed=seed)`` of the env made with ``env_kwargs``
    draws: the same numbers from the same stream, without building an env."""
    env_kwargs = dict(env_kwargs)
    for name in ("phase_mode", "objective", *PHASE_ARGUMENTS):
        env_kwargs.pop(name, None)  # the phase state is drawn after the channel
    sampler = get_variant(variant).make_sampler(env_kwargs.pop("scenario", None), env_kwargs)
    rng = np.random.default_rng(seed)
    scenario = sampler.sample(rng)
    return scenario, draw_channel(scenario, rng)


PAPER = register_variant(
    Variant("paper", sampler="paper", observation="paper"),
    env_id="RisUav-v0",
    entry_point="ris_uav_env.env:RisUavEnv",
    vector_entry_point="ris_uav_env.vector:RisUavVectorEnv",
)
RANDOM = register_variant(
    Variant("random", sampler="random", observation="instance"),
    env_id="RisUavRandom-v0",
    entry_point="ris_uav_env.env:RisUavRandomEnv",
    vector_entry_point="ris_uav_env.vector:RisUavRandomVectorEnv",
)
MULTIUSER = register_variant(
    Variant(
        "multiuser",
        sampler="users",
        observation="users",
        action="move+schedule",
        objective="maxmin",
    ),
    env_id="RisUavMultiUser-v0",
)
MULTIUSER_RANDOM = register_variant(
    Variant(
        "multiuser-random",
        sampler="random-users",
        observation="random-users",
        action="move+schedule",
        objective="maxmin",
    ),
    env_id="RisUavMultiUserRandom-v0",
)
