"""Properties of the Biot–Savart point-vortex kernel, for any Krasny core δ ≥ 0 (MODEL.md).

Every tolerance is round-off: a small multiple of ε times the sum of the magnitudes of the terms
involved (see vortex_oracle), so a wrong sign, a missing term or a lost factor fails by O(1).
"""

from __future__ import annotations

import math

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.kernels import BEYOND_DOUBLE
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from vortex_oracle import EPS, INV_TWO_PI, abs_scale, perturbation_scale

SETTINGS = settings(max_examples=60, deadline=None)

# Point coordinates on a 2⁻³⁰ grid in [-4, 4]: distinct points are then at least ~1e-9 apart, so no
# singular pair overflows (a pair 1e-160 apart with δ = 0 would give an infinite velocity). Shifts,
# rotations and pair centres below are arbitrary floats.
coord = st.integers(-(2**32), 2**32).map(lambda k: k * 2.0**-30)
anyfloat = st.floats(-4.0, 4.0, allow_nan=False, allow_infinity=False)
# Circulations on a 2⁻²⁰ grid in [-3, 3] (no subnormals, whose products lose all relative precision).
circ = st.integers(-3 * 2**20, 3 * 2**20).map(lambda k: k * 2.0**-20)
deltas = st.one_of(st.just(0.0), st.floats(1e-6, 2.0))


@st.composite
def vortex_sets(draw, min_size: int = 2, max_size: int = 40):
    n = draw(st.integers(min_size, max_size))
    pts = draw(arrays(float, (n, 2), elements=coord))
    gam = draw(arrays(float, n, elements=circ))
    return pts, gam


# --- pair antisymmetry -------------------------------------------------------------------------

@SETTINGS
@given(a=arrays(float, 2, elements=anyfloat), b=arrays(float, 2, elements=anyfloat), g=circ, delta=deltas)
@example(a=np.zeros(2), b=np.full(2, 5e-324), g=9.5367431640625e-07, delta=0.0)  # found under hypothesis 6.100
def test_pair_interaction_is_antisymmetric(a, b, g, delta):
    # The velocity that b induces at a is minus the one a induces at b, for equal circulations:
    # K(−Δ) = −K(Δ). Float subtraction is sign-symmetric, so this holds bit for bit. A pair so close
    # that the velocity overflows is an error both ways (a subnormal pair had blamed gamma as "not
    # finite": its circulation in the pair's unit overflowed).
    try:
        uab = ah.induced_velocity(a[None], b[None], [g], delta)
    except ValueError as e:
        assert str(e) == BEYOND_DOUBLE
        for call in (lambda: ah.induced_velocity(b[None], a[None], [g], delta),
                     lambda: ah.self_induced_velocity(np.stack([a, b]), [g, g], delta)):
            with pytest.raises(ValueError, match="beyond double precision"):
                call()
        return
    uba = ah.induced_velocity(b[None], a[None], [g], delta)
    np.testing.assert_array_equal(uab, -uba)
    # ... and the pair is the self-induction of the set {a, b}.
    both = ah.self_induced_velocity(np.stack([a, b]), [g, g], delta)
    np.testing.assert_array_equal(both, np.vstack([uab, uba]))


# --- invariants of a set of free vortices ------------------------------------------------------

@SETTINGS
@given(vs=vortex_sets(), delta=deltas)
def test_linear_and_angular_impulse_are_conserved(vs, delta):
    pts, gam = vs
    vel = ah.self_induced_velocity(pts, gam, delta)
    n = len(gam)
    scale = abs_scale(pts, pts, gam, delta)  # typical |velocity| per vortex
    tol = (2 * n + 8) * EPS * np.sum(np.abs(gam) * scale)
    # Linear impulse: ΣΓu = ΣΓv = 0.
    assert abs(np.sum(gam * vel[:, 0])) <= tol
    assert abs(np.sum(gam * vel[:, 1])) <= tol
    # Angular impulse: ΣΓ (x u + y v) = 0.
    radius = np.abs(pts).sum(axis=1)
    tol_ang = (2 * n + 8) * EPS * np.sum(np.abs(gam) * radius * scale)
    assert abs(np.sum(gam * (pts[:, 0] * vel[:, 0] + pts[:, 1] * vel[:, 1]))) <= tol_ang


def test_impulse_check_detects_a_broken_kernel():
    # The conservation test above can fail: a kernel that loses the 1/r² (here, a uniform stream
    # added to every vortex) violates ΣΓu = 0 by O(1), far above the round-off tolerance.
    rng = np.random.default_rng(1)
    pts, gam = rng.uniform(-1, 1, (20, 2)), rng.uniform(0.5, 1.0, 20)
    vel = ah.self_induced_velocity(pts, gam, 0.1) + [0.01, 0.0]
    tol = 48 * EPS * np.sum(np.abs(gam) * abs_scale(pts, pts, gam, 0.1))
    assert abs(np.sum(gam * vel[:, 0])) > 1e6 * tol


