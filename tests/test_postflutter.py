"""Tests of aeroharvest.postflutter: the pool runner, the Stuart–Landau fit, the δ choice, and every
reproduction end to end in its quick form (N = 10, 600 steps), with the physics checks a quick run
can make (a collision recorded, the middle plate of a mirror-symmetric three-plate start at rest,
the two-plate flow tending to mirror symmetry)."""

from __future__ import annotations

import csv
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from aeroharvest import postflutter as pf
from figures import kept_figures
from hypothesis import given, settings
from hypothesis import strategies as st

TWO_PI = 2.0 * np.pi


# --------------------------------------------------------------------------------------------------
# run_many


def _square(x):
    return x * x


def test_run_many_spawn_workers_use_one_rayon_thread():
    info = pf.run_many(pf.worker_info, range(4))
    assert len(info) == 4
    assert {i["RAYON_NUM_THREADS"] for i in info} == {"1"}
    assert {i["threads"] for i in info} == {1}
    assert 1 <= len({i["pid"] for i in info}) <= 2  # at most 2 worker processes


def test_run_many_keeps_order_and_uses_a_given_executor():
    pts = list(range(20))[::-1]
    with ThreadPoolExecutor(3) as ex:
        assert pf.run_many(_square, pts, executor=ex) == [p * p for p in pts]
    assert pf.run_many(_square, []) == []
    with pytest.raises(ValueError, match="workers"):
        pf.run_many(_square, [1], workers=0)


# --------------------------------------------------------------------------------------------------
# Stuart–Landau fit on the exact solution of dA/dt = σA − βA³


def landau_signal(sigma, a_inf, a0, f=5.0, duration=20.0, dt=1e-3, offset=0.0):
    t = np.arange(0.0, duration, dt)
    a = a_inf / np.sqrt(1.0 + (a_inf**2 / a0**2 - 1.0) * np.exp(-2.0 * sigma * t))
    return t, offset + a * np.sin(TWO_PI * f * t)


@settings(max_examples=15, deadline=None)
@given(sigma=st.floats(0.2, 1.5), a_inf=st.floats(0.05, 0.5), ratio=st.floats(0.02, 0.3))
def test_landau_fit_recovers_growth_rate_and_lco_amplitude(sigma, a_inf, ratio):
    t, x = landau_signal(sigma, a_inf, ratio * a_inf)
    fit = pf.landau_fit(x, t)
    assert fit.sigma == pytest.approx(sigma, rel=0.03)
    assert fit.beta == pytest.approx(sigma / a_inf**2, rel=0.05)
    assert fit.amplitude == pytest.approx(a_inf, rel=0.02)


def test_landau_fit_decay_from_above_and_offset():
    # approach to the LCO from above (the ±20 mm start near onset), with a static offset
    t, x = landau_signal(0.8, 0.1, 0.3, offset=0.05)
    fit = pf.landau_fit(x, t)
    assert fit.amplitude == pytest.approx(0.1, rel=0.02)
    assert fit.sigma == pytest.approx(0.8, rel=0.05)


def test_landau_fit_below_onset_gives_zero_amplitude():
    t = np.arange(0.0, 10.0, 1e-3)
    x = 0.1 * np.exp(-0.4 * t) * np.sin(TWO_PI * 5.0 * t)  # linear decay: σ = −0.4, β = 0
    fit = pf.landau_fit(x, t)
    assert fit.sigma == pytest.approx(-0.4, rel=0.02)
    assert fit.amplitude == 0.0


def test_landau_fit_rejects_steady_and_short_signals():
    t = np.arange(0.0, 5.0, 1e-3)
    with pytest.raises(ValueError, match="does not change"):
        pf.landau_fit(np.sin(TWO_PI * 5.0 * t), t)
    with pytest.raises(ValueError, match="at least 7"):
        pf.landau_fit(np.sin(TWO_PI * 5.0 * t[:500]), t[:500])


# --------------------------------------------------------------------------------------------------
# the choice of δ


def _row(d, p, a, cls="lco"):
    return {"delta_over_dx": d, "mean_power_W": [p, p], "pitch_amplitude_deg": [a, a], "classification": cls}


