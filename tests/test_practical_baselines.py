"""Baselines of the practical RIS: the mismatched and matched SCA, the heuristic, the bound."""

import numpy as np
import pytest

from baselines import practical, sca
from baselines.bounds import upper_bound
from baselines.compare import compare
from baselines.settings import setting_of
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.channel import distances
from ris_uav_env.phases import average_rate, make_phase_model, slot_rates

SC = Scenario(T=60)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_matched_is_at_least_mismatched_on_every_draw_and_the_bound_holds():
    methods = practical.methods({"phase_mode": "practical"}, {})
    for seed in range(3):
        channel, _ = draw_flight(SC, 100 + seed)
        results = compare(SC, channel, methods)
        matched, mismatched = results[practical.MATCHED], results[practical.MISMATCHED]
        assert matched.average_rate >= mismatched.average_rate
        # The heuristic is one of its starts: it ends above it, up to the epsilon of the tie rule.
        assert matched.average_rate >= results[practical.HEURISTIC].average_rate * (1 - SC.epsilon)
        bound = upper_bound(SC, channel)
        assert all(r.average_rate <= bound for r in results.values())
        # The practical R-bar is below the ideal JT&PB's on the same draw.
        assert mismatched.average_rate < sca.solve(SC, channel, dpp=True).average_rate


def test_unit_amplitude_gives_the_papers_sca():
    model = make_phase_model("practical", beta_min=1.0)
    channel, _ = draw_flight(SC, 3)
    paper = sca.solve(SC, channel, dpp=True)
    matched = practical.solve(SC, channel, phase_mode=model, dpp=True)
    np.testing.assert_array_equal(matched.trajectory, paper.trajectory)
    assert matched.average_rate == pytest.approx(paper.average_rate, rel=1e-12)
    assert average_rate(SC, channel, paper.trajectory, model) == pytest.approx(paper.average_rate, rel=1e-12)


def test_rate_model_is_the_practical_rate_where_the_paths_add():
    model = make_phase_model("practical")
    channel, _ = draw_flight(SC, 8)
    q = sca.solve(SC, channel, dpp=True).trajectory
    lemma = practical.practical_lemma(SC, channel, q, model)
    aligned = lemma.K3 > 0
    assert aligned.any()
    rates = lemma.rate(*distances(SC, q[:, 0], q[:, 1]))
    np.testing.assert_allclose(rates[aligned], slot_rates(SC, channel, q, model)[aligned], rtol=1e-12)


def test_setting_is_found_for_the_practical_kwargs_only():
    assert setting_of("RisUav-v0", {"phase_mode": "practical"}).name == "practical RIS"
    assert setting_of("RisUav-v0", {"beta_min": 0.5, "phase_bits": 2}).name == "practical RIS"
    assert setting_of("RisUav-v0", {"phase_bits": 2}).name == "b-bit RIS"
    assert setting_of("RisUav-v0", {}).name == "paper"


def test_matched_sca_refuses_other_phase_models():
    channel, _ = draw_flight(SC, 0)
    for mode in ("optimal", "practical on csi 0.1"):
        with pytest.raises(ValueError, match="matched SCA"):
            practical.solve(SC, channel, phase_mode=mode)
