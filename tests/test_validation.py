"""Bad input to the public API: an error before any work, naming the argument and what it allows."""

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import checks

H = ah.Harvester.erturk2010()
PAIR = ah.vertical(H, 2, H.b)
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("kw,match", [
    ({"min_gap": NAN}, "min_gap"), ({"min_gap": -1.0}, "min_gap"), ({"min_gap": INF}, "min_gap"),
    ({"min_gap": "x"}, "min_gap"),
    ({"checkpoint": "/nonexistent-dir/ck.nc"}, "does not exist"), ({"checkpoint": ""}, "checkpoint"),
    ({"checkpoint_every": 0}, "checkpoint_every"), ({"checkpoint_seconds": NAN}, "checkpoint_seconds"),
    ({"q0": [[-0.06, 0, 0], [0.06, 0, 0]]}, "q0 puts harvesters 0 and 1"),
    ({"q0": [[0.3, 0, 0], [0, 0, 0]]}, r"q0\[0\]: plunge"),
    ({"q0": [[0, 1.2, 0], [0, 0, 0]]}, r"q0\[0\]: pitch"),
    ({"q0": [["a", 0, 0], [0, 0, 0]]}, "q0"), ({"q0": [[0, 0, 0], [0, 0]]}, "q0"),
    ({"delta_plate": 1e300}, "delta_plate"), ({"delta": 10.0}, "delta"), ({"delta": "x"}, "delta"),
    ({"wake_tol": None}, "wake_tol"), ({"snapshots": 2}, "snapshots"), ({"max_pitch": 100.0}, "max_pitch"),
])
def test_simulate_rejects_before_the_first_step(kw, match):
    with pytest.raises(ValueError, match=match):
        ah.simulate(PAIR, 8.7, 3, panels=6, **kw)


def test_simulate_rejects_a_bool_speed_and_a_directory_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="speed"):
        ah.simulate(PAIR, True, 3, panels=6)
    with pytest.raises(ValueError, match="must name a file"):
        ah.simulate(PAIR, 8.7, 3, panels=6, checkpoint=tmp_path)
    assert list(tmp_path.iterdir()) == []  # no stray temporary file


@pytest.mark.parametrize("kw,err,match", [
    ({"bogus": 1}, TypeError, "bogus"),
    ({"mode_phase": "bogus"}, ValueError, "mode_phase"),
    ({"method": "theodorsen", "mode_phase": "in-phase"}, ValueError, "mode_phase"),
    ({"xtol": INF}, ValueError, "xtol"), ({"xtol": NAN}, ValueError, "xtol"), ({"xtol": -1.0}, ValueError, "xtol"),
    ({"panels": 5000}, ValueError, "panels"), ({"grid": 2.7}, ValueError, "grid"), ({"rho": "x"}, ValueError, "rho"),
    ({"wake_chords": 1e7}, ValueError, "wake vortices per plate"), ({"dt": 1e-7}, ValueError, "wake vortices"),
    ({"method": "time", "guess": 100.0}, ValueError, "guess"), ({"method": "time", "guess": NAN}, ValueError, "guess"),
    ({"method": "time", "max_runs": 0}, ValueError, "max_runs"),
])
def test_flutter_speed_rejects_before_solving(kw, err, match):
    with pytest.raises(err, match=match):
        ah.flutter_speed(ah.single(H), **kw)


