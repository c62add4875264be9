"""The piezoelectric circuit: Hamming's stability limit and the exact integrator for stiff circuits."""

import aeroharvest as ah
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize
from aeroharvest.hamming import Hamming
from aeroharvest.simulate import HAMMING_STABLE_DT_OVER_TAU
from hypothesis import given, settings
from hypothesis import strategies as st

H = ah.Harvester.erturk2010()


def spectral_radius(z):
    """Largest root of Hamming's recurrence on y' = (z/Δt) y with the corrector converged, built here
    from MODEL.md's formulas (not from hamming.py): y_{n+1} = (112 c + 9 p)/121 with
    p = y_{n−3} + (4z/3)(2y_n − y_{n−1} + 2y_{n−2}) and
    c = [(9y_n − y_{n−2})/8 + (3z/8)(2y_n − y_{n−1})] / (1 − 3z/8)."""
    # ascending powers of ζ, with y_{n−3} = 1, y_{n−2} = ζ, y_{n−1} = ζ², y_n = ζ³
    c = (np.array([0.0, -1 / 8, 0.0, 9 / 8]) + 3 * z / 8 * np.array([0.0, 0.0, -1.0, 2.0])) / (1 - 3 * z / 8)
    p = np.array([1.0, 0.0, 0.0, 0.0]) + 4 * z / 3 * np.array([0.0, 2.0, -1.0, 2.0])
    poly = np.concatenate([-(112 * c + 9 * p) / 121, [1.0]])
    return float(np.max(np.abs(np.roots(poly[::-1]))))


def growth_per_step(z, steps=4000):
    """|y| growth factor per step of the integrator itself on y' = z y, Δt = 1 (late steps)."""
    integ = Hamming(lambda t, y: z * y, 0.0, np.array([1.0]), 1.0, tol=1e-14, max_iterations=500)
    logs = []
    for n in range(steps):
        integ.step()
        if n >= steps - 1000:
            logs.append(np.log(abs(integ.y_n[0])))
    # over whole periods of the dominant complex pair the log-amplitude slope is log ρ
    return float(np.exp(np.polyfit(np.arange(len(logs)), logs, 1)[0]))


def test_hamming_real_stability_limit_is_the_documented_one():
    limit = scipy.optimize.brentq(lambda x: spectral_radius(-x) - 1.0, 1.0, 1.5, xtol=1e-12)
    assert limit == pytest.approx(1.2939465, abs=1e-6)
    # The constant is the limit rounded down, never above it.
    assert limit - 1e-4 < HAMMING_STABLE_DT_OVER_TAU <= limit
    # The integrator follows the root locus: decay just inside, growth just outside.
    for x in (0.995 * limit, 1.005 * limit):
        assert growth_per_step(-x) == pytest.approx(spectral_radius(-x), abs=2e-4)
    assert growth_per_step(-0.995 * limit) < 1.0 < growth_per_step(-1.005 * limit)


def test_stiff_circuit_is_refused_for_hamming_with_the_largest_stable_dt():
    h = H.replace(R=1e3)  # R C_eq = 1.2e-4 s, below the default step ~9.6e-4 s
    largest = f"{1.2939465 * h.rc_time:.3g}"  # the root-locus limit above, to 3 digits
    with pytest.raises(ValueError, match=rf"harvester 0 stiff .* largest stable dt is {largest}"):
        ah.simulate(ah.single(h), 8.7, 10, panels=30, circuit="hamming")


def test_exact_circuit_matches_a_resolved_hamming_run():
    # A stiff circuit (dt/RC ≈ 4) integrated exactly vs. Hamming with 8x smaller steps where it is stable.
    h = H.replace(R=2e3)
    lay = ah.single(h)
    q0 = [[2e-3, 0.0, 0.0]]
    dt = 1e-3
    exact = ah.simulate(lay, 8.0, 400, panels=10, dt=dt, q0=q0)  # auto -> exact circuit
    assert exact.case["circuit_exact"] == [True]
    fine = ah.simulate(lay, 8.0, 3200, panels=10, dt=dt / 8, q0=q0, circuit="hamming")
    v_exact = exact["V"].values[:, 0]
    v_fine = fine["V"].values[::8, 0]
    assert np.abs(v_exact).max() > 0.05
    assert np.abs(v_exact - v_fine).max() < 0.015 * np.abs(v_fine).max()  # measured 0.64 %


def test_quasi_static_voltage_when_circuit_is_very_fast():
    # RC much shorter than the motion: V -> -λ R ḣ.
    h = H.replace(R=200.0)
    r = ah.simulate(ah.single(h), 8.0, 300, panels=10, q0=[[2e-3, 0.0, 0.0]])
    v, hd = r["V"].values[50:, 0], r["hdot"].values[50:, 0]
    # The first-order lag of the circuit, V = −λRḣ/(1 + iωRC), leaves a deviation of about ωRC
    # (7.5e-4 here at the ≈ 5 Hz motion; measured 7.8e-4 of max|V|): allow 3 ωRC at 5.5 Hz.
    omega = 2 * np.pi * 5.5
    np.testing.assert_allclose(v, -h.lam * h.R * hd, atol=3 * omega * h.rc_time * np.abs(v).max())


