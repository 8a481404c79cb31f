"""The configuration upper bound of several UAVs (``baselines.multi_uav_bound``): its cross-link
identity against the env's rates, the array-factor certificate, its caps against the exact rates of
flown flights and of points sampled in the reachable sets, and the bound between every method and
the aligned bound."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines import multi_uav_bcd as mb
from baselines import multi_uav_bound as mbb
from ris_uav_env.channel import distances
from ris_uav_env.multi_uav import ENV_ID, link_coefficients, ris_phases


def _random_flight(seed: int, **kwargs):
    env = gym.make(ENV_ID, **kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        _, _, done, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
    return mb.draw(seed, **kwargs), info


def _array_factor(h_rg, u, v, delta, d_over_lambda):
    """F_{u,v}(delta) of the module docstring, directly, for an array of delta."""
    i = np.arange(h_rg.shape[1])
    w = np.abs(h_rg[u]) * np.exp(1j * (np.angle(h_rg[v]) - np.angle(h_rg[u])))
    return np.abs(np.exp(-2j * np.pi * d_over_lambda * np.multiply.outer(delta, i)) @ w)


def test_a_cross_links_cascade_is_the_array_factor_of_the_phi_gap():
    d, info = _random_flight(7, K=3, T=50.0)
    fleet, sc = d.fleet, d.fleet.scenario
    Fmax = mbb.cross_array_factors(d.h_rg)
    for n in (0, 17, 49):
        q = info["trajectory"][:, n]
        _, c = link_coefficients(fleet, d.h_tilde, d.h_rg, q)
        d_UR = distances(sc, q[:, 0], q[:, 1])[1]
        phi = (sc.w_R[0] - q[:, 0]) / d_UR
        for link in ((0, 1), (2, 3), (1, 1)):
            theta = ris_phases(fleet, d.h_tilde, d.h_rg, q, link)
            for k in range(fleet.K):
                for u in range(fleet.U):
                    cascade = abs(np.sum(c[k, u] * np.exp(1j * theta)))
                    F = _array_factor(d.h_rg, u, link[1], phi[k] - phi[link[0]], sc.d_over_lambda)
                    assert cascade == pytest.approx(np.sqrt(sc.rho) * F / d_UR[k], rel=1e-9)
                    assert F <= Fmax[u, link[1]]


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_the_array_factor_certificate_holds_on_a_fine_grid():
    d = mb.draw(3, K=2, T=50.0)
    Fmax = mbb.cross_array_factors(d.h_rg)
    U = d.fleet.U
    delta = np.linspace(-2.0, 2.0, 40_001)
    total = np.abs(d.h_rg).sum(axis=1)
    for u in range(U):
        for v in range(U):
            sampled = _array_factor(d.h_rg, u, v, delta, d.fleet.scenario.d_over_lambda).max()
            assert sampled <= Fmax[u, v]
            # The certificate's margin is small: within 1e-3 of the sampled max (plus the grid's own gap).
            assert Fmax[u, v] <= sampled * (1 + 1e-2)
            assert Fmax[u, v] <= total[u] * (1 + 1e-11)
    np.testing.assert_allclose(np.diag(Fmax), total, rtol=1e-11)
    # The RIS aligned to another user's link gives a cross link less than the coherent sum.
    assert np.all(Fmax[~np.eye(U, dtype=bool)] < np.repeat(total, U - 1))


def test_the_caps_bound_the_exact_rates_of_a_flown_flight():
    d, info = _random_flight(8, K=2, T=50.0)
    g, x = mbb.configuration_caps(d)
    table = mb.link_table(d, info["trajectory"])  # (N, K, U, K*, U*)
    K, U = d.fleet.K, d.fleet.U
    for k in range(K):
        for u in range(U):
            assert np.all(table[:, k, u, k, u] <= g[k, :, u] * (1 + 1e-9))
            for ks in set(range(K)) - {k}:
                assert np.all(table[:, k, u, ks, :] <= x[k, :, u, :] * (1 + 1e-9))
    # The configuration caps are at least the exact configuration rates of the flight.
    served, ris = mb.configurations(K, U)
    exact = mb.configuration_rates(table, served, ris)
    assert np.all(exact <= mbb.configuration_rates(g, x) * (1 + 1e-9))


def _lens_points(rng, q0, qF, r0, rF, count):
    """Points of disk(q0, r0) ∩ disk(qF, rF), by rejection from the smaller disk."""
    (c, r), (other, r_other) = sorted([(q0, r0), (qF, rF)], key=lambda disk: disk[1])
    out = []
    while len(out) < count:
        t = rng.uniform(0, 2 * np.pi)
        p = c + r * np.sqrt(rng.uniform()) * np.array([np.cos(t), np.sin(t)])
        if np.hypot(*(p - other)) <= r_other:
            out.append(p)
    return np.array(out)


def test_the_caps_bound_points_sampled_in_the_reachable_sets_and_the_lp_of_their_maxima():
    # A short flight (T = 44 s, two slots of slack) and M = 8: every slot's reachable set is a
    # small lens, sampled; each configuration's per-user max over pairs of sampled positions is below
    # the caps, and the max-min LP of those maxima is below the bound.
    d = mb.draw(2, K=2, T=44.0, M=8, users=[[0.0, 30.0], [60.0, -40.0]])
    fleet, sc = d.fleet, d.fleet.scenario
    g, x = mbb.configuration_caps(d)
    caps = mbb.configuration_rates(g, x)
    served, ris = mb.configurations(fleet.K, fleet.U)
    rng = np.random.default_rng(0)
    samples = 24
    sampled = np.empty_like(caps)
    for n in range(sc.N):
        points = np.stack(
            [_lens_points(rng, fleet.q0s[k], fleet.qFs[k], n * sc.D, (sc.N - n) * sc.D, samples) for k in range(2)]
        )
        # Every pair of sampled positions (UAV 0's i, UAV 1's j): positions (S*S, K, 2).
        q = np.stack(np.broadcast_arrays(points[0][:, None], points[1][None, :]), axis=2).reshape(-1, 2, 2)
        table = mb.link_table(d, q.transpose(1, 0, 2))  # slots stand for the sampled pairs
        sampled[n] = mb.configuration_rates(table, served, ris).max(axis=0)
    assert np.all(sampled <= caps * (1 + 1e-9))
    _, eta = mb.schedule_lp(sampled)
    bound = mbb.configuration_bound(d)
    assert eta <= bound
    assert bound <= mb.upper_bound(d) * (1 + 1e-9)


def test_any_simplex_weights_give_an_upper_bound_on_the_lp():
    d = mb.draw(4, K=2, T=50.0)
    r = mbb.configuration_rates(*mbb.configuration_caps(d))
    _, eta = mb.schedule_lp(r)
    lam = mbb.dual_weights(r)
    assert mbb.weighted_bound(r, lam) == pytest.approx(eta, rel=1e-6)
    rng = np.random.default_rng(1)
    for _ in range(5):
        w = rng.dirichlet(np.ones(d.fleet.U))
        assert mbb.weighted_bound(r, w) >= eta * (1 - 1e-9)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
@pytest.mark.parametrize("seed", [0, 1])
def test_the_bound_is_above_every_flight_and_at_most_the_aligned_bound(seed):
    d = mb.draw(seed, K=2, T=50.0)
    bound = mbb.configuration_bound(d)
    assert bound >= mb.bcd_sca(d).min_rate
    assert bound >= mb.heuristic(d).min_rate
    for action_seed in range(3):
        env = gym.make(ENV_ID, **d.env_kwargs)
        env.reset(seed=d.seed)
        rng = np.random.default_rng(action_seed)
        done = False
        while not done:
            _, _, done, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
        assert bound >= info["objective"]
    assert bound <= mb.upper_bound(d) * (1 + 1e-9)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_the_bound_groups_cover_every_user_and_every_uav():
    d = mb.draw(5, K=3, T=50.0, users=[[0.0, 70.0], [-150.0, 50.0], [150.0, 50.0], [0.0, -100.0], [300.0, -40.0]])
    tau = mb.bound_shares(d)
    assert tau.shape == (3, 5)
    assert np.all(tau >= -1e-9) and np.all(tau.sum(axis=1) <= 1 + 1e-6)
    for share in (*mb.BOUND_SHARES, 0.9):
        groups = mb.bound_groups(tau, share)
        assert len(groups) == 3 and all(groups)
        assert set().union(*groups) == set(range(5))
    # A made-up share table: UAVs 1 and 2 have no share above 0.3 and keep the user of their largest.
    tau = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 0.2], [0.0, 0.0, 0.1]])
    assert mb.bound_groups(tau, 0.3) == ((0, 1), (2,), (2,))
