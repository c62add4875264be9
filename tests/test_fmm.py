"""The fast multipole method (rust/fmm.rs) against the direct sum, through the public kernels.

Error measure (the one the FMM's ``tol`` promises):

    err = max_i max(|u_i − u_direct,i|, |v_i − v_direct,i|) / max_i max(|u_direct,i|, |v_direct,i|)

i.e. the largest error of any velocity component at any target, relative to the largest velocity
component of the exact (direct) field. It must be ≤ tol.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import _core
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

TOLS = [1e-6, 1e-8, 1e-10, 1e-12, 1e-13]


# ---------------------------------------------------------------------------------------------
# Clouds


def uniform(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.random((n, 2)), rng.standard_normal(n)


def clustered(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian blobs whose widths span four decades, one blob of equal-sign vortices."""
    k = max(1, n // 300)
    centres = rng.random((k, 2)) * 10.0
    widths = 10.0 ** rng.uniform(-4, 0, k)
    which = rng.integers(0, k, n)
    p = centres[which] + rng.standard_normal((n, 2)) * widths[which, None]
    g = np.where(which == 0, 1.0, rng.standard_normal(n))
    return p, g


def wake(rng: np.random.Generator, n: int, length: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """Two rolled-up wake sheets, 0.125 m apart at the plates (y = ±0.0625 m), ``length`` m long (a long thin cloud),
    with a spiral every 0.5 m and sinusoidal, anti-phase shed circulation."""
    per = n // 2
    s = np.arange(per) / per * length
    phase = np.mod(s / 0.5, 1.0)
    centre = np.floor(s / 0.5) * 0.5 + 0.25
    ang = 12.0 * phase + rng.uniform(0, 2 * np.pi)
    rad = 0.06 * np.sqrt(phase)
    pts, gam = [], []
    for sign in (1.0, -1.0):
        x = centre + rad * np.cos(ang)
        y = sign * (0.0625 + rad * np.sin(ang))
        pts.append(np.column_stack([x, y]))
        gam.append(sign * 0.01 * np.sin(6.0 * phase))
    return np.concatenate(pts), np.concatenate(gam)


def spirals(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tightly rolled-up spirals (points crowd toward each centre)."""
    k = max(1, n // 500)
    t = rng.random(n)
    which = rng.integers(0, k, n)
    r = 0.2 * t**2
    a = 40.0 * t
    c = np.column_stack([which * 1.0, np.zeros(n)])
    p = c + np.column_stack([r * np.cos(a), r * np.sin(a)])
    return p, 0.01 * (1.0 + t)


def with_near_duplicates(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A cloud in which a third of the points are exact copies and a third are 1e-12 m away."""
    p, g = uniform(rng, n)
    m = n // 3
    p[m : 2 * m] = p[:m]
    p[2 * m : 3 * m] = p[:m] + 1e-12 * rng.standard_normal((m, 2))
    return p, g


CLOUDS = {
    "uniform": uniform,
    "clustered": clustered,
    "wake": wake,
    "spirals": spirals,
    "duplicates": with_near_duplicates,
}


def rel_error(a: np.ndarray, ref: np.ndarray) -> float:
    scale = np.abs(ref).max()
    err = np.abs(a - ref).max()
    return float(err / scale) if scale > 0 else float(err)


def term_scale(t: np.ndarray, p: np.ndarray, g: np.ndarray, delta: float) -> float:
    """max over targets of Σ_k |Γ_k| r/(2π(r² + δ²)): the size of the terms of the sum (m/s), which
    is what the FMM's a-priori bounds are relative to. At a target where the field cancels, |u| can
    sit far below it, and no summation (the direct one included) is accurate relative to |u|."""
    d = t[:, None, :] - p[None, :, :]
    r2 = (d**2).sum(axis=2)
    r = np.sqrt(r2)
    with np.errstate(invalid="ignore", divide="ignore"):
        terms = np.where(r2 > 0, np.abs(g)[None, :] * r / (2 * np.pi * (r2 + delta**2)), 0.0)
    return float(terms.sum(axis=1).max())


# ---------------------------------------------------------------------------------------------
# Accuracy


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(sorted(CLOUDS)),
    n=st.integers(300, 4000),
    seed=st.integers(0, 2**32 - 1),
    tol=st.sampled_from(TOLS),
    delta=st.sampled_from([0.0, 1e-9, 1e-4, 0.25 / 30]),
)
def test_self_induction_within_tolerance(kind, n, seed, tol, delta):
    p, g = CLOUDS[kind](np.random.default_rng(seed), n)
    ref = ah.self_induced_velocity(p, g, delta, method="direct")
    got = ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol)
    assert np.all(np.isfinite(got))
    assert rel_error(got, ref) <= tol


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(sorted(CLOUDS)),
    n=st.integers(300, 4000),
    m=st.integers(1, 400),
    seed=st.integers(0, 2**32 - 1),
    tol=st.sampled_from(TOLS),
    delta=st.sampled_from([0.0, 1e-3]),
)
def test_distinct_targets_within_tolerance(kind, n, m, seed, tol, delta):
    """Error ≤ tol relative to the size of the terms (a handful of targets can sit where the
    field cancels: hypothesis found one target with |u| = 1e-4 under terms of 1, where the error
    relative to |u| was 2.4e-10 at tol 1e-10); also ≤ tol relative to max|u| once there are
    enough targets for that to be the field's scale."""
    rng = np.random.default_rng(seed)
    p, g = CLOUDS[kind](rng, n)
    lo, hi = p.min(axis=0), p.max(axis=0)
    t = lo + (hi - lo) * rng.random((m, 2))
    ref = ah.induced_velocity(t, p, g, delta, method="direct")
    got = ah.induced_velocity(t, p, g, delta, method="fmm", tol=tol)
    assert np.abs(got - ref).max() <= tol * term_scale(t, p, g, delta)
    if m >= 100:
        assert rel_error(got, ref) <= tol


