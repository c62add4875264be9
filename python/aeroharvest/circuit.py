"""The piezoelectric circuit C_eq V̇ + V/R + λ ḣ = 0 integrated exactly over a step, for stiff circuits.

With τ = R C_eq, V(t_n + s) = e^{−s/τ} V_n − (λ/C_eq) ∫_0^s e^{−(s−u)/τ} ḣ(t_n + u) du. The integral is
exact for a polynomial ḣ: the cubic with ḣ_n, ḧ_n (the slope at the accepted state), ḣ_{n−1} and the
trial ḣ(t_n + s), so the local error is O(Δt⁵) and the scheme is fourth order like Hamming's method
(MODEL.md, "Time integration and coupling"). Without ḣ_{n−1} (the first step) it is the quadratic
with ḣ_n, ḧ_n and ḣ(t_n + s). It has no stability limit in Δt/τ.
"""

from __future__ import annotations

import math

import numpy as np

#: Below this s/τ the φ_k come from their series (the recursion loses digits as (k/x)^k there).
_SERIES_BELOW = 1.0
_SERIES_TERMS = 24  # x^24 k!/(k+25)! < 1e-25 for x ≤ 1
#: The series' coefficients k!/(k+j+1)!, (4, terms): φ_k(x) = Σ_j C[k, j] (−x)^j.
_SERIES = np.array([[math.factorial(k) / math.factorial(k + j + 1) for j in range(_SERIES_TERMS)]
                    for k in range(4)])


def phi(x: np.ndarray) -> np.ndarray:
    """φ_k(x) = ∫_0^1 e^{−x(1−σ)} σ^k dσ for k = 0…3, shape (4,) + x.shape (x = s/τ ≥ 0).

    A handful of array operations whatever the size (it runs at every coupling iteration of a run
    with stiff circuits): the series as one product with a table, the recursion in four steps."""
    x = np.asarray(x, dtype=float)
    series = x < _SERIES_BELOW
    # series φ_k = k! Σ_j (−x)^j / (k+j+1)!: accurate for x ≤ 1
    powers = np.power.outer(-np.where(series, x, 0.0), np.arange(_SERIES_TERMS))
    by_series = np.moveaxis(powers @ _SERIES.T, -1, 0)
    # recursion φ_0 = (1 − e^{−x})/x, φ_k = (1 − k φ_{k−1})/x: accurate for x ≥ 1
    xr = np.where(series, 1.0, x)
    rec = [-np.expm1(-xr) / xr]
    for k in range(1, 4):
        rec.append((1.0 - k * rec[-1]) / xr)
    return np.where(series, by_series, np.stack(rec))


def voltage(s: float, tau: np.ndarray, lam_c: np.ndarray, v_n: np.ndarray, hd_n: np.ndarray,
            hdd_n: np.ndarray, hd_prev: np.ndarray | None, dt: float, hd_end: np.ndarray,
            p: np.ndarray | None = None) -> np.ndarray:
    """V(t_n + s) (V) of circuits with time constants ``tau`` (s) and couplings λ/C_eq ``lam_c`` (V/m).

    ``v_n`` (V), ``hd_n`` (m/s), ``hdd_n`` (m/s²) at t_n; ``hd_prev`` the ḣ (m/s) at t_n − ``dt`` or None;
    ``hd_end`` the ḣ (m/s) at t_n + s (0 < s). ``p``: :func:`phi` of s/τ if the caller has it.
    """
    # ḣ(σ s) = b0 + b1 σ + b2 σ² + b3 σ³ on σ ∈ [0, 1]; the node at u = −dt is σ = −r
    b0, b1 = hd_n, hdd_n * s
    e_end = hd_end - b0 - b1  # = b2 + b3
    if hd_prev is None:
        b2, b3 = e_end, 0.0
    else:
        r = dt / s
        e_prev = hd_prev - b0 + b1 * r  # = b2 r² − b3 r³
        # b2 + b3 = e_end, r² b2 − r³ b3 = e_prev
        b3 = (e_end * r * r - e_prev) / (r * r * (1.0 + r))
        b2 = e_end - b3
    x = s / tau
    if p is None:
        p = phi(x)
    integral = s * (b0 * p[0] + b1 * p[1] + b2 * p[2] + b3 * p[3])
    return np.exp(-x) * v_n - lam_c * integral
