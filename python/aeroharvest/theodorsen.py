"""Classical frequency-domain flutter of one harvester: Theodorsen's unsteady thin-aerofoil loads, with
the exact lift-deficiency function C(k) from Hankel functions, coupled to the piezoelectric circuit.

Typical section about the reference point at x = a b from mid-chord (a = −0.5 for MODEL.md's harvester),
plunge h positive down, pitch θ positive nose-up, harmonic motion ~ e^{iωt}. The circuit equation
C_eq V̇ + V/R + λ ḣ = 0 gives V̂ = −iωλ ĥ / (iωC_eq + 1/R), which is eliminated, leaving a 2×2 complex
flutter determinant in (U∞, ω). Its real roots are found with a 2-D Newton solve (scipy.optimize.root).
Static divergence is the same determinant at ω → 0 (C = 1): k_θ = 2πρU²b²(a + ½), possible only for a
reference point aft of the quarter chord (a > −½); it is reported when it comes before flutter.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import root
from scipy.special import hankel2

from . import checks
from .harvester import Harvester
from .layout import Layout


def theodorsen_c(k: float) -> complex:
    """Theodorsen's function C(k) = H₁⁽²⁾(k) / (H₁⁽²⁾(k) + i H₀⁽²⁾(k)), reduced frequency k = ωb/U ≥ 0
    (C(0) = 1, its steady limit)."""
    k = checks.real("k", k, 0.0, None)
    if k == 0.0:
        return 1.0 + 0.0j
    h1 = hankel2(1, k)
    h0 = hankel2(0, k)
    return complex(h1 / (h1 + 1j * h0))


def flutter_matrix(h: Harvester, speed: float, omega: float, rho: float) -> np.ndarray:
    """D(U, ω) with D (ĥ, θ̂) = 0 for harmonic motion at ω (rad/s), free stream ``speed`` (m/s).

    Rows: plunge and pitch equations of MODEL.md with Theodorsen's L (up) and M (nose-up, about the
    reference point) moved to the left, and the circuit eliminated.
    """
    b, a, U, w = h.b, h.a, speed, omega
    iw = 1j * w
    k = w * b / U
    C = theodorsen_c(k)
    S = h.m * h.x_theta * h.b
    piezo = (h.lam**2 / h.span) * iw / (iw * h.C_eq + 1.0 / h.R)
    # Theodorsen loads as L = Lh ĥ + Lt θ̂, M = Mh ĥ + Mt θ̂; circulatory part uses the 3/4-chord downwash
    # w_3/4 = U θ + ḣ + b (1/2 − a) θ̇ (h down, θ nose-up).
    q = 2.0 * math.pi * rho * U * b * C
    Lh = math.pi * rho * b**2 * (-(w**2)) + q * iw
    Lt = math.pi * rho * b**2 * (iw * U + b * a * w**2) + q * (U + b * (0.5 - a) * iw)
    Mh = math.pi * rho * b**2 * (-b * a * w**2) + q * b * (a + 0.5) * iw
    Mt = (
        math.pi * rho * b**2 * (-U * b * (0.5 - a) * iw + b**2 * (1.0 / 8.0 + a**2) * w**2)
        + q * b * (a + 0.5) * (U + b * (0.5 - a) * iw)
    )
    D = np.empty((2, 2), dtype=complex)
    D[0, 0] = -(w**2) * (h.m + h.m_f) + iw * h.d_h + h.k_h + piezo + Lh
    D[0, 1] = -(w**2) * S + Lt
    D[1, 0] = -(w**2) * S - Mh
    D[1, 1] = -(w**2) * h.I_p + iw * h.d_theta + h.k_theta - Mt
    return D


def _residual(x: np.ndarray, h: Harvester, rho: float) -> np.ndarray:
    U, w = x
    if not (U > 0 and w > 0):  # NaN too: Newton's trial steps can leave the domain (an undamped harvester)
        return np.array([1e6, 1e6])
    with np.errstate(all="ignore"):  # C(k) at the huge k of a trial step near U = 0: inf/inf
        D = flutter_matrix(h, U, w, rho)
        # scale by the structural stiffnesses so both equations weigh alike
        d = np.linalg.det(D) / (h.k_h * h.k_theta)
    if not np.isfinite(d):
        return np.array([1e6, 1e6])
    return np.array([d.real, d.imag])


def theodorsen_flutter(layout: Layout, rho: float = 1.225, speed_range: tuple[float, float] = (2.0, 20.0)):
    """Flutter speed (m/s), frequency (Hz) and mode ratios of a single harvester by Theodorsen's theory,
    or its static divergence speed (0 Hz, the static mode's ratios) when that is lower."""
    from .flutter import FlutterResult, _no_result, mode_ratios

    if layout.n != 1:
        from .flutter_linear import (
            UnsupportedLayoutError,  # the layout, not an option, rules it out
        )

        raise UnsupportedLayoutError(
            f"method='theodorsen' is the classical flutter of one isolated harvester; the layout has "
            f"{layout.n}. Use method='linear' for arrays."
        )
    h = layout.harvesters[0]
    lo, hi = speed_range
    w_h = math.sqrt(h.k_h / (h.m + h.m_f))
    w_t = math.sqrt(h.k_theta / h.I_p)
    # Neutral points (U, ω > 0) from 0 up to hi: the lowest is the flutter speed, and one below lo
    # means the harvester is already unstable there (the range alone would miss it).
    roots = []
    for U0 in np.linspace(min(lo, 0.1 * hi), hi, 20):
        for w0 in (w_h, w_t, 0.5 * (w_h + w_t)):
            sol = root(_residual, [U0, w0], args=(h, rho), method="hybr", options={"xtol": 1e-13})
            if not sol.success:
                continue
            U, w = sol.x
            # U → 0 is neutral for a structure without damping (each mode free in vacuo), not flutter
            # (an undamped harvester had been "already unstable", at 1e-11 m/s; a stress test): that
            # limit's reduced frequency ωb/U is huge, a flutter's is O(1) at any scale
            if 0.0 < U <= hi and w > 0 and w * h.b / U < 1e4 and np.max(np.abs(_residual(sol.x, h, rho))) < 1e-9:
                roots.append((float(U), float(w)))
    # Static divergence: the same matrix at ω → 0 (C = 1), where det D = k_h (k_θ − 2πρU²b²(a + ½))
    # vanishes; only an elastic axis behind the quarter chord (a > −½) can diverge.
    u_div = math.sqrt(h.k_theta / (2.0 * math.pi * rho * h.b**2 * (h.a + 0.5))) if h.a > -0.5 else None
    diag = {"rho": rho, "roots": sorted({(round(U, 9), round(w, 9)) for U, w in roots}),
            "divergence_speed": u_div,  # m/s, the steady (ω → 0) limit; None: the harvester cannot diverge
            "note": "classical flutter (ω > 0) and static divergence (ω → 0, steady thin-aerofoil loads)"}
    U, w = min(roots) if roots else (math.inf, 0.0)
    if u_div is not None and u_div < U and u_div <= hi:
        if u_div < lo:
            return _no_result(layout, "theodorsen", f"already unstable at the lowest speed searched, {lo:g} m/s: "
                              f"static divergence at {u_div:.6g} m/s, below the range", diag, "unstable_at_low_end")
        D = flutter_matrix(h, u_div, 0.0, rho)
        theta_h = -D[0, 0] / D[0, 1]  # θ̂/ĥ of the static mode (plunge row; V = 0 at ω = 0)
        r = mode_ratios(h, 1.0, complex(theta_h), 0.0)
        after = f"; classical flutter would follow at {U:.6g} m/s" if roots else ""
        return FlutterResult(u_div, 0.0, (r[0],), (r[1],), (r[2],), "theodorsen",
                             f"static divergence at {u_div:.6g} m/s, 0 Hz{after}", diag)
    if not roots:
        return _no_result(layout, "theodorsen", f"no flutter below {hi:g} m/s (and no static divergence)", diag)
    if U < lo:
        return _no_result(layout, "theodorsen", f"already unstable at the lowest speed searched, {lo:g} m/s: "
                          f"classical flutter at {U:.6g} m/s, below the range", diag, "unstable_at_low_end")
    D = flutter_matrix(h, U, w, rho)
    theta_h = -D[0, 0] / D[0, 1]  # θ̂/ĥ from the plunge row
    volt_h = -1j * w * h.lam / (1j * w * h.C_eq + 1.0 / h.R)
    r = mode_ratios(h, 1.0, theta_h, volt_h)
    k = w * h.b / U
    diag.update({"reduced_frequency": k, "C(k)": theodorsen_c(k)})
    f = w / (2 * math.pi)
    return FlutterResult(U, f, (r[0],), (r[1],), (r[2],), "theodorsen", f"flutter at {U:.6g} m/s, {f:.4g} Hz", diag)