def test_choose_delta_picks_the_plateau_member_nearest_one_element():
    rows = [_row(0.5, 0.0630, 17.0), _row(1.0, 0.0632, 17.1), _row(2.0, 0.0700, 18.5), _row(5.0, 0.09, 21.0)]
    c = pf.choose_delta(rows)
    assert c["converged"] and c["delta_over_dx"] == 1.0 and c["plateau"] == [0.5, 1.0]


def test_choose_delta_moves_off_one_element_when_it_is_not_on_the_plateau():
    rows = [_row(0.5, 0.050, 15.0), _row(1.0, 0.058, 16.0), _row(2.0, 0.0630, 17.0), _row(5.0, 0.0635, 17.1)]
    c = pf.choose_delta(rows)
    assert c["converged"] and c["delta_over_dx"] == 2.0


def test_choose_delta_ignores_unsettled_runs_and_reports_no_plateau():
    rows = [_row(0.5, 0.05, 15.0), _row(1.0, 0.0501, 15.0, "collided"), _row(2.0, 0.07, 18.0), _row(5.0, 0.09, 21.0)]
    c = pf.choose_delta(rows)
    assert not c["converged"] and c["delta_over_dx"] == 1.0 and "no two" in c["reason"]
    with pytest.raises(ValueError, match="tol"):
        pf.choose_delta(rows, tol=0.0)


def test_run_spec_name_is_a_stable_function_of_every_input():
    a = pf.RunSpec("bif", 2, 1.0, 8.7, 100, 10)
    assert a.name == pf.RunSpec("bif", 2, 1.0, 8.7, 100, 10).name
    assert a.name != pf.RunSpec("bif", 2, 1.0, 8.7, 100, 10, delta_over_dx=2.0).name
    assert a.name != pf.RunSpec("bif", 2, 1.0, 8.7, 100, 10, q0=pf.FIG13_Q0).name


# --------------------------------------------------------------------------------------------------
# every reproduction, quick, end to end


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return out, pf.reproduce_all(out, quick=True)


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_quick_all_writes_every_file_and_a_machine_readable_summary(quick):
    out, _ = quick
    for name in ("fig10", "fig11", "fig12", "fig13", "fig14", "sensitivity"):
        summ = json.loads((out / f"{name}_summary.json").read_text())
        assert summ["quick"] is True and summ["placeholder"] is True
        assert summ["command"].startswith("aeroharvest reproduce")
        assert summ["wall_s"] > 0
        for f in summ["files"]:
            assert (out / f).stat().st_size > 0
        assert any(f.endswith(".png") for f in summ["files"]) and any(f.endswith(".csv") for f in summ["files"])
    total = json.loads((out / "summary.json").read_text())
    assert total["total_wall_s"] > 0
    table = (out / "reproduction_table.md").read_text()
    assert "63.049 mW at 8.7 m/s" in table and "320.277 mW" in table and "QUICK" in table


def test_quick_bifurcation_records_the_collision_at_9p4(quick):
    out, s = quick
    c1 = s["fig10"]["cases"]["d/b=1"]
    # MODEL.md: from ±20 mm at 9.4 m/s, d/b = 1, the plates touch (the model has no contact)
    assert c1["classification"]["9.4"] == "collided" and 9.4 in c1["collided_speeds"]
    rows = {float(r["speed"]): r for r in _csv(out / "fig10_db1.csv")}
    assert set(rows) == set(pf.QUICK_SPEEDS[1])  # no run dropped
    assert rows[9.4]["status"] == "collided" and "touch" in rows[9.4]["message"]
    assert c1["paper_flutter_speed"] == 7.78 and s["fig12"]["cases"]["d/b=2"]["paper_max_power_mW"] == 320.277
    # the completed runs harvest: positive mean power, equal for mirror-image plates
    for r in rows.values():
        if r["status"] == "completed":
            p0, p1 = float(r["mean_power_mW_0"]), float(r["mean_power_mW_1"])
            assert p0 > 0 and p1 == pytest.approx(p0, rel=1e-6)


