"""Exact linearisation, about rest, of the UVLM lattice and wake (MODEL.md) as a discrete step map.

At rest every circulation is zero, so the free wake is a flat force-free sheet; a change of a wake
vortex's position changes velocities only at second order. To first order, then, the wake of plate p
is a row of point vortices at fixed positions x_TE + (j + 1/4) U∞Δt, y = y_p, and each step passes its
circulations one slot downstream. The last slot accumulates what reaches it, so the total circulation of
each plate and its wake is conserved (one neutral eigenvalue exactly 1 per plate, which is excluded).

One step n → n+1 is the linear system E z(n+1) = H z(n), with, per plate p, the state

    z_p = (h, θ, V, ḣ, θ̇,  Γ_1 … Γ_N,  w_0 … w_{Nw−1},  L, M)

(plunge m, pitch rad, voltage V, their rates; bound circulations m²/s from the leading edge; wake
slots m²/s, w_0 shed this step; aerodynamic lift N/m and moment N about the reference point).
The structure is advanced with the trapezoidal rule (A-stable, second order), with the loads at n+1
computed implicitly from the circulations at n+1, as the strong coupling of the simulator does. (The
simulator steps it with Hamming's fourth-order method; the two differ by O(Δt²) in the growth rate,
2.3e-4 relative in the flutter speed at N = 10: tests/test_flutter.py measures it.)

The wake slots form a shift register, so on an eigenvector w_j = μ^{−j} w_0 (the last slot
w_L = μ^{−(L−1)} w_0/(μ − 1)). Eliminating them exactly leaves a small nonlinear eigenproblem
Q(μ) c = 0 of size 8 + N per plate (:meth:`LinearStep.Q`), whose roots Newton's method finds from
seeds; the wake can then be hundreds of chords long at no cost. Its Newton steps take an even smaller
problem, of size 9 per plate: H and the wake's columns have low rank, and the determinant lemma gives
det Q exactly from it (:meth:`LinearStep.log_det_derivative`).

Static divergence is a real eigenvalue crossing μ = 1, where Q(μ) is singular on its own (the last
slot's 1/(μ − 1)). It is found without seeds instead: at the crossing the map has a fixed point with no
net circulation per plate (the eigenvector of a μ ≠ 1 is orthogonal to the conserved circulations),
a steady state with the starting vortex in the last slot. Its equations are affine in U∞,
(S_0 + U∞ S_1) c = 0, so the divergence speeds are the real eigenvalues of that pencil
(:func:`divergence_speeds`). A steady state proper has its starting vortex infinitely far, and its
speeds do not depend on the wake at all: for one plate they are thin-aerofoil theory's exactly (the
lattice's steady lift and moment are exact), where the L-chord wake's last slot lowers the lift by
O(c/L) (+0.16 % on the speed at 160 chords).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .harvester import Harvester
from .layout import MIN_GAP_CHORDS, Layout

#: Structural states per harvester: h, θ, V, ḣ, θ̇.
N_STRUCT = 5
#: Load states per harvester: L, M.
N_LOAD = 2


@dataclass(frozen=True)
class LinearGeometry:
    """Rest geometry of the lattice and the flat wakes (all positions in m)."""

    panels: int
    wake_slots: int
    x_vp: tuple[np.ndarray, ...]  # absolute x of the vortex points, per plate
    x_cp: tuple[np.ndarray, ...]
    s_vp: tuple[np.ndarray, ...]  # chordwise offsets from the reference point
    s_cp: tuple[np.ndarray, ...]
    x_wake: tuple[np.ndarray, ...]  # wake slot positions, per plate
    y: np.ndarray  # rest height of each plate
    dx: np.ndarray  # element length per plate

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def block(self) -> int:
        """State size per harvester."""
        return N_STRUCT + self.panels + self.wake_slots + N_LOAD


def wake_slots_for(layout: Layout, panels: int, wake_chords: float, step_length: float) -> int:
    """Number of wake slots that spans ``wake_chords`` chords of the longest plate (at least 2)."""
    chord = max(h.chord for h in layout.harvesters)
    # a relative slack, so that a step length U·(Δx/U) that misses Δx in the last bit does not add a slot
    # at some speeds and not at others (that made the spectral radius jump by ~1e-7 between speeds)
    return max(2, math.ceil(wake_chords * chord / step_length * (1.0 - 1e-12)))


def geometry(layout: Layout, panels: int, wake_slots: int, step_length: float, check: bool = True) -> LinearGeometry:
    """Rest geometry; ``step_length`` = U∞Δt (m), the distance a shed vortex travels per step.

    Raises UnsupportedLayoutError (a ValueError) when a flat wake would pass through another plate
    (e.g. a tandem row), unless ``check`` is False.
    """
    x_vp, x_cp, s_vp, s_cp, x_w, dxs = [], [], [], [], [], []
    for h, (x0, _) in zip(layout.harvesters, layout.positions):
        sv, sc = h.lattice(panels)
        s_vp.append(sv)
        s_cp.append(sc)
        x_vp.append(x0 + sv)
        x_cp.append(x0 + sc)
        x_w.append(x0 + h.s_te + (np.arange(wake_slots) + 0.25) * step_length)
        dxs.append(h.chord / panels)
    geo = LinearGeometry(
        panels, wake_slots, tuple(x_vp), tuple(x_cp), tuple(s_vp), tuple(s_cp), tuple(x_w),
        layout.positions[:, 1].copy(), np.array(dxs),
    )
    if check:
        _check_wakes(layout, geo)
    return geo


class UnsupportedLayoutError(ValueError):
    """The layout itself, not an option, rules out the linear method: a flat wake passes through another
    plate (a tandem row). A ValueError, so that callers that catch bad input keep working."""


def wake_cuts(layout: Layout, geo: LinearGeometry) -> tuple[int, int] | None:
    """The first (p, q) such that the flat wake of plate p passes within MIN_GAP_CHORDS chord of plate q,
    or None."""
    for p in range(geo.n):
        w0, w1 = geo.x_wake[p][0], geo.x_wake[p][-1]
        for q in range(geo.n):
            if q == p:
                continue
            hq = layout.harvesters[q]
            xq = layout.positions[q, 0]
            le, te = xq + hq.s_le, xq + hq.s_te
            gap = MIN_GAP_CHORDS * min(hq.chord, layout.harvesters[p].chord)
            if abs(geo.y[q] - geo.y[p]) < gap and te >= w0 and le <= w1:
                return p, q
    return None


def _check_wakes(layout: Layout, geo: LinearGeometry) -> None:
    """A flat wake must pass no other plate: the linearisation assumes it is force-free and apart."""
    cut = wake_cuts(layout, geo)
    if cut is None:
        return
    p, q = cut
    w0, w1 = geo.x_wake[p][0], geo.x_wake[p][-1]
    hq = layout.harvesters[q]
    xq = layout.positions[q, 0]
    raise UnsupportedLayoutError(
        f"the layout, not an option, rules out the linear method: the flat wake of harvester {p} "
        f"(y = {geo.y[p]:.4g} m, x from {w0:.4g} to {w1:.4g} m) cuts harvester {q} (y = {geo.y[q]:.4g} m, x from "
        f"{xq + hq.s_le:.4g} to {xq + hq.s_te:.4g} m), and the linear flutter analysis needs every wake to pass at "
        f"least {MIN_GAP_CHORDS} chord from the other plates, which a tandem row cannot; use method='time' "
        f"(the simulator's growth rates) with a small plate core, delta_plate (e.g. {0.05 * float(np.min(geo.dx)):.3g} m = "
        f"0.05 Δx: flutter_speed(..., delta_plate=...) in Python, numerics.delta_plate in a case file), since a wake "
        f"vortex passing a plate's control points can make the coupling diverge without one"
    )


def normal_influence(x_t: np.ndarray, y_t: float, x_s: np.ndarray, y_s: float) -> np.ndarray:
    """Upward velocity (m/s) at targets from unit clockwise point vortices, singular kernel.

    K(Δ)·ŷ = −Δx / (2π |Δ|²), Δ = target − source (MODEL.md, "Conventions").
    """
    ddx = x_t[:, None] - x_s[None, :]
    ddy = y_t - y_s
    return -ddx / (2.0 * math.pi * (ddx * ddx + ddy * ddy))


def structural_ode(h: Harvester) -> tuple[np.ndarray, np.ndarray]:
    """y' = A y + B F for y = (h, θ, V, ḣ, θ̇) and F = (L, M) (MODEL.md, "Equations of motion")."""
    s = h.m * h.x_theta * h.b
    Ms = np.array([[h.m + h.m_f, s], [s, h.I_p]])
    Mi = np.linalg.inv(Ms)
    A = np.zeros((N_STRUCT, N_STRUCT))
    A[0, 3] = 1.0
    A[1, 4] = 1.0
    # Ms q̈ = −[k_h h − (λ/l) V + d_h ḣ, k_θ θ + d_θ θ̇] + [−L, M]
    force_of_y = np.zeros((2, N_STRUCT))
    force_of_y[0, 0] = -h.k_h
    force_of_y[0, 2] = h.lam / h.span
    force_of_y[0, 3] = -h.d_h
    force_of_y[1, 1] = -h.k_theta
    force_of_y[1, 4] = -h.d_theta
    A[3:5] = Mi @ force_of_y
    A[2, 2] = -1.0 / (h.R * h.C_eq)
    A[2, 3] = -h.lam / h.C_eq
    B = np.zeros((N_STRUCT, N_LOAD))
    B[3:5] = Mi @ np.diag([-1.0, 1.0])
    return A, B


