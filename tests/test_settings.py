"""``baselines.settings``: one table of settings for every generic command (issue 22)."""

import argparse
import re
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.envs.registration import registry

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines.compare import EnergyMethod, FlightMethod, Method, compare
from baselines.settings import (
    PARTS,
    SETTINGS,
    Setting,
    add_family_options,
    family_arguments,
    family_of,
    parts_of,
    register_setting,
    serves,
    setting_of,
)
from ris_uav_env.options import parse_env_kwargs
from ris_uav_env.phases import draw_flight
from ris_uav_env.scenario import Scenario

NO_SETTING_YET: dict[str, str] = {}
"""Registered ids with no pipeline setting yet, with the reason: each must still be refused in one line."""


def test_every_registered_id_has_a_setting_with_baselines():
    # Every id that importing the core registers, read in a fresh interpreter: ids that other tests
    # register (toy variants) are not settings.
    code = "import gymnasium, ris_uav_env; print(' '.join(i for i in gymnasium.registry if i.startswith('RisUav')))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    ids = sorted(done.stdout.split())
    assert set(ids) <= set(registry)
    assert ids
    for env_id in ids:
        if env_id in NO_SETTING_YET:
            with pytest.raises(ValueError, match=f"--env {env_id}: no setting registered for it"):
                setting_of(env_id)
            continue
        setting = setting_of(env_id)
        methods = setting.baselines({}, {})
        assert {m.name for m in methods} >= set(setting.reference), env_id
        for method in methods:
            assert isinstance(method, (Method, FlightMethod)), (env_id, method)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "name", "evaluation"),
    [
        ("RisUav-v0", {}, "paper", "rate"),
        ("RisUav-v0", {"T": 100}, "paper", "rate"),
        ("RisUav-v0", {"phase_bits": 1}, "b-bit RIS", "variant"),
        ("RisUav-v0", {"csi_error": 0.1}, "imperfect CSI", "variant"),
        ("RisUav-v0", {"csi_error": 0.0}, "paper", "rate"),
        ("RisUav-v0", {"objective": "energy_efficiency"}, "energy efficiency", "energy"),
        ("RisUav-v0", {"user_speed": 2.0}, "moving users (RisUav-v0)", "moving"),
        ("RisUavMultiUser-v0", {"user_speed": 2.0}, "moving users (RisUavMultiUser-v0)", "moving"),
        ("RisUavMultiUserRandom-v0", {}, "multi-user random instances", "schedule"),
        ("RisUavRandom-v0", {}, "random instances", "instances"),
        ("RisUavMultiUser-v0", {"T": 200}, "multi-user", "schedule"),
    ],
)
def test_the_env_kwargs_pick_the_setting(env_id, kwargs, name, evaluation):
    setting = setting_of(env_id, kwargs)
    assert (setting.name, setting.evaluation) == (name, evaluation)


def test_a_family_a_setting_lacks_is_one_line():
    # The multi-user b-bit report draws its own figure; no figures family is registered for it.
    setting = setting_of("RisUavMultiUser-v0", {"phase_bits": 1})
    with pytest.raises(
        ValueError, match=r"RisUavMultiUser-v0 \(multi-user b-bit RIS \(RisUavMultiUser-v0\)\): no figures registered"
    ):
        family_of(setting, "figures")


def test_an_unknown_id_is_one_line():
    with pytest.raises(ValueError, match=r"--env Bogus-v0: unknown env id; registered: RisUav-v0"):
        setting_of("Bogus-v0")
    # Users that move on random multi-user layouts are no setting (the env refuses them too).
    with pytest.raises(
        ValueError,
        match=r"--env RisUavMultiUserRandom-v0 --env-kwargs \{'user_speed': 1\}: no setting of these env kwargs",
    ):
        setting_of("RisUavMultiUserRandom-v0", {"user_speed": 1})