def test_quick_fig12_and_fig10_share_runs(quick):
    out, s = quick
    assert s["fig10"]["cases"]["d/b=1"]["max_power_mW"] == s["fig12"]["cases"]["d/b=1"]["max_power_mW"]
    n_runs = len(list((out / "runs").glob("*.nc")))
    # 5 bifurcation + 1 Fig. 11/13 + 1 Fig. 14 + 7 sensitivity runs, of which one (δ = Δx, N = 10, 8.7 m/s)
    # is a bifurcation run and counts in both of its studies
    assert n_runs == 5 + 1 + 1 + (4 - 1) + (3 - 1)
    assert not list((out / "runs").glob("*checkpoint*"))
    # each figure's cold cost is its runs' own compute times, and the total counts a shared run once
    assert s["fig10"]["runs"] == s["fig12"]["runs"] == 5 and s["fig12"]["runs_from_cache"] == 5
    assert s["fig10"]["runs_compute_s"] > 0
    assert s["fig12"]["runs_compute_s"] == pytest.approx(s["fig10"]["runs_compute_s"])
    assert s["distinct_runs"] == n_runs
    # the sensitivity study's baseline (the middle of its δ and N series) counts once
    assert s["sensitivity"]["runs"] == len(s["sensitivity"]["run_compute_s"]) == (4 - 1) + 3
    assert s["sensitivity"]["runs_without_time"] == 0
    assert s["distinct_runs_compute_s"] < sum(s[f]["runs_compute_s"] for f in
                                              ("fig10", "fig12", "fig11", "fig13", "fig14", "sensitivity"))


def test_quick_fig14_middle_plate_stays_at_rest_by_mirror_symmetry(quick):
    _, s = quick
    f = s["fig14"]
    outer = f["run"]["max_abs_pitch_deg"][0]
    assert outer == pytest.approx(math.degrees(pf.FIG14_THETA0), rel=0.5)
    assert f["run"]["max_abs_pitch_deg"][2] == pytest.approx(outer, rel=1e-9)
    assert f["middle_max_abs_theta_deg"] < 1e-9 * outer
    assert f["symmetry_defect_theta"]["0,2"] < 1e-9
    assert f["middle_at_rest_whole_run"] is True


def test_quick_fig13_snapshots_and_symmetrisation(quick):
    out, s = quick
    f = s["fig13"]
    want = [max(1, round(x * pf.QUICK_STEPS / pf.FULL_STEPS)) for x in pf.PAPER["fig13_steps"]]
    assert f["snapshot_steps"] == want
    assert [r["step"] for r in f["wake_symmetry"]] == want
    # the paper: from q2 = −1 mm the flow symmetrises; the motion's mirror defect falls
    th = f["motion_symmetry"]["theta"]
    assert th["last"] < 0.5 * th["first"]
    assert len(_csv(out / "fig13_symmetry.csv")) == 5


def test_quick_fig13_wake_panels_line_up_under_one_legend_and_fig14s_wake_is_titled(quick, monkeypatch):
    # a review: seven alike legends and panels of seven widths (equal aspect, y ranges of their own);
    # fig14_wake.png had no "Fig. 14" title, unlike the other Fig. 14 figures
    from aeroharvest import plotting as pl

    out, _ = quick
    figs = kept_figures(monkeypatch, pf, "_new_figure")
    pf.reproduce_fig13(out, quick=True)  # its run is in out already: only the figures are drawn again
    wake = next(f for f in figs if f._suptitle is not None and "wake evolution" in f._suptitle.get_text())
    axes = wake.axes
    assert len(axes) == 7 and sum(ax.get_legend() is not None for ax in axes) == 1
    assert len({ax.get_ylim() for ax in axes}) == 1 and len({ax.get_xlim() for ax in axes}) == 1
    made = kept_figures(monkeypatch, pl, "_figure")
    pf.reproduce_fig14(out, quick=True)
    titles = [f._suptitle.get_text() for f in made if f._suptitle is not None]
    assert any(t.startswith("Fig. 14: the wake at the last snapshot") and t.endswith("[QUICK]") for t in titles)