def test_a_target_where_the_field_cancels():
    """The case hypothesis found: within tol of the terms' size, though not of its own tiny |u|."""
    rng = np.random.default_rng(1386)
    p, g = wake(rng, 1386)
    lo, hi = p.min(axis=0), p.max(axis=0)
    t = lo + (hi - lo) * rng.random((1, 2))
    ref = ah.induced_velocity(t, p, g, method="direct")
    got = ah.induced_velocity(t, p, g, method="fmm", tol=1e-10)
    scale = term_scale(t, p, g, 0.0)
    assert np.abs(ref).max() < 1e-3 * scale  # the terms cancel to 1e-4 of their size
    assert np.abs(got - ref).max() <= 1e-10 * scale


def _ring_about_a_centre() -> tuple[np.ndarray, np.ndarray, float]:
    """1,000 equal vortices on a unit circle about an opposite one of 0.99 of the strength that
    would hold the ring still: the field cancels to 2e-3 of its terms everywhere."""
    a = 2 * np.pi * np.arange(1000) / 1000
    p = np.vstack([np.column_stack([np.cos(a), np.sin(a)]), [[0.0, 0.0]]])
    return p, np.concatenate([np.ones(1000), [-999 / 2 * 0.99]]), 0.0


def _opposite_rows() -> tuple[np.ndarray, np.ndarray, float]:
    """Two rows of 1,000 opposite vortices 1e-6 apart, δ = 0.01: a dipole sheet (2e-5)."""
    x = np.linspace(0.0, 1.0, 1000)
    p = np.concatenate([np.column_stack([x, 0 * x]), np.column_stack([x, 0 * x + 1e-6])])
    return p, np.concatenate([np.ones(1000), -np.ones(1000)]), 0.01


