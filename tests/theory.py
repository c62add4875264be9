"""Analytic references for the aerodynamic validation: thin-airfoil lift, Wagner, Theodorsen."""

from __future__ import annotations

import numpy as np
from scipy.special import hankel2


def theodorsen_C(k: float) -> complex:
    """Theodorsen's function C(k) = H1(2)(k) / (H1(2)(k) + i H0(2)(k))."""
    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def theodorsen_lift(k: float, U: float, b: float, rho: float, a: float, h0: complex, theta0: complex) -> complex:
    """Complex lift amplitude (N/m, up) for h = h0 e^{iωt} (down) and θ = θ0 e^{iωt} (nose-up) about x = a b.

    L = πρb²(ḧ + Uθ̇ − b a θ̈) + 2πρUb C(k) [ḣ + Uθ + b(1/2 − a) θ̇], ω = kU/b.
    """
    w = k * U / b
    hd, hdd = 1j * w * h0, -(w**2) * h0
    td, tdd = 1j * w * theta0, -(w**2) * theta0
    noncirc = np.pi * rho * b**2 * (hdd + U * td - b * a * tdd)
    circ = 2 * np.pi * rho * U * b * theodorsen_C(k) * (hd + U * theta0 + b * (0.5 - a) * td)
    return noncirc + circ


def jones_wagner(s: np.ndarray) -> np.ndarray:
    """R. T. Jones' approximation of Wagner's function, s in semichords travelled."""
    return 1.0 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s)


def harmonic_fit(t: np.ndarray, x: np.ndarray, w: float) -> complex:
    """Complex amplitude X of x ≈ Re(X e^{iωt}) + c, by least squares."""
    A = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(A, x, rcond=None)
    return complex(c[0], c[1])


def theodorsen_moment(k: float, U: float, b: float, rho: float, a: float, h0: complex, theta0: complex) -> complex:
    """Complex moment amplitude (N m/m, nose-up) about x = a b, same motion as :func:`theodorsen_lift`.

    M = πρb²[b a ḧ − U b(1/2 − a) θ̇ − b²(1/8 + a²) θ̈] + 2πρUb²(a + 1/2) C(k) [ḣ + Uθ + b(1/2 − a) θ̇].
    """
    w = k * U / b
    hd, hdd = 1j * w * h0, -(w**2) * h0
    td, tdd = 1j * w * theta0, -(w**2) * theta0
    noncirc = np.pi * rho * b**2 * (b * a * hdd - U * b * (0.5 - a) * td - b**2 * (0.125 + a * a) * tdd)
    circ = 2 * np.pi * rho * U * b**2 * (a + 0.5) * theodorsen_C(k) * (hd + U * theta0 + b * (0.5 - a) * td)
    return noncirc + circ