def test_quick_fig11_spectrum_and_ellipse(quick):
    out, s = quick
    f = s["fig11"]
    spec = _csv(out / "fig11_spectrum.csv")
    fr = np.array([float(r["frequency_Hz"]) for r in spec])
    amp = np.array([float(r["amplitude_deg"]) for r in spec])
    # the pitch oscillates near the coupled flutter frequency (~5 Hz), not at a spurious one
    assert 3.5 < fr[np.argmax(amp)] < 6.5
    # Checked against the pitch itself (fig11_pitch.csv) over the analysed window, by means that share
    # no code with the FFT or the fit: the fundamental against the rate of upward zero crossings, and
    # the fitted ellipse's half-width against √2 × the rms of θ (equal for a sinusoid; the quick run's
    # oscillation still grows, so a least-squares ellipse gives a mean amplitude, not the last one).
    rows = _csv(out / "fig11_pitch.csv")
    t = np.array([float(r["t_s"]) for r in rows])
    th = np.array([float(r["theta_deg_0"]) for r in rows])
    m = (t >= f["window"][0]) & (t <= f["window"][1])
    t, x = t[m], th[m] - th[m].mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    crossings = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    assert crossings.size >= 3
    f_zero = (crossings.size - 1) / (crossings[-1] - crossings[0])
    assert f["fundamental_Hz"] == pytest.approx(f_zero, rel=0.01)
    assert f["pitch_amplitude_deg"] == pytest.approx(np.sqrt(2.0) * x.std(), rel=0.03)


def test_fig11_of_a_run_that_stopped_leaves_out_its_approach_to_contact(quick, tmp_path, monkeypatch):
    # The Fig. 11 run at 9.4 m/s may end with the plates touching (round-off decides which way that
    # chaotic run goes; REPRODUCTION.md): the spectrum and the ellipse then end a margin before the
    # stop instead of taking in the approach to contact.
    out, _ = quick
    real = pf._run_specs

    def stopped(specs, _out, executor):
        return [dict(r, status="collided") for r in real(specs, out, executor)]  # the quick run, from its cache

    monkeypatch.setattr(pf, "_run_specs", stopped)
    f = pf.reproduce_fig11(tmp_path, quick=True)
    t_stop = f["run"]["time_s"]
    assert f["analysis_end_s"] == pytest.approx(t_stop - min(pf.STOP_MARGIN_S, 0.1 * t_stop), rel=1e-12)
    assert f["analysis_end_s"] - 0.01 < f["window"][1] <= f["analysis_end_s"]
    completed = json.loads((out / "fig11_summary.json").read_text())
    assert completed["analysis_end_s"] is None and completed["window"][1] == pytest.approx(t_stop, rel=1e-12)


def test_quick_sensitivity_rows_and_choice(quick):
    _, s = quick
    r = s["sensitivity"]
    assert [x["delta_over_dx"] for x in r["rows"] if x["study"] == "delta"] == list(pf.DELTAS)
    assert [x["panels"] for x in r["rows"] if x["study"] == "panels"] == list(pf.QUICK_PANELS_STUDY)
    # equal simulated time at every N
    steps = {x["panels"]: x["steps"] for x in r["rows"] if x["study"] == "panels"}
    assert steps == {n: round(pf.QUICK_STEPS * n / pf.QUICK_PANELS) for n in pf.QUICK_PANELS_STUDY}
    assert r["chosen_delta"]["delta_over_dx"] in pf.DELTAS and r["chosen_delta"]["reason"]


def test_run_point_continues_an_interrupted_run_from_its_checkpoint(tmp_path, monkeypatch):
    """A study stopped mid-run resumes from the run's checkpoint, bit-identical to a fresh run."""
    import aeroharvest as ah

    spec = pf.RunSpec("ck", 2, 1.0, 8.7, 300, 10)
    layout, h = pf._layout(spec)
    ck = tmp_path / "runs" / f"{spec.name}.checkpoint.nc"
    ck.parent.mkdir()
    # killed in step 211, it leaves the checkpoint of step 200 behind
    from aeroharvest.checkpoint import load_checkpoint
    from interrupts import crash_after_convections

    crash_after_convections(monkeypatch, 210, lambda: ah.simulate(
        layout, spec.speed, spec.steps, panels=spec.panels, delta=h.chord / spec.panels,
        q0=[list(r) for r in spec.q0], checkpoint=ck, checkpoint_every=200))
    assert load_checkpoint(ck).step == 200
    resumed = pf.run_point(spec, tmp_path / "runs")
    assert not ck.is_file() and resumed["status"] == "completed" and not resumed["cached"]
    fresh = pf.run_point(spec, tmp_path / "fresh")
    a, b = pf._load(resumed), pf._load(fresh)
    np.testing.assert_array_equal(a["theta"].values, b["theta"].values)
    np.testing.assert_array_equal(a["V"].values, b["V"].values)
    again = pf.run_point(spec, tmp_path / "runs")
    assert again["cached"] and again["max_abs_pitch_deg"] == resumed["max_abs_pitch_deg"]
    # 300 steps hold under two cycles in the last half: too short for an LCO amplitude, either way
    assert again["classification"] == resumed["classification"] == "short"
    np.testing.assert_array_equal(again["pitch_amplitude_deg"], resumed["pitch_amplitude_deg"])