def _dipole_pairs() -> tuple[np.ndarray, np.ndarray, float]:
    """1,500 random pairs of opposite vortices 1e-5 apart, δ = 0.01 (2e-5)."""
    rng = np.random.default_rng(1)
    c, a = rng.random((1500, 2)), rng.uniform(0, 2 * np.pi, 1500)
    p = np.concatenate([c, c + 1e-5 * np.column_stack([np.cos(a), np.sin(a)])])
    return p, np.concatenate([np.ones(1500), -np.ones(1500)]), 0.01


@pytest.mark.parametrize("cloud", [_ring_about_a_centre, _opposite_rows, _dipole_pairs])
@pytest.mark.parametrize("tol", [1e-6, 1e-10, 1e-13])
def test_a_field_that_cancels_everywhere_keeps_the_bound_on_its_terms(cloud, tol):
    # Found by an adversarial search (2026-12-24): where the field cancels over the whole cloud, the
    # error relative to max|u| reached 3-65 × tol (kernels.py says so); what the a-priori bounds
    # guarantee, tol × the terms' size, holds (measured at most 0.12 of it, on the ring).
    p, g, delta = cloud()
    ref = ah.self_induced_velocity(p, g, delta, method="direct")
    got = ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol)
    scale = term_scale(p, p, g, delta)
    assert np.abs(ref).max() < 3e-3 * scale  # the regime: |u| far below its terms everywhere
    assert np.abs(got - ref).max() <= tol * scale


def simulator_wake(rng: np.random.Generator, n: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """One wake sheet as the simulator sheds it: a vortex every `spacing` along x, rolling up into
    tight clusters every 200 spacings (points crowd to a few spacings of each centre), with a
    sinusoidal circulation."""
    s = np.arange(n) * spacing
    period = 200 * spacing
    phase = np.mod(s / period, 1.0)
    centre = (np.floor(s / period) + 0.5) * period
    r = 20 * spacing * phase**2 + 0.3 * spacing * rng.random(n)
    a = 30.0 * phase + rng.uniform(0, 2 * np.pi)
    p = np.column_stack([centre + r * np.cos(a), r * np.sin(a) + 0.1 * np.sin(s)])
    return p, 0.01 * np.sin(2 * np.pi * phase) + 1e-3 * rng.standard_normal(n)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(2000, 8000),
    seed=st.integers(0, 2**32 - 1),
    tol=st.sampled_from(TOLS),
    core=st.sampled_from([0.3, 1.0, 3.0]),
)
def test_core_correction_within_tolerance(n, seed, tol, core):
    """The Krasny core of the simulator (δ = spacing, and 0.3× and 3× it) carried into the far field by
    the core correction: still within tol of the direct sum."""
    spacing = 0.25 / 30
    p, g = simulator_wake(np.random.default_rng(seed), n, spacing)
    delta = core * spacing
    ref = ah.self_induced_velocity(p, g, delta, method="direct")
    got = ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol)
    assert rel_error(got, ref) <= tol


@pytest.mark.parametrize("tol", [1e-6, 1e-10, 1e-13])
@pytest.mark.parametrize("delta", [0.0, 1e-5, 0.25 / 30])
def test_large_wake_within_tolerance(tol, delta):
    """A 20,000-vortex, 100 m wake: a tree deep enough for every translation to be used."""
    p, g = wake(np.random.default_rng(1), 20_000)
    ref = ah.self_induced_velocity(p, g, delta, method="direct")
    got = ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol)
    assert rel_error(got, ref) <= tol


def test_plate_points_against_a_long_wake():
    """The simulator's case: 120 points on two plates against a 30,000-vortex wake."""
    rng = np.random.default_rng(2)
    p, g = wake(rng, 30_000, length=60.0)
    s = np.linspace(-0.5, 0.0, 60)
    plates = np.concatenate([np.column_stack([s, np.full(60, y)]) for y in (0.0625, -0.0625)])
    for tol in (1e-6, 1e-10, 1e-13):
        ref = ah.induced_velocity(plates, p, g, method="direct")
        got = ah.induced_velocity(plates, p, g, method="fmm", tol=tol)
        assert rel_error(got, ref) <= tol