def test_env_kwargs_are_json_or_key_value_items():
    assert parse_env_kwargs(['{"phase_bits": 1, "T": 200.5}']) == {"phase_bits": 1, "T": 200.5}
    assert parse_env_kwargs(["phase_bits=1", "csi_refresh=slot", "T=1e2"]) == {
        "phase_bits": 1,
        "csi_refresh": "slot",
        "T": 100.0,
    }
    assert parse_env_kwargs(None) == parse_env_kwargs([]) == {}
    for bad, message in (
        ("[1]", "expected KEY=VALUE or one JSON object"),
        ('{"a": }', "not a JSON object"),
        ("{1", "not a JSON object"),
        ("1x=2", "expected KEY=VALUE"),
    ):
        with pytest.raises(ValueError, match=message):
            parse_env_kwargs([bad])


def test_the_bit_and_csi_baselines_design_what_the_variant_needs():
    """b-bit: the continuous design flown with b-bit phases, and the quantisation-aware one; CSI:
    SCA on the estimate, and the genie on the true channel (``compare`` hands each its channel)."""
    sc = Scenario(T=60)
    bits = setting_of("RisUav-v0", {"phase_bits": 1}).baselines({"phase_bits": 1}, {"max_iter": 3})
    assert [(m.name, m.phase_mode, m.solver) for m in bits[:2]] == [
        ("SCA, quantise after", "1-bit optimal", "sca"),
        ("SCA, quantisation-aware", "1-bit optimal", "discrete"),
    ]
    csi = setting_of("RisUav-v0", {"csi_error": 0.1}).baselines({"csi_error": 0.1}, {"max_iter": 3})
    model_name = csi[0].phase_mode
    channel, state = draw_flight(sc, 3, model_name)
    results = compare(sc, channel, csi, theta=state)
    genie = csi[1].last_result.trajectory
    estimate = csi[0].last_result.trajectory
    assert not np.array_equal(genie, estimate)  # designed on different channels
    assert results["JT&PB, perfect CSI (genie)"].phase_mode == "optimal"


def test_the_energy_setting_registers_dinkelbach_sca_as_a_method():
    """Dinkelbach-SCA of ``baselines.energy`` as a ``compare`` method of the energy-efficiency
    setting, under the scenario's acceleration bound."""
    from baselines import energy

    sc = Scenario(T=45, a_max=5.0)
    channel, _ = draw_flight(sc, 0)
    method, hover = setting_of("RisUav-v0", {"objective": "energy_efficiency"}).baselines({}, {"max_iter": 2})
    assert isinstance(method, EnergyMethod) and method.name == "Dinkelbach-SCA"
    results = compare(sc, channel, [method, hover])
    direct = energy.dinkelbach_sca(sc, channel, a_max=5.0, max_iter=2)
    np.testing.assert_array_equal(results["Dinkelbach-SCA"].trajectory, direct.trajectory)
    assert method.last_result.energy_efficiency == direct.energy_efficiency
    assert results["fly-hover-fly"].average_rate > 0


def test_a_setting_is_one_entry_and_a_name_is_registered_once():
    toy = Setting("toy", "RisUav-v0", baselines=lambda kwargs, options: [], reference=(), parts={"limit": ("a_max",)})
    try:
        register_setting(toy)
        register_setting(toy)  # the same entry again is no change
        assert setting_of("RisUav-v0", {"a_max": 3.0}) is toy and setting_of("RisUav-v0", {}).name == "paper"
        with pytest.raises(ValueError, match="registered already"):
            register_setting(Setting("toy", "RisUav-v0", baselines=toy.baselines, reference=("x",)))
        with pytest.raises(ValueError, match=r"parts \['colour'\] are not registered"):
            register_setting(Setting("toy 2", "RisUav-v0", toy.baselines, (), parts={"colour": ("red",)}))
    finally:
        SETTINGS.pop("toy", None)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        # Issue 32: first-match predicates resolved these to the b-bit and the paper's settings.
        ({"phase_bits": 1, "objective": "energy_efficiency"}, "serves phase=bits with objective=energy_efficiency"),
        ({"a_max": 5.0}, "serves limit=a_max"),
        ({"phase_bits": 1, "user_speed": 1.0}, "serves phase=bits with motion=moving"),
        ({"phase_bits": 1, "csi_error": 0.1}, "serves phase=bits+csi"),
    ],
)
def test_parts_no_setting_serves_together_are_refused_in_one_line(kwargs, message):
    with pytest.raises(ValueError, match=re.escape("no setting of these env kwargs " + message)) as info:
        setting_of("RisUav-v0", kwargs)
    assert "\n" not in str(info.value) and "b-bit RIS: phase=bits" in str(info.value)


