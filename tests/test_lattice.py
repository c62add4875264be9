"""The influence matrix of AeroCore against a plain NumPy construction (MODEL.md, "Lattice" and
"Shedding and Kelvin's theorem").

Unknowns: the N bound circulations of plate 0, 1, …, then one shed vortex per plate. Rows:
no-penetration at the control points of plate 0, 1, …, with entry K(CP_j − source)·n̂_j, K(Δ) =
(Δy, −Δx)/(2π(|Δ|² + δ²)); then one Kelvin row per plate (ones over its bound columns and its shed
column). A plate point at offset s sits at (x_ref, y_ref − h) + s t̂, t̂ = (cos θ, −sin θ), n̂ = (sin θ,
cos θ); each plate sheds at r_TE + 0.25 (r_TE_prev + U∞ τ x̂ − r_TE).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from aeroharvest import Harvester, _core
from hypothesis import given, settings
from hypothesis import strategies as st


def _frame(x_ref, y_ref, pose):
    h, theta = pose[0], pose[1]
    origin = np.array([x_ref, y_ref - h])
    tangent = np.array([math.cos(theta), -math.sin(theta)])
    normal = np.array([math.sin(theta), math.cos(theta)])
    return origin, tangent, normal


def numpy_influence(harvesters, x_ref, y_ref, panels, u_inf, poses0, poses, tau, delta=0.0):
    """The influence matrix built from the definition, plate point by plate point."""
    k_plates = len(harvesters)
    nb = k_plates * panels
    size = nb + k_plates
    cps, vps, normals, sheds = [], [], [], []
    for p, hv in enumerate(harvesters):
        s_vp, s_cp = hv.lattice(panels)
        o, t, n = _frame(x_ref[p], y_ref[p], poses[p])
        o0, t0, _ = _frame(x_ref[p], y_ref[p], poses0[p])
        vps.append(o + s_vp[:, None] * t)
        cps.append(o + s_cp[:, None] * t)
        normals.append(n)
        te, te_prev = o + hv.s_te * t, o0 + hv.s_te * t0
        sheds.append(te + 0.25 * (te_prev + np.array([u_inf * tau, 0.0]) - te))
    sources = np.vstack(vps + [np.array(sheds)])  # columns in unknown order
    a = np.zeros((size, size))
    for p in range(k_plates):
        d = cps[p][:, None, :] - sources[None, :, :]
        r2 = (d**2).sum(axis=2) + delta**2
        kx, ky = d[..., 1] / (2 * np.pi * r2), -d[..., 0] / (2 * np.pi * r2)
        a[p * panels:(p + 1) * panels] = kx * normals[p][0] + ky * normals[p][1]
        a[nb + p, p * panels:(p + 1) * panels] = 1.0
        a[nb + p, nb + p] = 1.0
    return a


def _core_for(harvesters, x_ref, y_ref, panels, u_inf, poses0, delta_plate=0.0):
    return _core.AeroCore(
        np.array([h.b for h in harvesters]), np.array([h.a for h in harvesters]),
        np.asarray(x_ref, float), np.asarray(y_ref, float), panels, u_inf, 1.225,
        delta_plate, 0.01, np.asarray(poses0, float),
    )


pose = st.tuples(st.floats(-0.02, 0.02), st.floats(-0.35, 0.35), st.floats(-1, 1), st.floats(-5, 5))


@st.composite
def arrays_of_plates(draw):
    k = draw(st.integers(1, 3))
    hs = [Harvester.erturk2010().replace(b=draw(st.floats(0.05, 0.2)), a=draw(st.floats(-0.9, 0.9)))
          for _ in range(k)]
    gap = draw(st.floats(0.6, 2.0)) * 2 * max(h.b for h in hs)  # no plates touching at any pose
    y_ref = [gap * (i - (k - 1) / 2) for i in range(k)]
    x_ref = [draw(st.floats(-0.2, 0.2)) for _ in range(k)]
    poses0 = [draw(pose) for _ in range(k)]
    poses = [draw(pose) for _ in range(k)]
    return hs, x_ref, y_ref, poses0, poses


def _assert_close(got, want):
    # 1e-13 relative per entry, with the matrix scale as the floor for near-zero entries.
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())


@settings(max_examples=40, deadline=None)
@given(plates=arrays_of_plates(), panels=st.integers(1, 30), u_inf=st.floats(1.0, 20.0),
       tau=st.floats(1e-4, 2e-2))
def test_influence_matrix_matches_numpy(plates, panels, u_inf, tau):
    hs, x_ref, y_ref, poses0, poses = plates
    core = _core_for(hs, x_ref, y_ref, panels, u_inf, poses0)
    got = core.influence_matrix(np.array(poses), tau)
    want = numpy_influence(hs, x_ref, y_ref, panels, u_inf, poses0, poses, tau)
    assert got.shape == want.shape == (len(hs) * (panels + 1),) * 2
    _assert_close(got, want)
    # The Kelvin rows are exact.
    nb = len(hs) * panels
    np.testing.assert_array_equal(got[nb:], want[nb:])


@pytest.mark.parametrize("delta_plate", [1e-3, 0.02])
def test_influence_matrix_with_a_plate_core(delta_plate):
    rng = np.random.default_rng(4)
    hs = [Harvester.erturk2010(), Harvester.erturk2010().replace(a=0.2)]
    x_ref, y_ref = [0.0, 0.1], [0.125, -0.125]
    poses0 = rng.uniform([-0.01, -0.2, 0, 0], [0.01, 0.2, 0, 0], (2, 4))
    poses = rng.uniform([-0.01, -0.2, 0, 0], [0.01, 0.2, 0, 0], (2, 4))
    core = _core_for(hs, x_ref, y_ref, 12, 9.0, poses0, delta_plate)
    want = numpy_influence(hs, x_ref, y_ref, 12, 9.0, poses0, poses, 2e-3, delta_plate)
    _assert_close(core.influence_matrix(poses, 2e-3), want)


def test_the_cached_diagonal_blocks_follow_the_plates():
    # The same-plate blocks are cached (the plates are rigid); at any pose they must still equal the
    # geometric construction, while the cross-plate blocks change with the poses.
    hs = [Harvester.erturk2010()] * 2
    x_ref, y_ref = [0.0, 0.0], [0.125, -0.125]
    poses0 = np.zeros((2, 4))
    core = _core_for(hs, x_ref, y_ref, 10, 8.0, poses0)
    a_rest = core.influence_matrix(poses0, 1e-3)
    moved = np.array([[0.01, 0.3, 0.0, 0.0], [-0.015, -0.25, 0.0, 0.0]])
    a_moved = core.influence_matrix(moved, 1e-3)
    _assert_close(a_moved, numpy_influence(hs, x_ref, y_ref, 10, 8.0, poses0, moved, 1e-3))
    np.testing.assert_allclose(a_moved[:10, :10], a_rest[:10, :10], rtol=1e-12)
    assert np.abs(a_moved[:10, 10:20] - a_rest[:10, 10:20]).max() > 1e-3 * np.abs(a_rest[:10, 10:20]).max()


def test_shed_vortex_at_rest_sits_a_quarter_step_behind_the_trailing_edge():
    # MODEL.md: at rest the new vortex is 0.25 U∞ Δt behind the trailing edge. For one plate at rest,
    # the shed column is then K(CP_j − (x_TE + 0.25 U τ, y))·n̂ = +1/(2π (x_TE + 0.25 U τ − x_CP)):
    # a clockwise vortex downstream of a point lifts it.
    h = Harvester.erturk2010()
    panels, u, tau = 8, 9.5, 1.7e-3
    core = _core_for([h], [0.3], [0.0], panels, u, np.zeros((1, 4)))
    a = core.influence_matrix(np.zeros((1, 4)), tau)
    _, s_cp = h.lattice(panels)
    x_shed = 0.3 + h.s_te + 0.25 * u * tau
    np.testing.assert_allclose(a[:panels, panels], 1.0 / (2 * np.pi * (x_shed - (0.3 + s_cp))), rtol=1e-13)
    # Own-plate entries at rest: K(CP_j − VP_k)·n̂ = −1/(2π (s_cp_j − s_vp_k)).
    s_vp, _ = h.lattice(panels)
    np.testing.assert_allclose(a[:panels, :panels], -1.0 / (2 * np.pi * (s_cp[:, None] - s_vp[None, :])), rtol=1e-13)


def test_bad_poses_and_tau_raise():
    core = _core_for([Harvester.erturk2010()], [0.0], [0.0], 4, 8.0, np.zeros((1, 4)))
    with pytest.raises(ValueError, match="poses"):
        core.influence_matrix(np.zeros((2, 4)), 1e-3)
    with pytest.raises(ValueError, match="poses"):
        core.influence_matrix(np.zeros((1, 3)), 1e-3)
    with pytest.raises(ValueError, match="poses"):
        core.influence_matrix(np.full((1, 4), np.nan), 1e-3)
    with pytest.raises(ValueError, match="tau"):
        core.influence_matrix(np.zeros((1, 4)), float("nan"))