@pytest.mark.parametrize("make,match", [
    (lambda: ah.vertical(H, NAN, H.b), "n must be an integer"), (lambda: ah.vertical(H, True, H.b), "n must be"),
    (lambda: ah.vertical(H, 10_000, H.b), r"\[1, 256\]"), (lambda: ah.tandem(H, 2, "x"), "gap"),
    (lambda: ah.staggered(H, 2, H.b, NAN), "stagger"), (lambda: ah.Layout(H, [[0.0, "a"]]), "positions"),
    (lambda: ah.Layout(H, [[0.0, 0.0], [1.0]]), "positions"), (lambda: H.lattice(0), "panels"),
    (lambda: H.lattice(2.5), "panels"),
])
def test_layouts_and_lattices_reject_bad_sizes(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_single_rejects_what_is_not_a_harvester():
    for bad in (0, False, 5, "ab"):
        with pytest.raises(TypeError, match="h must be a Harvester"):
            ah.single(bad)


def test_plate_segments_at_a_state_match_the_core():
    # The Python contact test at q0 and the core's at every step measure the same distance.
    lay = ah.staggered(H, 3, 1.2 * H.b, 0.3 * H.b)
    q = np.array([[0.01, 0.2, 0.0], [-0.02, -0.3, 0.0], [0.03, 0.5, 0.0]])
    aero = ah.aero.Aerodynamics(lay, 8.7, 8, 1.225, H.chord / 8, 0.0, np.column_stack([q, np.zeros((3, 2))]))
    d, i, j = lay.closest_pair(q)
    dc, ic, jc = aero.min_distance(np.column_stack([q, np.zeros((3, 2))]))
    assert (i, j) == (ic, jc) and d == pytest.approx(dc, rel=1e-12)


@pytest.mark.parametrize("x,lo,hi,kw,ok", [
    (1.0, 0.0, None, {"lo_open": True}, True), (0.0, 0.0, None, {"lo_open": True}, False),
    (0.0, 0.0, 1.0, {}, True), (1.0, 0.0, 1.0, {"hi_open": True}, False), (np.float32(0.5), 0, 1, {}, True),
    (True, None, None, {}, False), ("1", None, None, {}, False), (None, None, None, {}, False),
])
def test_real_checks_kind_finiteness_and_range(x, lo, hi, kw, ok):
    if ok:
        assert checks.real("a", x, lo, hi, **kw) == float(x)
    else:
        with pytest.raises(ValueError, match="^a must be a finite number in"):
            checks.real("a", x, lo, hi, **kw)


def test_analysis_takes_a_result_or_its_dataset_and_checks_var():
    from aeroharvest import analysis

    r = ah.simulate(PAIR, 8.7, 60, panels=6, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    np.testing.assert_array_equal(analysis.mean_power(r).per_harvester, analysis.mean_power(r.ds).per_harvester)
    for f in (analysis.mean_power, analysis.steady_window, analysis.lco_summary, analysis.symmetry_defect):
        for bad in ("nope", "iterations", "wake_x", "time"):
            with pytest.raises(ValueError, match="var must be a time history per harvester"):
                f(r, var=bad)
    with pytest.raises(TypeError, match="ds must be an xarray Dataset or an aeroharvest Result"):
        analysis.mean_power(5)


def test_max_power_speed_stays_within_the_samples_and_takes_the_upper_branch():
    from aeroharvest import analysis

    u, p = analysis.max_power_speed([1.0, 2.0, 2.0, 3.0], [0.0, 1.0, 2.0, 0.0])
    assert 1.0 <= u <= 3.0 and p == pytest.approx(2.0)
    assert analysis.max_power_speed([1.0, 2.0, 3.0], [0.0, 1.0, 0.0]) == pytest.approx((2.0, 1.0))
    with pytest.raises(ValueError, match="speeds must be > 0"):
        analysis.max_power_speed([-1.0, 2.0, 3.0], [0.0, 1.0, 0.0])


def test_fit_ellipse_on_collinear_points_is_a_value_error():
    from aeroharvest import analysis

    t = np.linspace(0.0, 1.0, 50)
    with pytest.raises(ValueError, match="line"):
        analysis.fit_ellipse(t, 2.0 * t)


def test_spectral_helpers_name_bad_levels_bands_and_padding():
    from aeroharvest import analysis

    t = np.linspace(0.0, 10.0, 2001)
    x = np.sin(2 * np.pi * t)
    s = analysis.spectrum(x, t)
    for call, word in ((lambda: analysis.up_crossings(x, t, level=NAN), "level"),
                       (lambda: analysis.up_crossings(x, t, hysteresis=5.0), "hysteresis"),
                       (lambda: s.peaks(fmin=5.0, fmax=1.0), "fmax"),
                       (lambda: s.dominant_frequency(fmin=NAN), "fmin"),
                       (lambda: s.amplitude_at(INF), "f must"),
                       (lambda: analysis.spectrum(x, t, pad=10**9), "pad")):
        with pytest.raises(ValueError, match=word):
            call()
    assert len(analysis.up_crossings(x, t)) == 9 and s.dominant_frequency() == pytest.approx(1.0, rel=1e-4)


def test_plotting_names_bad_steps_variables_and_resolution(tmp_path):
    from aeroharvest import plotting

    r = ah.simulate(PAIR, 8.7, 20, panels=6, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    assert plotting.plate_segments(r.ds, -1).shape == (2, 2, 2)
    for step in (21, -100, 2.5):
        with pytest.raises(ValueError, match="step must be an integer"):
            plotting.plate_segments(r.ds, step)
    with pytest.raises(ValueError, match="variable must be one of"):
        plotting.time_histories(r.ds, ["iterations"])
    fig = plotting.time_histories(r.ds)
    with pytest.raises(ValueError, match="dpi"):
        plotting.save(fig, tmp_path / "x.png", dpi=NAN)
    assert not (tmp_path / "x.png").exists()


def test_symmetry_measures_check_the_layout_the_snapshot_and_the_extent():
    from aeroharvest import analysis

    r = ah.simulate(PAIR, 8.7, 40, panels=6, q0=[[0.02, 0, 0], [-0.02, 0, 0]], snapshots=[40])
    assert set(analysis.wake_symmetry(r, extent=1.0)) == {(0, 1)}
    assert set(analysis.symmetry_trend(r, windows=2)[1]) == {(0, 1)}  # a Result, as the others take
    for bad in (0.0, -1.0, NAN, INF, "x"):
        with pytest.raises(ValueError, match=r"^extent must be a finite number in \(0, inf\) m"):
            analysis.wake_symmetry(r, extent=bad)
    for bad in (1.5, 1, -2, "0"):
        with pytest.raises(ValueError, match=r"^snapshot must be an integer in \[-1, 0\]"):
            analysis.wake_symmetry(r, snapshot=bad)
    one = ah.simulate(ah.single(H), 8.7, 40, panels=6, q0=[0.02, 0, 0], snapshots=[40])
    for f in (analysis.symmetry_defect, analysis.wake_symmetry):
        with pytest.raises(ValueError, match="at least 2 harvesters; this run has 1"):
            f(one)
    # A tandem row: every plate is on the midline, so none mirrors another.
    row = ah.simulate(ah.tandem(H, n=2, gap=2 * H.b), 8.7, 20, panels=6, q0=[[0.01, 0, 0]] * 2, snapshots=[20])
    for f in (analysis.symmetry_defect, analysis.wake_symmetry, analysis.symmetry_trend):
        with pytest.raises(ValueError, match="no two harvesters mirror each other"):
            f(row)


def test_a_time_step_far_above_the_element_transit_time_is_warned_about():
    import warnings as _w

    h = ah.Harvester.erturk2010()
    with pytest.warns(UserWarning, match=r"dt = 0\.01 s is 10\.4 x the element transit time"):
        ah.simulate(ah.single(h), 8.7, 3, panels=30, dt=0.01)
    with _w.catch_warnings():
        _w.simplefilter("error")  # the default Δt = Δx/U∞, and up to twice it, stay quiet
        ah.simulate(ah.single(h), 8.7, 3, panels=30, q0=[[0.01, 0, 0]])
        ah.simulate(ah.single(h), 8.7, 3, panels=30, dt=1.9 * h.chord / 30 / 8.7, q0=[[0.01, 0, 0]])


@pytest.mark.parametrize("kwargs", [
    {"steps": 0}, {"panels": 0}, {"tol": 0.01}, {"delta": 1.0}, {"delta_plate": -1.0}, {"rho": 0.0},
    {"q0": [[0.3, 0.0, 0.0]]}, {"q0": [[0.0, 2.0, 0.0]]}, {"max_iterations": 0}, {"snapshots": [99]},
    {"circuit": "rk4"}, {"wake_solver": "tree"}, {"wake_tol": 1e-3}, {"wake_chords": -1.0},
    {"attrs": {"status": "x"}}, {"dt": -1.0}, {"speed": -1.0},
])
def test_check_arguments_refuses_what_simulate_refuses_with_the_same_message(kwargs):
    from aeroharvest.simulate import check_arguments

    h = ah.Harvester.erturk2010()
    args = {"layout": ah.single(h), "speed": 8.7, "steps": 10, "panels": 10}
    args.update(kwargs)
    layout, speed, steps = args.pop("layout"), args.pop("speed"), args.pop("steps")
    with pytest.raises(ValueError) as mine:
        check_arguments(layout, speed, steps, **args)
    with pytest.raises(ValueError) as theirs:
        ah.simulate(layout, speed, steps, **args)
    assert str(mine.value) == str(theirs.value)


def test_check_arguments_accepts_a_valid_run_quietly():
    import warnings as _w

    from aeroharvest.simulate import check_arguments

    h = ah.Harvester.erturk2010()
    with _w.catch_warnings():
        _w.simplefilter("error")  # a coarse dt warns when a run starts, not when it is checked
        check_arguments(ah.vertical(h, 2, h.b), 8.7, 100, panels=10, dt=0.05, q0=[[0.01, 0, 0], [-0.01, 0, 0]])


def _segment_distance(a0, a1, b0, b1) -> float:
    def point_seg(p, s0, s1):
        d = s1 - s0
        t = np.clip(np.dot(p - s0, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
        return float(np.hypot(*(s0 + t * d - p)))

    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    if orient(a0, a1, b0) * orient(a0, a1, b1) < 0 and orient(b0, b1, a0) * orient(b0, b1, a1) < 0:
        return 0.0
    return min(point_seg(a0, b0, b1), point_seg(a1, b0, b1), point_seg(b0, a0, a1), point_seg(b1, a0, a1))


def test_all_pair_plate_distances_match_the_pairwise_formula():
    # the layout checks and closest_pair take every pair at once; each distance must be the
    # pairwise segment distance (crossing segments: 0)
    from aeroharvest import layout as L

    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 9):
        seg = rng.normal(size=(n, 2, 2))
        seg[1] = [[-1.0, 0.0], [1.0, 0.0]]
        seg[0] = [[0.0, -1.0], [0.0, 1.0]]  # crosses plate 1
        d, i, j = L._pair_distances(seg)
        assert len(d) == n * (n - 1) // 2 and d[0] == 0.0
        for k in range(len(d)):
            ref = _segment_distance(seg[i[k], 0], seg[i[k], 1], seg[j[k], 0], seg[j[k], 1])
            assert d[k] == pytest.approx(ref, rel=1e-14, abs=1e-300)
    h = ah.Harvester.erturk2010()
    assert ah.vertical(h, 4, h.b).closest_pair() == (pytest.approx(h.b), 0, 1)


def test_layout_states_and_harvesters_are_checked():
    h = ah.Harvester.erturk2010()
    lay = ah.Layout([h, h], [[0.0, 0.0], [0.0, 0.3]])
    for q in (np.zeros((3, 3)), np.zeros((1, 3)), np.zeros(2), np.zeros((2, 1))):
        with pytest.raises(ValueError, match=r"q must have shape \(2, k\) with k >= 2"):
            lay.closest_pair(q)
    # full states (h, θ, V, ḣ, θ̇) work as before
    assert lay.closest_pair(np.zeros((2, 5))) == lay.closest_pair()
    with pytest.raises(ValueError, match="q must be finite"):
        lay.segments_at(np.full((2, 2), np.nan))
    assert lay.closest_pair(np.zeros((2, 3))) == lay.closest_pair()
    for bad in ("erturk", {"R": 1.0}, 3):
        with pytest.raises(TypeError, match="must be a Harvester or a sequence of Harvesters"):
            ah.vertical(bad, 2, 0.2)


def test_a_layouts_repr_shows_where_the_plates_are():
    # the positions had repr=False: print(layout) showed two Harvester(...) and nothing of the layout
    h = ah.Harvester.erturk2010()
    assert repr(ah.tandem(h, 2, gap=h.b)) == f"Layout(positions=[[0, 0], [0.375, 0]] (m), harvesters=2 × {h!r})"
    other = h.replace(R=1e4)
    assert repr(ah.vertical([h, other], spacing=0.25)).endswith(f"(m), harvesters=({h!r}, {other!r}))")


def test_a_results_repr_counts_its_harvesters_and_samples():
    # "1 harvesters", and a Dataset cut with .isel had shown the whole run's step count
    r = ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.0, 10, panels=6, q0=[[0.01, 0.0, 0.0]])
    assert repr(r) == "Result(1 harvester, 10 steps, status='completed')"
    assert repr(ah.Result(r.ds.isel(time=slice(0, 5)))) == "Result(1 harvester, 5 samples of a 10-step run, status='completed')"
    assert repr(ah.Result(r.ds.isel(time=-1))) == "Result(1 harvester, 10 steps, status='completed')"  # no time axis


# --- ranges that keep the core's products finite (a fuzz of the boundary found these passing) ----

@pytest.mark.parametrize("speed,kw,match", [
    (1e300, {}, r"^speed must be a finite number in \[0.001, 10000\] m/s, got 1e\+300"),
    (5e-324, {}, r"^speed must be a finite number in \[0.001, 10000\] m/s"),
    (8.7, {"dt": 5e-324}, r"^dt must be a finite number in \[1e-09, 1000\] s"),
    (8.7, {"rho": 1e300}, r"^rho must be a finite number in \(0, 100000\] kg/m\^3"),
    (8.7, {"wake_chords": 5e-324}, r"^wake_chords must be a finite number in \[1, inf\) chords"),
])
def test_flow_and_step_ranges_are_checked_before_any_step(speed, kw, match):
    from aeroharvest.simulate import check_arguments

    for call in (ah.simulate, check_arguments):
        with pytest.raises(ValueError, match=match):
            call(PAIR, speed, 3, panels=6, **kw)
    motion_kw = {k: v for k, v in kw.items() if k != "wake_chords"}
    if speed != 8.7 or motion_kw:
        with pytest.raises(ValueError, match=match):
            ah.simulate_motion(PAIR, speed, 3, np.zeros((4, 2, 4)), panels=6, **motion_kw)


@pytest.mark.parametrize("kw,match", [
    ({"method": "theodorsen", "rho": 1e300}, r"^rho must be a finite number in \(0, 100000\]"),
    ({"speed_range": (1e-300, 1e-299)}, r"^speed_range must satisfy 0.001 <= lo < hi <= 10000 \(m/s\)"),
    ({"speed_range": (1e300, 1.1e300)}, r"^speed_range must satisfy"),
    ({"dt": 1e-20}, r"^dt must be a finite number in \[1e-09, 1000\] s"),
])
def test_flutter_ranges_name_the_argument(kw, match):
    with pytest.raises(ValueError, match=match):
        ah.flutter_speed(ah.single(H), **kw)


def test_a_case_file_checks_the_same_ranges(tmp_path):
    from aeroharvest.case import CaseError, load_case

    p = tmp_path / "c.toml"
    p.write_text("[flow]\nspeed = 1e300\n")
    with pytest.raises(CaseError, match=r"flow.speed.*0.001.*10000"):
        load_case(p)


def _pair_motion(steps=3):
    return np.zeros((steps + 1, 2, 4))


@pytest.mark.parametrize("edit,match", [
    (lambda m: m[1:, 0, 2].fill(1e300), r"^motion at step 1 \(t = .* s\), harvester 0: \|hdot\| = 1e\+300 m/s exceeds"),
    (lambda m: m[2:, 1, 3].fill(-1e6), r"^motion at step 2 .*harvester 1: \|thetadot\| = 1e\+06 rad/s exceeds"),
    (lambda m: m[3:, 0, 1].fill(2.0), r"^motion at step 3 .*\|theta\| = 2 rad exceeds 1.571 rad"),
    (lambda m: m[1:, 0, 0].fill(-H.b), r"^motion puts harvesters 0 and 1 0 m apart at step 1 .*the plates touch"),
])
def test_a_motion_beyond_its_bounds_or_through_another_plate_is_refused(edit, match):
    # 1e300 m/s of plunge gave NaN loads in a run reported as completed; coincident plates a bare
    # RuntimeError from the core
    m = _pair_motion()
    edit(m)
    with pytest.raises(ValueError, match=match):
        ah.simulate_motion(PAIR, 10.0, 3, m, panels=4)


@pytest.mark.parametrize("motion,kw,match", [
    ("abc", {}, r"^motion must be real numbers"),
    (_pair_motion() + 1j, {}, r"^motion must be real numbers"),  # not cut to the real part
    (lambda t: np.array([[0.0, 0.0, 2e4, 0.0]] * 2), {}, r"^motion\(t\) at step 0 .*\|hdot\|"),
    (_pair_motion(), {"snapshots": None}, r"^snapshots must be a sequence of steps in \[0, 3\]"),
])
def test_simulate_motion_names_a_motion_of_the_wrong_kind(motion, kw, match):
    with pytest.raises(ValueError, match=match):
        ah.simulate_motion(PAIR, 10.0, 3, motion, panels=4, **kw)


@pytest.mark.parametrize("edit,match", [
    (lambda st: st.case.__setitem__("panels", -1), r"its case does not pass simulate's checks .*panels"),
    (lambda st: st.case.__setitem__("dt", 0.0), r"its case does not pass simulate's checks .*dt"),
    (lambda st: st.case.__setitem__("steps", 2), r"its state does not fit its case: step 20 \(not in \[0, 2\]\)"),
    (lambda st: setattr(st, "hamming_f", st.hamming_f[:1]), r"its state does not fit its case: hamming_f"),
])
def test_resume_checks_a_rewritten_checkpoint_before_the_core_sees_it(tmp_path, edit, match):
    # a checkpoint rewritten with save_checkpoint has a valid checksum: its case must still pass the
    # checks of simulate (it had given OverflowError, ZeroDivisionError, IndexError ...)
    from aeroharvest.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

    ck = tmp_path / "ck.nc"
    ah.simulate(PAIR, 9.0, 20, panels=6, q0=[[0.01, 0, 0], [0, 0, 0]], checkpoint=ck)
    st = load_checkpoint(ck)
    edit(st)
    save_checkpoint(tmp_path / "edited.nc", st)
    with pytest.raises(CheckpointError, match=match):
        ah.resume(tmp_path / "edited.nc")


def test_a_harvester_parameter_beyond_the_double_range_is_a_value_error():
    with pytest.raises(ValueError, match="Harvester.b must be finite, got an integer of 401 digits"):
        H.replace(b=10**400)


def test_complex_positions_are_refused_not_cut_to_their_real_parts():
    with pytest.raises(ValueError, match=r"^positions must be an \(n, 2\) array of numbers"):
        ah.Layout([H, H], np.array([[0.0, 0.0], [0.0, 0.1 + 1j]]))


def test_the_least_gap_itself_is_accepted_for_any_number_of_plates():
    # a centred stack's rounded positions left 0.1 chord refused at n = 6, 8-11 ("0.025 m apart: plates
    # must be at least 0.1 chord (0.025 m) apart"; a stress test)
    h = ah.Harvester.erturk2010()
    for n in range(2, 16):
        assert ah.vertical(h, n, 0.1 * h.chord).n == n
    with pytest.raises(ValueError, match="at least 0.1 chord"):
        ah.vertical(h, 8, 0.0999 * h.chord)


def test_mixed_plates_in_a_row_keep_their_gap_and_the_least_gap_is_the_smaller_chords():
    # A second mutation review: a tandem of unequal plates measured from the wrong edges, and the 0.1
    # chord minimum gap taken from the larger chord, had passed every test
    import aeroharvest as ah

    h = ah.Harvester.erturk2010()
    big = h.replace(b=2 * h.b, a=0.0, I_p=4 * h.I_p)
    row = ah.tandem([h, big], gap=0.05)
    le = row.positions[1, 0] + big.s_le  # the second plate's leading edge
    te = row.positions[0, 0] + h.s_te  # the first plate's trailing edge
    assert le - te == pytest.approx(0.05, abs=1e-12)
    # 0.15 chords of the smaller plate apart: allowed, though it is 0.075 of the larger one's chord
    ok = ah.Layout([h, big], [[0.0, 0.0], [0.0, -(0.15 * h.chord)]])
    assert ok.n == 2
    with pytest.raises(ValueError):
        ah.Layout([h, big], [[0.0, 0.0], [0.0, -(0.05 * h.chord)]])
