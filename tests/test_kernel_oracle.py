"""The Rust direct sums against a plain NumPy oracle and exact rational arithmetic, and their
bit-for-bit determinism across thread counts and tilings. Every call asks for method="direct",
since "auto" may choose the FMM for large sets.

Relative errors of a sum are measured against the sum of the magnitudes of its terms (its condition
scale, vortex_oracle.abs_scale), because a sum that cancels has no meaningful relative error of its own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from fractions import Fraction
from pathlib import Path

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import _core
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from vortex_oracle import EPS, INV_TWO_PI, abs_scale, pair_terms, velocity

PATHS = ["scalar", "avx2", "avx512-div", "avx512"]


def _cloud(rng, n, spread=1.0):
    return rng.uniform(-spread, spread, (n, 2)), rng.standard_normal(n)


@pytest.mark.parametrize("delta", [0.0, 1e-3, 0.1])
@pytest.mark.parametrize(("m", "n"), [(1, 1), (7, 3), (8, 50), (9, 50), (31, 200), (33, 200), (120, 3000), (1000, 1000)])
def test_induced_velocity_matches_numpy(m, n, delta):
    rng = np.random.default_rng(1000 * m + n)
    tg, _ = _cloud(rng, m)
    src, gam = _cloud(rng, n)
    got = ah.induced_velocity(tg, src, gam, delta, method="direct")
    want = velocity(tg, src, gam, delta)
    scale = abs_scale(tg, src, gam, delta)
    assert got.shape == (m, 2)
    assert np.all(np.abs(got - want) <= 1e-14 * scale[:, None])


@pytest.mark.parametrize("delta", [0.0, 1e-2])
@pytest.mark.parametrize("n", [2, 33, 2000])
def test_self_induced_velocity_matches_numpy(n, delta):
    rng = np.random.default_rng(n)
    pts, gam = _cloud(rng, n)
    got = ah.self_induced_velocity(pts, gam, delta, method="direct")
    want = velocity(pts, pts, gam, delta)  # the 0/0 rule drops the self-term
    scale = abs_scale(pts, pts, gam, delta)
    assert np.all(np.abs(got - want) <= 1e-14 * scale[:, None])
    # On random clouds the sums barely cancel, so the error is small against the velocities too.
    assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()


@settings(max_examples=50, deadline=None)
@given(
    tg=arrays(float, st.tuples(st.integers(1, 40), st.just(2)), elements=st.floats(-1e3, 1e3)),
    src=arrays(float, st.tuples(st.integers(1, 40), st.just(2)), elements=st.floats(-1e3, 1e3)),
    delta=st.one_of(st.just(0.0), st.floats(1e-6, 10.0)),
    data=st.data(),
)
def test_random_inputs_match_numpy(tg, src, delta, data):
    gam = data.draw(arrays(float, len(src), elements=st.floats(-1e2, 1e2)))
    with np.errstate(over="ignore", invalid="ignore"):
        want = velocity(tg, src, gam, delta)
        scale = abs_scale(tg, src, gam, delta)
    finite = np.isfinite(want).all(axis=1) & np.isfinite(scale)  # pairs closer than ~1e-154 overflow
    # the plain formula counts a pair whose r² + δ² underflows (|Δ| below ~1e-154) as coincident; the
    # package sums such clouds in a power-of-two unit and gets them right (tests/test_bad_input.py)
    dist = pair_terms(tg, src, gam, delta)[2]
    finite &= ~((dist > 0.0) & (dist * dist + delta * delta < np.finfo(float).tiny)).any(axis=1)
    try:
        got = ah.induced_velocity(tg, src, gam, delta, method="direct")
    except ValueError as e:  # a term Γ/r² beyond double precision (a pair 2.5e-154 m apart, Γ = 12)
        assert "beyond double precision" in str(e) and not np.isfinite(want).all()
        return
    assert np.all(np.abs(got - want)[finite] <= 1e-14 * scale[finite, None] + 1e-300)


def test_a_term_beyond_double_precision_is_an_error_not_inf():
    # found by the test above: Γ/r² = 12/(2.5e-154)² overflows though Γ Δx/r² would not
    with np.errstate(over="ignore", invalid="ignore"):
        assert not np.isfinite(velocity(np.zeros((1, 2)), np.array([[2.48719248e-154, 0.0]]), np.array([12.0]),
                                        0.0)).all()
    with pytest.raises(ValueError, match="beyond double precision"):
        ah.induced_velocity(np.zeros((1, 2)), [[1.0, 0.0], [2.48719248e-154, 0.0]], [12.0, 12.0], method="direct")


@pytest.mark.parametrize("method", ["direct", "fmm"])
@pytest.mark.parametrize("n", [700, 1000, 4000])
def test_the_self_sum_of_a_cloud_beyond_the_reciprocal_range_matches_the_one_way_sum(n, method):
    # A review found the two-way self-sums (768-16,384 points direct, and the FMM's near field)
    # forming 1/r² = 1e320 → inf before the product with Γ = 1e-200: NaN at core level, and a
    # "beyond double precision" error from the package, though every term Γ/r = 1e-40 is finite.
    x = np.arange(n, dtype=float)
    x[40] = 1e-160
    p = np.c_[x, np.zeros(n)]
    g = np.full(n, 1e-200)
    got = _core.self_induced_velocity(p, g, 0.0, method, 1e-10)
    want = _core.induced_velocity(p, p, g, 0.0, "direct", 1e-10)  # one way; the self-term is 0
    assert np.isfinite(got).all()
    assert got[0, 1] == pytest.approx(1e-200 / (2 * np.pi * 1e-160), rel=1e-14)
    assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()
    public = ah.self_induced_velocity(p, g, 0.0, method=method)
    assert np.abs(public - want).max() <= 1e-13 * np.abs(want).max()


# --- one pair against exact rational arithmetic ---------------------------------------------------

def _exact_pair(t, s, g, delta):
    """(u, v) of one pair in exact arithmetic (with the double 1/(2π) of the code), as Fractions."""
    dx = Fraction(t[0]) - Fraction(s[0])
    dy = Fraction(t[1]) - Fraction(s[1])
    r2 = dx * dx + dy * dy + Fraction(delta) ** 2
    w = Fraction(g) / r2 * Fraction(INV_TWO_PI)
    return w * dy, -w * dx


@pytest.mark.parametrize("delta", [0.0, 0.05])
def test_one_pair_is_within_1e15_of_exact_and_of_the_plain_formula(delta):
    rng = np.random.default_rng(7)
    worst_exact = worst_plain = worst_numpy = 0.0
    for _ in range(1500):
        t, s = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        g = float(rng.standard_normal())
        got = ah.induced_velocity(t[None], s[None], [g], delta, method="direct")[0]
        plain = velocity(t[None], s[None], [g], delta)[0]
        exact = _exact_pair(t, s, g, delta)
        for k in (0, 1):
            e = float(exact[k])
            worst_exact = max(worst_exact, abs(float((Fraction(got[k]) - exact[k]) / exact[k])))
            worst_numpy = max(worst_numpy, abs(float((Fraction(plain[k]) - exact[k]) / exact[k])))
            worst_plain = max(worst_plain, abs(got[k] - plain[k]) / abs(e))
    assert worst_exact <= 1e-15, worst_exact
    assert worst_plain <= 1e-15, worst_plain
    # The plain formula itself rounds 7 times; the kernel is no less accurate than it.
    assert worst_exact <= max(worst_numpy, 4 * EPS)


# --- every SIMD path, and determinism across threads ----------------------------------------------

_PROBE = textwrap.dedent(
    """
    import hashlib, json, sys
    import numpy as np
    import aeroharvest as ah
    from aeroharvest import _core
    sys.path.insert(0, sys.argv[1])
    from vortex_oracle import velocity, abs_scale
    rng = np.random.default_rng(5)
    pts, gam = rng.uniform(-1, 1, (3001, 2)), rng.standard_normal(3001)
    tg = rng.uniform(-1, 1, (120, 2))
    wake, wg = rng.uniform(-1, 3, (30000, 2)), 1e-2 * rng.standard_normal(30000)
    small, sg = rng.uniform(-1, 1, (37, 2)), rng.standard_normal(37)
    cases = {
        "self_reg": ah.self_induced_velocity(pts, gam, 0.01, method="direct"),
        "self_sing": ah.self_induced_velocity(pts, gam, 0.0, method="direct"),
        "plate_wake": ah.induced_velocity(tg, wake, wg, 0.0, method="direct"),
        # 200 targets: wide tiles on one thread, narrow ones on two.
        "mid_wake": ah.induced_velocity(pts[:200], wake, wg, 0.0, method="direct"),
        "serial": ah.self_induced_velocity(small, sg, 0.0, method="direct"),
    }
    # Accuracy of this path against the plain formula.
    err = 0.0
    for t, s, g, d, got in [(pts[:300], pts, gam, 0.01, cases["self_reg"][:300]),
                            (tg, wake, wg, 0.0, cases["plate_wake"]),
                            (small, small, sg, 0.0, cases["serial"])]:
        err = max(err, float((np.abs(got - velocity(t, s, g, d)) / abs_scale(t, s, g, d)[:, None]).max()))
    print(json.dumps({
        "threads": _core.thread_count(),
        "simd": getattr(_core, "simd_level", lambda: None)(),
        "err": err,
        "hash": {k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest() for k, v in cases.items()},
    }))
    """
)


def _probe(threads: int, simd: str) -> dict:
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads), AEROHARVEST_SIMD=simd)
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(Path(__file__).parent)],
        env=env, check=True, capture_output=True, text=True, timeout=300,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize("simd", PATHS)
def test_bit_identical_for_one_and_two_threads(simd):
    if PATHS.index(simd) > PATHS.index(_core.simd_level()):
        pytest.skip(f"this CPU (or AEROHARVEST_SIMD) runs at most {_core.simd_level()}, not {simd}")
    one, two = _probe(1, simd), _probe(2, simd)
    assert (one["threads"], two["threads"]) == (1, 2)  # the setting took effect
    assert one["simd"] == two["simd"] == simd  # the path under test is the one that ran
    assert one["hash"] == two["hash"]
    assert max(one["err"], two["err"]) <= 1e-14


def test_result_does_not_depend_on_neighbouring_targets():
    # A target's velocity is computed the same whatever lane, tile or rayon task it falls in.
    rng = np.random.default_rng(3)
    wake, wg = rng.uniform(-1, 3, (20000, 2)), rng.standard_normal(20000)
    tg = rng.uniform(-1, 1, (777, 2))
    full = ah.induced_velocity(tg, wake, wg, 0.0, method="direct")
    for a, b in [(0, 1), (5, 6), (3, 40), (100, 777), (776, 777)]:
        np.testing.assert_array_equal(ah.induced_velocity(tg[a:b], wake, wg, 0.0, method="direct"), full[a:b])


def test_thread_count_is_reported():
    assert _core.thread_count() >= 1