def test_replot_redraws_fig10_and_fig12_from_their_files(quick):
    out, _ = quick
    before = {f: (out / f).read_bytes() for f in ("fig10_db1.csv", "fig10_summary.json", "fig12_db2.csv")}
    drawn = {f: (out / f).read_bytes() for f in ("fig10_db1.png", "fig12_db2_power.png")}
    for f in drawn:
        (out / f).unlink()
    written = pf.replot(out, "fig10") + pf.replot(out, "fig12")
    assert sorted(p.name for p in written) == sorted(
        [f"fig10_db{d}.png" for d in (1, 2)] + [f"fig12_db{d}_{w}.png" for d in (1, 2) for w in ("voltage", "power")])
    # the same figures, to the byte, as the study drew from its runs: the CSV holds all they show
    assert {f: (out / f).read_bytes() for f in drawn} == drawn
    assert {f: (out / f).read_bytes() for f in before} == before  # the data files are left as they are
    with pytest.raises(ValueError, match="fig10 or fig12"):
        pf.replot(out, "fig11")


def test_a_quick_diagram_marks_its_hopf_line_a_placeholder():
    from aeroharvest import postflutter as pf

    recs = [{"classification": "lco", "speed": u, "status": "completed", "pitch_amplitude_deg": [a, a]}
            for u, a in ((8.0, 5.0), (9.0, 8.0))]
    for quick, tail in ((True, " (quick: a placeholder)"), (False, "")):
        ax = pf._diagram(recs, 1, quick, "pitch_amplitude_deg", 1.0, "pitch (deg)", "Fig. 10", hopf=7.72).axes[0]
        labels = [ln.get_label() for ln in ax.get_lines() if ln.get_label().startswith("Hopf,")]
        assert labels == [f"Hopf, 7.72 m/s{tail}"]
        # the maximum too (a review: quick mode's came from unsettled runs, unflagged)
        ax = pf._diagram(recs, 1, quick, "pitch_amplitude_deg", 1.0, "pitch (deg)", "Fig. 12",
                         max_power=(9.0, 8.0)).axes[0]
        labels = [ln.get_label() for ln in ax.get_lines() if ln.get_label().startswith("maximum mean power")]
        assert len(labels) == 1 and labels[0].endswith(tail)


