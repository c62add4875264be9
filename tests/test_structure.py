"""The piezoelastic structure, against MODEL.md's equations of motion written out here term by term,
and against the energy it must conserve or dissipate."""

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import flutter_linear
from aeroharvest.structure import ArrayStructure, first_order
from hypothesis import given, settings
from hypothesis import strategies as st


@st.composite
def harvesters(draw):
    """Harvesters around the paper's, each parameter scaled by up to 3× either way (I_p kept above the
    positive-definiteness bound), so that no coincidence of the defaults can hide a wrong term."""
    base = ah.Harvester.erturk2010()
    scale = {name: draw(st.floats(1 / 3, 3.0)) for name in
             ("m", "m_f", "b", "span", "k_h", "k_theta", "d_h", "d_theta", "lam", "C_eq", "R")}
    p = {k: getattr(base, k) * s for k, s in scale.items()}
    p["x_theta"] = draw(st.floats(-0.5, 0.5))
    s = p["m"] * p["x_theta"] * p["b"]
    p["I_p"] = s * s / (p["m"] + p["m_f"]) + draw(st.floats(1e-4, 3e-2))
    return base.replace(**p)


def residuals(h, y, ydot, lift, moment):
    """MODEL.md, "Equations of motion", left side minus right side, for y = (h, θ, V, ḣ, θ̇):
        (m + m_f) ḧ + m x_θ b θ̈ + d_h ḣ + k_h h − (λ/l) V = −L
        m x_θ b ḧ + I_p θ̈ + d_θ θ̇ + k_θ θ                = M
        C_eq V̇ + V/R + λ ḣ                                 = 0"""
    pl, pi, v, hd, td = y
    hdd, tdd, vd = ydot[3], ydot[4], ydot[2]
    s = h.m * h.x_theta * h.b
    return np.array([
        (h.m + h.m_f) * hdd + s * tdd + h.d_h * hd + h.k_h * pl - h.lam / h.span * v + lift,
        s * hdd + h.I_p * tdd + h.d_theta * td + h.k_theta * pi - moment,
        h.C_eq * vd + v / h.R + h.lam * hd,
    ])


state = st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5).map(np.array)
load = st.floats(-10.0, 10.0)


@settings(max_examples=60, deadline=None)
@given(h=harvesters(), y=state, lift=load, moment=load)
def test_the_first_order_system_is_modelmds_equations_of_motion(h, y, lift, moment):
    a, b = first_order(h)
    ydot = a @ y + b @ np.array([lift, moment])
    np.testing.assert_array_equal(ydot[:2], y[3:])  # ḣ, θ̇ are the state's own
    s = h.m * h.x_theta * h.b
    hdd, tdd = ydot[3], ydot[4]
    scale = np.array([  # the largest term of each equation (inertia included: a mass matrix near
        # singular gives large accelerations), for a round-off tolerance
        max(abs((h.m + h.m_f) * hdd), abs(s * tdd), abs(h.k_h * y[0]), abs(h.lam / h.span * y[2]),
            abs(h.d_h * y[3]), abs(lift), 1.0),
        max(abs(s * hdd), abs(h.I_p * tdd), abs(h.k_theta * y[1]), abs(h.d_theta * y[4]), abs(moment), 1.0),
        max(abs(h.C_eq * ydot[2]), abs(y[2] / h.R), abs(h.lam * y[3]), 1e-12),
    ])
    assert np.all(np.abs(residuals(h, y, ydot, lift, moment)) <= 1e-12 * scale)


@settings(max_examples=40, deadline=None)
@given(h=harvesters(), y=state, lift=load, moment=load)
def test_power_balance_of_the_piezoelastic_system(h, y, lift, moment):
    # E = l (½ q̇ᵀ M q̇ + ½ k_h h² + ½ k_θ θ²) + ½ C_eq V² (J): its rate is the aerodynamic power
    # l (−L ḣ + M θ̇) less the dampers' l (d_h ḣ² + d_θ θ̇²) and the load's V²/R; the piezo coupling
    # only moves energy between the plate and the capacitor.
    a, b = first_order(h)
    ydot = a @ y + b @ np.array([lift, moment])
    s = h.m * h.x_theta * h.b
    mass = np.array([[h.m + h.m_f, s], [s, h.I_p]])
    q, qd, qdd = y[:2], y[3:], ydot[3:]
    e_rate = h.span * (qd @ mass @ qdd + h.k_h * q[0] * qd[0] + h.k_theta * q[1] * qd[1]) + h.C_eq * y[2] * ydot[2]
    want = h.span * (-lift * qd[0] + moment * qd[1] - h.d_h * qd[0] ** 2 - h.d_theta * qd[1] ** 2) - y[2] ** 2 / h.R
    terms = np.abs([h.span * h.k_h * q[0] * qd[0], h.span * lift * qd[0], y[2] ** 2 / h.R, h.lam * y[2] * qd[0],
                    h.span * moment * qd[1], h.span * h.k_theta * q[1] * qd[1], h.span * h.d_h * qd[0] ** 2,
                    h.span * h.d_theta * qd[1] ** 2, h.span * np.abs(qd) @ np.abs(mass) @ np.abs(qdd)])
    assert e_rate == pytest.approx(want, abs=1e-11 * max(terms.max(), 1e-30))


@settings(max_examples=30, deadline=None)
@given(h=harvesters())
def test_the_simulator_and_the_linear_flutter_solver_share_one_structure(h):
    # two codes build the same system (the simulator's and the eigen-solver's): a term changed in one
    # only would move the time-domain and linear flutter speeds apart by less than their tests see
    a, b = first_order(h)
    a2, b2 = flutter_linear.structural_ode(h)
    np.testing.assert_allclose(a, a2, rtol=1e-13, atol=0)
    np.testing.assert_allclose(b, b2, rtol=1e-13, atol=0)


def test_in_vacuo_frequencies_are_those_of_the_two_degree_of_freedom_system():
    # Undamped, open circuit (R → ∞ and the coupling off): the eigenvalues of A are ±iω with
    # det(K − ω² M) = 0, the textbook coupled plunge–pitch frequencies.
    h = ah.Harvester.erturk2010().replace(d_h=0.0, d_theta=0.0, lam=0.0, R=1e30)
    a, _ = first_order(h)
    w = np.sort(np.abs(np.linalg.eigvals(a).imag))[-4:]
    s = h.m * h.x_theta * h.b
    m11, m22 = h.m + h.m_f, h.I_p
    # (m11 m22 − s²) ω⁴ − (k_h m22 + k_θ m11) ω² + k_h k_θ = 0
    c2, c1, c0 = m11 * m22 - s * s, -(h.k_h * m22 + h.k_theta * m11), h.k_h * h.k_theta
    roots = np.sort(np.sqrt((-c1 + np.array([-1.0, 1.0]) * np.sqrt(c1 * c1 - 4 * c2 * c0)) / (2 * c2)))
    np.testing.assert_allclose(w, np.repeat(roots, 2), rtol=1e-12)
    # and the array's stacked system is the harvesters' own, block by block
    arr = ArrayStructure([h, ah.Harvester.erturk2010()])
    np.testing.assert_array_equal(arr.a[0], a)
    y = np.arange(10.0).reshape(2, 5) / 10
    np.testing.assert_allclose(arr.rhs(y, np.array([1.0, -2.0]), np.array([0.5, 0.1]))[1],
                               first_order(arr.harvesters[1])[0] @ y[1]
                               + first_order(arr.harvesters[1])[1] @ np.array([-2.0, 0.1]), rtol=1e-14)
