"""The fast wake inside the simulator: results must not depend on the solver beyond round-off."""

import numpy as np
import pytest

import aeroharvest as ah

H = ah.Harvester.erturk2010()
Q0 = [[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]]


def rel(a, b, v):
    return np.abs(a[v].values - b[v].values).max() / np.abs(b[v].values).max()


def test_fmm_matches_direct_before_the_flow_amplifies_round_off():
    lay = ah.vertical(H, 2, H.b)
    direct = ah.simulate(lay, 8.7, 400, panels=30, q0=Q0, wake_solver="direct")
    fmm = ah.simulate(lay, 8.7, 400, panels=30, q0=Q0, wake_solver="fmm", wake_tol=1e-10)
    for v in ("h", "theta", "V"):
        assert rel(fmm, direct, v) < 1e-12, v


@pytest.mark.slow
def test_fmm_run_of_3000_steps_is_as_close_to_direct_as_round_off_allows():
    # The two-plate flow at d/b = 1 amplifies any perturbation: a 1e-14 relative change of the initial
    # plunge grows to ~1e-6 by step 1,500 (measured; BENCHMARKS.md). So the FMM cannot match the
    # direct run to 1e-8 over 3,000 steps, and no non-bit-identical method can. What must hold: its
    # deviation is no larger than the one such a round-off-sized perturbation causes.
    lay = ah.vertical(H, 2, H.b)
    steps = 3000
    direct = ah.simulate(lay, 8.7, steps, panels=30, q0=Q0, wake_solver="direct")
    fmm = ah.simulate(lay, 8.7, steps, panels=30, q0=Q0, wake_solver="fmm", wake_tol=1e-10)
    q0p = [[0.02 * (1 + 1e-14), 0.0, 0.0], [-0.02, 0.0, 0.0]]
    perturbed = ah.simulate(lay, 8.7, steps, panels=30, q0=q0p, wake_solver="direct")
    for v in ("h", "theta", "V"):
        assert rel(fmm, direct, v) <= 10 * rel(perturbed, direct, v) + 1e-12, v


def test_wake_cutoff_keeps_kelvin_and_converges_with_length():
    lay = ah.vertical(H, 2, H.b)
    runs = {c: ah.simulate(lay, 8.7, 900, panels=20, q0=Q0, wake_chords=c) for c in (None, 4, 8)}
    for r in runs.values():
        total = r["bound_circulation"].values + r["wake_circulation"].values
        assert np.abs(total).max() < 1e-12 * np.abs(r["bound_circulation"].values).max()
    e4, e8 = rel(runs[4], runs[None], "theta"), rel(runs[8], runs[None], "theta")
    assert 0 < e8 < e4 < 0.05
