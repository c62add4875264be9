"""The fast wake inside the simulator: results must not depend on the solver beyond round-off."""

import copy

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.checkpoint import load_checkpoint
from aeroharvest.simulate import _Run, layout_from_dict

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


def _convection_velocity(st, solver, tol):
    """Wake velocities (m/s) of one convection from checkpoint state ``st``, with the given solver."""
    case = copy.deepcopy(st.case)
    case["wake_solver"], case["wake_tol"] = solver, tol
    run = _Run(layout_from_dict(case["layout"]), case)
    run.restore(st)
    w0 = run.aero.wake()
    x0, y0 = w0.x.copy(), w0.y.copy()
    run.aero.convect(case["dt"])
    w1 = run.aero.wake()
    return (w1.x - x0) / case["dt"], (w1.y - y0) / case["dt"], w0


def test_fmm_convection_keeps_its_tolerance_on_a_simulator_wake(tmp_path):
    # The 400-step runs above have 800 vortices: too few for the FMM to use any far field in the
    # convection (its error there is round-off). At 2,000 vortices its expansions and the Krasny-core
    # correction are in use; each convection velocity must stay within tol of the direct sum,
    # relative to the largest wake-induced velocity.
    lay = ah.vertical(H, 2, H.b)
    ck = tmp_path / "ck.nc"
    ah.simulate(lay, 8.7, 1000, panels=30, q0=Q0, wake_solver="direct", checkpoint=ck)  # holds the last step
    st = load_checkpoint(ck)
    assert st.step == 1000
    ud, vd, w = _convection_velocity(st, "direct", 1e-10)
    assert w.x.size == 2000
    uw = ah.self_induced_velocity(np.column_stack([w.x, w.y]), w.gamma, delta=st.case["delta"], method="direct")
    scale = np.abs(uw).max()
    errors = {}
    for tol in (1e-6, 1e-8):
        uf, vf, _ = _convection_velocity(st, "fmm", tol)
        errors[tol] = np.abs(np.concatenate([uf - ud, vf - vd])).max() / scale
        assert errors[tol] <= tol, tol
    # the far field is in use (a reordered direct sum would sit at round-off, ~1e-13 here) ...
    assert errors[1e-6] > 1e-11
    # ... and its error falls with the tolerance
    assert errors[1e-8] < errors[1e-6]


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