def test_error_falls_with_order():
    """Tighter tol means a higher order; on a cloud far above the round-off floor the error must fall."""
    p, g = uniform(np.random.default_rng(3), 20_000)
    g = np.abs(g)  # one sign: a smooth far field, so truncation, not round-off, sets the error
    ref = ah.self_induced_velocity(p, g, method="direct")
    # The order grows by about 1.7 per decade of tol (θ = 1/2); by 2e-14 round-off takes over.
    tols = (1e-6, 3e-7, 1e-7)
    errs = [rel_error(ah.self_induced_velocity(p, g, method="fmm", tol=t), ref) for t in tols]
    assert all(e <= t for e, t in zip(errs, tols))
    assert errs[0] > 1e-13, "the cloud must be above the round-off floor for this test to mean anything"
    assert errs[1] < 0.5 * errs[0] and errs[2] < 0.5 * errs[1], errs


# ---------------------------------------------------------------------------------------------
# Invariants


@settings(max_examples=20, deadline=None)
@given(
    kind=st.sampled_from(["uniform", "clustered", "wake", "spirals"]),
    n=st.integers(500, 4000),
    seed=st.integers(0, 2**32 - 1),
    tol=st.sampled_from([1e-6, 1e-10]),
    delta=st.sampled_from([0.0, 1e-3]),
)
def test_conservation_to_tolerance(kind, n, seed, tol, delta):
    """Self-induction conserves ΣΓ u, ΣΓ v and ΣΓ (x u + y v) (= 0); the FMM to its tolerance:
    |ΣΓ_i e_i| ≤ Σ|Γ_i| |e_i| ≤ tol · max|u| · Σ|Γ_i| (times |r_i| for the angular sum)."""
    p, g = CLOUDS[kind](np.random.default_rng(seed), n)
    p = p - p.mean(axis=0)
    vel = ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol)
    umax = np.abs(ah.self_induced_velocity(p, g, delta, method="direct")).max()
    eps = tol + 1e-14  # the direct sum's own round-off
    ga = np.abs(g)
    r = np.abs(p).sum(axis=1)
    assert abs(np.sum(g * vel[:, 0])) <= eps * umax * ga.sum()
    assert abs(np.sum(g * vel[:, 1])) <= eps * umax * ga.sum()
    assert abs(np.sum(g * (p[:, 0] * vel[:, 0] + p[:, 1] * vel[:, 1]))) <= eps * umax * (ga * r).sum()


def test_unit_vortex_convention_far_away():
    """A unit clockwise vortex gives v = −1/2π at distance 1 to the right, through the far field."""
    rng = np.random.default_rng(4)
    src = np.vstack([[0.0, 0.0], 100.0 + rng.random((5000, 2))])
    g = np.concatenate([[1.0], np.zeros(5000)])
    t = np.array([[1.0, 0.0], [0.0, 1.0]])
    vel = ah.induced_velocity(t, src, g, method="fmm", tol=1e-13)
    np.testing.assert_allclose(vel, [[0.0, -1 / (2 * np.pi)], [1 / (2 * np.pi), 0.0]], atol=1e-15)


def test_degenerate_sets():
    z = ah.self_induced_velocity(np.zeros((0, 2)), np.zeros(0), method="fmm")
    assert z.shape == (0, 2)
    t = np.random.default_rng(5).random((10, 2))
    assert np.all(ah.induced_velocity(t, np.zeros((0, 2)), np.zeros(0), method="fmm") == 0.0)
    # All points coincident: every velocity is exactly 0, singular kernel or not.
    p = np.tile([0.3, -0.2], (5000, 1))
    for delta in (0.0, 0.1):
        assert np.all(ah.self_induced_velocity(p, np.ones(5000), delta, method="fmm") == 0.0)


