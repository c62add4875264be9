"""Flutter onset: linear UVLM step map (Table 3, two harvesters), Theodorsen, API and CLI."""

from __future__ import annotations

import json
import math
import re

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import flutter_linear as fl
from aeroharvest import reproduce
from aeroharvest.flutter import LinearFlutter, flutter_speed
from aeroharvest.theodorsen import theodorsen_c
from hypothesis import assume, given, settings
from hypothesis import strategies as st

# The paper's Table 3 (Roccia et al. 2020): N -> (U_F m/s, θ̄/h̄ °/mm,
# V̄/h̄ V/mm, P̄/h̄² mW/mm²), written here, not imported, so that an edit of the code's copy cannot
# move the test with it.
TABLE3 = {
    10: (9.055, 0.565656, 4.682675, 0.219288),
    20: (9.352, 0.559435, 4.671655, 0.218240),
    30: (9.451, 0.557263, 4.667887, 0.217876),
    40: (9.5, 0.556163, 4.666002, 0.217666),
    50: (9.53, 0.555494, 4.664844, 0.217571),
    60: (9.55, 0.555044, 4.664059, 0.217509),
}

H = ah.Harvester.erturk2010()


def _step(layout, N, wake_chords, U, rho=1.225):
    dx = H.chord / N
    geo = fl.geometry(layout, N, fl.wake_slots_for(layout, N, wake_chords, dx), dx)
    return fl.step(layout, geo, U, dx / U, rho)


# ---------------------------------------------------------------- the paper's numbers


def _check_table3(N):
    r = flutter_speed(ah.single(H), panels=N, speed_range=(8.0, 11.0), grid=4)
    U, pitch, volt, power = TABLE3[N]
    # MODEL.md: the speeds to within 0.05 %, the ratios to four significant digits (measured at
    # N = 10/20/30: 1.6e-4, 1.4e-5, 2.1e-5 on the speed, ≤ 1.2e-4 on the ratios).
    assert r.speed == pytest.approx(U, rel=5e-4)
    assert r.pitch_plunge[0] == pytest.approx(pitch, rel=3e-4)
    assert r.voltage_plunge[0] == pytest.approx(volt, rel=3e-4)
    assert r.power_plunge[0] == pytest.approx(power, rel=3e-4)
    assert 5.0 < r.frequency < 5.3
    # the flat wake is long enough: doubling it moves U_F by < 0.01 %
    assert abs(r.diagnostics["wake_doubling_change"]) < 1e-4


@pytest.mark.parametrize("N", [10, 20, 30])
def test_table3_speeds_and_ratios(N):
    _check_table3(N)


@pytest.mark.slow
@pytest.mark.parametrize("N", [40, 50, 60])
def test_table3_fine_meshes(N):
    _check_table3(N)


@pytest.mark.parametrize("db, paper", [(1.0, 7.78), (2.0, 9.00)])
def test_two_vertical_harvesters(db, paper):
    r = flutter_speed(ah.vertical(H, 2, db * H.b), panels=30, speed_range=(7.0, 10.0), grid=4,
                      convergence_check=False)
    assert r.speed == pytest.approx(paper, rel=1e-3)  # MODEL.md: within 0.1 % (measured −0.096 %, +0.053 %)
    # identical harvesters in a mirror-symmetric layout flutter in a mirror-symmetric mode:
    # equal amplitudes, plunge in anti-phase
    assert r.pitch_plunge[0] == pytest.approx(r.pitch_plunge[1], rel=1e-6)
    amp = r.diagnostics["plunge_amplitude"]
    assert amp[0] == pytest.approx(amp[1], rel=1e-6)
    dphi = (r.diagnostics["plunge_phase_deg"][1] - r.diagnostics["plunge_phase_deg"][0]) % 360.0
    assert dphi == pytest.approx(180.0, abs=1e-3)


def test_theodorsen_knows_when_the_range_starts_above_flutter():
    r = flutter_speed(ah.single(H), method="theodorsen", speed_range=(10.0, 20.0))
    assert not r.found and "already unstable at the lowest speed searched, 10 m/s" in r.message
    assert r.status == "unstable_at_low_end"
    # where it does flutter (MODEL.md: 9.650 m/s)
    where = re.search(r"flutter at (\d+\.\d+) m/s", r.message)
    assert where, r.message
    assert float(where.group(1)) == pytest.approx(9.650, abs=5e-4)
    r = flutter_speed(ah.single(H), method="theodorsen", speed_range=(2.0, 9.6))
    assert not r.found and r.message.startswith("no flutter below 9.6 m/s")


def test_theodorsen_reference():
    r = flutter_speed(ah.single(H), method="theodorsen")
    assert r.speed == pytest.approx(9.650, abs=0.005)
    assert r.frequency == pytest.approx(5.13, abs=0.005)
    # MODEL.md's exact-Theodorsen ratios
    assert r.pitch_plunge[0] == pytest.approx(0.5528, abs=1e-4)
    assert r.voltage_plunge[0] == pytest.approx(4.660, abs=1e-3)
    assert r.power_plunge[0] == pytest.approx(0.2172, abs=1e-4)


def test_uvlm_tends_to_theodorsen():
    th = flutter_speed(ah.single(H), method="theodorsen").speed
    u = [flutter_speed(ah.single(H), panels=N, speed_range=(8.0, 11.0), grid=4, convergence_check=False).speed
         for N in (5, 10, 20)]
    assert u[0] < u[1] < u[2] < th
    # first-order convergence in 1/N: the gap halves when N doubles, and the Richardson extrapolation
    # 2 U(20) − U(10) lands on Theodorsen's exact continuum value
    assert (th - u[2]) / (th - u[1]) == pytest.approx(0.5, abs=0.05)
    assert 2 * u[2] - u[1] == pytest.approx(th, rel=5e-4)


@pytest.mark.parametrize("m", [4.1, 4.4, 5.0])
def test_a_heavier_plate_flutters_a_little_below_theodorsen(m):
    # The default grid from 2 m/s had found only a real wake mode there and tracked it alone: "no
    # flutter below 20 m/s" at m = 4.1, 4.4 and 5 kg, though 4.2 and 4.3 kg fluttered (found by a
    # review). The lattice's speed stays 0.5-1.5 % under Theodorsen's at N = 20, as at m = 1.78 kg.
    h = H.replace(m=m)
    th = flutter_speed(ah.single(h), method="theodorsen")
    r = flutter_speed(ah.single(h), panels=20)
    assert r.speed is not None, r.message
    assert 0.985 * th.speed < r.speed < 0.995 * th.speed
    assert r.frequency == pytest.approx(th.frequency, rel=0.03)


@pytest.mark.parametrize("kw", [{"wake_chords": 0.1}, {"rho": 1e5}])
def test_a_divergence_of_the_short_wake_alone_is_not_reported_as_the_harvesters(kw):
    # With the pivot at the quarter chord steady flow has no divergence (thin-aerofoil theory), but
    # the step map with a 0.1-chord wake, or at ρ = 1e5 kg/m³ with its 160 chords, crosses μ = 1 at
    # 7.8 / 8.4 m/s; both had been reported as "static divergence" that "no wake length changes"
    # (found by a review).
    r = flutter_speed(ah.single(H), panels=20, **kw)
    assert r.speed is None and r.diagnostics["divergence_speeds"] == []
    assert "steady flow does not" in r.message and "artefact" in r.message
    assert r.status == "search_stopped"
    u_map = r.diagnostics["map_divergence_speed"]
    assert 7.0 < u_map < 9.0 and r.message.startswith(f"no flutter below {u_map:.6g} m/s")
    assert "wake_doubling_change" not in r.diagnostics


def test_a_short_wakes_crossing_far_below_steady_divergence_is_not_a_divergence_result():
    # The default pair (d/b = 1) diverges in steady flow at 18.52 m/s, and flutters at 7.77 m/s. With a
    # 0.1-chord wake its step map crosses mu = 1 at 6.74 m/s, where the flutter search stops; the pair had
    # been reported as "static divergence at 18.5181 m/s", unwarned, the flutter in the gap unsearched.
    pair = ah.vertical(H, 2, H.b)
    r = flutter_speed(pair, panels=30, wake_chords=0.1)
    assert r.speed is None and r.status == "search_stopped"
    assert r.diagnostics["divergence_speeds"] == [pytest.approx(18.5181, abs=1e-4)]
    u_map = r.diagnostics["map_divergence_speed"]
    assert 6.0 < u_map < 7.5 and r.message.startswith(f"no flutter below {u_map:.6g} m/s")
    assert "far below steady flow's static divergence at 18.5181 m/s" in r.message and "artefact" in r.message
    # a wake long enough finds the flutter, below the map's crossing
    assert flutter_speed(pair, panels=30, wake_chords=4.0, convergence_check=False).speed == pytest.approx(7.78, abs=0.01)
    # damped so that it does not flutter, with a 1-chord wake the pair's divergence is found (the map's
    # crossing at 16.54 m/s lies within 20 % of it), and that flutter was searched only up to 16.54 is said
    damped = ah.vertical(H.replace(d_h=200.0), 2, H.b)
    r = flutter_speed(damped, panels=30, wake_chords=1.0)
    assert r.status == "divergence" and r.speed == pytest.approx(18.5181, abs=1e-4)
    assert r.diagnostics["flutter_searched_to"] == r.diagnostics["map_divergence_speed"] == r.diagnostics["grid_speeds"][-1]
    assert 16.0 < r.diagnostics["flutter_searched_to"] < 17.0
    assert r.diagnostics["note"].startswith("flutter searched up to 16.5376 m/s only (10.7 % below the divergence)")


# ---------------------------------------------------------------- analytic checks of the pieces


def test_theodorsen_function_limits():
    # C(k) → 1 for steady flow and → 1/2 for high frequency; known value at k = 0.1 (Bisplinghoff)
    assert theodorsen_c(1e-6) == pytest.approx(1.0, abs=1e-4)
    assert theodorsen_c(1e3) == pytest.approx(0.5, abs=1e-3)
    assert theodorsen_c(0.1) == pytest.approx(0.8319 - 0.1723j, abs=2e-4)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=5),
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=5),
)
def test_normal_influence_matches_the_rust_kernel(targets, sources):
    t = np.array(targets)
    s = np.array(sources)
    d2 = ((t[:, None, :] - s[None, :, :]) ** 2).sum(-1)
    assume(d2.min() >= 1e-6)  # the kernel's singular point is tested elsewhere
    for j in range(len(s)):
        g = np.zeros(len(s))
        g[j] = 1.0
        v = ah.induced_velocity(t, s, g)[:, 1]
        for i in range(len(t)):
            k = fl.normal_influence(t[i:i + 1, 0], t[i, 1], s[j:j + 1, 0], s[j, 1])[0, 0]
            assert k == pytest.approx(v[i], rel=1e-9, abs=1e-12)


def test_structure_alone_is_the_trapezoidal_map_of_the_ode():
    # with (almost) no air the loads vanish and every structural eigenvalue of the step map is the
    # trapezoidal (Cayley) image (1 + sΔt/2)/(1 − sΔt/2) of an eigenvalue s of y' = A y
    N, U = 6, 5.0
    step = _step(ah.single(H), N, 3.0, U, rho=1e-12)
    mu = np.linalg.eigvals(step.transition())
    A, _ = fl.structural_ode(H)
    dt = step.dt
    for s in np.linalg.eigvals(A):
        expected = (1 + s * dt / 2) / (1 - s * dt / 2)
        assert np.min(np.abs(mu - expected)) < 1e-9