def test_non_stiff_default_keeps_the_paper_scheme():
    r = ah.simulate(ah.single(H), 8.7, 5, panels=30)
    assert r.case["circuit_exact"] == [False]


def _no_air_voltage_error(h, dt, steps, circuit):
    """max |V − V_ref| / max |V_ref| with the air almost removed (ρ = 1e-12 kg/m³): the harvester is
    then the linear system ẏ = A y of MODEL.md's equations, whose solution is expm(A t) y_0."""
    from aeroharvest.structure import first_order

    q0 = np.array([[1e-3, 0.0, 0.0]])
    r = ah.simulate(ah.single(h), 8.0, steps, panels=10, dt=dt, q0=q0, rho=1e-12, circuit=circuit)
    a, _ = first_order(h)
    y0 = np.array([1e-3, 0.0, 0.0, 0.0, 0.0])
    ref = np.array([(scipy.linalg.expm(a * n * dt) @ y0)[2] for n in range(steps + 1)])
    return float(np.abs(r["V"].values[:, 0] - ref).max() / np.abs(ref).max())


@pytest.mark.parametrize("dt_over_rc", [0.3, 2.0])
def test_exact_circuit_is_fourth_order(dt_over_rc):
    # The exponential integrator with a cubic ḣ: its V error falls as Δt⁴ (the linear ḣ it replaced
    # gave 4e-4 here at any Δt/RC, second order). Measured: 1.4e-6 → 9.1e-8 (order 3.92) at 0.3;
    # 4.9e-6 → 4.3e-7 (order 3.50) at 2.0, where the halving also halves Δt/RC.
    dt = 2.0 * H.chord / 30 / 8.0
    h = H.replace(R=dt / dt_over_rc / H.C_eq)
    coarse = _no_air_voltage_error(h, dt, 400, "exact")
    fine = _no_air_voltage_error(h, dt / 2, 800, "exact")
    assert coarse < 1e-5
    assert np.log2(coarse / fine) > 3.3


def test_exact_circuit_beats_hamming_where_both_are_stable():
    dt = 2.0 * H.chord / 30 / 8.0
    h = H.replace(R=dt / 0.6 / H.C_eq)  # Δt/RC = 0.6, where "auto" already takes the exact integrator
    exact, hamming = _no_air_voltage_error(h, dt, 400, "exact"), _no_air_voltage_error(h, dt, 400, "hamming")
    assert exact < 0.1 * hamming  # measured 2.4e-6 against 7.7e-5


@given(st.floats(0.0, 60.0))
@settings(max_examples=60, deadline=None)
def test_phi_functions_are_their_integrals(x):
    from aeroharvest.circuit import phi

    p = phi(np.array([x]))[:, 0]
    for k in range(4):
        ref = scipy.integrate.quad(lambda s, k=k: np.exp(-x * (1.0 - s)) * s**k, 0.0, 1.0, epsabs=0, epsrel=2e-14)[0]
        assert p[k] == pytest.approx(ref, rel=1e-12)


def test_phi_functions_join_at_the_branch_point():
    from aeroharvest.circuit import _SERIES_BELOW, phi

    np.testing.assert_allclose(phi(np.array([np.nextafter(_SERIES_BELOW, 0.0)]))[:, 0],
                               phi(np.array([_SERIES_BELOW]))[:, 0], rtol=1e-14)


@pytest.mark.parametrize("frac", [0.5, 1.0])
def test_the_exact_circuit_step_at_a_half_step_and_a_whole_one(frac):
    # V' = −V/τ − (λ/C) ḣ with ḣ linear in t (which the cubic fit holds exactly), against quadrature at
    # s = dt/2 (the RK4 start's half-steps) and s = dt (a second mutation review: the decay taken over
    # dt at a half-step had passed every test)
    from aeroharvest.circuit import voltage
    from scipy.integrate import quad

    tau, lam_c, dt = np.array([0.012]), np.array([25.0]), 0.005
    a, c, v0 = 0.3, -4.0, 1.5  # ḣ(u) = a + c u (m/s), V(0) (V)
    s = frac * dt
    got = voltage(s, tau, lam_c, np.array([v0]), np.array([a]), np.array([c]), np.array([a - c * dt]), dt,
                  np.array([a + c * s]))
    conv, _ = quad(lambda u: np.exp(-(s - u) / tau[0]) * (a + c * u), 0.0, s, epsabs=1e-14, epsrel=1e-13)
    assert got[0] == pytest.approx(np.exp(-s / tau[0]) * v0 - lam_c[0] * conv, rel=1e-12)