def test_extreme_but_finite_values_do_not_fail():
    rng = np.random.default_rng(6)
    for scale in (1e-150, 1e150):
        p, g = uniform(rng, 3000)
        ref = ah.self_induced_velocity(p * scale, g, method="direct")
        got = ah.self_induced_velocity(p * scale, g, method="fmm", tol=1e-10)
        assert rel_error(got, ref) <= 1e-10
    # Near the overflow limit the direct sum itself overflows; the FMM must still return, not crash.
    p = np.column_stack([np.linspace(-1.0, 1.0, 3000) * 1e308, np.zeros(3000)])
    ah.self_induced_velocity(p, np.full(3000, 1e300), 1e300, method="fmm")


# ---------------------------------------------------------------------------------------------
# Method selection and arguments


def test_auto_is_direct_below_crossover_and_fmm_above():
    rng = np.random.default_rng(7)
    n = _core.FMM_AUTO_CROSSOVER - 1
    p, g = wake(rng, n)
    a = ah.self_induced_velocity(p, g)
    assert np.array_equal(a, ah.self_induced_velocity(p, g, method="direct"))
    p, g = wake(rng, 4 * _core.FMM_AUTO_CROSSOVER)
    a = ah.self_induced_velocity(p, g, tol=1e-8)
    assert np.array_equal(a, ah.self_induced_velocity(p, g, method="fmm", tol=1e-8))
    assert rel_error(a, ah.self_induced_velocity(p, g, method="direct")) <= 1e-8
    # A core that matters across the cloud: the core correction raises the crossover, so auto
    # stays direct below FMM_AUTO_CROSSOVER_CORE and takes the FMM above it.
    assert _core.FMM_AUTO_CROSSOVER_CORE > _core.FMM_AUTO_CROSSOVER
    p, g = wake(rng, _core.FMM_AUTO_CROSSOVER_CORE - 2)
    b = ah.self_induced_velocity(p, g, 0.1, tol=1e-10)
    assert np.array_equal(b, ah.self_induced_velocity(p, g, 0.1, method="direct"))
    p, g = simulator_wake(rng, 2 * _core.FMM_AUTO_CROSSOVER_CORE, 0.25 / 30)
    c = ah.self_induced_velocity(p, g, 0.25 / 30, tol=1e-10)
    assert np.array_equal(c, ah.self_induced_velocity(p, g, 0.25 / 30, method="fmm", tol=1e-10))
    assert rel_error(c, ah.self_induced_velocity(p, g, 0.25 / 30, method="direct")) <= 1e-10


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"method": "multipole"}, "method"),
        ({"method": None}, "method"),
        ({"tol": 1e-3}, "tol"),
        ({"tol": 1e-14}, "tol"),
        ({"tol": float("nan")}, "tol"),
        ({"tol": "tight"}, "tol"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, word):
    p = np.random.default_rng(8).random((10, 2))
    with pytest.raises(ValueError, match=word):
        ah.self_induced_velocity(p, np.ones(10), **kwargs)
    with pytest.raises(ValueError, match=word):
        ah.induced_velocity(p, p, np.ones(10), **kwargs)


def test_core_rejects_bad_method_and_tol_directly():
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="method"):
        _core.self_induced_velocity(p, np.ones(3), 0.0, "fast", 1e-10)
    with pytest.raises(ValueError, match="tol"):
        _core.induced_velocity(p, p, np.ones(3), 0.0, "fmm", 0.5)


# ---------------------------------------------------------------------------------------------
# Determinism

_SCRIPT = """
import hashlib, numpy as np, aeroharvest as ah
from aeroharvest import _core
rng = np.random.default_rng(9)
per = 20000
s = np.arange(per) / per * 80.0
ph = np.mod(s / 0.5, 1.0)
c = np.floor(s / 0.5) * 0.5 + 0.25
p = np.concatenate([np.column_stack([c + 0.06*np.sqrt(ph)*np.cos(12*ph), sg*(0.0625 + 0.06*np.sqrt(ph)*np.sin(12*ph))]) for sg in (1, -1)])
g = np.concatenate([0.01*np.sin(6*ph), -0.01*np.sin(6*ph)])
a = ah.self_induced_velocity(p, g, 1e-4, method="fmm", tol=1e-8)
b = ah.induced_velocity(rng.random((300, 2)), p, g, method="fmm", tol=1e-12)
print(_core.thread_count(), hashlib.sha256(a.tobytes() + b.tobytes()).hexdigest())
"""