@settings(max_examples=15, deadline=None)
@given(st.floats(3.0, 15.0), st.integers(3, 9), st.integers(1, 2))
def test_circulation_of_each_plate_and_its_wake_is_conserved(U, N, n):
    layout = ah.single(H) if n == 1 else ah.vertical(H, 2, 1.5 * H.b)
    step = _step(layout, N, 2.0, U)
    E, Hm = step.full()
    T = np.linalg.solve(E, Hm)
    nc, nw = step.core, step.geo.wake_slots - 1
    for p in range(n):
        ell = np.zeros(T.shape[0])
        ell[p * nc + fl.N_STRUCT: p * nc + fl.N_STRUCT + N + 1] = 1.0  # bound Γ and the shed vortex
        ell[n * nc + p * nw: n * nc + (p + 1) * nw] = 1.0  # the rest of its wake
        np.testing.assert_allclose(ell @ T, ell, atol=1e-9)
    # hence one neutral eigenvalue exactly 1 per plate
    mu = np.linalg.eigvals(T)
    assert np.sum(np.abs(mu - 1.0) < 1e-7) == n


@pytest.mark.parametrize("U", [6.0, 9.0, 10.5])
def test_reduced_eigenproblem_gives_the_dense_spectral_radius(U):
    # the Newton roots of the reduced problem are exact eigenvalues of the full map, and the
    # least stable one is the full map's spectral radius (neutral modes left out)
    N, wc = 8, 8.0
    layout = ah.vertical(H, 2, 2.0 * H.b)
    lf = LinearFlutter(layout, N, wc, None, 1.225)
    mu, step = lf.eigenvalues(U)
    dense = np.linalg.eigvals(step.transition())
    dense = dense[np.abs(dense - 1.0) > 1e-7]
    for m in mu:
        assert np.min(np.abs(dense - m)) < 1e-8
    assert abs(mu[0]) == pytest.approx(np.max(np.abs(dense)), abs=1e-10)


def _low_rank_cases():
    light = H.replace(m=1.2, k_h=3.0e3)
    return {
        "one": (ah.single(H), 10, 8.0, None),
        "pair": (ah.vertical(H, 2, 2.5 * H.b), 8, 8.0, None),
        "three": (ah.vertical(H, 3, 2.5 * H.b), 6, 12.0, None),
        # unlike harvesters, staggered, a fixed Δt
        "staggered": (ah.staggered([H, light], 2, 3.0 * H.b, 1.5 * H.b), 8, 8.0, 1e-3),
        # λ = 0 and Δt = 2RC: the voltage row of H is zero, so r = 8 + 1 for this plate
        "no coupling": (ah.single(H.replace(lam=0.0)), 8, 8.0, 2.0 * H.R * H.C_eq),
    }


@pytest.mark.parametrize("case", list(_low_rank_cases()))
def test_low_rank_reduction_is_the_determinant_of_the_reduced_problem(case):
    # det Q(μ) = μ^(k−r) det E det T(μ) (the determinant lemma: H has at most 8 non-zero rows per
    # plate and the wake enters n columns), so Newton's tr(Q⁻¹Q') is (k − r)/μ + tr(T⁻¹T'):
    # checked against the k × k problem on and off the unit circle, and a finite difference of ln det Q
    layout, N, wc, dt = _low_rank_cases()[case]
    n, U = layout.n, 9.0
    dx = min(h.chord for h in layout.harvesters) / N
    step_length = U * dt if dt is not None else dx
    geo = fl.geometry(layout, N, fl.wake_slots_for(layout, N, wc, step_length), step_length)
    st = fl.step(layout, geo, U, dt if dt is not None else dx / U, 1.225)
    m, C, B = st._low_rank
    r = C.shape[0]
    assert r == m + n and m == (7 if case == "no coupling" else 8 * n) and B.shape == (n * r, st.geo.wake_slots)
    for mu in (0.999 + 0.04j, 1.02 - 0.1j, 0.97 + 0.0j, 1.3 + 0.5j):
        Q, dQ = st.Q(mu)
        exact = np.trace(np.linalg.solve(Q, dQ))
        got = st.log_det_derivative(mu)
        assert abs(got - exact) <= 1e-9 * abs(exact)
        h = 1e-6
        fd = (np.linalg.slogdet(st.Q(mu + h)[0])[1] - np.linalg.slogdet(st.Q(mu - h)[0])[1]) / (2 * h)
        assert got.real == pytest.approx(fd, rel=1e-5, abs=1e-5 * abs(got))  # d ln|det Q|/dμ along real μ


def test_the_rest_geometrys_influences_are_kept_across_speeds_and_equal_fresh_ones():
    lf = LinearFlutter(ah.vertical(H, 2, 2.0 * H.b), 8, 8.0, None, 1.225)
    a, b = lf._build(7.0, 8.0), lf._build(9.5, 8.0)
    assert a.W is b.W  # Δt = Δx/U∞: the same slots at every speed, built once
    _, W = fl.influences(b.geo)
    assert all(np.array_equal(W[k], b.W[k]) for k in W)
    fresh = fl.step(lf.layout, b.geo, 9.5, b.dt, 1.225)
    assert np.array_equal(fresh.E_c, b.E_c) and np.array_equal(fresh.H_c, b.H_c)
    fixed = LinearFlutter(ah.single(H), 8, 8.0, 1e-3, 1.225)  # a fixed Δt: another geometry at each speed
    c, d = fixed._build(7.0, 8.0), fixed._build(9.5, 8.0)
    assert c.W is not d.W and c.geo.x_wake[0][1] - c.geo.x_wake[0][0] == pytest.approx(7.0e-3)
    assert all(np.array_equal(v, d.W[k]) for k, v in fl.influences(d.geo)[1].items())


def test_a_singular_core_matrix_falls_back_to_the_full_reduced_problem():
    import dataclasses

    st = _step(ah.single(H), 8, 8.0, 9.0)
    assert st._low_rank is not None
    E = st.E_c.copy()
    E[:, 3] = E[:, 2]  # two equal columns: singular (a near copy: nearly)
    for bad in (E, E + np.where(np.arange(E.shape[1]) == 3, 1e-15, 0.0)):
        sing = dataclasses.replace(st, E_c=bad)
        assert sing._low_rank is None
        mu = 0.999 + 0.04j
        assert sing.log_det_derivative(mu) == np.trace(np.linalg.solve(*sing.Q(mu)))


def test_lu_is_scipys_and_says_a_zero_pivot_without_a_warning_filter():
    # LAPACK's getrf directly: lu_factor says a zero pivot by a LinAlgWarning, and catching it took
    # the process's warning filters, which the threads of a threaded Dask worker share.
    import warnings

    import scipy.linalg
    from aeroharvest.flutter_linear import _lu

    rng = np.random.default_rng(3)
    for a in (rng.normal(size=(9, 9)), rng.normal(size=(7, 7)) + 1j * rng.normal(size=(7, 7))):
        lu, piv = _lu(a)
        ref = scipy.linalg.lu_factor(a)
        assert np.array_equal(lu, ref[0]) and np.array_equal(piv, ref[1])
        b = rng.normal(size=a.shape[0])
        assert np.allclose(a @ scipy.linalg.lu_solve((lu, piv), b), b, rtol=0, atol=1e-12)
    zero = np.array([[1.0, 2.0], [2.0, 4.0]])  # an exactly zero second pivot
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _lu(zero) is None
        assert _lu(zero.astype(complex)) is None


def test_one_blas_thread_in_the_main_thread_only_and_restored():
    import threading

    from aeroharvest import flutter as flm

    def counts():
        return [lib.num_threads for lib in flm._blas().lib_controllers]

    before = counts()
    with flm._one_blas_thread():
        assert all(c == 1 for c in counts())
    assert counts() == before
    with pytest.raises(KeyError), flm._one_blas_thread():  # restored after an exception too
        raise KeyError
    assert counts() == before
    seen = []

    def worker():  # another thread leaves the process's count alone
        with flm._one_blas_thread():
            seen.append(counts())

    t = threading.Thread(target=worker)
    t.start()
    t.join(10)
    assert seen == [before] and counts() == before


# ---------------------------------------------------------------- behaviour and bad input


def test_no_flutter_in_range_is_a_result_not_an_error():
    r = flutter_speed(ah.single(H), panels=10, speed_range=(3.0, 8.0), grid=4)
    assert r.speed is None and not r.found
    assert r.message == "no flutter below 8 m/s"
    assert r.status == "none_in_range" and r.to_dict()["found"] is False
    assert all(math.isnan(x) for x in r.pitch_plunge)
    json.dumps(r.to_dict(), allow_nan=False)
    # a stiff, heavily damped plunge does not flutter at all in the range
    stiff = H.replace(d_h=200.0)
    r = flutter_speed(ah.single(stiff), panels=10, speed_range=(3.0, 15.0), grid=5)
    assert r.speed is None and "no flutter below 15 m/s" in r.message
    assert max(r.diagnostics["grid_growth_rates"]) < 0


def test_tandem_wake_cutting_a_plate_is_rejected():
    with pytest.raises(ValueError, match="cuts harvester 1"):
        flutter_speed(ah.tandem(H, 2, gap=H.chord), panels=10)


def test_staggered_layout_with_clear_wakes_is_accepted():
    layout = ah.staggered(H, 2, spacing=2.0 * H.b, stagger=H.b)
    r = flutter_speed(layout, panels=8, speed_range=(6.0, 11.0), grid=3, convergence_check=False)
    assert r.found and 6.0 < r.speed < 11.0


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"method": "nope"}, "method"),
        ({"speed_range": (5.0, 4.0)}, "speed_range"),
        ({"speed_range": (-1.0, 4.0)}, "speed_range"),
        ({"panels": 1}, "panels"),
        ({"rho": 0.0}, "rho"),
        ({"wake_chords": -1.0}, "wake_chords"),
        ({"dt": 0.0}, "dt"),
    ],
)
def test_bad_arguments_raise_value_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        flutter_speed(ah.single(H), **kw)


def test_theodorsen_needs_one_harvester():
    with pytest.raises(ValueError, match="one isolated harvester"):
        flutter_speed(ah.vertical(H, 2, H.b), method="theodorsen")


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a far-off map root with a fixed dt had warned
def test_explicit_time_step_agrees_with_the_default():
    # dt = Δx/U_F given explicitly reproduces the default (Δt = Δx/U at every speed) at U_F
    r = flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 10.0), grid=3, convergence_check=False)
    dt = H.chord / 10 / r.speed
    r2 = flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 10.0), grid=3, dt=dt, convergence_check=False)
    assert r2.speed == pytest.approx(r.speed, rel=2e-4)


def test_a_fixed_time_step_far_above_the_element_transit_time_is_warned_about():
    # dt = 0.5 s had aliased the 5.1 Hz flutter to "0.92 Hz at 7.90 m/s" without a word (a review);
    # the warning is the simulator's (simulate._coarse_dt), at the speed found
    with pytest.warns(RuntimeWarning, match=r"at 9.1\d* m/s, dt = 0.02 s is 14.\d x the element transit time"):
        r = flutter_speed(ah.single(H), panels=20, dt=0.02, speed_range=(8.0, 10.0), grid=3)
    assert 9.0 < r.speed < 9.2


def test_a_wake_too_short_to_double_says_so_beside_a_number():
    # "wake_doubling_change" had been a float or an English sentence (a review): now NaN and a note
    r = flutter_speed(ah.single(H), panels=10, wake_chords=2.0, speed_range=(8.0, 10.0), grid=3)
    assert math.isnan(r.diagnostics["wake_doubling_change"]) and "±1 %" in r.diagnostics["note"]
    assert json.loads(json.dumps(r.to_dict(), allow_nan=False))["diagnostics"]["wake_doubling_change"] is None


def test_a_status_outside_the_list_or_at_odds_with_the_speed_is_refused():
    with pytest.raises(ValueError, match="status must be one of"):
        ah.FlutterResult(None, None, (), (), (), "linear", "", {}, "maybe")
    with pytest.raises(ValueError, match="does not fit speed = None"):
        ah.FlutterResult(None, None, (), (), (), "linear", "", {}, "flutter")
    with pytest.raises(ValueError, match="does not fit speed = 9.0"):
        ah.FlutterResult(9.0, 5.0, (), (), (), "linear", "", {}, "none_in_range")
    assert ah.FlutterResult(9.0, 0.0, (), (), (), "linear", "", {}).status == "divergence"


