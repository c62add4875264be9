"""The core's coupled step against a plain NumPy transcription of MODEL.md, rule by rule.

Two plates under a prescribed large-amplitude motion (pitch up to 0.5 rad, with θ̇ and ḣ nonzero), so
that every nonlinear part of the scheme counts: the wake's Euler convection with Krasny's core
δ = Δx (wake on wake and bound on wake, the bound vortices at their time-t poses and strengths), the
shed vortex's position and Kelvin's theorem, no-penetration at the control points with the plate's
velocity at large angle, and the loads' unsteady Bernoulli terms (V_m from everything but the
element's own vortex, Φ_k summed from the leading edge, forces at the vortex points; the plate's
velocity along t̂ is ḣ sin θ, its rotation having none). The flutter and Theodorsen tests are linear
in the amplitude, and in the linearisation most of these terms vanish.
"""

from __future__ import annotations

import math

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.aero import Aerodynamics
from vortex_oracle import velocity

H = ah.Harvester.erturk2010()
U, N, RHO = 9.0, 8, 1.225
DX = H.chord / N
DT = DX / U
DELTA = DX  # MODEL.md's default core at the wake vortices
OMEGA = 2 * np.pi * 6.0


def prescribed(t: float) -> np.ndarray:
    """Poses (h, θ, ḣ, θ̇) of the two plates at t (s): large pitch, plunge and their rates."""
    s, c = math.sin(OMEGA * t + 0.3), math.cos(OMEGA * t + 0.3)
    return np.array([
        [0.02 * math.sin(OMEGA * t), 0.5 * s, 0.02 * OMEGA * math.cos(OMEGA * t), 0.5 * OMEGA * c],
        [-0.01 * math.cos(OMEGA * t), -0.3 * c, 0.01 * OMEGA * math.sin(OMEGA * t), 0.3 * OMEGA * s],
    ])


def state(p: np.ndarray) -> np.ndarray:
    """States (h, θ, V, ḣ, θ̇) of poses p."""
    return np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p)), p[:, 2], p[:, 3]])


def frame(ref: np.ndarray, pose: np.ndarray):
    """MODEL.md's conventions: origin (x_ref, y_i − h), t̂ = (cos θ, −sin θ), n̂ = (sin θ, cos θ)."""
    h, th = pose[0], pose[1]
    return np.array([ref[0], ref[1] - h]), np.array([math.cos(th), -math.sin(th)]), np.array([math.sin(th), math.cos(th)])


def points(ref, pose, s):
    o, t, _ = frame(ref, pose)
    return o[None, :] + np.asarray(s, dtype=float)[:, None] * t[None, :]


def plate_velocity(pose, s):
    """v = (−s θ̇ sin θ, −ḣ − s θ̇ cos θ) at chordwise distance s aft of the reference point."""
    _, th, hd, thd = pose
    s = np.asarray(s, dtype=float)
    return np.column_stack([-s * thd * math.sin(th), -hd - s * thd * math.cos(th)])


def euler(w0: np.ndarray, wg0: np.ndarray, vp: np.ndarray, g0: np.ndarray, delta: float) -> np.ndarray:
    """MODEL.md's step 1: wake vortices w0 (strengths wg0) moved over Δt with U∞ plus the velocities of
    the wake and of the bound vortices at vp (strengths g0), core δ."""
    vel = velocity(w0, w0, wg0, delta) + velocity(w0, vp, g0, delta)
    return w0 + DT * (vel + [U, 0.0])