def core_size(panels: int) -> int:
    """Core states per plate: h, θ, V, ḣ, θ̇, the N circulations, the shed w_0, L and M."""
    return N_STRUCT + panels + 1 + N_LOAD


#: Reciprocal condition number (1-norm) of the scaled E below which Newton works on the k × k problem
#: itself instead of the low-rank one (typical: 1e-2 to 1e-3).
_RCOND_MIN = 1e-13
#: Slots per block of the wake weights' powers (:meth:`LinearStep.wake_series`).
_POWER_BLOCK = 64


def _lu(a: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """LU factors of square ``a`` for ``scipy.linalg.lu_solve``, or None at an exactly zero pivot.

    LAPACK's getrf called directly: ``scipy.linalg.lu_factor`` says a zero pivot by a warning, and a
    warning filter (``warnings.catch_warnings``) is the process's, not the thread's, so two flutter
    points in the threads of one process (a threaded Dask worker) would change each other's filters.
    """
    (getrf,) = scipy.linalg.get_lapack_funcs(("getrf",), (a,))
    lu, piv, info = getrf(a)
    if info < 0:
        raise ValueError(f"getrf: argument {-info} is invalid")
    return None if info > 0 else (lu, piv)


def _with_conjugates(roots: tuple[complex, ...]) -> list[complex]:
    """Roots found already, and their conjugates (det Q is real on the real axis): Newton's deflation."""
    return [complex(r) for r in roots] + [complex(r).conjugate() for r in roots]


def _deflation(mu: complex, roots: list[complex]) -> complex:
    """Σ 1/(μ − μ_k): taken from d ln det Q/dμ, it keeps Newton off the roots μ_k."""
    return sum(1.0 / (mu - r) for r in roots)


@dataclass(frozen=True)
class LinearStep:
    """The linear step split into a small core and the wake shift register.

    Core state per plate: c_p = (h, θ, V, ḣ, θ̇, Γ_1…Γ_N, w_0, L, M) (size 8 + N). The core equations are
    E_c c(n+1) + Σ_q W_pq w_q(n+1) = H_c c(n), where W_pq (N × Nw) is the upward velocity at plate p's
    control points from plate q's wake slots (rows of the no-penetration conditions only), and the slots
    follow w_j(n+1) = w_{j−1}(n) (j ≥ 1), with the last slot accumulating.
    """

    E_c: np.ndarray
    H_c: np.ndarray
    W: dict[tuple[int, int], np.ndarray]
    geo: LinearGeometry
    dt: float

    @property
    def core(self) -> int:
        return core_size(self.geo.panels)

    def cp_rows(self, p: int) -> slice:
        o = p * self.core + N_STRUCT
        return slice(o, o + self.geo.panels)

    def shed_col(self, q: int) -> int:
        return q * self.core + N_STRUCT + self.geo.panels

    # --- the reduced (nonlinear) eigenproblem Q(μ) c = 0 with the wake eliminated exactly ---
    def wake_series(self, mu: complex) -> tuple[np.ndarray, np.ndarray]:
        """Weights ω_j(μ) with w_j = ω_j w_0 on an eigenvector, and dω_j/dμ.

        μ w_j = w_{j−1} gives w_j = μ^{−j} w_0 for j < Nw − 1; the accumulating last slot gives
        (μ − 1) w_L = w_{L−1}, so w_L = μ^{−(L−1)} w_0 / (μ − 1).
        """
        Nw = self.geo.wake_slots
        j = np.arange(Nw, dtype=float)
        # μ^{−j} = μ^{−64a} μ^{−b} (j = 64a + b): 2 exp per 64 slots instead of 64, each factor an exp
        # of its own. Both this and exp(−j ln μ) carry j times the rounding of ln μ (about 1e-12 at
        # j = 4800, |μ| ≈ 1); a cumulative product of powers would add 100× more
        lg = np.log(complex(mu))
        blocks = -(-Nw // _POWER_BLOCK)
        w = np.multiply.outer(np.exp(-_POWER_BLOCK * np.arange(blocks) * lg),
                              np.exp(-np.arange(_POWER_BLOCK) * lg)).ravel()[:Nw]
        dw = -j * w / mu
        L = Nw - 1
        base = w[L - 1]
        w[L] = base / (mu - 1.0)
        dw[L] = -(L - 1) * base / mu / (mu - 1.0) - base / (mu - 1.0) ** 2
        return w, dw

    def Q(self, mu: complex) -> tuple[np.ndarray, np.ndarray]:
        """Q(μ) = μ E_c − H_c + μ·(wake at the control points), and dQ/dμ."""
        w, dw = self.wake_series(mu)
        Q = mu * self.E_c - self.H_c
        dQ = self.E_c.astype(complex)
        n = self.geo.n
        for p in range(n):
            r = self.cp_rows(p)
            for q in range(n):
                Wpq = self.W[(p, q)]
                g = Wpq @ w.real + 1j * (Wpq @ w.imag)  # real BLAS (real @ complex is slow)
                dg = Wpq @ dw.real + 1j * (Wpq @ dw.imag)
                c = self.shed_col(q)
                Q[r, c] += mu * g
                dQ[r, c] += g + mu * dg
        return Q, dQ

    @functools.cached_property
    def _low_rank(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """Q(μ) = μE − H + G(μ)Sᵀ with H of low rank: only its structure, Kelvin and load rows can be
        non-zero (at most 8 per plate; the rows taken are those that are), and the wake enters the n
        shed columns S. So Q(μ) = μE − F(μ)Rᵀ with R = [H[rows]ᵀ, S] (r = len(rows) + n columns) and,
        by the determinant lemma,
        det Q(μ) = μ^(k−r) det E det T(μ),  T(μ) = μI_r − Rᵀ E⁻¹ F(μ),
        exactly, at every μ ≠ 0. Returns (m = len(rows), C = [Rᵀ E⁻¹ U, 0] (r × r), B (n·r × Nw):
        column block q of Rᵀ E⁻¹ G(μ) is μ B_q ω(μ)); None when E is singular or nearly so
        (scaled, a reciprocal condition number below :data:`_RCOND_MIN`): the k × k problem then.
        """
        E, H = self.E_c, self.H_c
        n, k = self.geo.n, E.shape[0]
        rows = np.flatnonzero(np.any(H != 0.0, axis=1))
        shed = [self.shed_col(q) for q in range(n)]
        R = np.concatenate([H[rows].T, np.eye(k)[:, shed]], axis=1)
        # E's rows and columns are of other units (loads ~ ρU∞, influences ~ 1/Δx, states in m, rad, V):
        # scaled by powers of two (exact) to unit largest entries, its condition falls from ~1e5–1e6 to
        # ~50, and so does the forward error of Rᵀ E⁻¹, which the roots inherit (unscaled, a mirror
        # pair's plunges differed by 1e-9)
        big_r = np.max(np.abs(E), axis=1)
        if not np.all(big_r > 0.0):
            return None  # a zero row: singular
        sr = np.exp2(-np.round(np.log2(big_r)))
        big_c = np.max(np.abs(E * sr[:, None]), axis=0)
        if not np.all(big_c > 0.0):
            return None
        sc = np.exp2(-np.round(np.log2(big_c)))
        Es = E * sr[:, None] * sc[None, :]  # E = diag(1/sr) Es diag(1/sc)
        lu = _lu(Es)
        if lu is None:
            return None  # an exactly zero pivot
        rcond, info = scipy.linalg.lapack.dgecon(lu[0], np.linalg.norm(Es, 1), norm="1")
        if info != 0 or not rcond >= _RCOND_MIN:
            return None
        # Rᵀ E⁻¹ = Rᵀ diag(sc) Es⁻¹ diag(sr), from Esᵀ Y = diag(sc) R
        RtEi = (sr[:, None] * scipy.linalg.lu_solve(lu, sc[:, None] * R, trans=1, check_finite=False)).T
        if not np.all(np.isfinite(RtEi)):
            return None
        r, m = R.shape[1], len(rows)
        C = np.zeros((r, r))
        C[:, :m] = RtEi[:, rows]  # U = I[:, rows]
        B = np.concatenate([sum(RtEi[:, self.cp_rows(p)] @ self.W[(p, q)] for p in range(n)) for q in range(n)])
        return m, C, B

    def _log_det_derivative_full(self, mu: complex) -> complex:
        """tr(Q⁻¹ Q') from the k × k problem itself (LinAlgError where Q(μ) is singular)."""
        Q, dQ = self.Q(mu)
        return complex(np.trace(np.linalg.solve(Q, dQ)))

    def log_det_derivative(self, mu: complex) -> complex:
        """d/dμ ln det Q(μ) = tr(Q⁻¹ Q'), from the r × r matrix T(μ) of :attr:`_low_rank`:
        (k − r)/μ + tr(T⁻¹ T'), the same number (four times fewer wake products and an r × r solve
        instead of k × k with k right-hand sides: a third of the cost). Raises LinAlgError where
        Q(μ) is singular, ZeroDivisionError at μ = 0 (no eigenvalue: ``refine`` stays away)."""
        mu = complex(mu)
        red = self._low_rank
        if red is None:
            return self._log_det_derivative_full(mu)
        m, C, B = red
        n, r, k = self.geo.n, C.shape[0], self.E_c.shape[0]
        w, dw = self.wake_series(mu)
        prod = B @ np.stack([w.real, w.imag, dw.real, dw.imag], axis=1)  # one real product for all
        g = (prod[:, 0] + 1j * prod[:, 1]).reshape(n, r)  # g[q] = B_q ω
        dg = (prod[:, 2] + 1j * prod[:, 3]).reshape(n, r)
        T = mu * np.eye(r) - C
        dT = np.eye(r, dtype=complex)
        for q in range(n):
            T[:, m + q] += mu * g[q]
            dT[:, m + q] += g[q] + mu * dg[q]
        return (k - r) / mu + complex(np.trace(np.linalg.solve(T, dT)))

    def refine(
        self, mu0: complex, found: tuple[complex, ...] = (), tol: float = 1e-13, maxiter: int = 25
    ) -> complex:
        """Newton on det Q(μ) = 0 from ``mu0``: μ ← μ − 1 / (tr(Q⁻¹ Q') − Σ_k 1/(μ − μ_k)), with
        tr(Q⁻¹ Q') from :meth:`log_det_derivative`.

        The sum deflates the roots ``found`` already (and their conjugates), so that a seed near a
        nearly degenerate pair (two distant plates) converges to the other root of the pair.
        Raises RuntimeError when Newton does not converge (seeds of truncated-wake modes).
        """
        mu = complex(mu0)
        roots = _with_conjugates(found)
        for it in range(maxiter):
            if any(abs(mu - r) < 1e-12 for r in roots):
                raise RuntimeError(f"seed μ = {mu0} is a root found already")
            if mu == 0:
                break  # no eigenvalue there (the wake weights μ^{−j} have none)
            try:
                d = self.log_det_derivative(mu) - _deflation(mu, roots)
            except np.linalg.LinAlgError:
                return mu
            if not np.isfinite(d) or d == 0:
                break
            step = 1.0 / d
            mu -= step
            if abs(step) < tol * max(1.0, abs(mu)):
                return mu
            # a converging Newton run from a good seed takes ~5 steps; give up early on bad seeds
            if not 0.2 < abs(mu) < 5.0 or (it >= 10 and abs(step) > 1e-6):
                break
        raise RuntimeError(f"Newton on the reduced flutter eigenproblem did not converge from μ = {mu0}")

    def polish(self, mu: complex, others: tuple[complex, ...] = (), steps: int = 2) -> complex:
        """A root ``mu`` of :meth:`refine` polished by Newton on the k × k problem itself (at most
        ``steps`` steps, deflating the roots ``others`` and their conjugates as :meth:`refine` does, so
        that a nearly degenerate partner is not taken for it; unchanged where a step would move it by
        more than 1e-9 relative). The low-rank steps find the root to about 1e-12; a mode shape read
        at it then mixes in a nearly degenerate partner mode (a distant mirror pair's other family) by
        that error over their gap (2e-8 in a pair's plunges at d/b = 15), where the k × k problem's
        root keeps them 1e-9 alike."""
        mu = complex(mu)
        start = mu
        roots = _with_conjugates(others)
        for _ in range(steps):
            if any(mu == r for r in roots):
                return start
            try:
                d = self._log_det_derivative_full(mu) - _deflation(mu, roots)
            except np.linalg.LinAlgError:
                break  # singular to the last bit: the root itself
            if not np.isfinite(d) or d == 0:
                break
            step = 1.0 / d
            if abs(mu - step - start) > 1e-9 * abs(start):
                return start
            mu -= step
            if abs(step) <= 1e-15 * abs(mu):
                break
        return mu

    def mode(self, mu: complex) -> np.ndarray:
        """Core eigenvector at eigenvalue ``mu`` (null vector of Q(μ)), by two steps of inverse iteration."""
        Q, _ = self.Q(mu)
        lu = _lu(Q)
        if lu is not None:
            with np.errstate(all="ignore"):
                x = np.ones(Q.shape[0], dtype=complex)
                for _ in range(2):
                    x = scipy.linalg.lu_solve(lu, x, check_finite=False)
                    x /= np.linalg.norm(x)
            if np.all(np.isfinite(x)):
                return x
        # μ so close to the root that Q(μ) is singular to the last bit (a zero pivot): its null vector
        # is then the right singular vector of the smallest singular value
        return np.linalg.svd(Q)[2][-1].conj()

    # --- the full map, for dense checks and seeds ---
    def full(self) -> tuple[np.ndarray, np.ndarray]:
        """Dense E, H of the whole state (core states then every wake slot j ≥ 1, plate by plate)."""
        n, Nw, nc = self.geo.n, self.geo.wake_slots, self.core
        nwk = Nw - 1
        size = n * nc + n * nwk
        E = np.zeros((size, size))
        H = np.zeros((size, size))
        E[: n * nc, : n * nc] = self.E_c
        H[: n * nc, : n * nc] = self.H_c
        off = n * nc
        for p in range(n):
            r = self.cp_rows(p)
            for q in range(n):
                Wpq = self.W[(p, q)]
                E[r, self.shed_col(q)] += Wpq[:, 0]
                E[r, off + q * nwk: off + (q + 1) * nwk] += Wpq[:, 1:]
        for q in range(n):
            o = off + q * nwk
            for j in range(nwk):  # slot j + 1
                E[o + j, o + j] = 1.0
                src = self.shed_col(q) if j == 0 else o + j - 1
                H[o + j, src] = 1.0
            H[o + nwk - 1, o + nwk - 1] += 1.0
        return E, H

    def transition(self) -> np.ndarray:
        """T = E⁻¹ H, dense."""
        E, H = self.full()
        # numpy's LAPACK, as the eigvals that takes T: two OpenBLAS libraries (scipy's and numpy's) in
        # turn keep each other's threads spinning
        return np.linalg.solve(E, H)


#: Time step (s) of the maps whose fixed points are taken: any Δt has the same fixed points; a long one
#: keeps the load rows' (Φ(n+1) − Φ(n))/Δt terms, which cancel there, far below the round-off of ρU∞Γ.
_FIXED_POINT_DT = 1e3


def fixed_point_pencil(
    layout: Layout, geo: LinearGeometry, rho: float, start_vortex: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(S_0, S_1), square of the core's size: the steady states with no net circulation per plate are
    the null vectors of S_0 + U∞ S_1 at free-stream speed U∞ (m/s).

    The rows are the core's equations at a fixed point: the structure's A y + B F = 0 (statics: no
    rates, and V = 0 through the load resistor), the no-penetration conditions, Kelvin (w_0 = 0), and
    the steady loads L = ρU∞ Σ Γ, M = −ρU∞ Σ s Γ. Only the U∞ θ of no-penetration and the ρU∞ of the
    loads depend on U∞, so two speeds give the pencil exactly. The starting vortex −Σ Γ of each plate is
    infinitely far (default: steady flow proper), or with ``start_vortex`` in the last slot of the wake
    ``geo``, every other slot empty: the step map's own fixed points.
    """
    mats = []
    for speed in (1.0, 2.0):
        st = step(layout, geo, speed, _FIXED_POINT_DT, rho)
        S = st.E_c - st.H_c
        for p, h in enumerate(layout.harvesters):
            o = p * st.core
            A, B = structural_ode(h)
            ys = slice(o, o + N_STRUCT)
            S[ys] = 0.0
            S[ys, ys] = A
            S[ys, o + st.core - N_LOAD: o + st.core] = B
            for q in range(layout.n if start_vortex else 0):
                g = slice(q * st.core + N_STRUCT, q * st.core + N_STRUCT + geo.panels)
                S[st.cp_rows(p), g] -= st.W[(p, q)][:, -1:]  # last slot w_L = −Σ Γ_q
        mats.append(S)
    return 2.0 * mats[0] - mats[1], mats[1] - mats[0]


def divergence_speeds(
    layout: Layout, geo: LinearGeometry, rho: float, start_vortex: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Static divergence speeds U∞ (m/s, ascending): the real eigenvalues of the pencil of
    :func:`fixed_point_pencil`, with their core states (columns, real, the largest entry 1). With
    ``start_vortex`` and Δt = Δx/U∞ (``geo`` the same at every speed) they are exactly the speeds
    where a real eigenvalue of the step map on ``geo`` crosses μ = 1.
    """
    S0, S1 = fixed_point_pencil(layout, geo, rho, start_vortex)
    with np.errstate(all="ignore"):
        U, v = scipy.linalg.eig(S0, -S1)  # S_1 has low rank: most eigenvalues are infinite
    keep = np.isfinite(U) & (np.abs(U) < 1e12) & (np.abs(U.imag) <= 1e-8 * np.abs(U)) & (U.real > 0.0)
    U, v = U[keep].real, v[:, keep]
    order = np.argsort(U)
    U, v = U[order], v[:, order]
    v = v / v[np.argmax(np.abs(v), axis=0), np.arange(v.shape[1])]
    return U, v.real


def influences(geo: LinearGeometry) -> tuple[dict[tuple[int, int], np.ndarray], dict[tuple[int, int], np.ndarray]]:
    """Upward velocity (1/m) at plate p's control points from unit circulations at plate q's vortex
    points and at its wake slots, keyed (p, q): the rest geometry's alone, so the same at every speed
    whose wake slots are the same (Δt = Δx/U∞)."""
    K: dict[tuple[int, int], np.ndarray] = {}
    W: dict[tuple[int, int], np.ndarray] = {}
    for p in range(geo.n):
        for q in range(geo.n):
            K[(p, q)] = normal_influence(geo.x_cp[p], geo.y[p], geo.x_vp[q], geo.y[q])
            W[(p, q)] = normal_influence(geo.x_cp[p], geo.y[p], geo.x_wake[q], geo.y[q])
    return K, W


def step(layout: Layout, geo: LinearGeometry, speed: float, dt: float, rho: float,
         influence: tuple[dict, dict] | None = None) -> LinearStep:
    """The linear step at free-stream ``speed`` (m/s), time step ``dt`` (s) and air density ``rho`` (kg/m³);
    ``influence`` is :func:`influences` of ``geo``, when the caller keeps it."""
    K, W = influences(geo) if influence is None else influence
    n, N = geo.n, geo.panels
    nc = core_size(N)
    iY, iG, iS, iF = 0, N_STRUCT, N_STRUCT + N, N_STRUCT + N + 1
    E = np.zeros((n * nc, n * nc))
    H = np.zeros((n * nc, n * nc))
    for p, h in enumerate(layout.harvesters):
        o = p * nc
        A, B = structural_ode(h)
        I5 = np.eye(N_STRUCT)
        ys, fs = slice(o + iY, o + iY + N_STRUCT), slice(o + iF, o + iF + N_LOAD)
        # trapezoidal rule: (I − dt/2 A) y' − dt/2 B F' = (I + dt/2 A) y + dt/2 B F
        E[ys, ys] = I5 - 0.5 * dt * A
        E[ys, fs] = -0.5 * dt * B
        H[ys, ys] = I5 + 0.5 * dt * A
        H[ys, fs] = 0.5 * dt * B

        # no-penetration at every CP of plate p, at n+1: Σ (K·ŷ) Γ + U θ + ḣ + s_cp θ̇ = 0
        r = slice(o + iG, o + iG + N)
        for q in range(n):
            oq = q * nc
            E[r, oq + iG: oq + iG + N] = K[(p, q)]
        E[r, o + 1] = speed
        E[r, o + 3] = 1.0
        E[r, o + 4] = geo.s_cp[p]

        # Kelvin, per plate: Σ Γ(n+1) + w_0(n+1) = Σ Γ(n)
        k = o + iS
        E[k, o + iG: o + iG + N] = 1.0
        E[k, k] = 1.0
        H[k, o + iG: o + iG + N] = 1.0

        # loads: Δp_k = ρ [U Γ_k/Δx + (Φ_k(n+1) − Φ_k(n))/Δt], Φ_k = Σ_{i≤k} Γ_i;
        # L = Σ Δp_k Δx, M = −Σ s_vp,k Δp_k Δx.  Σ_k Φ_k = Σ_i (N − i) Γ_i, Σ_k s_k Φ_k = Σ_i (Σ_{k≥i} s_k) Γ_i.
        dx = geo.dx[p]
        s = geo.s_vp[p]
        count = (N - np.arange(N)).astype(float)
        s_tail = np.cumsum(s[::-1])[::-1]
        g = slice(o + iG, o + iG + N)
        E[o + iF, o + iF] = 1.0
        E[o + iF + 1, o + iF + 1] = 1.0
        E[o + iF, g] = -(rho * speed + rho * dx / dt * count)
        E[o + iF + 1, g] = rho * speed * s + rho * dx / dt * s_tail
        H[o + iF, g] = -rho * dx / dt * count
        H[o + iF + 1, g] = rho * dx / dt * s_tail
    return LinearStep(E, H, W, geo, dt)