def test_parts_compose_where_a_setting_serves_them_together():
    energy = setting_of("RisUav-v0", {"objective": "energy_efficiency", "a_max": 5.0})
    assert energy.name == "energy efficiency"
    assert setting_of("RisUav-v0", {"phase_mode": "random", "T": 100}).name == "paper"
    assert setting_of("RisUavMultiUser-v0", {"csi_error": 0.1, "T": 200}).name.startswith("multi-user imperfect CSI")


def _combinations():
    """Every pair of registered parts, every pair of their values (``Part.examples``), on every
    id that has a setting: the kwargs that make them together."""
    import itertools

    for env_id in sorted({s.env_id for s in SETTINGS.values()}):
        for (a, part_a), (b, part_b) in itertools.combinations(PARTS.items(), 2):
            for (value_a, kwargs_a), (value_b, kwargs_b) in itertools.product(
                part_a.examples().items(), part_b.examples().items()
            ):
                yield env_id, {a: value_a, b: value_b}, {**kwargs_a, **kwargs_b}


def test_every_pair_of_registered_parts_resolves_to_the_setting_that_serves_both_or_is_refused():
    """Generated from the registries (``PARTS``, ``SETTINGS``, the objectives): each combination
    resolves to the one setting of its id whose parts hold both values, and the kwargs make
    those parts; or, where no setting serves them together, one line says which parts."""
    resolved = refused = 0
    for env_id, wanted, kwargs in _combinations():
        made = parts_of(env_id, kwargs)
        assert {k: made[k] for k in wanted} == wanted, (env_id, kwargs, made)
        serving = [s for s in SETTINGS.values() if s.env_id == env_id and serves(s, made)]
        assert len(serving) <= 1, (env_id, kwargs, [s.name for s in serving])
        if serving:
            setting = setting_of(env_id, kwargs)
            assert setting is serving[0], (env_id, kwargs)
            own = parts_of(env_id)
            for name, value in wanted.items():
                assert value in setting.parts.get(name, (own[name],)), (env_id, kwargs, setting.name)
            resolved += 1
        else:
            with pytest.raises(ValueError, match="no setting of these env kwargs serves") as info:
                setting_of(env_id, kwargs)
            assert "\n" not in str(info.value)
            refused += 1
    assert resolved and refused


def _family_a(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=50)
    parser.add_argument("--only-a", type=int, default=1)
    parser.add_argument("--need", required=True)


def _family_b(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=100)


def test_family_options_are_shared_once_and_refused_where_they_do_not_apply():
    parser = argparse.ArgumentParser()
    families = {"a": _family_a, "b": _family_b}
    add_family_options(parser, families)
    args = family_arguments(parser.parse_args([]), families, "b", "B")
    assert args.draws == 100 and not hasattr(args, "only_a")
    assert family_arguments(parser.parse_args(["--need", "x"]), families, "a", "A").draws == 50
    with pytest.raises(ValueError, match="--only-a does not apply to B"):
        family_arguments(parser.parse_args(["--only-a", "2"]), families, "b", "B")
    with pytest.raises(ValueError, match="A needs --need"):
        family_arguments(parser.parse_args([]), families, "a", "A")

    def clash(p: argparse.ArgumentParser) -> None:
        p.add_argument("--draws", type=float, default=1.0)

    with pytest.raises(TypeError, match="parse it apart"):
        add_family_options(argparse.ArgumentParser(), {"a": _family_a, "c": clash})