def test_quick_sensitivity_figure_marks_its_stopped_runs(quick, monkeypatch):
    # a run that stopped (plates touched) has no value to draw: it is marked along the bottom, not dropped
    out, s = quick
    stopped = [r for r in s["sensitivity"]["rows"] if r["status"] != "completed"]
    assert stopped, "the quick study has a run that stops (N = 8 collides)"
    figs = kept_figures(monkeypatch, pf, "_new_figure")
    pf.sensitivity(out, quick=True)  # the runs are in out already: only the figures are drawn again
    marks = [ln for f in figs for ax in f.axes for ln in ax.get_lines()
             if ln.get_label() == "stopped (plates touched / fault): no value"]
    studies = {r["study"] for r in stopped}
    assert len(marks) == 2 * len(studies)  # both panels of each study with a stopped run
    xs = sorted(float(x) for ln in marks[::2] for x in ln.get_xdata())
    assert xs == sorted(float(r["delta_over_dx"] if r["study"] == "delta" else r["panels"]) for r in stopped)
    # in a grey band below every value and tick, not on the bottom edge among them (where it had sat
    # on the 17° reference line, a review found); and no legend entry for a series with no point
    for ln in marks:
        ax = ln.axes
        lo, _ = ax.get_ylim()
        drawn = [y for other in ax.get_lines() if other is not ln for y in np.ravel(other.get_ydata())
                 if np.isfinite(y)]
        assert all(y > lo + 0.05 * np.ptp(ax.get_ylim()) for y in drawn if y > lo)
        assert min(t for t in ax.get_yticks()) > lo + 0.06 * np.ptp(ax.get_ylim())
        assert any(p.get_facecolor()[:3] == pytest.approx((0.93, 0.93, 0.93)) for p in ax.patches)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        for other in ax.get_lines():
            if other.get_label() in labels:
                assert np.isfinite(np.asarray(other.get_ydata(), dtype=float)).any(), other.get_label()
    panels = [f for f in figs if "Sensitivity to N" in f._suptitle.get_text()]
    for ax in panels[0].axes:  # N is an integer: ticks at the N run only
        assert [float(t) for t in ax.get_xticks()] == sorted({float(r["panels"]) for r in s["sensitivity"]["rows"]
                                                              if r["study"] == "panels"})


def test_a_diagram_without_a_steady_lco_has_no_legend_entries_for_its_empty_branches():
    recs = [{"classification": "decaying", "speed": 8.0, "status": "completed", "pitch_amplitude_deg": [1.0, 1.0]},
            {"classification": "collided", "speed": 9.4, "status": "plates touch", "pitch_amplitude_deg": [np.nan] * 2,
             "max_abs_pitch_deg": [30.0, 30.0]}]
    ax = pf._diagram(recs, 1, True, "pitch_amplitude_deg", 1.0, "pitch (deg)", "Fig. 10").axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert not any("steady LCO" in lab for lab in labels), labels
    assert any(lab.startswith("stopped: plates touch") for lab in labels)


