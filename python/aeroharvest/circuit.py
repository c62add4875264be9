"""The piezoelectric circuit C_eq V̇ + V/R + λ ḣ = 0 integrated exactly over a step, for stiff circuits.

With τ = R C_eq, V(t_n + s) = e^{−s/τ} V_n − (λ/C_eq) ∫_0^s e^{−(s−u)/τ} ḣ(t_n + u) du. The integral is
exact for a polynomial ḣ: the cubic with ḣ_n, ḧ_n (the slope at the accepted state), ḣ_{n−1} and the
trial ḣ(t_n + s), so the local error is O(Δt⁵) and the scheme is fourth order like Hamming's method
(MODEL.md, "Time integration and coupling"). Without ḣ_{n−1} (the first step) it is the quadratic
with ḣ_n, ḧ_n and ḣ(t_n + s). It has no stability limit in Δt/τ.
"""

from __future__ import annotations

import numpy as np

#: Below this s/τ the φ_k come from their series (the recursion loses digits as (k/x)^k there).
_SERIES_BELOW = 1.0
_SERIES_TERMS = 24  # x^24 k!/(k+25)! < 1e-25 for x ≤ 1


def phi(x: np.ndarray) -> np.ndarray:
    """φ_k(x) = ∫_0^1 e^{−x(1−σ)} σ^k dσ for k = 0…3, shape (4,) + x.shape (x = s/τ ≥ 0)."""
    x = np.asarray(x, dtype=float)
    out = np.empty((4,) + x.shape)
    # recursion φ_0 = (1 − e^{−x})/x, φ_k = (1 − k φ_{k−1})/x: accurate for x ≥ 1
    xr = np.where(x < _SERIES_BELOW, 1.0, x)
    rec = -np.expm1(-xr) / xr
    rec_k = [rec]
    for k in range(1, 4):
        rec_k.append((1.0 - k * rec_k[-1]) / xr)
    # series φ_k = k! Σ_j (−x)^j / (k+j+1)!: accurate for x ≤ 1
    xs = np.where(x < _SERIES_BELOW, x, 0.0)
    for k in range(4):
        term = np.full(x.shape, 1.0 / (k + 1))  # k!/(k+1)!
        total = term.copy()
        for j in range(1, _SERIES_TERMS):
            term = term * (-xs) / (k + j + 1)
            total = total + term
        out[k] = np.where(x < _SERIES_BELOW, total, rec_k[k])
    return out


def voltage(s: float, tau: np.ndarray, lam_c: np.ndarray, v_n: np.ndarray, hd_n: np.ndarray,
            hdd_n: np.ndarray, hd_prev: np.ndarray | None, dt: float, hd_end: np.ndarray) -> np.ndarray:
    """V(t_n + s) (V) of circuits with time constants ``tau`` (s) and couplings λ/C_eq ``lam_c`` (V/m).

    ``v_n`` (V), ``hd_n`` (m/s), ``hdd_n`` (m/s²) at t_n; ``hd_prev`` the ḣ (m/s) at t_n − ``dt`` or None;
    ``hd_end`` the ḣ (m/s) at t_n + s (0 < s).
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
    p = phi(x)
    integral = s * (b0 * p[0] + b1 * p[1] + b2 * p[2] + b3 * p[3])
    return np.exp(-x) * v_n - lam_c * integral
