"""The piezoelastic model of an array as one first-order system (MODEL.md, "Equations of motion").

Per harvester, with y = (h, θ, V, ḣ, θ̇):

    (m + m_f) ḧ + m x_θ b θ̈ + d_h ḣ + k_h h − (λ/l) V = −L
    m x_θ b ḧ + I_p θ̈ + d_θ θ̇ + k_θ θ                = M
    C_eq V̇ + V/R + λ ḣ                                 = 0

The harvesters are coupled only through the loads, so the system is block-diagonal:
ẏ = A y + B (L, M), with A and B built once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .harvester import Harvester

STATE = ("h", "theta", "V", "hdot", "thetadot")
STATE_UNITS = ("m", "rad", "V", "m/s", "rad/s")


def first_order(h: Harvester) -> tuple[np.ndarray, np.ndarray]:
    """A (5×5) and B (5×2) of one harvester: ẏ = A y + B (L, M)."""
    m2 = h.M[:2, :2]
    minv = np.linalg.inv(m2)
    # Generalised forces without the aerodynamics: Q = −K q − C q̇ on the (h, θ) rows.
    k_hq = np.array([[-h.k_h, 0.0, h.lam / h.span], [0.0, -h.k_theta, 0.0]])  # acts on (h, θ, V)
    c_hq = np.array([[-h.d_h, 0.0], [0.0, -h.d_theta]])  # acts on (ḣ, θ̇)
    a = np.zeros((5, 5))
    a[0, 3] = 1.0
    a[1, 4] = 1.0
    a[2, 2] = -1.0 / (h.R * h.C_eq)
    a[2, 3] = -h.lam / h.C_eq
    a[3:5, 0:3] = minv @ k_hq
    a[3:5, 3:5] = minv @ c_hq
    b = np.zeros((5, 2))
    b[3:5, :] = minv @ np.array([[-1.0, 0.0], [0.0, 1.0]])  # (−L, M) on the (h, θ) rows
    return a, b


class ArrayStructure:
    """The stacked first-order system of K harvesters (state shape (K, 5))."""

    def __init__(self, harvesters: Sequence[Harvester]) -> None:
        self.harvesters = tuple(harvesters)
        k = len(self.harvesters)
        self.a = np.zeros((k, 5, 5))
        self.b = np.zeros((k, 5, 2))
        for i, h in enumerate(self.harvesters):
            self.a[i], self.b[i] = first_order(h)
        # B's two columns apart: rhs adds B (L, M) without stacking the loads (the same values, and
        # a third less time in a function the corrector calls several times a step).
        self._b_lift = np.ascontiguousarray(self.b[:, :, 0])
        self._b_moment = np.ascontiguousarray(self.b[:, :, 1])

    def rhs(self, y: np.ndarray, lift: np.ndarray, moment: np.ndarray) -> np.ndarray:
        """ẏ (K, 5) for states y (K, 5) and loads (N/m, N m/m) per harvester."""
        out = np.einsum("kij,kj->ki", self.a, y)
        out += self._b_lift * np.asarray(lift)[:, None] + self._b_moment * np.asarray(moment)[:, None]
        return out
