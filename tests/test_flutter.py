"""Flutter onset: linear UVLM step map (Table 3, two harvesters), Theodorsen, API and CLI."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import aeroharvest as ah
from aeroharvest import flutter_linear as fl
from aeroharvest import reproduce
from aeroharvest.flutter import LinearFlutter, flutter_speed
from aeroharvest.theodorsen import theodorsen_c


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


# ---------------------------------------------------------------- behaviour and bad input


def test_no_flutter_in_range_is_a_result_not_an_error():
    r = flutter_speed(ah.single(H), panels=10, speed_range=(3.0, 8.0), grid=4)
    assert r.speed is None and not r.found
    assert r.message == "no flutter below 8 m/s"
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


def test_explicit_time_step_agrees_with_the_default():
    # dt = Δx/U_F given explicitly reproduces the default (Δt = Δx/U at every speed) at U_F
    r = flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 10.0), grid=3, convergence_check=False)
    dt = H.chord / 10 / r.speed
    r2 = flutter_speed(ah.single(H), panels=10, speed_range=(8.0, 10.0), grid=3, dt=dt, convergence_check=False)
    assert r2.speed == pytest.approx(r.speed, rel=2e-4)


def test_result_to_dict_is_json():
    r = flutter_speed(ah.single(H), panels=6, speed_range=(6.0, 11.0), grid=3)
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["method"] == "linear" and d["speed"] == pytest.approx(r.speed)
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
    assert "[flutter] speed_range must be a list of two speeds" in err
    assert f"{tmp_path / 'case.toml'}: not valid TOML" in _flutter_case_error(tmp_path, capsys, "[layout\n")
    # far below any flutter, where the eigen-solver cannot converge: a message and exit status 3
    assert main(["flutter", "--panels", "10", "--speed-range", "0.001", "0.01"]) == 3
    assert "flutter_speed failed" in capsys.readouterr().err


def test_flutter_json_carries_units(capsys):
    from aeroharvest.cli import main

    assert main(["flutter", "--n", "1", "--panels", "10", "--speed-range", "8", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["units"]["speed"] == "m/s" and d["units"]["pitch_plunge"] == "deg/mm"
    assert d["units"]["power_plunge"] == "mW/mm^2" and d["units"]["frequency"] == "Hz"


def test_cli_flutter_method_flag_overrides_the_case_file(tmp_path, capsys):
    from aeroharvest.cli import main

    case = tmp_path / "case.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\npanels = 10\nmethod = "linear"\n'
                    'speed_range = [8.0, 10.0]\n')
    assert main(["flutter", str(case), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "linear"
    assert main(["flutter", str(case), "--method", "theodorsen", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "theodorsen"


def test_reproduce_writes_table_and_figure(tmp_path):
    from aeroharvest import reproduce

    rows = reproduce.table3(tmp_path, panels=(10,), progress=False)
    assert rows[0]["speed_diff_pct"] == pytest.approx(0.0, abs=0.1)
    assert rows[-1]["panels"] == "Theodorsen"
    md = (tmp_path / "table3.md").read_text()
    assert "Theodorsen" in md and "| 10 |" in md
    assert (tmp_path / "table3.csv").read_text().count("\n") == 3
    rows = reproduce.fig8(tmp_path, spacings=(1.0, 4.0), panels=6, progress=False)
    assert len(rows) == 2 and all(r["speed"] for r in rows)
    assert (tmp_path / "fig8.png").stat().st_size > 10_000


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


def test_static_divergence_is_called_so_and_converges_to_thin_airfoil_theory():
    # Reference point at mid-chord (a = 0), aft of the quarter-chord aerodynamic centre: the pitch
    # spring diverges statically (0 Hz) before any flutter. Thin-airfoil theory puts the lift
    # 2πρU²bθ at the quarter chord, b/2 ahead of the pivot, so k_θ = πρU²b² there (the plunge and the
    # circuit carry no static moment). The linear model's flat wake ends in a slot that keeps the
    # starting vortex (Kelvin), L chords behind the plate, which lowers the steady lift by O(c/L):
    # the speed must approach the analytic one as 1/L.
    u_d = math.sqrt(H.k_theta / (math.pi * 1.225 * H.b**2))  # 5.2784 m/s
    speeds = {}
    for chords in (80.0, 160.0, 320.0):
        r = flutter_speed(ah.single(H.replace(a=0.0)), panels=10, wake_chords=chords, convergence_check=False)
        assert r.found and r.frequency == 0.0 and r.message.startswith("static divergence at "), chords
        speeds[chords] = r.speed
    err = {c: u / u_d - 1.0 for c, u in speeds.items()}
    assert 0.0 < err[320.0] < err[160.0] < err[80.0] < 4e-3  # measured 0.078 %, 0.156 %, 0.310 %
    assert err[160.0] / err[80.0] == pytest.approx(0.5, abs=0.03)
    assert err[320.0] / err[160.0] == pytest.approx(0.5, abs=0.03)
    # Richardson extrapolation in 1/L removes the wake's end: thin-airfoil theory to 1e-5
    assert 2.0 * speeds[320.0] - speeds[160.0] == pytest.approx(u_d, rel=1e-5)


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
    assert "--spacing-b must be a number > 0 (semichords), got -1.0" in capsys.readouterr().err
    missing = tmp_path / "nope.toml"
    assert main(["flutter", str(missing)]) == 2
    assert f"cannot read the case file {missing}: No such file or directory" in capsys.readouterr().err
    case = tmp_path / "fl.toml"
    case.write_text('[layout]\nkind = "single"\n[flutter]\nspeed_range = [12, 5]\n')
    assert main(["flutter", str(case)]) == 2
    assert f"{case}: [flutter] speed_range must be [lo, hi] with 0 < lo < hi (m/s)" in capsys.readouterr().err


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
