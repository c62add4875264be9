"""The piezoelectric circuit: Hamming's stability limit and the exact integrator for stiff circuits."""

import numpy as np
import pytest

import aeroharvest as ah
from aeroharvest.hamming import ConvergenceError, Hamming
from aeroharvest.simulate import HAMMING_STABLE_DT_OVER_TAU

H = ah.Harvester.erturk2010()


def decays(z, steps=3000):
    integ = Hamming(lambda t, y: z * y, 0.0, np.array([1.0]), 1.0, tol=1e-13, max_iterations=500)
    try:
        for _ in range(steps):
            integ.step()
    except ConvergenceError:
        return False
    return abs(integ.y_n[0]) < 1.0


def test_hamming_real_stability_limit_is_the_documented_one():
    assert decays(-0.99 * HAMMING_STABLE_DT_OVER_TAU)
    assert not decays(-1.01 * HAMMING_STABLE_DT_OVER_TAU)


def test_stiff_circuit_is_refused_for_hamming_with_the_largest_stable_dt():
    h = H.replace(R=1e3)  # R C_eq = 1.2e-4 s, below the default step ~9.6e-4 s
    with pytest.raises(ValueError, match=r"harvester 0 stiff .* largest stable dt is 0\.000156 s"):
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
    assert np.abs(v_exact - v_fine).max() < 0.03 * np.abs(v_fine).max()


def test_quasi_static_voltage_when_circuit_is_very_fast():
    # RC much shorter than the motion: V -> -λ R ḣ.
    h = H.replace(R=200.0)
    r = ah.simulate(ah.single(h), 8.0, 300, panels=10, q0=[[2e-3, 0.0, 0.0]])
    v, hd = r["V"].values[50:, 0], r["hdot"].values[50:, 0]
    np.testing.assert_allclose(v, -h.lam * h.R * hd, atol=0.02 * np.abs(v).max())


def test_non_stiff_default_keeps_the_paper_scheme():
    r = ah.simulate(ah.single(H), 8.7, 5, panels=30)
    assert r.case["circuit_exact"] == [False]