def test_result_to_dict_is_json():
    r = flutter_speed(ah.single(H), panels=6, speed_range=(6.0, 11.0), grid=3)
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["method"] == "linear" and d["speed"] == pytest.approx(r.speed)
    assert d["found"] is True and d["status"] == "flutter" and r.frequency > 0.0
    assert len(d["diagnostics"]["eigenvalues"][0]) == 2  # complex as [re, im]


def test_cli_flutter_json(capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "8", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["speed"] == pytest.approx(TABLE3[10][0], rel=1e-3)


def _flutter_case_error(tmp_path, capsys, text: str) -> str:
    """``aeroharvest flutter`` on a case file with ``text``: its exit status must be 2; its stderr."""
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text(text)
    assert main(["flutter", str(case)]) == 2
    return capsys.readouterr().err


def test_cli_flutter_case_file(tmp_path, capsys):
    err = _flutter_case_error(tmp_path, capsys, '[layout]\nkind = "tandem"\nn = 2\ngap_b = 2.0\n[flutter]\npanels = 8\n')
    assert "cuts harvester" in err


def test_cli_flutter_takes_the_cases_time_step_and_refuses_a_plate_core(tmp_path, capsys):
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text('[layout]\nkind = "single"\n[numerics]\npanels = 10\ndt = 1e-3\n')
    assert main(["flutter", str(case), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["speed"]
    want = flutter_speed(ah.single(H), panels=10, dt=1e-3).speed  # 8.848 m/s, not 9.056 at Δt = Δx/U
    assert got == pytest.approx(want, rel=1e-9) and abs(got / TABLE3[10][0] - 1) > 0.01
    err = _flutter_case_error(tmp_path, capsys, '[layout]\nkind = "single"\n[numerics]\npanels = 10\ndelta_plate = 1e-3\n')
    assert "numerics.delta_plate" in err


def test_cli_flutter_errors_are_messages_not_tracebacks(tmp_path, capsys):
    from aeroharvest.cli import main

    err = _flutter_case_error(tmp_path, capsys, '[layout]\nkind = "single"\n[flutter]\nspeed_range = 5\n')
    assert "case.toml: flutter.speed_range: must be [lo, hi], two speeds with 0.001 <= lo < hi <= 10000 (m/s), got 5" in err
    assert f"{tmp_path / 'case.toml'}: not valid TOML" in _flutter_case_error(tmp_path, capsys, "[layout\n")
    # far below any flutter the eigen-solver now converges (dense seeds where tracked ones fail)
    assert main(["flutter", "--panels", "10", "--speed-range", "0.001", "0.01"]) == 0
    assert "no flutter below 0.01 m/s" in capsys.readouterr().out


def test_cli_flutter_solver_failure_is_a_message(capsys, monkeypatch):
    # an eigen-solver that finds no answer at the flutter point: a message and exit status 3
    from aeroharvest.cli import main

    def fail(self, *a, **k):
        raise RuntimeError("no eigenvalue of the linear step map converged at 9 m/s")

    monkeypatch.setattr(LinearFlutter, "result_at", fail)
    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "8", "10"]) == 3
    assert "flutter_speed failed" in capsys.readouterr().err


def test_flutter_json_carries_units(capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "8", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["units"]["speed"] == "m/s" and d["units"]["pitch_plunge"] == "degree/mm"
    assert d["units"]["power_plunge"] == "mW/mm^2" and d["units"]["frequency"] == "Hz"


def test_cli_flutter_says_a_set_key_its_search_does_not_read(tmp_path, capsys):
    """A fresh user's review, 2026-12-25: `flutter case.toml --set flow.speed=20` was accepted and
    silently ignored (a flutter sweep refuses such a key)."""
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\npanels = 10\nspeed_range = [8.0, 10.0]\n')
    assert main(["flutter", str(case), "--set", "flow.speed=20", "--json"]) == 0
    out, err = capsys.readouterr()
    assert "note: --set flow.speed: the linear flutter search does not read it" in err
    assert json.loads(out)["speed"] == pytest.approx(9.05642, abs=1e-5)  # the file's answer
    assert main(["flutter", str(case), "--set", "harvester.R=2e5", "--json"]) == 0
    assert "does not read" not in capsys.readouterr().err  # a key it reads: no note
    assert main(["flutter", str(case), "--method", "theodorsen", "--set", "numerics.panels=20", "--json"]) == 0
    assert "--set numerics.panels: the theodorsen flutter search does not read it" in capsys.readouterr().err
    # a key the [flutter] table sets too: the table's value wins, and that is said (a diff review)
    assert main(["flutter", str(case), "--set", "numerics.panels=20", "--json"]) == 0
    out, err = capsys.readouterr()
    assert "--set numerics.panels (the table's panels = 10): the [flutter] table's value is the one" in err
    assert json.loads(out)["speed"] == pytest.approx(9.05642, abs=1e-5)


def test_cli_flutter_method_flag_overrides_the_case_file(tmp_path, capsys):
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\npanels = 10\nmethod = "linear"\n'
                    'speed_range = [8.0, 10.0]\n')
    assert main(["flutter", str(case), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "linear"
    assert main(["flutter", str(case), "--method", "theodorsen", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["method"] == "theodorsen"
    assert "note: " in err and "[flutter] panels do not apply to method = 'theodorsen'" in err


def test_reproduce_writes_table_and_figure(tmp_path):
    from aeroharvest import reproduce

    rows = reproduce.table3(tmp_path, panels=(10,), progress=False)
    assert rows[0]["speed_diff_pct"] == pytest.approx(0.0, abs=0.1)
    assert rows[-1]["panels"] == "Theodorsen"
    md = (tmp_path / "table3.md").read_text()
    assert "Theodorsen" in md and "| 10 |" in md
    assert (tmp_path / "table3.csv").read_text().count("\n") == 3
    # every difference is (ours − paper)/paper in %, and the speed's against Theodorsen's (a review's
    # mutants of the sign, the factor 100 and the denominator had passed the ±0.1 % check above)
    th = rows[-1]["speed_ours"]
    for name in ("speed", "pitch_plunge", "voltage_plunge", "power_plunge"):
        ours, paper = rows[0][f"{name}_ours"], rows[0][f"{name}_paper"]
        assert rows[0][f"{name}_diff_pct"] == pytest.approx(100.0 * (ours - paper) / paper, rel=1e-12)
    assert rows[0]["speed_vs_theodorsen_pct"] == pytest.approx(100.0 * (rows[0]["speed_ours"] - th) / th, rel=1e-12)
    assert rows[0]["speed_vs_theodorsen_pct"] < 0.0  # the lattice's speed lies below Theodorsen's
    two = reproduce.table3(tmp_path / "two", panels=(6, 8), progress=False)
    u6, u8 = two[0]["speed_ours"], two[1]["speed_ours"]
    u_inf = (8 * u8 - 6 * u6) / 2  # U(N) ≈ U∞ − c/N through both meshes
    assert u6 < u8 < u_inf  # the speed converges from below
    md = (tmp_path / "two" / "table3.md").read_text()
    assert (f"Richardson extrapolation of N = 6 and 8 (error ∝ 1/N): {u_inf:.4f} m/s, "
            f"{100 * (u_inf - th) / th:+.3f} % from Theodorsen.") in md
    rows = reproduce.fig8(tmp_path, spacings=(1.0, 4.0), panels=6, progress=False)
    assert len(rows) == 2
    for r in rows:  # the array flutters with the lower of its two mode families, and says which
        fams = {"anti-phase": r["speed_anti_phase"], "in-phase": r["speed_in_phase"]}
        assert all(fams.values()) and r["speed"] == min(fams.values())
        assert fams[r["critical_mode"]] == r["speed"]
    # at d/b = 1 the pair flutters well below the single harvester (the paper's Fig. 8: 7.78 against
    # 9.45 m/s); at d/b = 4 it is within a few per cent of it
    assert rows[0]["speed"] < 0.9 * rows[0]["single_speed"]
    assert rows[1]["speed"] == pytest.approx(rows[1]["single_speed"], rel=0.05)
    assert (tmp_path / "fig8.png").stat().st_size > 10_000


def test_reproduce_fig8_keeps_the_spacings_done_when_stopped_part_way(tmp_path, monkeypatch):
    """fig8.csv had been written only at the end: a Ctrl-C at the last of 20 spacings lost them all."""
    from aeroharvest import reproduce
    from interrupts import ctrl_c_at_call

    real = reproduce.flutter_speed
    monkeypatch.setattr(reproduce, "flutter_speed", ctrl_c_at_call(real, 4))  # at the second spacing
    (tmp_path / "fig8.csv").write_text("an earlier complete table\n")  # with its figure: left as a pair
    (tmp_path / "fig8.png").write_bytes(b"its figure")
    with pytest.raises(KeyboardInterrupt):
        reproduce.fig8(tmp_path, spacings=(1.0, 4.0), panels=6, progress=False)
    lines = (tmp_path / "fig8.partial.csv").read_text().splitlines()
    assert len(lines) == 2 and lines[0].startswith("d_over_b,speed,") and lines[1].startswith("1.0,")
    # no half-written file beside them, and the earlier table is not replaced by a part of this one
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig8.csv", "fig8.partial.csv", "fig8.png"]
    assert (tmp_path / "fig8.csv").read_text() == "an earlier complete table\n"
    monkeypatch.setattr(reproduce, "flutter_speed", real)  # a whole run: the table, and no partial one
    reproduce.fig8(tmp_path, spacings=(1.0, 4.0), panels=6, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig8.csv", "fig8.png"]
    assert len((tmp_path / "fig8.csv").read_text().splitlines()) == 3


# ---------------------------------------------------------------- time-domain search


def _check_time_vs_linear(N, duration):
    lin = flutter_speed(ah.single(H), panels=N, speed_range=(8.0, 11.0), grid=4, convergence_check=False)
    r = flutter_speed(ah.single(H), panels=N, method="time", guess=lin.speed, duration=duration)
    assert r.method == "time" and r.found
    assert r.speed == pytest.approx(lin.speed, rel=3e-3)
    assert r.diagnostics["uncertainty"] < 1e-3 * r.speed
    sig = r.diagnostics["growth_rates"]
    assert min(sig) < 0 < max(sig)  # the zero growth rate was bracketed by real runs
    assert r.frequency == pytest.approx(lin.frequency, rel=5e-3)
    assert r.pitch_plunge[0] == pytest.approx(lin.pitch_plunge[0], rel=5e-3)
    # the same plain Python types from either method (the time method's had been np.float64)
    for res in (r, lin):
        assert type(res.speed) is float and type(res.frequency) is float
        assert all(type(x) is float for f in (res.pitch_plunge, res.voltage_plunge, res.power_plunge) for x in f)


def test_a_flutter_result_rebuilds_from_its_json_and_refuses_text_for_numbers():
    # NaN ratios are null in to_dict's JSON: they read back as NaN (a float() of None had broken this)
    import dataclasses

    r = flutter_speed(ah.single(H), panels=6, speed_range=(2.0, 3.0), grid=3)
    d = json.loads(json.dumps(r.to_dict()))
    assert r.status == "none_in_range" and d["pitch_plunge"] == [None]
    again = ah.FlutterResult(**{f.name: d[f.name] for f in dataclasses.fields(ah.FlutterResult)})
    assert again.status == r.status and np.isnan(again.pitch_plunge[0]) and again.speed is None
    for bad, field in (({"pitch_plunge": "12"}, "pitch_plunge"), ({"pitch_plunge": 5.0}, "pitch_plunge"),
                       ({"frequency": 1j}, "frequency"), ({"speed": "9.0"}, "speed")):
        with pytest.raises(ValueError, match=rf"^FlutterResult\.{field} must"):
            dataclasses.replace(r, **bad)


def test_time_domain_search_agrees_with_linear_n10():
    _check_time_vs_linear(10, 3.0)


def test_simulator_flutter_of_a_close_pair_agrees_with_linear():
    # d/b = 1, N = 10: the coupled simulator (plate-to-plate induction through the wake, both
    # plates' loads) finds the flutter speed where the linear step map puts it, from an anti-phase
    # start and from the default start (the linear mode's plunge pattern; a start on one plate
    # excites the in-phase family too, whose beating gave 7.63 m/s).
    pair = ah.vertical(H, 2, 1.0 * H.b)
    lin = flutter_speed(pair, panels=10, speed_range=(6.5, 9.5), grid=4, convergence_check=False)
    r = flutter_speed(pair, panels=10, method="time", q0=[[1e-3, 0, 0], [-1e-3, 0, 0]], guess=lin.speed,
                      duration=3.0)
    assert r.found
    sig = r.diagnostics["growth_rates"]
    assert min(sig) < 0 < max(sig)
    assert r.speed == pytest.approx(lin.speed, rel=1e-3)  # measured −1.1e-4 (7.4185 against 7.4193 m/s)
    d = flutter_speed(pair, panels=10, method="time", guess=lin.speed, duration=3.0)
    assert d.diagnostics["start"] == "linear mode"
    assert d.speed == pytest.approx(lin.speed, rel=1e-3)


def test_time_search_refines_after_bracketing_and_reports_an_honest_error():
    # From a guess 4 % low, bracketing takes three runs; the search must still refine (it had
    # stopped there and reported ± 3e-5 m/s for an estimate 0.05 m/s off).
    r = flutter_speed(ah.single(H), panels=10, method="time", guess=8.7, duration=4.0)
    lin = TABLE3[10][0]
    assert len(r.diagnostics["runs"]) > 3
    assert r.speed == pytest.approx(lin, rel=1e-3)
    assert abs(r.speed - lin) < 10 * r.diagnostics["uncertainty"] + 2e-3  # time vs linear model gap ≈ 2e-3 m/s
    out = flutter_speed(ah.single(H), panels=10, method="time", guess=7.0, max_runs=2)
    assert not out.found and "no bracket within max_runs = 2" in out.message
    for name, bad in (("duration", "6"), ("duration", math.inf), ("skip", -1.0), ("bracket", 0.7)):
        with pytest.raises(ValueError, match=rf"^{name} must be"):
            flutter_speed(ah.single(H), panels=10, method="time", guess=9.0, **{name: bad})


@pytest.mark.slow
def test_time_domain_search_agrees_with_linear_n20():
    _check_time_vs_linear(20, 4.0)


def test_mode_families_of_a_vertical_pair():
    # far apart, the in-phase and anti-phase families split symmetrically about the single harvester
    N = 10
    single = flutter_speed(ah.single(H), panels=N, speed_range=(8.0, 10.0), grid=3, convergence_check=False).speed
    pair = ah.vertical(H, 2, 20.0 * H.b)
    u = {ph: flutter_speed(pair, panels=N, speed_range=(8.0, 10.0), grid=3, convergence_check=False,
                           mode_phase=ph) for ph in ("in-phase", "anti-phase")}
    lo, hi = sorted(r.speed for r in u.values())
    assert lo < single < hi
    assert abs((hi - single) - (single - lo)) < 0.1 * (hi - lo)
    assert hi - lo < 0.02 * single
    both = flutter_speed(pair, panels=N, speed_range=(8.0, 10.0), grid=3, convergence_check=False)
    assert both.speed == pytest.approx(lo, rel=1e-9)
    with pytest.raises(ValueError, match="two harvesters"):
        flutter_speed(ah.single(H), mode_phase="in-phase")


@pytest.mark.slow
def test_time_domain_confirms_both_mode_families_at_d6():
    # d/b = 6, N = 10: started in phase the simulator finds the in-phase branch, started in anti-phase
    # the anti-phase one, each where the linear analysis puts it (~50 s)
    pair = ah.vertical(H, 2, 6.0 * H.b)
    for ph, q0 in (("in-phase", [[1e-3, 0, 0], [1e-3, 0, 0]]), ("anti-phase", [[1e-3, 0, 0], [-1e-3, 0, 0]])):
        lin = flutter_speed(pair, panels=10, speed_range=(8.0, 11.0), grid=4, convergence_check=False, mode_phase=ph)
        r = flutter_speed(pair, panels=10, method="time", q0=q0, guess=lin.speed, duration=4.0)
        assert r.speed == pytest.approx(lin.speed, rel=3e-3)


def test_static_divergence_is_thin_airfoil_theorys_and_the_maps_converges_to_it():
    # Reference point at mid-chord (a = 0), aft of the quarter-chord aerodynamic centre: the pitch
    # spring diverges statically (0 Hz) before any flutter. Thin-airfoil theory puts the lift
    # 2πρU²bθ at the quarter chord, b/2 ahead of the pivot, so k_θ = πρU²b² there (the plunge and the
    # circuit carry no static moment). The lattice's steady lift and moment are exact at any N, and a
    # steady state's starting vortex is infinitely far: the result is the analytic speed to round-off,
    # whatever the wake. The step map's own flat wake ends in a slot that keeps the starting vortex, L
    # chords behind the plate, which lowers the steady lift by O(c/L): its crossing must approach the
    # analytic speed as 1/L.
    u_d = math.sqrt(H.k_theta / (math.pi * 1.225 * H.b**2))  # 5.2784 m/s
    maps = {}
    for chords, panels in ((80.0, 10), (160.0, 4), (320.0, 10)):
        r = flutter_speed(ah.single(H.replace(a=0.0)), panels=panels, wake_chords=chords)
        assert r.found and r.frequency == 0.0 and r.message.startswith("static divergence at "), chords
        assert r.status == "divergence" and r.to_dict()["status"] == "divergence"
        assert "flutter_searched_to" not in r.diagnostics  # the map crosses above: searched up to U_d
        assert r.speed == pytest.approx(u_d, rel=1e-13) and r.diagnostics["wake_doubling_change"] == 0.0
        maps[chords] = r.diagnostics["map_divergence_speed"]
    err = {c: u / u_d - 1.0 for c, u in maps.items()}
    assert 0.0 < err[320.0] < err[160.0] < err[80.0] < 4e-3  # measured 0.078 %, 0.156 %, 0.310 %
    assert err[160.0] / err[80.0] == pytest.approx(0.5, abs=0.03)
    assert err[320.0] / err[160.0] == pytest.approx(0.5, abs=0.03)
    # Richardson extrapolation in 1/L removes the wake's end: thin-airfoil theory to 1e-5
    assert 2.0 * maps[320.0] - maps[160.0] == pytest.approx(u_d, rel=1e-5)


def test_static_divergence_of_a_pair_is_found_as_of_one_harvester():
    # Two harvesters far apart (d/b = 8) with the pivot aft of the quarter chord diverge near the
    # speed of one alone, in phase just below it and in anti-phase just above. The grid had tracked
    # only the damped complex pair that splits into two real modes there and reported a flutter at
    # 11.4 m/s; then the seeded search found the anti-phase divergence (8.36057 m/s, of the map with
    # its 160-chord wake) and missed the in-phase one below, which the steady states give without seeds.
    h = H.replace(a=-0.3)
    one = flutter_speed(ah.single(h), panels=10, convergence_check=False)
    pair = flutter_speed(ah.vertical(h, 2, 8.0 * h.b), panels=10, convergence_check=False)
    anti = flutter_speed(ah.vertical(h, 2, 8.0 * h.b), panels=10, convergence_check=False, mode_phase="anti-phase")
    assert one.message.startswith("static divergence at ") and pair.message.startswith("static divergence at ")
    assert pair.frequency == 0.0 and pair.voltage_plunge == (0.0, 0.0)  # static: no current through the load
    assert pair.diagnostics["critical_mode_phase"] == "in-phase" and anti.diagnostics["critical_mode_phase"] == "anti-phase"
    assert pair.speed < one.speed < anti.speed  # measured 8.33236 < 8.34596 < 8.36055 m/s
    assert pair.speed == pytest.approx(one.speed, rel=3e-3) and anti.speed == pytest.approx(one.speed, rel=3e-3)
    assert pair.diagnostics["divergence_speeds"][:2] == [pair.speed, anti.speed]
    # in-phase plunges and pitches alike, anti-phase mirror images
    assert pair.diagnostics["plunge_phase_deg"] == [0.0, 0.0]  # exactly, as anti-phase is exactly 180
    assert anti.diagnostics["plunge_amplitude"] == pytest.approx([1.0, 1.0], rel=1e-9)


def _outside_unit_circle(lf: LinearFlutter, speed: float, chords: float) -> np.ndarray:
    """Eigenvalues of the dense step map with |μ| > 1, the conserved circulations (μ = 1) left out."""
    mu = np.linalg.eigvals(lf._build(speed, chords).transition())
    mu = mu[np.abs(mu - 1.0) > 1e-9]
    return mu[np.abs(mu) > 1.0]


@pytest.mark.parametrize("case", ["one", "pair d/b = 8", "three d/b = 2", "one, fixed dt"])
def test_divergence_speed_is_where_a_real_eigenvalue_of_the_step_map_crosses_one(case):
    # The pencil of the map's fixed points (no seeds, no Newton) against the dense spectrum of the
    # same map (a 20-chord wake keeps it small): 1e-7 below its speed no eigenvalue lies outside the
    # unit circle, 1e-7 above exactly one does, real, just above 1. (The seeded search's roots were
    # 1e-6 high: a real μ within 1e-7 of 1 is left out as neutral, which moves the sign change.) The
    # steady state's speed, the result, lies below, where the map is still stable.
    h = H.replace(a=-0.3)
    layout = {"one": ah.single(h), "pair d/b = 8": ah.vertical(h, 2, 8.0 * h.b),
              "three d/b = 2": ah.vertical(h, 3, 2.0 * h.b), "one, fixed dt": ah.single(h)}[case]
    dt = 3e-3 if case == "one, fixed dt" else None
    r = flutter_speed(layout, panels=10, wake_chords=20.0, dt=dt, convergence_check=False)
    assert r.message.startswith("static divergence at ") and r.frequency == 0.0
    lf = LinearFlutter(layout, 10, 20.0, dt, 1.225)
    u_map = lf.divergence(0.0, start_vortex=True)[0][0]  # the map's first crossing (of any mode)
    assert r.speed < u_map <= r.diagnostics["map_divergence_speed"]
    assert _outside_unit_circle(lf, r.speed, 20.0).size == 0
    assert _outside_unit_circle(lf, u_map * (1.0 - 1e-7), 20.0).size == 0
    out = _outside_unit_circle(lf, u_map * (1.0 + 1e-7), 20.0)
    assert out.size == 1 and out[0].imag == 0.0 and 0.0 < out[0].real - 1.0 < 1e-6


@settings(max_examples=12, deadline=None)
@given(a=st.floats(-0.45, 0.3), rho=st.floats(0.3, 3.0), stiff=st.floats(0.25, 4.0), k_h=st.floats(0.25, 4.0),
       n=st.integers(1, 2))
def test_divergence_speeds_scale_as_the_square_root_of_pitch_stiffness_over_density(a, rho, stiff, k_h, n):
    # Steady loads are ρU∞² times the pitch (no-penetration holds U∞θ; h carries no angle of attack),
    # and only the pitch spring resists their moment: every divergence speed is sqrt(k_θ/ρ) times a
    # number of the geometry, whatever the plunge spring, the mass or the circuit.
    h = H.replace(a=a)
    lay = ah.single(h) if n == 1 else ah.vertical(h, 2, 3.0 * h.b)
    ref = [u for u, _ in LinearFlutter(lay, 8, 40.0, None, 1.225).divergence(0.0)]
    h2 = h.replace(k_theta=stiff * h.k_theta, k_h=k_h * h.k_h, m=2.0 * h.m)
    lay2 = ah.single(h2) if n == 1 else ah.vertical(h2, 2, 3.0 * h2.b)
    got = [u for u, _ in LinearFlutter(lay2, 8, 40.0, None, rho).divergence(0.0)]
    assert len(got) == len(ref) >= 1  # every a > −½ diverges: the lattice's centre of lift is ahead of it
    assert got == pytest.approx([u * math.sqrt(stiff * 1.225 / rho) for u in ref], rel=1e-9)


def test_a_divergence_below_or_above_the_range_is_said_so():
    # mid-chord pivot: thin-aerofoil divergence at sqrt(k_θ/(πρb²)) = 5.27845 m/s
    u_d = math.sqrt(H.k_theta / (math.pi * 1.225 * H.b**2))
    one = ah.single(H.replace(a=0.0))
    r = flutter_speed(one, panels=10, speed_range=(6.0, 10.0), convergence_check=False)
    assert not r.found and r.message == ("already unstable at the lowest speed searched, 6 m/s: static divergence "
                                         f"at {u_d:.6g} m/s, below the range")
    assert r.status == "unstable_at_low_end"
    r = flutter_speed(one, panels=10, speed_range=(3.0, 5.0), convergence_check=False)
    assert not r.found and r.message == "no flutter below 5 m/s" and r.diagnostics["divergence_speeds"] == []
    assert r.status == "none_in_range"
    r = flutter_speed(one, panels=10, speed_range=(3.0, 5.3), convergence_check=False)
    assert r.speed == pytest.approx(u_d, rel=1e-13) and r.diagnostics["grid_speeds"][-1] == r.speed
    # a range that starts at the divergence speed finds it (it had been "below the range")
    at = flutter_speed(one, panels=10, speed_range=(r.speed, 10.0), convergence_check=False)
    assert at.speed == r.speed and at.message.startswith("static divergence at ")
    # two diverged modes below the range (a pair's in-phase and anti-phase ones) are said so too
    # (an odd-count rule had let the grid call it "flutter below 8.5 m/s")
    pair = ah.vertical(H.replace(a=-0.3), 2, 8.0 * H.b)
    first = flutter_speed(pair, panels=10, convergence_check=False)  # the default range holds both
    assert first.message.startswith("static divergence") and len(first.diagnostics["divergence_speeds"]) == 2
    assert max(first.diagnostics["divergence_speeds"]) < 8.5
    r = flutter_speed(pair, panels=10, speed_range=(8.5, 12.0), convergence_check=False)
    assert r.message == (f"already unstable at the lowest speed searched, 8.5 m/s: static divergence at "
                         f"{first.speed:.6g} m/s, below the range")
    assert r.diagnostics["divergence_speeds"] == first.diagnostics["divergence_speeds"]


def test_a_mode_family_search_finds_that_familys_divergence():
    # mode_phase = "in-phase" at d/b = 1 had reported a flutter at 9.03 m/s while the in-phase real
    # mode grows from 8.67 m/s (its short-wake seed lies 3.5 /s below, behind the leading seeds)
    h = H.replace(a=-0.3)
    pair = ah.vertical(h, 2, h.b)
    r = flutter_speed(pair, panels=10, convergence_check=False, mode_phase="in-phase")
    assert r.message.startswith("static divergence at ") and r.diagnostics["critical_mode_phase"] == "in-phase"
    lf = LinearFlutter(pair, 10, r.diagnostics["wake_chords"], None, 1.225, mode_phase="in-phase")
    for du, sign in ((-5e-3, -1.0), (5e-3, 1.0)):  # about the map's own crossing (its 160-chord wake)
        s, k = lf.exponents(r.diagnostics["map_divergence_speed"] + du)
        assert sign * s[k].real > 0.0


def test_time_method_finds_static_divergence():
    # The modal fit took only oscillatory modes, so a plate that diverges (a = −0.3) was reported to
    # flutter at 8.79 ± 0.18 m/s, 5.14 Hz, while its static mode grew from 8.36 m/s. The simulator's
    # wake grows with the run, and a static mode growing at σ sheds its start vortex some U/σ behind:
    # its divergence lies between the steady one (thin-aerofoil theory's, the linear result) and the
    # step map's with its 160-chord wake.
    h = H.replace(a=-0.3)
    lin = flutter_speed(ah.single(h), panels=6, convergence_check=False)
    thin = flutter_speed(ah.single(h), method="theodorsen")
    r = flutter_speed(ah.single(h), panels=6, method="time")
    assert r.message.startswith("static divergence at ") and r.frequency == 0.0
    assert thin.speed == pytest.approx(lin.speed, rel=1e-13)
    assert lin.speed < r.speed < lin.diagnostics["map_divergence_speed"]  # measured 8.34596 < 8.35093 < 8.35893 m/s
    assert r.pitch_plunge == pytest.approx(lin.pitch_plunge, rel=2e-3)  # the static mode's shape
    assert any(run["static"] and run["sigma"] > 0.0 for run in r.diagnostics["runs"])


def test_time_method_takes_no_pole_of_the_circuit_alone_for_a_divergence():
    # With a large load resistance the circuit's real pole −1/RC (RC = 120 s here) decays more slowly
    # than the flutter mode just below U_F: it had been taken as the critical "static" mode there.
    from aeroharvest.flutter_time import growth_rate_at

    h = H.replace(R=1e9)
    lin = flutter_speed(ah.single(h), panels=6, convergence_check=False)
    rec = growth_rate_at(ah.single(h), 0.98 * lin.speed, 6, 6.0, 1.0, [[1e-4, 0.0, 0.0]], None, 1.225)
    assert not rec["static"] and rec["frequency"] == pytest.approx(lin.frequency, rel=0.02) and rec["sigma"] < 0


def test_theodorsen_reports_static_divergence_when_it_comes_first():
    # The same matrix at ω → 0 gives k_θ = 2πρU²b²(a + ½): for a = −0.3 that is below the classical
    # flutter speed, which the result then only mentions; the UVLM's divergence agrees to O(c/L).
    h = H.replace(a=-0.3)
    u_d = math.sqrt(h.k_theta / (2.0 * math.pi * 1.225 * h.b**2 * 0.2))
    r = flutter_speed(ah.single(h), method="theodorsen")
    assert r.found and r.frequency == 0.0 and r.speed == pytest.approx(u_d, rel=1e-12)
    assert r.message.startswith("static divergence at ") and "classical flutter would follow at" in r.message
    lin = flutter_speed(ah.single(h), panels=20, convergence_check=False)
    assert lin.speed == pytest.approx(u_d, rel=1e-13)  # a steady state: the lattice is exact there
    # the paper's harvester (pivot at the quarter chord, a = −½) cannot diverge: flutter as before
    r = flutter_speed(ah.single(H), method="theodorsen")
    assert r.message.startswith("flutter at ") and r.diagnostics["divergence_speed"] is None


def test_theodorsen_function_steady_limit_and_range():
    assert theodorsen_c(0.0) == 1.0
    assert abs(theodorsen_c(1e-9) - 1.0) < 1e-6
    with pytest.raises(ValueError, match=r"^k must be a finite number in \[0, inf\)"):
        theodorsen_c(-0.1)


def test_cli_flutter_layout_flags(tmp_path, capsys):
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text('[layout]\nkind = "single"\n')
    assert main(["flutter", str(case), "--n", "2"]) == 2
    assert "--n and --spacing-b describe the layout without a case file" in capsys.readouterr().err
    assert main(["flutter", "--n", "0"]) == 2
    assert main(["flutter", "--n", "2", "--spacing-b", "1", "--panels", "10", "--mode-phase", "in-phase",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["diagnostics"]["mode_phase"] == "in-phase"
    anti = flutter_speed(ah.vertical(H, 2, H.b), panels=10, mode_phase="anti-phase").speed
    assert d["speed"] > anti  # at d/b = 1 the in-phase family flutters later (10.93 against 7.42 m/s)


def test_time_search_shows_its_runs_in_a_progress_bar(capsys):
    out = flutter_speed(ah.single(H), panels=6, method="time", guess=7.0, max_runs=2, duration=1.5, skip=0.5,
                        progress=True)
    err = capsys.readouterr().err
    assert "flutter (time)" in err and "2/2" in err and "σ =" in err
    assert not out.found  # two decaying runs: no bracket, said in the result as before


def test_the_reproduction_scripts_quote_the_papers_table3():
    assert reproduce.TABLE3 == TABLE3


def test_flutter_cli_errors_name_the_argument_and_the_file(tmp_path, capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--n", "2", "--spacing-b", "-1"]) == 2
    assert "--spacing-b must be a finite number >= 0.2 (semichords: plates at least 0.1 chord apart), got -1.0" \
        in capsys.readouterr().err
    missing = tmp_path / "nope.toml"
    assert main(["flutter", str(missing)]) == 2
    assert f"cannot read the case file {missing}: No such file or directory" in capsys.readouterr().err
    case = tmp_path / "fl.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\nspeed_range = [12, 5]\n')
    assert main(["flutter", str(case)]) == 2
    assert f"{case}: flutter.speed_range: must be [lo, hi], two speeds with 0.001 <= lo < hi <= 10000 (m/s)" in capsys.readouterr().err
    # the same checks as a sweep's [sweep.flutter]: names, and the method each option applies to
    case.write_text('[layout]\nkind = "single"\n[flutter]\nmode_phse = "anti-phase"\n')
    assert main(["flutter", str(case)]) == 2
    assert f"{case}: flutter.mode_phse: unknown option of flutter_speed" in capsys.readouterr().err
    case.write_text('[layout]\nkind = "single"\n[flutter]\nguess = 9.0\n')
    assert main(["flutter", str(case)]) == 2
    assert "flutter.guess: applies to method = 'time' only" in capsys.readouterr().err
    # a plate core is the time method's (its runs are the simulator's), refused for the linear one
    case.write_text('[layout]\nkind = "single"\n[numerics]\npanels = 10\ndelta_plate = 1e-3\n')
    from aeroharvest.flutter_case import load_flutter_case

    assert load_flutter_case(case, method="time")[1]["delta_plate"] == 1e-3
    with pytest.raises(ValueError, match="models no plate core"):
        load_flutter_case(case)


def test_the_critical_mode_family_is_reported():
    # d/b = 1: the mirror-symmetric (anti-phase) mode flutters first, as the paper's limit cycle; at
    # d/b = 6 (N = 10) an in-phase mode flutters below the anti-phase one (REPRODUCTION.md, Fig. 8)
    r1 = flutter_speed(ah.vertical(H, 2, H.b), panels=10, convergence_check=False)
    assert r1.diagnostics["critical_mode_phase"] == "anti-phase" and r1.message.endswith(", anti-phase mode")
    dphi = (r1.diagnostics["plunge_phase_deg"][1] - r1.diagnostics["plunge_phase_deg"][0]) % 360.0
    assert dphi == pytest.approx(180.0, abs=1e-3)
    pair6 = ah.vertical(H, 2, 6.0 * H.b)
    r6 = flutter_speed(pair6, panels=10, convergence_check=False)
    anti = flutter_speed(pair6, panels=10, convergence_check=False, mode_phase="anti-phase")
    assert r6.diagnostics["critical_mode_phase"] == "in-phase" and r6.message.endswith(", in-phase mode")
    assert anti.diagnostics["critical_mode_phase"] == "anti-phase" and r6.speed < anti.speed
    assert flutter_speed(ah.single(H), panels=10).diagnostics["critical_mode_phase"] is None


def test_mode_vector_at_an_exactly_singular_matrix():
    # At d/b = 10, N = 30 the anti-phase root's Q(μ) had an exact zero pivot on this host: inverse
    # iteration gave inf and the sweep point failed ("array must not contain infs or NaNs").
    from types import SimpleNamespace

    q = np.diag([1.0, 0.0, 2.0]).astype(complex)
    x = fl.LinearStep.mode(SimpleNamespace(Q=lambda mu: (q, None)), 1.0)
    assert np.all(np.isfinite(x))
    np.testing.assert_allclose(np.abs(x), [0.0, 1.0, 0.0], atol=1e-15)
    # a regular near-singular case keeps inverse iteration: null vector of the rank-one-deficient Q
    v = np.array([1.0, 2.0, -1.0]) / np.sqrt(6.0)
    q = np.eye(3) - np.outer(v, v) + 1e-13 * np.eye(3)
    x = fl.LinearStep.mode(SimpleNamespace(Q=lambda mu: (q.astype(complex), None)), 1.0)
    assert abs(abs(np.vdot(v, x)) - 1.0) < 1e-12


def test_cli_flutter_defaults_to_the_run_commands_case(capsys):
    # `aeroharvest run` simulates the paper's default case; `aeroharvest flutter` answers for the same
    # array: two harvesters at d/b = 1 (the paper: 7.78 m/s), anti-phase
    from aeroharvest.cli import main

    assert main(["flutter", "--panels", "30", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["pitch_plunge"]) == 2
    assert d["speed"] == pytest.approx(7.78, rel=1e-3)  # MODEL.md: within 0.1 %
    assert d["diagnostics"]["critical_mode_phase"] == "anti-phase"


# ---------------------------------------------------------------- walkthrough fixes (tandem rows, stops, ±, low speeds)

from aeroharvest import flutter_time as ft

TANDEM3 = ah.tandem(H, 3, 2.0 * H.b)  # /tmp/walkA/tandem3.toml: three in a row, gap_b = 2


def test_linear_method_says_the_layout_rules_it_out():
    with pytest.raises(ah.flutter.UnsupportedLayoutError) as e:
        flutter_speed(TANDEM3, panels=10)
    msg = str(e.value)
    assert isinstance(e.value, ValueError)  # callers that catch bad input keep working
    assert msg.startswith("the layout, not an option, rules out the linear method: the flat wake of harvester 0")
    assert "cuts harvester 1" in msg and "use method='time'" in msg


def test_time_method_does_a_tandem_row_without_the_linear_method():
    # it used to run the linear method first (for the guess or the start) and fail with its error
    pair = ah.tandem(H, 2, 2.0 * H.b)
    core = 0.05 * H.chord / 6
    for kw in ({"guess": 8.0}, {}):
        r = flutter_speed(pair, panels=6, method="time", duration=2.0, skip=0.5, max_runs=2, delta_plate=core, **kw)
        assert r.method == "time" and len(r.diagnostics["runs"]) == 2
        assert r.diagnostics["linear"].startswith("not applicable")
        assert r.diagnostics["start"] == "h = 0.1 mm on harvester 0"
    # without a guess: the single harvester's linear speed, with a wider first bracket
    single = flutter_speed(ah.single(H), panels=6, convergence_check=False).speed
    assert r.diagnostics["guess_from"].startswith("lowest single-harvester linear flutter speed")
    assert r.diagnostics["guess"] == pytest.approx(single, rel=1e-9)
    assert r.diagnostics["speeds"][0] == pytest.approx(0.9 * single, rel=1e-9)


@pytest.mark.slow
def test_time_method_finds_the_flutter_speed_of_a_tandem_row():
    # three plates 2b apart, N = 10 (~60 s): from the single-harvester guess (9.06 m/s) down to 6.82 m/s;
    # the ± brackets the simulator's own root (one run on each side of it)
    kw = {"panels": 10, "duration": 4.0, "delta_plate": 1e-3}
    r = flutter_speed(TANDEM3, method="time", **kw)
    assert r.found and 6.7 < r.speed < 6.95, r.message
    unc = r.diagnostics["uncertainty"]
    assert unc < 0.01
    q0 = np.zeros((3, 3))
    q0[0, 0] = ft.DEFAULT_START
    lo = ft.growth_rate_at(TANDEM3, r.speed - unc, 10, 4.0, 1.0, q0, None, 1.225, delta_plate=1e-3)
    hi = ft.growth_rate_at(TANDEM3, r.speed + unc, 10, 4.0, 1.0, q0, None, 1.225, delta_plate=1e-3)
    assert lo["sigma"] < 0 < hi["sigma"]


def test_modal_fit_is_not_fooled_by_energy_passed_down_a_tandem_row():
    # Started on the first plate, the downstream plates of a tandem row grow for seconds while every
    # mode decays: the envelope of the plate that moves most grew at +0.43 1/s at 5.5 m/s (1-4 s), and the
    # search took it for flutter. The modal fit finds the least stable mode, decaying at ~0.2 1/s.
    q0 = np.zeros((3, 3))
    q0[0, 0] = 1e-3
    r = ft.growth_rate_at(TANDEM3, 5.5, 10, 4.0, 1.0, q0, None, 1.225, delta_plate=1e-3)
    assert -0.3 < r["sigma"] < -0.15
    assert abs(r["sigma"] - r["sigma_half"]) < 0.02


def test_a_run_that_stops_early_reports_why_and_where():
    # the corrector diverges as the first plate's wake reaches the second (N = 10, 8.5 m/s, step 122):
    # it was "ValueError: window must have t0 < t1 (s), got (1.0, 0.36)"
    q0 = [[1e-3, 0, 0], [0, 0, 0], [0, 0, 0]]
    with pytest.raises(ft.TimeRunError, match=r"run at 8\.5 m/s stopped at t = 0\.3\d* s") as e:
        ft.growth_rate_at(TANDEM3, 8.5, 10, 4.0, 1.0, q0, None, 1.225)
    assert "corrector did not converge" in str(e.value) and "delta_plate" in str(e.value)
    assert isinstance(e.value, RuntimeError) and e.value.speed == 8.5


def test_the_search_passes_on_a_stop_reason(monkeypatch, capsys):
    import sys

    from aeroharvest.cli import main

    sim = sys.modules["aeroharvest.simulate"]  # the module (the package's name `simulate` is the function)
    real = sim.simulate

    def stops(layout, speed, steps, **kw):
        res = real(layout, speed, 40, **kw)
        raise sim.SimulationError("corrector did not converge at step 41: residual 3.8e-03 (t = 0.1 s)", res)

    monkeypatch.setattr(sim, "simulate", stops)
    with pytest.raises(ft.TimeRunError, match=r"run at 8\.33 m/s stopped at .*: corrector did not converge at step 41"):
        flutter_speed(ah.single(H), panels=6, method="time", guess=8.5)
    assert main(["flutter", "--n", "1", "--panels", "6", "--method", "time", "--json"]) == 3
    assert "flutter_speed failed: the time-domain run at" in capsys.readouterr().err


def _synthetic_runs(monkeypatch, u0):
    """Replace the runs by σ(U) = 0.1 (U − u0) 1/s (a flutter speed u0), measured exactly."""

    def fake(layout, speed, *a, **k):
        s = 0.1 * (speed - u0)
        return {"speed": float(speed), "sigma": s, "sigma_half": s, "sigma_window": 0.0, "frequency": 5.0,
                "ratios": [(0.5, 4.6)], "status": "completed", "modes": [[s, 5.0, 1.0]], "t_end": 6.0, "steps": 1}

    monkeypatch.setattr(ft, "growth_rate_at", fake)


def test_every_run_growing_means_flutter_below_them(monkeypatch):
    _synthetic_runs(monkeypatch, 5.0)
    r = flutter_speed(ah.single(H), panels=6, method="time", guess=9.0, max_runs=3)
    assert not r.found
    assert r.message.startswith("flutter speed below 8.1 m/s: every run grew (no bracket within max_runs = 3")
    assert r.status == "search_stopped"
    assert r.diagnostics["speed_upper_bound"] == pytest.approx(8.1)
    # at the bottom of speed_range
    _synthetic_runs(monkeypatch, 1.0)
    r = flutter_speed(ah.single(H), panels=6, method="time", guess=3.0, speed_range=(2.5, 12.0))
    assert r.message.startswith("flutter speed below 2.5 m/s, the lowest speed searched")
    assert r.status == "unstable_at_low_end"


def test_every_run_decaying_means_no_flutter_up_to_them(monkeypatch):
    _synthetic_runs(monkeypatch, 15.0)
    r = flutter_speed(ah.single(H), panels=6, method="time", guess=9.0, max_runs=3)
    assert not r.found
    assert r.message.startswith("no flutter up to 9.9 m/s: every run decayed (no bracket within max_runs = 3")
    assert r.status == "search_stopped"
    assert r.diagnostics["speed_lower_bound"] == pytest.approx(9.9)
    r = flutter_speed(ah.single(H), panels=6, method="time", guess=11.0, speed_range=(2.0, 12.0))
    assert r.message.startswith("no flutter below 12 m/s: every run decayed, up to the top of speed_range")
    assert r.status == "none_in_range"


def test_the_bracket_widens_by_doubling_steps(monkeypatch):
    # a guess 24 % high (a tandem row from the single-harvester speed): bracketed and refined in 6 runs
    _synthetic_runs(monkeypatch, 7.3)
    r = flutter_speed(ah.single(H), panels=6, method="time", guess=9.05, bracket=0.1, max_runs=6)
    assert r.found and abs(r.speed - 7.3) <= r.diagnostics["uncertainty"] + 1e-9
    assert r.speed == pytest.approx(7.3, abs=1e-6)


def test_time_uncertainty_is_the_simulators_and_says_of_what():
    # N = 10: the ± is the measurement's (root finding + the fit's window dependence), and the
    # simulator's own root lies within it: a run on each side of U_F ± u decays / grows.
    lin = flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 11.0), grid=4, convergence_check=False)
    r = flutter_speed(ah.single(H), panels=10, method="time", guess=lin.speed, duration=3.0)
    unc = r.diagnostics["uncertainty"]
    parts = r.diagnostics["uncertainty_parts"]
    assert unc == pytest.approx(parts["root_finding"] + parts["growth_rate_fit"])
    assert all(run["sigma_window"] >= 0 for run in r.diagnostics["runs"])
    q0 = [[ft.DEFAULT_START, 0, 0]]
    below = ft.growth_rate_at(ah.single(H), r.speed - unc, 10, 3.0, 1.0, q0, None, 1.225)
    above = ft.growth_rate_at(ah.single(H), r.speed + unc, 10, 3.0, 1.0, q0, None, 1.225)
    assert below["sigma"] < 0 < above["sigma"]
    # the message gives the frequency, as the linear method's does
    assert r.message.endswith(f"{r.frequency:.4g} Hz ({len(r.diagnostics['runs'])} runs)")
    assert r.frequency == pytest.approx(lin.frequency, rel=2e-3)
    # The linear answer is 2e-3 m/s higher (9.0564 against 9.0543), ~10 times the ±: not an error of the
    # measurement but a difference of schemes, which the ± does not claim to cover (next test).
    assert 1e-3 < lin.speed - r.speed < 3e-3
    # every diagnostic with a number has a unit
    units = r.to_dict()["units"]
    words = {"runs", "start", "guess_from", "linear", "bracket_speeds"}
    assert {f"diagnostics.{k}" for k in r.diagnostics if k not in words} <= set(units)
    per_run = ("speed", "sigma", "sigma_half", "sigma_window", "frequency")
    assert {f"diagnostics.runs[].{k}" for k in per_run} <= set(units)


def test_time_and_linear_differ_by_the_linear_maps_trapezoidal_step():
    # The linear step map advances the structure by the trapezoidal rule, the simulator by Hamming's
    # 4th-order predictor-corrector: their growth rates at the same speed differ by O(Δt²) (a quarter at
    # half the step), which is the 2e-3 m/s between their flutter speeds at N = 10.
    U, N = 9.04, 10
    gaps = []
    for f in (1.0, 0.5):
        dt = H.chord / N / U * f
        s, k = LinearFlutter(ah.single(H), N, 160.0, dt, 1.225).exponents(U)
        sim = ft.growth_rate_at(ah.single(H), U, N, 3.0, 1.0, [[ft.DEFAULT_START, 0, 0]], dt, 1.225)
        gaps.append(sim["sigma"] - float(s[k].real))
    assert 2e-4 < gaps[0] < 4e-4  # 1/s; measured 2.8e-4
    assert 3.0 < gaps[0] / gaps[1] < 5.0  # measured 3.7


def test_low_speeds_do_not_kill_the_linear_search(monkeypatch):
    # the tracked seeds from the previous grid speed failed at long Δt and ended the search:
    # "no eigenvalue of the linear step map converged at 2.75 m/s"
    r = flutter_speed(ah.single(H), panels=2, convergence_check=False)
    ref = flutter_speed(ah.single(H), panels=2, speed_range=(5.0, 15.0), convergence_check=False)
    assert r.found and r.speed == pytest.approx(ref.speed, rel=1e-8)
    for sr in ((0.2, 20.0), (0.5, 20.0)):
        assert flutter_speed(ah.single(H), panels=10, speed_range=sr, convergence_check=False).speed == pytest.approx(
            TABLE3[10][0], rel=5e-4)
    # speeds where no eigenvalue converges are left out, and said so
    real = LinearFlutter.exponents
    limit = [3.0]

    def fails_below(self, speed, *a, **k):
        if speed < limit[0]:
            raise RuntimeError("no eigenvalue of the linear step map converged")
        return real(self, speed, *a, **k)

    monkeypatch.setattr(LinearFlutter, "exponents", fails_below)
    r = flutter_speed(ah.single(H), panels=10, speed_range=(1.0, 11.0), grid=11, convergence_check=False)
    assert r.speed == pytest.approx(TABLE3[10][0], rel=5e-4)
    assert r.diagnostics["unsolved_speeds"] == [1.0, 2.0]
    # four times as dense air flutters at 4.2 m/s, below the first speed solved (5 m/s)
    limit[0] = 5.0
    r = flutter_speed(ah.single(H), panels=10, speed_range=(1.0, 9.0), grid=9, convergence_check=False, rho=4.9)
    assert not r.found and r.message.startswith("already unstable at 5 m/s, the lowest speed searched at which the "
                                                "step map could be solved (4 grid speeds below it")
    assert r.status == "unstable_at_low_end"

    def never(self, speed, *a, **k):
        raise RuntimeError("no eigenvalue of the linear step map converged")

    monkeypatch.setattr(LinearFlutter, "exponents", never)
    with pytest.raises(ValueError, match=r"^speed_range = \(1, 2\) m/s: no eigenvalue"):
        flutter_speed(ah.single(H), panels=10, speed_range=(1.0, 2.0), convergence_check=False)


def test_unknown_time_options_name_flutter_speed():
    with pytest.raises(TypeError, match=r"^flutter_speed\(\) got an unexpected keyword argument 'foo'"):
        flutter_speed(ah.single(H), method="time", foo=1)
    with pytest.raises(TypeError, match=r"^time_flutter\(\) got an unexpected keyword argument 'foo'"):
        ft.time_flutter(ah.single(H), foo=1)
    import inspect

    from aeroharvest.simulate import simulate

    assert set(ft.TIME_SIM_OPTIONS) <= set(inspect.signature(simulate).parameters)
    assert set(ft.TIME_OPTIONS) <= set(inspect.signature(ft.time_flutter).parameters)


def test_theodorsen_has_no_lattice():
    # panels had been ignored here while the CLI refused --panels (a review): refused now, as there
    r = flutter_speed(ah.single(H), method="theodorsen")
    assert r.speed == pytest.approx(9.650, abs=0.005)
    with pytest.raises(ValueError, match="panels is the lattice's"):
        flutter_speed(ah.single(H), method="theodorsen", panels=1)


def test_boolean_flags_must_be_booleans():
    with pytest.raises(TypeError, match=r"^convergence_check must be True or False, got 'no'"):
        flutter_speed(ah.single(H), panels=10, convergence_check="no")
    with pytest.raises(TypeError, match=r"^progress must be True or False, got 1"):
        flutter_speed(ah.single(H), panels=10, method="time", guess=9.0, progress=1)


def test_units_cover_the_time_methods_numeric_diagnostics():
    """Read from the source (a time-method search is too slow here): every number the time method
    puts in its diagnostics has a unit (stopped_runs and decaying_above had none: a review)."""
    import inspect
    import re

    from aeroharvest import flutter_time

    src = inspect.getsource(flutter_time)
    keys = set(re.findall(r'diag\["([a-z_]+)"\]', src))
    for block in re.findall(r"diag\.update\(\{(.*?)\}\)", src, flags=re.DOTALL):
        keys |= set(re.findall(r'"([a-z_]+)":', block))
    words = {"linear", "guess_from", "start", "runs", "root_finding", "growth_rate_fit"}  # text, or a unit's parts
    assert {"stopped_runs", "decaying_above", "speeds"} <= keys
    missing = {f"diagnostics.{k}" for k in keys - words} - set(ah.flutter.FlutterResult.UNITS)
    assert not missing


def test_units_cover_the_diagnostics():
    units = ah.flutter.FlutterResult.UNITS
    for key in ("grid_growth_rates", "grid_speeds", "frequencies", "dt", "speed_wake_doubled", "plunge_phase_deg"):
        assert f"diagnostics.{key}" in units, key
    words = {"mode_phase", "critical_mode_phase", "note"}
    for r in (flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 10.0), grid=3),
              flutter_speed(ah.single(H), method="theodorsen")):
        missing = {f"diagnostics.{k}" for k in r.diagnostics if k not in words} - set(units)
        assert not missing, (r.method, missing)


def test_time_flutter_is_annotated():
    ann = ft.time_flutter.__annotations__
    assert "q0" in ann and "ArrayLike" in str(ann["q0"]) and "FlutterResult" in str(ann["return"])


def test_theodorsen_on_an_array_is_a_layout_error_and_the_case_numerics_reach_the_time_method(tmp_path):
    from aeroharvest.case import Case
    from aeroharvest.flutter import UnsupportedLayoutError
    from aeroharvest.flutter_case import case_flutter_options

    with pytest.raises(UnsupportedLayoutError, match="one isolated harvester"):
        flutter_speed(ah.vertical(H, 2, H.b), method="theodorsen")
    case = Case.from_dict({"layout": {"kind": "tandem", "n": 3, "gap_b": 2.0},
                           "numerics": {"panels": 6, "max_iterations": 60, "tol": 1e-8, "delta_plate": 1e-3}},
                          for_simulation=False)
    # the time method's runs are the simulator's: the case's own numerics go with them (defaults stay out)
    assert case_flutter_options(case, method="time") == {"panels": 6, "rho": 1.225, "delta_plate": 1e-3,
                                                         "tol": 1e-8, "max_iterations": 60}
    with pytest.raises(ValueError, match="models no plate core"):
        case_flutter_options(case)


@pytest.mark.parametrize("kw", [{"grid": 10}, {"wake_chords": 40.0}, {"xtol": 1e-4}, {"convergence_check": False}])
def test_the_linear_methods_options_are_refused_for_the_other_methods(kw):
    for method in ("time", "theodorsen"):
        with pytest.raises(ValueError, match=f"{next(iter(kw))} applies to method='linear' only"):
            flutter_speed(ah.single(H), method=method, **kw)


def test_a_tandem_rows_time_runs_are_told_the_plate_core_is_what_lets_them_through():
    from aeroharvest.flutter_time import _wake_hint
    from aeroharvest.simulate import wake_passing_hint

    hint = wake_passing_hint(ah.tandem(H, 2, gap=2 * H.b), 10)
    assert "The wake of harvester 0 passes harvester 1" in hint and "delta_plate, e.g. 0.00125 m = 0.05 Δx" in hint
    assert "did not" in hint  # more iterations are not offered as the cure
    assert wake_passing_hint(ah.vertical(H, 2, H.b), 10) == ""
    # said once: the simulator's stop message has it already
    assert _wake_hint(ah.tandem(H, 2, gap=2 * H.b), 10, "corrector did not converge" + hint) == ""
    assert _wake_hint(ah.tandem(H, 2, gap=2 * H.b), 10, "x", {"delta_plate": 1e-3}) == ""  # a core given already
    assert _wake_hint(ah.tandem(H, 2, gap=2 * H.b), 10, "x", {"delta_plate": 0.0}) == hint


def test_a_mirror_pairs_mode_shape_is_the_same_at_every_spacing():
    # Equal plunges: round-off had picked the reference plate, so a sweep's plunge_phase swapped
    # between [-180, 0] and [0, -180] from point to point, and amplitudes read 1 - 6e-13.
    for d in (1.0, 2.0, 3.0):
        r = flutter_speed(ah.vertical(H, 2, d * H.b), panels=8, convergence_check=False)
        assert r.diagnostics["plunge_amplitude"] == [1.0, 1.0] and r.diagnostics["plunge_phase_deg"] == [0.0, 180.0]
    # distant plates: the two families nearly degenerate, so a root 1e-12 off mixes them by 3e-9
    # (the low-rank Newton's roots, before they were polished on the k × k problem)
    for d in (8.0, 20.0):
        r = flutter_speed(ah.vertical(H, 2, d * H.b), panels=8, convergence_check=False, mode_phase="anti-phase")
        assert r.diagnostics["plunge_amplitude"] == [1.0, 1.0] and r.diagnostics["plunge_phase_deg"] == [0.0, 180.0]


def test_cli_flutter_prints_the_modes_shape_across_the_array(capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--panels", "10"]) == 0
    out = capsys.readouterr().out
    # the paper's pair flutters anti-phase, the plates mirror images: equal plunges, 180° apart, from
    # harvester 0 (the first of equal plunges is the reference: round-off had picked one)
    line = {ln.split(":")[0]: ln for ln in out.splitlines() if ln.startswith("harvester ")}
    assert line["harvester 0"].endswith("mode: plunge amplitude 1 of the largest, phase +0 deg")
    assert line["harvester 1"].endswith("mode: plunge amplitude 1 of the largest, phase +180 deg")
    assert main(["flutter", "--n", "1", "--panels", "10"]) == 0
    assert "of the largest" not in capsys.readouterr().out  # one harvester: no shape to give


def test_cli_flutter_says_a_divergence_is_a_steady_state(tmp_path, capsys):
    from aeroharvest.cli import main

    case = tmp_path / "div.toml"
    case.write_text('[layout]\nkind = "single"\n[harvester]\na = 0.0\n[flutter]\npanels = 10\n')
    assert main(["flutter", str(case)]) == 0
    out = capsys.readouterr().out
    u_d = math.sqrt(H.k_theta / (math.pi * 1.225 * H.b**2))  # thin-aerofoil theory's, for a = 0
    u_map = flutter_speed(ah.single(H.replace(a=0.0)), panels=10).diagnostics["map_divergence_speed"]
    assert out.startswith(f"linear: static divergence at {u_d:.6g} m/s, 0 Hz")
    assert ("a steady state, whose starting vortex is infinitely far: no wake length changes it (the step map "
            f"with its 160-chord wake crosses at {u_map:.6g} m/s, {100 * (u_map / u_d - 1):+.3g} %)") in out
    assert 0.0 < u_map / u_d - 1.0 < 3e-3 and "doubling it" not in out


def test_cli_flutter_refuses_panels_for_theodorsen_and_notes_left_out_options(tmp_path, capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--n", "1", "--method", "theodorsen", "--panels", "10"]) == 2
    assert "--panels is the lattice's" in capsys.readouterr().err
    case = tmp_path / "f.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\nmethod = "linear"\ngrid = 5\n')
    assert main(["flutter", str(case), "--method", "theodorsen"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("note: ") and "grid do not apply to method = 'theodorsen'; left out" in err
    assert "UserWarning" not in err and "warnings.warn" not in err


def test_the_cli_says_a_layout_error_in_its_own_words(capsys):
    from aeroharvest import cli

    assert cli.main(["flutter", "--method", "theodorsen"]) == 2
    err = capsys.readouterr().err
    assert "--method theodorsen is the classical flutter of one isolated harvester" in err
    assert "Use --method linear for arrays" in err and "method='" not in err


def test_flutter_set_changes_the_case_files_keys(tmp_path, capsys):
    from pathlib import Path

    from aeroharvest import cli

    case = Path(__file__).resolve().parents[1] / "cases" / "paper-default.toml"
    speeds = {}
    for name, argv in (("plain", []), ("wider", ["--set", "layout.spacing_b=3"]),
                       ("flag", ["--set", "flutter.panels=6"])):
        assert cli.main(["flutter", str(case), "--json", *(["--panels", "6"] if name != "flag" else []), *argv]) == 0
        speeds[name] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["speed"]
    assert speeds["flag"] == speeds["plain"]  # --set flutter.panels=6 is --panels 6
    # the pair's flutter speed rises towards the single harvester's with the spacing (Fig. 8)
    assert speeds["wider"] > 1.1 * speeds["plain"]
    assert cli.main(["flutter", "--set", "harvester.R=2e5"]) == 2
    assert "--set changes keys of a case file" in capsys.readouterr().err
    assert cli.main(["flutter", str(case), "--set", "harvester.R=-1"]) == 2
    assert "--set: harvester.R: must be a number in (0, inf) (ohm)" in capsys.readouterr().err


def test_a_wide_speed_range_from_a_low_speed_finds_the_same_flutter():
    # A 25-speed grid over (0.5, 500) m/s bracketed flutter between 0.5 and 21.3 m/s, where Δt = Δx/U
    # changes 40-fold and the tracked mode jumps: 10.01 m/s for 9.056, and over (0.1, 2000) a static
    # divergence that is none (a stress test). Wide brackets are now narrowed by tracked speeds first.
    ref = flutter_speed(ah.single(H), panels=10, convergence_check=False)
    assert "bracket_speeds" not in ref.diagnostics  # the default grid's brackets need no narrowing
    for rng in ((0.5, 500.0), (0.2, 1000.0), (0.1, 2000.0)):
        r = flutter_speed(ah.single(H), panels=10, speed_range=rng, convergence_check=False)
        assert r.speed == pytest.approx(ref.speed, rel=1e-8), (rng, r.message)
        assert r.frequency == pytest.approx(ref.frequency, rel=1e-6)
        b = r.diagnostics["bracket_speeds"]
        assert len(b) == len(r.diagnostics["bracket_growth_rates"]) >= 2
    # a range narrower than the default xtol per grid step takes the step as its tolerance
    narrow = flutter_speed(ah.single(H), panels=10, speed_range=(9.05, 9.06), convergence_check=False)
    assert narrow.speed == pytest.approx(ref.speed, abs=1e-3)
    assert "no flutter below 9.00001" in flutter_speed(ah.single(H), panels=10, speed_range=(9.0, 9.00001)).message


def test_theodorsen_finds_the_flutter_of_an_undamped_section():
    # With d_h = d_θ = λ = 0 every mode is neutral as U → 0: that limit was taken for flutter ("already
    # unstable ... at 1.05e-11 m/s"), and from 2 m/s a trial step gave NaN inside scipy (a stress test)
    from aeroharvest.theodorsen import flutter_matrix

    h = H.replace(d_h=0.0, d_theta=0.0, lam=0.0)
    found = [flutter_speed(ah.single(h), method="theodorsen", speed_range=rng) for rng in ((0.5, 20.0), (2.0, 20.0))]
    r = found[0]
    assert r.speed is not None and found[1].speed == r.speed and 5.0 < r.speed < 9.65  # below the damped 9.65
    w = 2 * np.pi * r.frequency
    D = flutter_matrix(h, r.speed, w, 1.225)
    assert abs(np.linalg.det(D)) < 1e-9 * h.k_h * h.k_theta  # a neutral point of the flutter determinant
    assert r.speed == pytest.approx(min(u for u, _ in r.diagnostics["roots"]), abs=1e-8)  # (rounded to 1e-9)


def test_a_coarse_xtol_is_no_jump_and_a_real_jump_is_said_with_exit_status_3(monkeypatch, capsys):
    # the neutrality check must allow what a coarse xtol leaves (|mu| - 1 = -2.3e-6 at xtol = 0.1 had been
    # refused as a jump; a review), and a tracked mode that does jump is said, not reported, with the CLI's
    # "no answer" status
    from aeroharvest.cli import main
    from aeroharvest.flutter import LinearFlutter

    ref = flutter_speed(ah.single(H), panels=10, convergence_check=False)
    coarse = flutter_speed(ah.single(H), panels=10, xtol=0.1, convergence_check=False)
    assert coarse.speed == pytest.approx(ref.speed, abs=0.1) and "jump_speed" not in coarse.diagnostics
    grid = set(np.linspace(0.5, 500.0, 25).tolist())
    orig = LinearFlutter._grid_exponents

    def grid_only(self, U, previous):  # no speed inside the wide bracket can be solved: it stays wide
        if U not in grid:
            raise RuntimeError("not solved")
        return orig(self, U, previous)

    monkeypatch.setattr(LinearFlutter, "_grid_exponents", grid_only)
    r = flutter_speed(ah.single(H), panels=10, speed_range=(0.5, 500.0), convergence_check=False)
    assert r.speed is None and "jumps there" in r.message and r.diagnostics["jump_radius"] != 0.0
    assert r.status == "no_neutral_speed" and r.to_dict()["status"] == "no_neutral_speed"
    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "0.5", "500"]) == 3
    assert "jumps there" in capsys.readouterr().out
    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "0.5", "500", "--json"]) == 3
    assert json.loads(capsys.readouterr().out)["status"] == "no_neutral_speed"  # a script's reason for the 3
    # the time method's linear pre-scan says the same, with the speed to give its runs as a guess
    # (its advice had been to raise grid, an option the time method refuses)
    t = flutter_speed(ah.single(H), panels=10, method="time", speed_range=(0.5, 500.0))
    assert t.status == "no_neutral_speed" and t.diagnostics["jump_speed"] == r.diagnostics["jump_speed"]
    assert "raise grid" not in t.message and t.message.endswith(
        f"give guess = {r.diagnostics['jump_speed']:.4g} m/s to search there with runs")


def test_theodorsen_keeps_a_real_flutter_at_a_tiny_speed_over_a_wide_range():
    # the U -> 0 limit of an undamped section is left out by its reduced frequency, not by a fraction of
    # the range's top, which had dropped a harvester scaled to flutter at 0.00965 m/s over (0.001, 1e4)
    s = 1e-3  # stiffnesses × s², damping and coupling × s, load / s: the flutter speed × s
    h = H.replace(k_h=H.k_h * s**2, k_theta=H.k_theta * s**2, d_h=H.d_h * s, d_theta=H.d_theta * s,
                  lam=H.lam * s, R=H.R / s)
    ref = flutter_speed(ah.single(H), method="theodorsen")
    for rng in ((0.001, 1.0), (0.001, 10_000.0)):
        r = flutter_speed(ah.single(h), method="theodorsen", speed_range=rng)
        assert r.speed == pytest.approx(s * ref.speed, rel=1e-9), (rng, r.message)


def test_a_wake_of_fewer_than_two_vortices_is_refused():
    # 0.05 and 0.1 chords had been rounded up to 2 slots, and the doubled wake of the convergence
    # check too: it compared the map with itself and "confirmed" 8.842 m/s (converged: 9.056; a review)
    for wc in (0.05, 0.1):
        with pytest.raises(ValueError, match=r"^wake_chords = .* at least 2: wake_chords >= 0\.2 chords"):
            flutter_speed(ah.single(H), panels=10, wake_chords=wc)
    # a fixed dt: fewest vortices at the range's top speed, which the message names
    with pytest.raises(ValueError, match=r"0\.5 wake vortices per plate at 20 m/s .* wake_chords >= 4 chords"):
        flutter_speed(ah.single(H), panels=10, wake_chords=1.0, dt=0.025)


def test_plates_too_far_apart_for_the_eigen_search_are_refused():
    # 100,000 semichords apart the two plates' modes coincide to ~1e-9, the deflated search merged
    # them and "no flutter below 20 m/s" came out with exit 0 (a review); up to 5,000 it held
    from aeroharvest.flutter import MAX_NEIGHBOUR_SEMICHORDS, _check_not_decoupled

    _check_not_decoupled(ah.vertical(H, 3, MAX_NEIGHBOUR_SEMICHORDS * H.b))
    _check_not_decoupled(ah.single(H))
    # the farthest plate of an otherwise close array counts: harvester 2, 2001 semichords above harvester 1
    lay = ah.Layout([H] * 3, [[0.0, 0.0], [0.0, H.b], [0.0, (MAX_NEIGHBOUR_SEMICHORDS + 2.0) * H.b]])
    with pytest.raises(fl.UnsupportedLayoutError, match=r"^harvester 2 is 2001 semichords from its nearest neighbour"):
        _check_not_decoupled(lay)
    with pytest.raises(fl.UnsupportedLayoutError, match="use method='time'"):
        flutter_speed(ah.vertical(H, 2, 1e5 * H.b), panels=10)


def test_theodorsen_refuses_the_lattice_options_and_a_case_gives_it_none():
    for kw, name in (({"panels": 10}, "panels is"), ({"dt": 1e-3}, "dt is"), ({"panels": 10, "dt": 1e-3}, "panels, dt are")):
        with pytest.raises(ValueError, match=rf"^{name} the lattice's \(methods linear and time\); method='theodorsen'"):
            flutter_speed(ah.single(H), method="theodorsen", **kw)
    from aeroharvest.case import Case
    from aeroharvest.flutter_case import case_flutter_options

    case = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 12, "dt": 1e-3}}, for_simulation=False)
    assert case_flutter_options(case, method="theodorsen") == {"rho": 1.225}
    assert case_flutter_options(case, method="linear") == {"panels": 12, "rho": 1.225, "dt": 1e-3}
    # a plate core is refused for theodorsen too (it had been dropped without a word: a review)
    cored = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"delta_plate": 1e-3}}, for_simulation=False)
    with pytest.raises(ValueError, match="the theodorsen flutter method models no plate core"):
        case_flutter_options(cored, method="theodorsen")


def test_a_speed_range_may_be_any_iterable_of_two_speeds():
    from aeroharvest.flutter import _speed_range

    assert _speed_range(iter([5, 12])) == _speed_range(v for v in (5, 12)) == _speed_range([5, 12]) == (5.0, 12.0)


@pytest.mark.parametrize("bad", [(True, 20), (2, False), ("2", "20"), "2 20"])
def test_a_speed_range_of_booleans_or_strings_is_refused(bad):
    with pytest.raises(ValueError, match=r"^speed_range must be a pair \(lo, hi\) of speeds in m/s"):
        flutter_speed(ah.single(H), panels=10, speed_range=bad)


def test_mode_phases_are_said_in_the_half_open_interval():
    from aeroharvest.cli import _degrees_said

    assert [_degrees_said(p) for p in (-179.6, -180.0, 180.0, 179.4, -0.2, 90.5)] == [180, 180, 180, 179, 0, 90]
