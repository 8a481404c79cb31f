"""The practical RIS: a reflection amplitude that depends on the phase, and the phases that
maximise the received amplitude under it.

Abeywickrama, Zhang, Yuen, "Intelligent reflecting surface: practical phase shift model and
beamforming optimization", IEEE TCOM 68(9), 2020: an element set to phase theta reflects with
the coefficient ``beta(theta) e^{j theta}``,

    beta(theta) = (1 - beta_min) ((sin(theta - phi) + 1) / 2)^alpha + beta_min,

beta_min in [0, 1] the least amplitude (at theta = phi - pi/2), phi the phase offset (rad),
alpha >= 0 the steepness. ``Reflection()`` holds the paper's fit, beta_min = 0.2, phi =
0.43 pi, alpha = 1.6 (what was checked is in ``Reflection``'s docstring). beta_min = 1 (or alpha = 0) is the ideal RIS.

Eq. (12) aligns every path with unit amplitude; here an element's best phase trades alignment
against amplitude. Eq. (5)'s amplitude is ``a0 + sum_i c_i beta(theta_i) e^{j theta_i}``
(``channel.cascade_coefficients``), and its largest modulus over the M phases is found here
exactly up to a one-dimensional search:

    |S| = max_psi Re(e^{-j psi} S)   so   max_theta |S| = max_psi F(psi),
    F(psi) = Re(e^{-j psi} a0) + sum_i |c_i| g(psi - arg c_i),
    g(delta) = max_theta beta(theta) cos(theta - delta),

because for a fixed direction psi the elements separate. g is the support function of the
reflection curve ``P(theta) = beta(theta) e^{j theta}``, so element i's best phase for the
direction psi, ``theta*(psi - arg c_i)``, lies on the curve's convex hull; where the curve is
not convex (for the fitted values, phases within about 0.4 rad of the least amplitude) those
phases are never chosen and theta* jumps across them. The M-dimensional problem is therefore
one angle psi: ``best_phases`` scans F on a grid of psi (``PSI_GRID`` points, g from its
Fourier series), then refines psi by a safeguarded Newton iteration whose inner problem,
theta* of every element, is solved by Newton from its hull vertex to rounding (the tests
check the stationarity residual below 1e-10 rad). Only the grid makes it a search: a narrower
global peak of F between two grid points could be missed; the tests compare it with brute
force over the phases at M = 2-4 and with the paper's element-wise alternating optimisation
(AO) from many starts at M = 90.

This is the AO's fixed point made global: at the optimum each theta_i maximises
``|a + c_i beta(theta) e^{j theta}|`` with the others fixed (the first-order conditions of
both are Re(e^{-j arg S} dS/dtheta_i) = 0), but AO over elements is a local method that must
visit the M elements one after another, whereas the scan over psi treats the M elements at
once (vectorised over slots and flights as well).

Both optimisers compute over the array namespace of their inputs (``_xp``): NumPy arrays, or
JAX arrays under ``jax.jit`` and ``jax.vmap`` (the functional env). The iteration counts are
fixed (``INNER_NEWTON``, ``OUTER_NEWTON``), masks are ``where``s, and the constants of a
``Reflection`` (its hull, the binned table of its normals, its harmonics) are NumPy arrays
computed once.

A b-bit RIS under the same amplitude (``best_levels``) is solved exactly: for a fixed
direction each element takes the vertex of the convex hull of its L = 2^b points ``P(2 pi l /
L)`` with the largest projection, which changes only where psi crosses an edge normal, so one
sweep of psi around the circle visits every assignment that can be optimal (the sweep of
``phases.optimal_levels``, whose L points all lie on the unit circle).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env._xp import may_hold, namespace, unit_order

PAPER_BETA_MIN = 0.2
PAPER_PHI = 0.43 * np.pi
PAPER_ALPHA = 1.6

PSI_GRID = 64
"""Directions psi of the coarse scan of F (spacing 2 pi / 64 = 0.098 rad)."""
HULL_POINTS = 8192
"""Phases sampled on the reflection curve to build its convex hull (spacing 7.7e-4 rad)."""
TABLE_POINTS = 4096
"""Directions delta at which g is sampled for its Fourier coefficients."""
HARMONICS = 24
"""Fourier harmonics of g in the coarse scan (g has corners where theta* jumps: its
coefficients fall as k^-2)."""
NORMAL_BINS = 1 << 16
"""Bins of delta in the table of the hull's normals (``Reflection.normals_ahead``): at most 5
normals share a bin for the paper's fit (13 at 2^14 bins), so a lookup compares 5 of them."""
INNER_NEWTON = 3
"""Newton iterations of theta* from its starting vertex (quadratic from 1e-3 rad: below 1e-12)."""
OUTER_NEWTON = 12
"""Safeguarded Newton iterations on psi from the best grid direction: under JAX always all 12
(a fixed count, so that ``jax.jit`` and ``jax.vmap`` trace one loop); NumPy stops once every
step of the batch is below ``STEP_TOLERANCE``, as the steps left would move psi by less.

Why 12 reach the tolerance: an iteration either takes a step or rejects it and quarters the
radius. Near a peak of F (F'' < 0) Newton's error obeys e_(k+1) <= K e_k^2, K = |F'''| /
(2 |F''|); from the grid's error e_0 <= pi / 64 = 0.049 rad, with K e_0 <= 1/2, e_k <= e_0
2^(1 - 2^k): 2.3e-11 rad after 5 steps, 5e-21 after 6, which leaves 6 iterations for
rejections. Measured on 400 slots of the paper setting (M = 90, 20 draws; the paper's fit and
beta_min = 0.5, alpha = 2.5): the step fell below the tolerance after 2 to 7 iterations, with
at most one rejection."""