# --- symmetries ---------------------------------------------------------------------------------

@SETTINGS
@given(vs=vortex_sets(min_size=1), tg=arrays(float, (5, 2), elements=coord),
       shift=arrays(float, 2, elements=anyfloat), delta=deltas)
def test_translation_invariance(vs, tg, shift, delta):
    src, gam = vs
    base = ah.induced_velocity(tg, src, gam, delta)
    moved = ah.induced_velocity(tg + shift, src + shift, gam, delta)
    size = 2 * (np.abs(np.vstack([tg, src])).max() + np.abs(shift).max())
    tol = (2 * len(gam) + 16) * EPS * perturbation_scale(tg, src, gam, delta, size)
    assert np.all(np.abs(moved - base) <= tol[:, None])


@SETTINGS
@given(vs=vortex_sets(min_size=1), tg=arrays(float, (5, 2), elements=coord),
       phi=st.floats(-math.pi, math.pi), delta=deltas)
def test_rotation_equivariance(vs, tg, phi, delta):
    # Rotating every point by R rotates every velocity by R: K(RΔ) = R K(Δ).
    src, gam = vs
    c, s = math.cos(phi), math.sin(phi)
    rot = np.array([[c, -s], [s, c]])
    base = ah.induced_velocity(tg, src, gam, delta)
    turned = ah.induced_velocity(tg @ rot.T, src @ rot.T, gam, delta)
    size = 4 * np.abs(np.vstack([tg, src])).max()
    tol = (2 * len(gam) + 16) * EPS * perturbation_scale(tg, src, gam, delta, size)
    assert np.all(np.abs(turned - base @ rot.T) <= tol[:, None])


@SETTINGS
@given(vs=vortex_sets(min_size=1), tg=arrays(float, (6, 2), elements=coord),
       g2=arrays(float, 40, elements=circ), a=circ, b=circ, delta=deltas)
def test_linearity_in_circulation(vs, tg, g2, a, b, delta):
    src, g1 = vs
    g2 = g2[: len(g1)]
    combo = ah.induced_velocity(tg, src, a * g1 + b * g2, delta)
    parts = a * ah.induced_velocity(tg, src, g1, delta) + b * ah.induced_velocity(tg, src, g2, delta)
    n = len(g1)
    tol = (n + 8) * EPS * (
        abs_scale(tg, src, np.abs(a * g1) + np.abs(b * g2), delta)
        + abs_scale(tg, src, np.abs(a * g1 + b * g2), delta)
    )
    assert np.all(np.abs(combo - parts) <= tol[:, None])
    # Scaling by a power of two is exact in binary floating point, so it must be bit-exact.
    np.testing.assert_array_equal(
        ah.induced_velocity(tg, src, 4.0 * g1, delta), 4.0 * ah.induced_velocity(tg, src, g1, delta)
    )


# --- the analytic pairs -------------------------------------------------------------------------

def _pair_speed(gamma: float, d: float, delta: float) -> float:
    return gamma * d / (2 * math.pi * (d * d + delta * delta))


@SETTINGS
@given(c=arrays(float, 2, elements=anyfloat), d=st.floats(1e-2, 3.0), phi=st.floats(-math.pi, math.pi),
       g=st.floats(0.05, 3.0), sign=st.sampled_from([1.0, -1.0]), delta=deltas)
def test_co_rotating_pair(c, d, phi, g, sign, delta):
    # Two equal vortices Γ a distance d apart rotate about their midpoint, each at speed
    # Γ d / (2π (d² + δ²)), perpendicular to the line joining them: clockwise for Γ > 0.
    gamma = sign * g
    e = np.array([math.cos(phi), math.sin(phi)])
    pts = np.stack([c + 0.5 * d * e, c - 0.5 * d * e])
    vel = ah.self_induced_velocity(pts, [gamma, gamma], delta)
    sep = pts[0] - pts[1]
    dist = float(np.hypot(*sep))
    speed = _pair_speed(abs(gamma), dist, delta)
    tol = 64 * EPS * speed * (1 + np.abs(c).max() / dist)
    # Equal and opposite: the midpoint does not move.
    assert np.all(np.abs(vel[0] + vel[1]) <= tol)
    for i in (0, 1):
        assert abs(float(np.hypot(*vel[i])) - speed) <= tol
        r = pts[i] - 0.5 * (pts[0] + pts[1])
        assert abs(float(r @ vel[i])) <= tol * dist  # perpendicular to the radius
        cross = r[0] * vel[i][1] - r[1] * vel[i][0]   # > 0 is counter-clockwise
        assert math.copysign(1.0, cross) == -math.copysign(1.0, gamma)
    # The angular velocity is Γ / (π (d² + δ²)), clockwise for Γ > 0.
    omega = -(sep[0] * (vel[0] - vel[1])[1] - sep[1] * (vel[0] - vel[1])[0]) / dist**2
    assert abs(omega - gamma / (math.pi * (dist**2 + delta**2))) <= 8 * tol / dist