def _simd_paths():
    """The instruction-set paths this process may run: every one up to the core's choice (which the
    CPU and AEROHARVEST_SIMD set), in the order of kernel.rs's `Simd`."""
    order = ["scalar", "avx2", "avx512-div", "avx512"]
    return order[: order.index(_core.simd_level()) + 1]


def _run(script, *args, **env_extra):
    """Run ``script`` in a fresh interpreter (the SIMD path is chosen once per process)."""
    pkg_root = os.path.dirname(os.path.dirname(os.path.abspath(ah.__file__)))
    env = dict(os.environ, PYTHONPATH=pkg_root, **env_extra)
    cmd = [sys.executable, "-c", script, *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("simd", _simd_paths())
def test_bit_identical_for_one_and_two_threads(simd):
    out = {}
    for threads in ("1", "2"):
        count, digest = _run(_SCRIPT, RAYON_NUM_THREADS=threads, AEROHARVEST_SIMD=simd).split()
        assert count == threads
        out[threads] = digest
    assert out["1"] == out["2"]
    assert hashlib.sha256(b"").hexdigest() not in out.values()


_FAR_ONLY = """
import hashlib, numpy as np, aeroharvest as ah
from aeroharvest import _core
rng = np.random.default_rng(4)
p = rng.random((20000, 2)) * [80.0, 0.3]
g = rng.standard_normal(20000) * 0.01
t = rng.random((500, 2)) * 10.0 + [2000.0, 3000.0]   # far from every source: expansions only
a = ah.induced_velocity(t, p, g, 1e-4, method="fmm", tol=1e-8)
b = ah.induced_velocity(t, p, g, 0.0, method="fmm", tol=1e-12)
print(_core.simd_level(), hashlib.sha256(a.tobytes() + b.tobytes()).hexdigest())
"""


def test_expansions_give_the_same_bits_on_every_instruction_set():
    """The expansions are compiled for AVX-512, AVX2 and the baseline (fmm.rs `wide!`), and Rust
    neither fuses a·b + c nor reorders a sum (the core correction's explicit fused multiply-adds
    round once on every path, in hardware or in libm), so each version must give the same bits on
    targets that only the expansions reach. (The near field's tiles differ by path: FMA, and
    reciprocals on some; the next test bounds that.)"""
    out = {}
    for simd in _simd_paths():
        level, digest = _run(_FAR_ONLY, AEROHARVEST_SIMD=simd).split()
        assert level == simd
        out[simd] = digest
    assert len(set(out.values())) == 1, out


_ALL_PATHS = """
import sys, numpy as np, aeroharvest as ah
d = sys.argv[1]
p, g = np.load(d + "/p.npy"), np.load(d + "/g.npy")
for tol in (1e-10, 1e-12):
    np.save(d + f"/{sys.argv[2]}_{tol:g}.npy", ah.self_induced_velocity(p, g, 0.25 / 30, method="fmm", tol=tol))
"""


def test_every_instruction_set_meets_the_tolerance(tmp_path):
    # Two rolled-up sheets (40,000 vortices) with the simulator's core: the two-way tiles' fast
    # reciprocals (tol 1e-10) and full precision or division (1e-12), on every path this CPU has.
    p, g = wake(np.random.default_rng(9), 40_000, 80.0)
    np.save(tmp_path / "p.npy", p)
    np.save(tmp_path / "g.npy", g)
    ref = ah.self_induced_velocity(p, g, 0.25 / 30, method="direct")
    for simd in _simd_paths():
        _run(_ALL_PATHS, str(tmp_path), simd, AEROHARVEST_SIMD=simd)
        for tol in (1e-10, 1e-12):
            got = np.load(tmp_path / f"{simd}_{tol:g}.npy")
            assert rel_error(got, ref) <= tol, (simd, tol)