_TINY = 1e-300
STEP_TOLERANCE = 1e-11
"""A Newton step on psi below this is the end of the refinement, rad (``OUTER_NEWTON``)."""
_ROUNDING = 1e-15
_ROUNDING_32 = 5e-7
"""The relative rounding error of F in float64 and in float32 (about 4.5 float epsilons)."""


def _check_real(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} = {value!r}: expected a real number")
    if not np.isfinite(value):
        raise ValueError(f"{name} = {value!r}: expected a finite number")
    return float(value)


@dataclass(frozen=True)
class Reflection:
    """The amplitude model of one practical RIS (Abeywickrama, Zhang, Yuen 2020).

    Attributes:
        beta_min: the least amplitude, in [0, 1] (1: the ideal RIS). Dimensionless.
        phi: the phase offset, rad (the amplitude is least at theta = phi - pi/2).
        alpha: the steepness, >= 0 (0: the ideal RIS). Dimensionless.

    The defaults (beta_min = 0.2, phi = 0.43 pi, alpha = 1.6) are the fit quoted for the
    paper's element. What was checked (no copy of the paper itself could be read here): the
    public code of Wang, Lam, Ng, Liu (IEEE TVT 2025, "On the impact of phase errors in
    phase-dependent amplitudes of near-field RISs", github.com/ken0225/On-Impact-PEs-PDAs-NF-RISs)
    uses this formula with b = 0.2, a = 1.6, c = 0.43 pi and plots it over the reflection
    coefficient of the paper's element circuit (its eq. (3): inductances L1 = 2.5 nH, L2 =
    0.7 nH, resistance R = 0.5 ... 2.5 Ohm, capacitance C = 0.47 ... 2.35 pF, 2.4 GHz, Z0 =
    377 Ohm). Recomputing that circuit here (``tests/test_practical.py``), at R = 2.5 Ohm its
    least amplitude is 0.198 at phase -0.065 pi (the model: 0.2 at phi - pi/2 = -0.07 pi), and
    the model's beta(arg v) is within 0.031 of |v| over the capacitance range (0.009 rms): the
    values are the fit to R = 2.5 Ohm.
    """

    beta_min: float = PAPER_BETA_MIN
    phi: float = PAPER_PHI
    alpha: float = PAPER_ALPHA

    def __post_init__(self) -> None:
        beta_min = _check_real("beta_min", self.beta_min)
        phi = _check_real("beta_phi", self.phi)
        alpha = _check_real("beta_alpha", self.alpha)
        if not 0.0 <= beta_min <= 1.0:
            raise ValueError(f"beta_min = {beta_min!r}: expected 0 <= beta_min <= 1 (1 is the ideal RIS)")
        if alpha < 0:
            raise ValueError(f"beta_alpha = {alpha!r}: expected alpha >= 0 (0 is the ideal RIS)")
        object.__setattr__(self, "beta_min", beta_min)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "alpha", alpha)

    @property
    def ideal(self) -> bool:
        """Whether every phase reflects with amplitude 1."""
        return self.beta_min == 1.0 or self.alpha == 0.0

    def amplitude(self, theta: ArrayLike) -> NDArray[np.float64]:
        """beta(theta), dimensionless, for phases theta in rad."""
        xp = namespace(theta)
        s = (xp.sin(xp.asarray(theta) - self.phi) + 1.0) / 2.0
        return (1.0 - self.beta_min) * s**self.alpha + self.beta_min

    def coefficient(self, theta: ArrayLike) -> NDArray[np.complex128]:
        """The reflection coefficient beta(theta) e^{j theta}."""
        xp = namespace(theta)
        theta = xp.asarray(theta)
        return self.amplitude(theta) * xp.exp(1j * theta)

    def derivatives(self, theta: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """beta, d beta / d theta and d^2 beta / d theta^2 at theta (rad).

        With s = (sin u + 1) / 2, u = theta - phi: beta' = (1 - beta_min) alpha s^(alpha-1) cos u / 2
        and, since cos^2 u = 2 s (1 - sin u), beta'' = (1 - beta_min) alpha s^(alpha-1)
        ((alpha - 1)(1 - sin u) - sin u) / 2: no s^(alpha-2), finite at s = 0 for alpha >= 1."""
        xp = namespace(theta)
        u = xp.asarray(theta) - self.phi
        return self._derivatives(xp.sin(u), xp.cos(u))

    def _derivatives(self, sin_u: NDArray, cos_u: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """``derivatives`` from sin and cos of u = theta - phi."""
        xp = namespace(sin_u)
        s = xp.maximum((sin_u + 1.0) / 2.0, _precise(sin_u, _TINY, float(np.finfo(np.float32).tiny)))
        scale = 1.0 - self.beta_min
        p = s ** (self.alpha - 1.0)
        beta = scale * p * s + self.beta_min
        d1 = 0.5 * scale * self.alpha * p * cos_u
        d2 = 0.5 * scale * self.alpha * p * ((self.alpha - 1.0) * (1.0 - sin_u) - sin_u)
        return beta, d1, d2

    @functools.cached_property
    def hull(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The convex hull of the sampled curve P(theta), counter-clockwise: its vertices'
        phases (H,) rad, and the directions (H,) rad in [0, 2 pi) of the outward normals of the
        edges leaving them, sorted, and the vertex index of each normal's start (H,)."""
        theta = np.arange(HULL_POINTS) * (2 * np.pi / HULL_POINTS)
        vertices = convex_hull(self.coefficient(theta))
        theta_v = theta[vertices]
        points = self.coefficient(theta_v)
        normal = np.mod(np.angle(np.roll(points, -1) - points) - np.pi / 2, 2 * np.pi)
        order = np.argsort(normal)
        return theta_v, normal[order], order

    @functools.cached_property
    def normals_ahead(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The hull's normals (``hull``) binned for a lookup without a search: for each of
        ``NORMAL_BINS`` equal bins of delta in [0, 2 pi), the number of normals below its left
        end (NORMAL_BINS,), and the P normals from there on (P, NORMAL_BINS), padded with inf, P
        the most that one bin holds (5 for the paper's fit, and over beta_min in [0, 0.99],
        alpha in [0.01, 1000]). The normals below delta in its bin are those of its column below
        delta, so their count is ``np.searchsorted(normal, delta)`` (``support_vertex``). One row
        per place, compared row by row: a third of the time of one (n, P) comparison in NumPy."""
        _, normal, _ = self.hull
        below = np.searchsorted(normal, np.arange(NORMAL_BINS + 1) * (2 * np.pi / NORMAL_BINS))
        P = max(1, int(np.diff(below).max()))
        padded = np.concatenate([normal, np.full(P, np.inf)])
        return below[:-1], padded[np.arange(P)[:, None] + below[:-1]]

    @functools.cached_property
    def harmonics(self) -> NDArray[np.complex128]:
        """The Fourier coefficients g_k, k = 0..``HARMONICS``, of g(delta) = sum_k g_k e^{j k delta}
        (g real: g_-k = conj(g_k)), from g at ``TABLE_POINTS`` directions: the coarse scan's g."""
        delta = np.arange(TABLE_POINTS) * (2 * np.pi / TABLE_POINTS)
        theta = support_phase(self, delta)
        g = self.amplitude(theta) * np.cos(theta - delta)
        return np.fft.rfft(g)[: HARMONICS + 1] / TABLE_POINTS


def convex_hull(points: NDArray[np.complex128]) -> NDArray[np.int64]:
    """Indices of the vertices of the convex hull of ``points`` (complex), counter-clockwise
    (Andrew's monotone chain; collinear points dropped)."""
    order = np.lexsort((points.imag, points.real))

    def cross(o: complex, a: complex, b: complex) -> float:
        return (a.real - o.real) * (b.imag - o.imag) - (a.imag - o.imag) * (b.real - o.real)

    def chain(indices: NDArray[np.int64]) -> list[int]:
        kept: list[int] = []
        for i in indices.tolist():
            while len(kept) >= 2 and cross(points[kept[-2]], points[kept[-1]], points[i]) <= 0:
                kept.pop()
            kept.append(i)
        return kept

    lower, upper = chain(order), chain(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def _precise(x: Any, double: float, single: float) -> float:
    """A tolerance for the precision of ``x``'s dtype: ``single`` in float32 (JAX's default),
    else ``double`` (NumPy's float64, and JAX with x64)."""
    return single if getattr(x, "dtype", None) == np.float32 else double


def _constant(xp: Any, values: NDArray, like: Any) -> Any:
    """A NumPy constant (a hull, a table) as an array of ``xp`` in the real or complex float of ``like``."""
    if xp is np:
        return values
    real = xp.real(xp.zeros((), like.dtype)).dtype
    return xp.asarray(values, dtype=(xp.zeros((), real) + 0j).dtype if np.iscomplexobj(values) else real)


def _as_complex(xp: Any, value: ArrayLike) -> Any:
    """``value`` as a complex array: complex128 in NumPy; in JAX its own precision."""
    if xp is np:
        return np.asarray(value, dtype=np.complex128)
    value = xp.asarray(value)
    return value if xp.iscomplexobj(value) else value.astype((xp.zeros((), value.dtype) + 0j).dtype)


def support_vertex(reflection: Reflection, delta: ArrayLike) -> NDArray[np.float64]:
    """The phase (rad) of the hull vertex of the sampled curve with the largest projection on
    the direction delta (rad), shape of ``delta``: theta*(delta) to the sampling step."""
    xp = namespace(delta)
    delta = xp.mod(xp.asarray(delta), 2 * np.pi)
    theta_v, _, start = reflection.hull
    below, ahead = reflection.normals_ahead
    k = xp.minimum(xp.floor(delta * (NORMAL_BINS / (2 * np.pi))).astype(int), NORMAL_BINS - 1)
    # The normals below delta: those below its bin, and those of the bin below delta.
    crossed = xp.asarray(below)[k]
    for row in ahead:
        crossed = crossed + (_constant(xp, row, delta)[k] < delta)
    # Between the normals of edges e-1 and e the support vertex is edge e's start.
    return _constant(xp, theta_v, delta)[xp.asarray(start)[crossed % len(start)]]


def support_phase(reflection: Reflection, delta: ArrayLike) -> NDArray[np.float64]:
    """theta*(delta) = argmax_theta beta(theta) cos(theta - delta), rad: Newton on the
    stationarity condition from the hull vertex, each step clipped to a few sampling steps."""
    xp = namespace(delta)
    return _support(reflection, xp.asarray(delta, dtype=float) if xp is np else xp.asarray(delta))[0]


def _support(reflection: Reflection, delta: Any) -> tuple[Any, ...]:
    """theta*(delta) and, there, beta, beta', beta'', sin(theta - delta), cos(theta - delta)."""
    xp = namespace(delta)
    if reflection.ideal:
        one = xp.ones_like(delta)
        return delta + 0.0, one, 0.0 * one, 0.0 * one, 0.0 * one, one
    theta = support_vertex(reflection, delta)
    clip = 4 * 2 * np.pi / HULL_POINTS
    # theta - delta = u + (phi - delta): its sine and cosine from u's, one pair of trig calls per step.
    w = reflection.phi - delta
    sin_w, cos_w = xp.sin(w), xp.cos(w)
    start = theta
    for i in range(INNER_NEWTON + 1):
        u = theta - reflection.phi
        sin_u, cos_u = xp.sin(u), xp.cos(u)
        beta, d1, d2 = reflection._derivatives(sin_u, cos_u)
        sin = sin_u * cos_w + cos_u * sin_w
        cos = cos_u * cos_w - sin_u * sin_w
        if i == 0:
            f_start = beta * cos
        if i == INNER_NEWTON:
            break
        f1 = d1 * cos - beta * sin
        f2 = d2 * cos - 2 * d1 * sin - beta * cos
        concave = f2 < 0
        step = xp.where(concave, -f1 / xp.where(concave, f2, -1.0), xp.sign(f1) * clip)
        theta = theta + xp.clip(step, -clip, clip)
    # Newton from a hull vertex stays at that vertex's local maximum; should it ever end lower
    # than where it started (beyond rounding), the vertex is kept.
    worse = beta * cos < f_start - _precise(delta, 1e-12, 1e-6)
    if may_hold(xp, worse):
        theta = xp.where(worse, start, theta)
        beta, d1, d2 = reflection.derivatives(theta)
        sin, cos = xp.sin(theta - delta), xp.cos(theta - delta)
    return theta, beta, d1, d2, sin, cos


def stationarity(reflection: Reflection, theta: ArrayLike, delta: ArrayLike) -> NDArray:
    """d/dtheta [beta(theta) cos(theta - delta)] at theta: 0 at theta*(delta) (tests)."""
    xp = namespace(theta, delta)
    beta, d1, _ = reflection.derivatives(theta)
    u = xp.asarray(theta) - xp.asarray(delta)
    return d1 * xp.cos(u) - beta * xp.sin(u)


def _direction_terms(reflection: Reflection, r: Any, gamma: Any, psi: Any) -> tuple[Any, Any, Any, Any]:
    """At direction psi (...,): theta*_i (..., M), and sum_i r_i g, g', g'' of (psi - gamma_i)."""
    xp = namespace(psi)
    theta, beta, d1, d2, sin, cos = _support(reflection, psi[..., None] - gamma)
    g = beta * cos
    g1 = beta * sin  # envelope theorem: dg/ddelta = partial f / partial delta at theta*
    f_td = d1 * sin + beta * cos
    f_tt = d2 * cos - 2 * d1 * sin - beta * cos
    g2 = -beta * cos - f_td**2 / xp.where(f_tt < 0, f_tt, -np.inf)
    return theta, (r * g).sum(-1), (r * g1).sum(-1), (r * g2).sum(-1)


def best_phases(reflection: Reflection, a0: ArrayLike, c: ArrayLike) -> tuple[NDArray[np.float64], NDArray]:
    """The phases theta (..., M), rad, maximising ``|a0 + sum_i c_i beta(theta_i) e^{j theta_i}|``,
    and that modulus (...,); ``a0`` (...,) and ``c`` (..., M) complex, as from
    ``channel.cascade_coefficients`` (see the module docstring for the method). NumPy or JAX
    arrays (under ``jax.jit`` and ``jax.vmap``): fixed iteration counts, no branch on values."""
    xp = namespace(a0, c)
    a0 = _as_complex(xp, a0)
    c = _as_complex(xp, c)
    r, gamma = xp.abs(c), xp.angle(c)
    a_abs, a_arg = xp.abs(a0), xp.angle(a0)
    psi = _coarse_direction(reflection, a0, c, r)
    radius = xp.full(psi.shape, 2 * np.pi / PSI_GRID, dtype=psi.dtype)
    # F is a sum of |a0| + sum_i r_i terms of modulus <= 1 each: its rounding error.
    rounding = _precise(r, _ROUNDING, _ROUNDING_32) * (a_abs + r.sum(-1))
    theta, G, G1, G2 = _direction_terms(reflection, r, gamma, psi)
    F = a_abs * xp.cos(psi - a_arg) + G

    def newton_step(state: tuple[Any, ...]) -> Any:
        psi, _, G1, G2, _, radius = state
        F1 = -a_abs * xp.sin(psi - a_arg) + G1
        F2 = -a_abs * xp.cos(psi - a_arg) + G2
        return xp.clip(xp.where(F2 < 0, -F1 / xp.where(F2 < 0, F2, -1.0), xp.sign(F1) * radius), -radius, radius)

    def advance(state: tuple[Any, ...], step: Any) -> tuple[Any, ...]:
        psi, F, G1, G2, theta, radius = state
        trial = psi + step
        theta_t, G_t, G1_t, G2_t = _direction_terms(reflection, r, gamma, trial)
        F_t = a_abs * xp.cos(trial - a_arg) + G_t
        # A step that lowers F beyond rounding was too long (F is not concave there, or has a
        # corner): stay, and quarter the radius.
        accept = F_t >= F - rounding
        psi, F, G1, G2 = (xp.where(accept, new, old) for new, old in ((trial, psi), (F_t, F), (G1_t, G1), (G2_t, G2)))
        theta = xp.where(accept[..., None], theta_t, theta)
        return psi, F, G1, G2, theta, xp.where(accept, radius, radius / 4)

    state = (psi, F, G1, G2, theta, radius)
    if xp is np:
        for _ in range(OUTER_NEWTON):
            step = newton_step(state)
            if np.all(np.abs(step) < STEP_TOLERANCE):
                break  # the steps left would move psi by less than the tolerance
            state = advance(state, step)
    else:
        # All OUTER_NEWTON iterations, as one loop for XLA (unrolled, they cost 4 s to compile).
        import jax

        state = jax.lax.fori_loop(0, OUTER_NEWTON, lambda _, s: advance(s, newton_step(s)), state)
    theta = state[4]
    S = a0 + (c * reflection.coefficient(theta)).sum(-1)
    return theta, xp.abs(S)


def _coarse_direction(reflection: Reflection, a0: Any, c: Any, r: Any) -> Any:
    """The best of ``PSI_GRID`` directions psi for F, with g from its Fourier series:
    sum_i r_i g(psi - arg c_i) = sum_k g_k z_k e^{j k psi}, z_k = sum_i r_i e^{-j k arg c_i}."""
    xp = namespace(c)
    unit = xp.conj(c) / xp.where(r > 0, r, 1.0)
    power = r.astype(c.dtype)
    z = []
    for _ in range(HARMONICS + 1):
        z.append(power.sum(-1))
        power = power * unit
    psi = np.arange(PSI_GRID) * (2 * np.pi / PSI_GRID)
    weights = reflection.harmonics * np.where(np.arange(HARMONICS + 1) > 0, 2.0, 1.0)
    waves = np.exp(1j * np.multiply.outer(np.arange(HARMONICS + 1), psi))
    scan = (xp.stack(z, axis=-1) * _constant(xp, weights, c)) @ _constant(xp, waves, c)
    F = scan.real + (xp.conj(a0)[..., None] * _constant(xp, np.exp(1j * psi), c)).real
    return _constant(xp, psi, r)[xp.argmax(F, axis=-1)]


@functools.lru_cache(maxsize=64)
def level_hull(reflection: Reflection, L: int) -> tuple[NDArray[np.int64], NDArray[np.complex128], NDArray[np.float64]]:
    """The convex hull of a b-bit RIS's L reflection coefficients ``P_l = beta(2 pi l / L)
    e^{j 2 pi l / L}``, counter-clockwise: its vertices' level indices (H,), the vertices
    (H,) complex and the direction (rad, in [0, 2 pi)) of the outward normal of the edge from
    vertex e to vertex e + 1 (H,)."""
    points = reflection.coefficient(np.arange(L) * (2 * np.pi / L))
    levels = convex_hull(points)
    vertices = points[levels]
    normal = np.mod(np.angle(np.roll(vertices, -1) - vertices) - np.pi / 2, 2 * np.pi)
    return levels, vertices, normal


def best_levels(reflection: Reflection, L: int, a0: ArrayLike, c: ArrayLike) -> tuple[NDArray[np.int64], NDArray]:
    """The exact maximiser of ``|a0 + sum_i c_i P_{l_i}|`` over the L^M level assignments of a
    b-bit practical RIS (``level_hull``), and that modulus; ``a0`` (...,), ``c`` (..., M), NumPy
    or JAX arrays.

    For a direction psi element i takes the hull vertex e with the largest Re(e^{-j psi} c_i
    V_e); it moves from vertex e to e + 1 where psi - arg c_i crosses edge e's normal. Sweeping
    psi once around from arg a0 crosses the M H normals in the order of their offsets
    ``(arg c_i + n_e - arg a0) mod 2 pi``, each adding ``c_i (V_{e+1} - V_e)`` to the running
    sum; the largest modulus among the sums is the optimum (the module docstring). With unit
    amplitude the hull is all L levels and this is ``phases.optimal_levels``' sweep."""
    xp = namespace(a0, c)
    a0 = _as_complex(xp, a0)
    c = _as_complex(xp, c)
    levels_v, vertices, normal = level_hull(reflection, L)
    H = len(vertices)
    M = c.shape[-1]
    offsets = xp.mod(xp.angle(c)[..., None] + _constant(xp, normal, c.real) - xp.angle(a0)[..., None, None], 2 * np.pi)
    first = xp.argmin(offsets, axis=-1)  # the vertex each element holds at psi = arg a0
    s0 = a0 + (c * _constant(xp, vertices, c)[first]).sum(-1)
    deltas = c[..., None] * _constant(xp, np.roll(vertices, -1) - vertices, c)
    flat = offsets.reshape(*offsets.shape[:-2], M * H)
    # XLA's CPU argsort is slow: in JAX one sort of integer keys (``unit_order``) orders the offsets.
    order = np.argsort(flat, axis=-1) if xp is np else unit_order(flat * (1 / (2 * np.pi)))
    sums = s0[..., None] + xp.cumsum(xp.take_along_axis(deltas.reshape(flat.shape), order, axis=-1), axis=-1)
    magnitude = xp.abs(sums)
    k = xp.argmax(magnitude, axis=-1)
    # A crossing is taken only if it beats the start by more than the running sums' rounding.
    gain = 1 + _precise(c.real, 1e-12, 1e-6)
    better = xp.take_along_axis(magnitude, k[..., None], axis=-1)[..., 0] > xp.abs(s0) * gain
    # The inverse permutation: each normal's place in the sweep.
    places = xp.broadcast_to(xp.arange(M * H), order.shape)
    if xp is np:
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, places, axis=-1)
    else:
        rank = xp.put_along_axis(xp.empty_like(order), order, places, axis=-1, inplace=False)
    crossed = (rank.reshape(offsets.shape) <= k[..., None, None]).sum(-1) * better[..., None]
    levels = xp.asarray(levels_v)[(first + crossed) % H]
    points = reflection.coefficient(levels * (2 * np.pi / L))
    return levels, xp.abs(a0 + (c * points).sum(-1))