@SETTINGS
@given(c=arrays(float, 2, elements=anyfloat), d=st.floats(1e-2, 3.0), phi=st.floats(-math.pi, math.pi),
       g=st.floats(0.05, 3.0), delta=deltas)
def test_translating_opposite_pair(c, d, phi, g, delta):
    # Γ at r1 and −Γ at r2 translate together along a straight line, perpendicular to r1 − r2, at
    # speed Γ d / (2π (d² + δ²)); the velocity is −Γ K(r1 − r2) = Γ (−Δy, Δx)/(2π(d² + δ²)).
    e = np.array([math.cos(phi), math.sin(phi)])
    pts = np.stack([c + 0.5 * d * e, c - 0.5 * d * e])
    vel = ah.self_induced_velocity(pts, [g, -g], delta)
    np.testing.assert_array_equal(vel[0], vel[1])  # exactly the same velocity: no rotation
    sep = pts[0] - pts[1]
    dist = float(np.hypot(*sep))
    expect = g * np.array([-sep[1], sep[0]]) / (2 * math.pi * (dist**2 + delta**2))
    tol = 64 * EPS * _pair_speed(g, dist, delta) * (1 + np.abs(c).max() / dist)
    assert np.all(np.abs(vel[0] - expect) <= tol)


def test_pair_directions_follow_the_clockwise_convention():
    # Explicit orientations (MODEL.md: Γ > 0 is clockwise; a unit vortex at the origin induces
    # v = −1/(2π) at (1, 0)).
    u = ah.induced_velocity([[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0]], [1.0])
    np.testing.assert_allclose(u, [[0.0, -INV_TWO_PI], [INV_TWO_PI, 0.0]], rtol=0, atol=1e-17)
    # Clockwise vortex above, counter-clockwise below (like a plate's starting vortex above its
    # image): between them the flow runs along −x, so the pair moves upstream, along −x.
    vel = ah.self_induced_velocity([[0.0, 0.5], [0.0, -0.5]], [1.0, -1.0])
    np.testing.assert_allclose(vel, [[-INV_TWO_PI, 0.0], [-INV_TWO_PI, 0.0]], rtol=1e-15, atol=1e-17)
    # Two clockwise vortices side by side: the right one moves down, the left one up.
    vel = ah.self_induced_velocity([[0.5, 0.0], [-0.5, 0.0]], [1.0, 1.0], 0.5)
    speed = 1.0 / (2 * math.pi * 1.25)
    np.testing.assert_allclose(vel, [[0.0, -speed], [0.0, speed]], rtol=1e-15, atol=1e-17)


@pytest.mark.parametrize("delta", [0.0, 0.3])
def test_self_term_is_zero(delta):
    # A lone vortex does not move itself, for any core; a coincident pair with δ = 0 adds nothing.
    np.testing.assert_array_equal(ah.self_induced_velocity([[0.2, 0.7]], [3.0], delta), [[0.0, 0.0]])
    vel = ah.self_induced_velocity([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], [1.0, 2.0, 1.0], delta)
    np.testing.assert_array_equal(vel[0], vel[1])
    # the coincident pair adds nothing (zero numerator, for any core); only the vortex 1 m to the
    # right counts, through the Krasny kernel: v = Γ/(2π (1 + δ²))
    np.testing.assert_allclose(vel[0], [0.0, INV_TWO_PI / (1.0 + delta**2)], rtol=1e-15, atol=1e-300)


@SETTINGS
@given(vs=vortex_sets(min_size=1, max_size=30), tg=arrays(float, (4, 2), elements=coord), delta=deltas)
def test_far_field_is_a_single_vortex(vs, tg, delta):
    # Seen from far away, a cluster acts as one vortex of the total circulation at its centre (when the
    # total is not small), with relative error O(size / distance).
    src, gam = vs
    total = gam.sum()
    assume(abs(total) > 0.1 * np.abs(gam).sum())
    far = 1e4 * (tg / np.maximum(np.hypot(tg[:, :1], tg[:, 1:]), 1e-3) + [[1.0, 0.0]])
    assume(np.all(np.hypot(far[:, 0], far[:, 1]) > 5e3))
    centre = (gam[:, None] * src).sum(axis=0) / total
    one = ah.induced_velocity(far, centre[None], [total], delta)
    many = ah.induced_velocity(far, src, gam, delta)
    dist = np.hypot(*(far - centre).T)
    spread = np.abs(src - centre).max() + delta
    rel = (np.abs(gam).sum() / abs(total)) * (spread / dist) ** 2 * 4 + 1e-12
    assert np.all(np.abs(many - one) <= (rel * np.abs(total) / (2 * math.pi * dist))[:, None])
