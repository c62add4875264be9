"""Plain NumPy point-vortex kernel (MODEL.md, "Kernels and regularisation"), for the kernel tests.

Clockwise-positive circulation: a vortex Γ at r0 induces u = Γ Δy/(2π(r² + δ²)), v = −Γ Δx/(2π(r² + δ²))
at r, with Δ = r − r0; a coincident source with δ = 0 (0/0) adds nothing.
"""

from __future__ import annotations

import numpy as np

INV_TWO_PI = 1.0 / (2.0 * np.pi)
EPS = np.finfo(float).eps


def pair_terms(targets, sources, gamma, delta: float = 0.0):
    """Per-pair contributions (u, v), each (M, N), and the pair distances |Δ| (M, N)."""
    t = np.asarray(targets, dtype=float).reshape(-1, 2)
    s = np.asarray(sources, dtype=float).reshape(-1, 2)
    g = np.asarray(gamma, dtype=float).reshape(-1)
    dx = t[:, None, 0] - s[None, :, 0]
    dy = t[:, None, 1] - s[None, :, 1]
    r2 = dx * dx + dy * dy + delta * delta
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(r2 > 0.0, g[None, :] / r2, 0.0)
    return w * dy * INV_TWO_PI, -w * dx * INV_TWO_PI, np.hypot(dx, dy)


def velocity(targets, sources, gamma, delta: float = 0.0) -> np.ndarray:
    """(M, 2) velocities by the plain formula."""
    tu, tv, _ = pair_terms(targets, sources, gamma, delta)
    return np.column_stack([tu.sum(axis=1), tv.sum(axis=1)])


def abs_scale(targets, sources, gamma, delta: float = 0.0) -> np.ndarray:
    """Σ_k |Γ_k| |Δ| / (2π (r² + δ²)) per target: the sum of the magnitudes of its terms (m/s).

    Rounding errors of a sum are bounded by a multiple of ε times this, whatever the cancellation.
    """
    tu, tv, _ = pair_terms(targets, sources, gamma, delta)
    return np.hypot(tu, tv).sum(axis=1)


def perturbation_scale(targets, sources, gamma, delta: float, size: float) -> np.ndarray:
    """Σ_k |Γ_k| (size + |Δ|) / (2π (r² + δ²)) per target (m/s).

    First-order change of a target's velocity when every Δ is perturbed by up to ε·size (as rounding
    does when the points are moved, rotated or shifted by coordinates of magnitude `size`), plus the
    rounding of the terms themselves; scale by a small multiple of ε.
    """
    t = np.asarray(targets, dtype=float).reshape(-1, 2)
    s = np.asarray(sources, dtype=float).reshape(-1, 2)
    g = np.asarray(gamma, dtype=float).reshape(-1)
    d = np.hypot(t[:, None, 0] - s[None, :, 0], t[:, None, 1] - s[None, :, 1])
    r2 = d * d + delta * delta
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(r2 > 0.0, np.abs(g)[None, :] * (size + d) / r2, 0.0)
    return k.sum(axis=1) * INV_TWO_PI