@pytest.fixture(scope="module")
def run():
    """Each step of the core beside the oracle's version of it: the worst relative differences."""
    layout = ah.vertical(H, 2, 2 * H.b)
    refs = layout.positions
    s_vp, s_cp = H.lattice(N)
    aero = Aerodynamics(layout, U, N, RHO, DELTA, 0.0, state(prescribed(0.0)), wake_solver="direct")
    core = aero.core
    worst: dict[str, float] = {}

    def note(key: str, value: float) -> None:
        worst[key] = max(worst.get(key, 0.0), float(value))

    for n in range(40):
        wx0, wy0, wg0 = (np.array(a) for a in core.wake()[:3])
        g0, p0 = np.array(core.bound_gamma()), np.array(core.poses())
        aero.convect(DT)
        wx, wy, wg = (np.array(a) for a in core.wake()[:3])
        if len(wx0):
            # 1. Euler: every wake vortex moves with U∞ plus wake-on-wake and bound-on-wake velocities,
            # core δ, the bound vortices at their time-t poses and strengths.
            vp0 = np.concatenate([points(refs[i], p0[i], s_vp) for i in range(2)])
            moved = euler(np.column_stack([wx0, wy0]), wg0, vp0, g0, DELTA)
            note("convection", np.abs(moved - np.column_stack([wx, wy])).max() / (U * DT))
            assert np.array_equal(wg, wg0)  # convection carries circulation unchanged
        p = prescribed((n + 1) * DT)
        lift, moment = aero.loads(state(p), DT)
        aero.commit()
        g = np.array(core.bound_gamma())
        wx, wy, wg, wplate = (np.array(a) for a in core.wake()[:4])
        shed = np.column_stack([wx[-2:], wy[-2:]])
        assert list(wplate[-2:]) == [0, 1]  # one new vortex per plate, plate by plate
        scale = np.abs(g).max()
        for i in range(2):
            gi, gi0 = g[i * N:(i + 1) * N], g0[i * N:(i + 1) * N]
            # 2. Kelvin per plate, and the new vortex 25 % of the way to the fluid that left the TE.
            note("kelvin", abs(gi.sum() + wg[-2 + i] - gi0.sum()) / scale)
            te1, te0 = points(refs[i], p[i], [H.s_te])[0], points(refs[i], p0[i], [H.s_te])[0]
            where = te1 + 0.25 * (te0 + [U * DT, 0.0] - te1)
            note("shed position", np.hypot(*(where - shed[i])) / DX)
        sources = np.concatenate([np.column_stack([wx[:-2], wy[:-2]]),
                                  np.concatenate([points(refs[i], p[i], s_vp) for i in range(2)]), shed])
        strengths = np.concatenate([wg[:-2], g, wg[-2:]])
        for i in range(2):
            _, t_hat, n_hat = frame(refs[i], p[i])
            # 3. No penetration at the control points (singular kernel on the plates).
            cp = points(refs[i], p[i], s_cp)
            rel = velocity(cp, sources, strengths) + [U, 0.0] - plate_velocity(p[i], s_cp)
            note("no penetration", np.abs(rel @ n_hat).max() / U)
            # 4. Loads: Δp_k = ρ[(V_m − V_P)·t̂ Γ_k/Δx + (Φ_k(t) − Φ_k(t − Δt))/Δt], force at the VP.
            vp = points(refs[i], p[i], s_vp)
            own = len(wx) - 2 + i * N  # index of the plate's first bound vortex among the sources
            dp = np.empty(N)
            gi, phi, phi0 = g[i * N:(i + 1) * N], np.cumsum(g[i * N:(i + 1) * N]), np.cumsum(g0[i * N:(i + 1) * N])
            for k in range(N):
                others = np.ones(len(strengths), dtype=bool)
                others[own + k] = False
                vm = velocity(vp[k:k + 1], sources[others], strengths[others])[0] + [U, 0.0]
                tang = (vm - plate_velocity(p[i], s_vp[k:k + 1])[0]) @ t_hat
                dp[k] = RHO * (tang * gi[k] / DX + (phi[k] - phi0[k]) / DT)
            note("lift", abs((dp * DX).sum() * math.cos(p[i, 1]) - lift[i]) / np.abs(lift).max())
            note("moment", abs(-(s_vp * dp * DX).sum() - moment[i]) / np.abs(moment).max())
    return worst


@pytest.mark.parametrize("rule, bound", [
    ("convection", 1e-12), ("kelvin", 1e-13), ("shed position", 1e-13),
    ("no penetration", 1e-12), ("lift", 1e-12), ("moment", 1e-12),
])
def test_a_coupled_step_at_large_amplitude_is_model_md_transcribed(run, rule, bound):
    # Measured 0 to 4e-15 (rounding). Broken on purpose in the oracle: Φ_k as the element's own Γ_k
    # moves the loads by 1.1-1.5 (relative), leaving out the shed vortices no-penetration by 0.8 and the
    # loads by 1e-2, dropping θ̇ from the plate's velocity no-penetration by 0.4; a wrong core or time
    # level of the convection, below.
    assert run[rule] <= bound, (rule, run[rule])


def test_the_oracle_sees_a_wrong_core_and_time_level():
    # The oracle can fail: the convection with δ = 0, or with the bound vortices at their new poses,
    # is far from the core's one.
    layout = ah.vertical(H, 2, 2 * H.b)
    s_vp, _ = H.lattice(N)
    aero = Aerodynamics(layout, U, N, RHO, DELTA, 0.0, state(prescribed(0.0)), wake_solver="direct")
    core = aero.core
    for n in range(12):
        aero.convect(DT)
        aero.loads(state(prescribed((n + 1) * DT)), DT)
        aero.commit()
    wx0, wy0, wg0 = (np.array(a) for a in core.wake()[:3])
    g0, p0 = np.array(core.bound_gamma()), np.array(core.poses())
    aero.convect(DT)
    wx, wy = (np.array(a) for a in core.wake()[:2])
    w0, got = np.column_stack([wx0, wy0]), np.column_stack([wx, wy])
    vp_now = np.concatenate([points(layout.positions[i], p0[i], s_vp) for i in range(2)])
    vp_next = np.concatenate([points(layout.positions[i], prescribed(14 * DT)[i], s_vp) for i in range(2)])

    def err(delta, vp):
        return np.abs(euler(w0, wg0, vp, g0, delta) - got).max() / (U * DT)

    assert err(DELTA, vp_now) < 1e-12
    assert err(0.0, vp_now) > 1e-4
    assert err(DELTA, vp_next) > 1e-4
