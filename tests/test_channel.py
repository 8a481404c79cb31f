import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ris_uav_env import Channel, Scenario, average_rate, draw_channel, draw_flight, gains, optimal_phases, slot_rates
from ris_uav_env.channel import (
    distances,
    rate,
    rg_distance,
    snr_aligned,
    snr_full,
)

SC = Scenario()
positions = st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000))


@settings(max_examples=200, deadline=None)
@given(q=positions, seed=st.integers(0, 2**32 - 1), M=st.integers(1, 128))
def test_closed_form_equals_full_expression_with_eq12_phases(q, seed, M):
    sc = SC.replace(M=M)
    ch = draw_channel(sc, np.random.default_rng(seed))
    x, y = q
    theta = optimal_phases(sc, ch, x, y)
    full = snr_full(sc, ch, x, y, theta)
    A, B = gains(sc, ch)
    d_UG, d_UR = distances(sc, x, y)
    closed = snr_aligned(sc, A, B, d_UG, d_UR)
    assert closed == pytest.approx(full, rel=1e-9)


def test_closed_form_matches_full_along_a_trajectory():
    ch = draw_channel(SC, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    q = rng.uniform(-800, 800, size=(SC.N, 2))
    full = snr_full(SC, ch, q[:, 0], q[:, 1], optimal_phases(SC, ch, q[:, 0], q[:, 1]))
    closed = snr_aligned(SC, *gains(SC, ch), *distances(SC, q[:, 0], q[:, 1]))
    np.testing.assert_allclose(closed, full, rtol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_eq12_beats_1000_random_phase_vectors(seed):
    rng = np.random.default_rng(seed)
    ch = draw_channel(SC, rng)
    x, y = rng.uniform(-500, 500, size=2)
    best = snr_full(SC, ch, x, y, optimal_phases(SC, ch, x, y))
    random_snr = snr_full(SC, ch, x, y, rng.uniform(0, 2 * np.pi, size=(1000, SC.M)))
    assert best > random_snr.max()


def test_channel_statistics_carry_the_path_loss_of_eq4():
    # E|h_RG,i|^2 = rho d_RG^-alpha (unit-power LoS and NLoS parts), E|h_tilde|^2 = 1.
    rng = np.random.default_rng(0)
    draws = [draw_channel(SC, rng) for _ in range(2000)]
    power = np.mean([np.mean(np.abs(ch.h_rg) ** 2) for ch in draws])
    assert power == pytest.approx(SC.rho * rg_distance(SC) ** -SC.alpha, rel=0.02)
    assert np.mean([abs(ch.h_tilde) ** 2 for ch in draws]) == pytest.approx(1.0, rel=0.1)
    # The LoS component is the same in every draw: the mean of h_RG is its Rician LoS part.
    mean_h = np.mean([ch.h_rg for ch in draws], axis=0)
    los_amplitude = np.sqrt(SC.rho * rg_distance(SC) ** -SC.alpha * SC.beta / (1 + SC.beta))
    np.testing.assert_allclose(np.abs(mean_h), los_amplitude, rtol=0.1)


def test_paper_scale_rate_is_a_few_bps_per_hz():
    # Hovering above the user with |h_tilde| = 1 and all |h_RG,i| at their LoS amplitude.
    ch = Channel(h_tilde=1.0, h_rg=np.full(SC.M, np.sqrt(SC.rho * rg_distance(SC) ** -SC.alpha)))
    A, B = gains(SC, ch)
    snr = snr_aligned(SC, A, B, *distances(SC, 0.0, 70.0))
    expected = 1e9 * (0.1 * 80.0**-1.75 + 0.1 * 90 * 0.1 * rg_distance(SC) ** -1.4 / rg_distance(SC)) ** 2
    assert snr == pytest.approx(expected, rel=1e-12)
    assert 1.0 < rate(snr) < 5.0


def test_average_rate_is_mean_of_slot_rates_and_modes():
    sc = Scenario(T=60)
    ch, theta = draw_flight(sc, 5, "random")
    q = np.linspace(sc.q_0, sc.q_F, sc.N)
    r_opt = average_rate(sc, ch, q)
    assert r_opt == pytest.approx(np.mean(slot_rates(sc, ch, q)))
    assert r_opt > average_rate(sc, ch, q, "random", theta)
    assert r_opt > average_rate(sc, ch, q, "zero")


def test_average_rate_rejects_bad_input():
    sc = Scenario(T=60)
    ch = draw_channel(sc, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"shape \(N, 2\) = \(60, 2\)"):
        average_rate(sc, ch, np.zeros((59, 2)))
    with pytest.raises(ValueError, match="finite"):
        average_rate(sc, ch, np.full((60, 2), np.nan))
    with pytest.raises(ValueError, match="needs the phase vector theta"):
        average_rate(sc, ch, np.zeros((60, 2)), "random")
    with pytest.raises(ValueError, match="phase_mode = 'best'"):
        average_rate(sc, ch, np.zeros((60, 2)), "best")
    with pytest.raises(ValueError, match="M = 4 elements"):
        average_rate(sc.replace(M=4), ch, np.zeros((60, 2)))


def test_channel_validation():
    with pytest.raises(ValueError, match="h_tilde"):
        Channel(h_tilde=complex("nan"), h_rg=np.ones(3))
    with pytest.raises(ValueError, match="shape"):
        Channel(h_tilde=1.0, h_rg=np.ones((2, 2)))
    ch = Channel(h_tilde=1j, h_rg=[1, 2j])
    assert ch.h_rg.dtype == np.complex128 and not ch.h_rg.flags.writeable