def test_replot_refuses_damaged_files_naming_them_and_draws_nothing(quick, tmp_path):
    import shutil

    out, _ = quick
    for name, damage, match in [
        ("fig10_db2.csv", "", "fig10_db2.csv holds no runs"),
        ("fig10_db2.csv", "speed,classification\n8.7,lco\n", "not a study's CSV"),
        ("fig10_summary.json", "{not json", "fig10_summary.json is not JSON"),
        ("fig10_summary.json", '{"quick": true}', "is not a fig10 summary"),
        ("fig10_summary.json", '{"quick": true, "cases": {"d/b=1": {}, "d/b=2": {}}}', "each with a 'hopf_speed'"),
    ]:
        d = tmp_path / f"case{len(list(tmp_path.iterdir()))}"
        shutil.copytree(out, d, ignore=shutil.ignore_patterns("runs"))
        (d / name).write_text(damage)
        png = (d / "fig10_db1.png").read_bytes()
        with pytest.raises(ValueError, match=match):
            pf.replot(d, "fig10")
        assert (d / "fig10_db1.png").read_bytes() == png  # checked before any figure is drawn
    rows = _csv(out / "fig10_db1.csv")
    rows[0]["speed"] = "fast"
    with open(d / "fig10_db1.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (d / "fig10_summary.json").write_text((out / "fig10_summary.json").read_text())
    with pytest.raises(ValueError, match="fig10_db1.csv has a value that is not a number"):
        pf.replot(d, "fig10")


def test_a_cached_run_of_another_version_is_computed_again(tmp_path, monkeypatch):
    spec = pf.RunSpec("v", 2, 1.0, 8.7, 20, 10)
    first = pf.run_point(spec, tmp_path)
    assert not first["cached"] and pf.run_point(spec, tmp_path)["cached"]
    monkeypatch.setattr(pf, "__version__", "0.0.0-other")
    assert not pf.run_point(spec, tmp_path)["cached"]


def test_cli_reproduce_refuses_bad_arguments_before_any_work(tmp_path, capsys):
    from aeroharvest.cli import main

    assert main(["reproduce", "fig8", "--panels", "0", "--out", str(tmp_path / "a")]) == 2
    assert "--panels must be an integer in [2, 1000], got 0" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # nothing made
    (tmp_path / "file").write_text("")
    assert main(["reproduce", "table3", "--out", str(tmp_path / "file")]) == 2
    full = tmp_path / "full"
    full.mkdir()
    (full / "fig11_summary.json").write_text(json.dumps({"quick": False}))
    assert main(["reproduce", "fig11", "--quick", "--out", str(full)]) == 2
    assert "holds the full runs' fig11_summary.json" in capsys.readouterr().err
    assert json.loads((full / "fig11_summary.json").read_text()) == {"quick": False}  # kept


def test_a_checkpoint_of_another_version_is_not_resumed(tmp_path, monkeypatch):
    """A run stopped under another version starts again, as a cached result of it does."""
    from aeroharvest.checkpoint import checkpoint_for, load_checkpoint

    spec = pf.RunSpec("ckv", 2, 1.0, 8.7, 40, 10)
    layout, h = pf._layout(spec)
    path = tmp_path / f"{spec.name}.nc"
    ck = checkpoint_for(path)
    import aeroharvest as ah

    ah.simulate(layout, spec.speed, 20, panels=spec.panels, delta=h.chord / spec.panels,
                q0=[list(r) for r in spec.q0], checkpoint=ck, checkpoint_every=10)
    ck_same = ck.read_bytes()
    import importlib

    sim = importlib.import_module("aeroharvest.simulate")
    resumed = []
    real_resume = sim.resume
    monkeypatch.setattr(sim, "resume", lambda *a, **k: resumed.append(a) or real_resume(*a, **k))
    assert load_checkpoint(ck).step == 20
    pf.run_point(spec, tmp_path)
    assert len(resumed) == 1  # this version's checkpoint: resumed
    path.unlink()
    ck.write_bytes(ck_same)
    monkeypatch.setattr(pf, "__version__", "0.0.0-other")
    rec = pf.run_point(spec, tmp_path)
    assert len(resumed) == 1 and rec["status"] == "completed" and not ck.exists()  # started again


def test_cli_reproduce_says_where_ctrl_c_stopped_it(tmp_path, capsys, monkeypatch):
    from aeroharvest import reproduce
    from aeroharvest.cli import main

    def interrupted(out):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "table3", interrupted)
    assert main(["reproduce", "all", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted in table3" in err and "runs/" not in err  # no run had started
    assert "done are in" not in err  # no mesh was done
    # fig8 stopped at its second spacing: the first is in fig8.csv, and the message says so; a CSV
    # left from an earlier command is not taken for this one's
    from interrupts import ctrl_c_at_call

    stopped = ctrl_c_at_call(reproduce.flutter_speed, 4)  # at the second spacing
    monkeypatch.setattr(reproduce, "flutter_speed", stopped)
    assert main(["reproduce", "fig8", "--panels", "6", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert f"interrupted in fig8 (the spacings done are in {tmp_path / 'fig8.partial.csv'}; " in err
    assert len((tmp_path / "fig8.partial.csv").read_text().splitlines()) == 2
    os.utime(tmp_path / "fig8.partial.csv", (1e9, 1e9))  # an earlier command's
    stopped.calls["n"] = 3  # the next call, the reference's, is the Ctrl-C: no spacing done
    assert main(["reproduce", "fig8", "--panels", "6", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted in fig8" in err and "done are in" not in err


@pytest.mark.parametrize("sigma, label", [(0.4, "growing"), (-0.4, "decaying")])
def test_summarise_labels_an_unsettled_run_by_the_sign_of_its_growth(sigma, label):
    # θ = 0.1 e^{σt} sin(2π 5 t): no steady limit cycle; the late growth rate is σ and names the run
    # (a review's mutant that swapped the two labels had passed)
    from test_analysis import synthetic_ds

    t = np.arange(0.0, 6.0, 1e-3)
    env = np.exp(sigma * t)[:, None]
    wave = np.sin(2 * np.pi * 5.0 * t[:, None] + np.array([0.0, np.pi]))
    rec = pf.summarise(synthetic_ds(t, 0.1 * env * wave, 50.0 * env * wave))
    assert rec["status"] == "completed" and not rec["steady"]
    assert rec["late_growth_rate"] == pytest.approx(sigma, rel=0.05)
    assert rec["classification"] == label
