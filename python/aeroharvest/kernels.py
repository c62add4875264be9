"""Public face of the point-vortex kernels (MODEL.md, "Kernels and regularisation").

Circulation is positive clockwise: a unit vortex at r0 induces u = Δy/(2π(r² + δ²)),
v = −Δx/(2π(r² + δ²)) at r, with Δ = r − r0. δ = 0 is the singular kernel; a coincident source adds
nothing, so the self-term is 0.

Both functions sum either directly (O(M·N)) or with the fast multipole method of rust/fmm.rs
(O(M + N)), chosen by ``method``:

- ``"direct"``: the exact sum: in source order for each target, except a self-induction of 768 to
  16,384 points on a SIMD path, which sums each pair once for both directions in blocks of 512
  (another order of summation: round-off apart, ~1e-14 of max|u|; the same for any thread count).
- ``"fmm"``: the FMM at relative tolerance ``tol``. What it promises (and what the tests measure on
  random, clustered, sheet, spiral, near-duplicate and simulator clouds):
  ``max_i |u_fmm,i − u_direct,i| ≤ tol · max_i |u_direct,i|`` (both velocity components, maximum over
  all targets) for a self-induction or any field sampled where it is strong; measured errors are
  typically 100–1000× below. The a-priori bounds behind the choice of orders hold per interacting
  pair of cells, relative to Σ|Γ_s|/|c_t − c_s|, so what is guaranteed in every case is
  ``tol · S`` with ``S = max_i Σ_k |Γ_k| r_ik/(2π(r_ik² + δ²))``, the size of the terms (measured
  errors at most 0.15·tol·S, on a ring of vortices about a nearly opposite one). The promise relative to max|u| rests on max|u| being comparable to S:
  0.14–1 on the tests' clouds and simulator wakes (0.27 for two harvesters' 27,400 vortices). Where
  the field cancels over the whole cloud it fails: a ring of equal vortices about an opposite one of
  nearly the strength that holds it still (max|u| = 2e-3 S) gave 48–65 × tol·max|u|, two rows of
  opposite vortices 1e-6 apart or dipole pairs far closer than δ (2e-5 S) 3–15 ×; ask for a tol
  smaller by max|u|/S there (a field that cancels everywhere is also where the direct sum's own
  round-off, ~1e-16 S, is largest relative to |u|). At a few targets where the field cancels no
  summation is accurate relative to |u| itself. Far cells use the singular kernel plus,
  where the Krasny core is not negligible (δ²/r² > 0.1·tol), its far-field correction (the series
  Σ_m (−δ²)^m w^−(m+1) w̄^−m with moments in z and z̄, terms and orders chosen per pair so that it
  keeps 0.1·tol); pairs too close for that are summed directly (at tol ≥ 2.3e-11 with reciprocals
  accurate to 2⁻⁴² ≤ 0.01·tol of each term, below that to full precision).
- ``"auto"`` (default): the direct sum where it is the cheaper, the FMM elsewhere, by a cost model
  with the measured crossover c (``_core.FMM_AUTO_CROSSOVER``, or ``_core.FMM_AUTO_CROSSOVER_CORE``
  when the core correction is needed across the cloud): the FMM when there are at least c sources
  and M·N > (M + N)·c/2. A self-induction of N points takes the FMM from N = c + 1 on; many
  sources and few targets stay direct (1e5 sources: direct for 1,000 targets at c = 2,000, the FMM
  for 1,100). Results differ between the methods by at most the FMM's bound above (``tol · S``;
  ``tol · max|u|`` where the field does not cancel over the cloud).

A direct sum costs about 0.75 ns a pair on two cores (a self-induction of 1e5 points 7.5 s) and
cannot be interrupted by Ctrl-C until it returns (the GIL is released: other Python threads run).
The FMM's tree splits cells until few points share one, so a cloud in which most points coincide
(a case no wake makes) is summed at the direct sum's cost; the result stays right.

Any unit of length works: clouds far from metre scale (largest |coordinate| or δ below 2^−64 or above
2^64; a cloud whose points are all at the origin excepted, where every term is 0) are summed in an
exact power-of-two unit, in which their largest coordinate is about 1. That unit is the whole call's (all targets and sources), so what counts as "near" below is relative to
the cloud's extent: adding a target 1e30 away makes a pair 1e-140 apart coincident. The sum
forms Γ/(r² + δ²) for each pair, so with δ = 0 two vortices nearer than about 1e-154 in that unit (in
metres for ordinary clouds) are out of its range: a term beyond the double range (Γ/r² > 1.8e308,
even where the velocity itself would fit) is a ValueError; a pair whose r² is subnormal loses
precision, and one whose r² underflows to zero counts as coincident (no contribution), as the
self-term does. A δ whose square is subnormal in that unit (δ below 2⁻⁵¹¹ ≈ 1.5e-154) is taken as 0:
its Γ/δ² had overflowed on coincident pairs (0·∞), and it moves no other term by more than round-off
unless the pair is nearer than ~1.4e-146. A coincident pair's term is 0 whenever Γ/δ² fits a double;
with a δ just above 1.5e-154 and a large Γ it does not, and the sum is the ValueError above.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import _core, checks


def _array(name: str, a) -> np.ndarray:
    if isinstance(a, np.ma.MaskedArray):
        raise ValueError(f"{name} is a masked array; pass the values to use (e.g. {name}.compressed())")  # noqa: TRY004 (the boundary's rule: a ValueError naming the argument)
    try:
        return np.asarray(a)
    except (ValueError, TypeError) as exc:  # ragged lists and the like
        raise ValueError(f"{name} must be a rectangular numeric array ({exc})") from None


def _points(name: str, a) -> np.ndarray:
    arr = _array(name, a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise ValueError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim == 1 and arr.size == 0:  # an empty list: no points
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def _gamma(a, n: int, against: str) -> np.ndarray:
    arr = _array("gamma", a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise ValueError(f"gamma must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValueError(f"gamma must be one-dimensional, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.shape[0] != n:
        raise ValueError(f"gamma has length {arr.shape[0]} but {against} has {n} rows")
    if not np.all(np.isfinite(arr)):
        raise ValueError("gamma contains NaN or inf")
    return arr


def _delta(delta) -> float:
    return checks.real("delta", delta, 0.0, unit="m")


#: Clouds whose size (largest |coordinate| or δ) lies outside [2^−64, 2^64] m are summed in units of
#: a power of two, which is exact: squared distances of the raw numbers would underflow or overflow
#: (at 1e-155 m or 1e154 m). Ordinary clouds are passed through untouched, so they keep their bits.
_SCALE_EXPONENTS = (-64, 64)


def _exponent(*arrays: np.ndarray, delta: float) -> int:
    """The power of two to divide lengths (and circulations) by, 0 for ordinary clouds."""
    extent = max([0.0] + [float(np.abs(a).max()) for a in arrays if a.size])
    if extent == 0.0:  # every point at the origin: every pair coincident, every term 0 in any unit
        return 0  # (a unit from a tiny δ alone had made Γ overflow: one vortex at 0, δ = 5e-324)
    size = max(delta, extent)
    e = int(np.frexp(size)[1])
    return 0 if _SCALE_EXPONENTS[0] <= e <= _SCALE_EXPONENTS[1] else e


def _in_cloud_unit(points: tuple[np.ndarray, ...], gamma: np.ndarray, delta: float):
    """``points``, ``gamma`` and ``delta`` in the cloud's power-of-two unit (unchanged for ordinary
    clouds): u = Γ/(2π r) is the same when lengths and Γ are scaled alike."""
    e = _exponent(*points, delta=delta)
    if not e:
        return points, gamma, delta
    with np.errstate(over="ignore"):
        g = np.ldexp(gamma, -e)
    # Γ in units of a cloud smaller than ~1e-300 m can overflow: then so does every velocity Γ/(2πr)
    # of the cloud's scale (it is Γ/size to a factor of order one)
    return tuple(np.ldexp(p, -e) for p in points), _finite(g), math.ldexp(delta, -e)


def _finite(u: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(u)):
        raise ValueError(BEYOND_DOUBLE)
    return u


#: The message of a sum whose result would not be a finite double.
BEYOND_DOUBLE = ("a term Γ/(r² + δ²) of the sum is beyond double precision: circulations too large, or "
                 "(with delta = 0) two vortices nearer than about 1e-154 m (see aeroharvest.kernels)")


METHODS = ("auto", "direct", "fmm")
TOL_RANGE = (1e-13, 1e-6)


def _method(method) -> str:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    return method


def _tol(tol) -> float:
    return checks.real("tol", tol, *TOL_RANGE, unit="(relative)")


def induced_velocity(
    targets: ArrayLike, sources: ArrayLike, gamma: ArrayLike, delta: float = 0.0, method: str = "auto",
    tol: float = 1e-10,
) -> np.ndarray:
    """Velocity (m/s) induced at ``targets`` by point vortices.

    Parameters
    ----------
    targets : (M, 2) array of positions (m).
    sources : (N, 2) array of vortex positions (m).
    gamma : (N,) circulations (m²/s, clockwise positive).
    delta : Krasny core (m), >= 0; 0 is the singular kernel.
    method : "auto", "direct" or "fmm" (see the module docstring).
    tol : relative tolerance of the FMM, in [1e-13, 1e-6], relative to max|u| where the field does not
        cancel over the whole cloud (the module docstring says what is promised and where it is
        weaker); checked for every method, used by "fmm" and "auto" (when it takes the FMM).

    Returns
    -------
    (M, 2) array of (u, v) in m/s.
    """
    t = _points("targets", targets)
    s = _points("sources", sources)
    g = _gamma(gamma, s.shape[0], "sources")
    d = _delta(delta)
    m = _method(method)
    tl = _tol(tol)
    if t.shape[0] == 0:
        return np.zeros((0, 2))
    (t, s), g, d = _in_cloud_unit((t, s), g, d)
    return _finite(_core.induced_velocity(t, s, g, d, m, tl))


def self_induced_velocity(
    points: ArrayLike, gamma: ArrayLike, delta: float = 0.0, method: str = "auto", tol: float = 1e-10
) -> np.ndarray:
    """Velocity (m/s) that a set of point vortices induces on itself, without the self-term.

    Parameters are as for :func:`induced_velocity` (``method``, ``tol`` included); returns (N, 2)
    in m/s.
    """
    p = _points("points", points)
    g = _gamma(gamma, p.shape[0], "points")
    d = _delta(delta)
    m = _method(method)
    tl = _tol(tol)
    if p.shape[0] == 0:
        return np.zeros((0, 2))
    (p,), g, d = _in_cloud_unit((p,), g, d)
    return _finite(_core.self_induced_velocity(p, g, d, m, tl))
