"""Tests of aeroharvest.plotting on a small synthetic Dataset following the Result schema."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import xarray as xr
from aeroharvest import plotting as pl
from figures import kept_figures
from matplotlib.figure import Figure
from PIL import Image

TWO_PI = 2.0 * np.pi
B = 0.125


def synthetic_result(steps=2000, k=2, snapshots=(200, 1000, 1999), status="completed"):
    """A two-plate LCO at 5 Hz with a convecting wake: every schema variable, correct units."""
    dt = 1e-3
    t = np.arange(steps + 1) * dt
    w = TWO_PI * 5.0
    env = np.tanh(t / 0.5)[:, None]
    sign = np.array([1.0, -1.0, 0.5][:k])
    h = 0.01 * env * np.sin(w * t)[:, None] * sign
    theta = np.deg2rad(15.0) * env * np.sin(w * t + 1.0)[:, None] * sign
    V = 100.0 * env * np.sin(w * t + 0.3)[:, None] * sign
    dims = ("time", "harvester")
    u = lambda a, unit, name: (dims, a, {"units": unit, "long_name": name})
    positions = [[0.0, ((k - 1) / 2 - i) * B] for i in range(k)]
    case = {
        "layout": {"positions": positions, "harvesters": [{"b": B, "a": -0.5, "R": 100e3}] * k},
        "speed": 8.7,
        "panels": 30,
        "steps": steps,
        "dt": dt,
    }
    nv = max(snapshots) + 1
    wx = np.full((len(snapshots), nv * k), np.nan)
    wy = np.full_like(wx, np.nan)
    wg = np.full_like(wx, np.nan)
    wp = np.full(wx.shape, -1, dtype=np.int64)
    for j, s in enumerate(snapshots):
        age = np.arange(s + 1)[::-1] * dt  # shed at step s - age/dt
        for i in range(k):
            sl = slice(i * (s + 1), (i + 1) * (s + 1))
            wx[j, sl] = 0.19 + 8.7 * age
            wy[j, sl] = positions[i][1] + 0.01 * np.sin(w * (t[s] - age)) * sign[i]
            wg[j, sl] = 0.01 * np.cos(w * (t[s] - age))
            wp[j, sl] = i
    ds = xr.Dataset(
        {
            "h": u(h, "m", "plunge"),
            "theta": u(theta, "rad", "pitch"),
            "V": u(V, "V", "voltage"),
            "hdot": u(np.gradient(h, t, axis=0), "m/s", "plunge rate"),
            "thetadot": u(np.gradient(theta, t, axis=0), "rad/s", "pitch rate"),
            "power": u(V**2 / 100e3, "W", "power"),
            "wake_x": (("snapshot", "vortex"), wx, {"units": "m"}),
            "wake_y": (("snapshot", "vortex"), wy, {"units": "m"}),
            "wake_gamma": (("snapshot", "vortex"), wg, {"units": "m^2/s"}),
            "wake_plate": (("snapshot", "vortex"), wp),
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "harvester": np.arange(k),
            "snapshot_step": ("snapshot", np.asarray(snapshots)),
            "snapshot_time": ("snapshot", t[list(snapshots)], {"units": "s"}),
        },
        attrs={"case": json.dumps(case), "status": status, "steps_completed": steps, "aeroharvest_version": "0"},
    )
    return ds


def assert_labelled(fig: Figure, title_has: str | None = None):
    axes = [ax for ax in fig.get_axes() if ax.get_visible()]
    assert axes
    unit = re.compile(r"\(.+\)")
    for ax in axes:
        for lab in (ax.get_xlabel(), ax.get_ylabel()):
            # shared x axes label only the bottom panel
            if lab or not ax.get_shared_x_axes().get_siblings(ax)[1:]:
                assert unit.search(lab), f"axis label without units: {lab!r}"
    def suptitles(f):  # the figure's and its subfigures' own titles
        yield getattr(f, "_suptitle", None) and f._suptitle.get_text()
        for sub in getattr(f, "subfigs", []):
            yield from suptitles(sub)

    titles = [ax.get_title() for ax in axes] + list(suptitles(fig))
    text = " ".join(t for t in titles if t)
    assert text
    if title_has:
        assert title_has in text


@pytest.fixture(scope="module")
def ds():
    return synthetic_result()


def test_case_title_names_the_case(ds):
    title = pl.case_title(ds)
    assert "2 harvesters" in title and "d/b = 1" in title and "8.7 m/s" in title and "N = 30" in title
    ds2 = ds.copy()
    ds2.attrs["status"] = "plates 0 and 1 touch"
    ds2.attrs["steps_completed"] = 1500
    assert "stopped at step 1500" in pl.case_title(ds2)


def test_time_histories(ds, tmp_path):
    fig = pl.time_histories(ds, path=tmp_path / "th.png")
    assert len(fig.get_axes()) == 4
    ylabels = [ax.get_ylabel() for ax in fig.get_axes()]
    assert ylabels == ["plunge h (mm)", "pitch θ (deg)", "voltage V (V)", "power P = V²/R (mW)"]
    assert fig.get_axes()[-1].get_xlabel() == "time t (s)"
    assert_labelled(fig, "d/b = 1")
    # the plotted plunge is in mm: its peak is 10 mm
    line = fig.get_axes()[0].get_lines()[0]
    assert np.max(line.get_ydata()) == pytest.approx(10.0, rel=3e-3)
    assert (tmp_path / "th.png").stat().st_size > 1000


def test_phase_portrait_with_fitted_ellipse(ds, tmp_path):
    fig = pl.phase_portrait(ds, "theta", path=tmp_path / "pp.png")
    assert_labelled(fig)
    ax = fig.get_axes()[0]
    assert ax.get_xlabel() == "pitch θ (deg)"
    labels = [ln.get_label() for ln in ax.get_lines()]
    fitted = [lab for lab in labels if lab.startswith("fitted ellipse")]
    assert fitted, labels
    # the LCO amplitude in the legend is the known 15 deg
    assert float(fitted[0].split("amplitude ")[1].split()[0]) == pytest.approx(15.0, rel=1e-2)
    with pytest.raises(ValueError, match="var"):
        pl.phase_portrait(ds, "lift")


def test_plate_segments_follow_model_conventions(ds):
    # at step 0 the plates are at rest: LE at x_ref - b(1 + a) = -0.0625 m, TE 2b behind
    seg = pl.plate_segments(ds, 0)
    assert seg.shape == (2, 2, 2)
    assert seg[0, 0] == pytest.approx([-0.0625, 0.0625])
    assert seg[0, 1] == pytest.approx([0.1875, 0.0625])
    # nose-up pitch lifts the LE and lowers the TE; plunge (positive down) lowers both
    ds2 = ds.copy(deep=True)
    ds2["theta"][0, 0] = 0.1
    ds2["h"][0, 0] = 0.01
    seg = pl.plate_segments(ds2, 0)
    le, te = seg[0]
    assert le[1] == pytest.approx(0.0625 - 0.01 + 0.0625 * np.sin(0.1))
    assert te[1] == pytest.approx(0.0625 - 0.01 - 0.1875 * np.sin(0.1))
    assert np.hypot(*(te - le)) == pytest.approx(2 * B)


def test_wake_snapshot_and_summary(ds, tmp_path):
    fig = pl.wake_snapshot(ds, -1, path=tmp_path / "wake.png")
    assert_labelled(fig, "step 1999")
    # near field by default: one chord ahead of the foremost LE at that step to 20 chords behind it
    x0 = pl.plate_segments(ds, 1999)[:, 0, 0].min() - 2 * B
    assert -0.32 < x0 < -0.30
    assert fig.get_axes()[0].get_xlim() == pytest.approx((x0, x0 + 21 * 2 * B))
    fig = pl.wake_snapshot(ds, -1, extent_chords=None)
    ax = fig.get_axes()[0]
    cols = ax.collections
    n = sum(c.get_offsets().shape[0] for c in cols)
    assert n == 2 * 2000  # every non-padding vortex drawn once
    colours = {tuple(np.round(c.get_facecolor()[0], 3)) for c in cols if c.get_offsets().shape[0]}
    assert len(colours) == 2  # both signs present, two colours
    fig = pl.summary(ds, path=tmp_path / "summary.png")
    assert_labelled(fig)
    assert (tmp_path / "summary.png").stat().st_size > 1000
    # the case is named once, in the figure's title, not again over its wake panel
    wake_ax = next(a for a in fig.get_axes() if a.get_xlabel().startswith("x (m)"))
    assert pl.case_title(ds) not in wake_ax.get_title() and "step 1999" in wake_ax.get_title()
    assert pl.case_title(ds) in pl.wake_snapshot(ds, -1).get_axes()[0].get_title()
    with pytest.raises(ValueError, match="snapshot"):
        pl.wake_snapshot(ds, 5)


def test_animate_wake_gif(ds, tmp_path):
    out = pl.animate_wake(ds, tmp_path / "wake.gif", fps=5)
    assert out.exists()
    with Image.open(out) as im:
        assert im.n_frames == 3
    with pytest.warns(UserWarning, match="ffmpeg") if not pl.shutil.which("ffmpeg") else _nothing():
        out = pl.animate_wake(ds, tmp_path / "wake.mp4")
    assert out.exists() and out.stat().st_size > 1000
    with pytest.raises(ValueError, match="gif"):
        pl.animate_wake(ds, tmp_path / "wake.avi")


def test_animate_wake_shows_the_near_field_by_default(ds, tmp_path, monkeypatch):
    # a long run's whole wake left the plates a few pixels wide: frames show 20 chords, as the summary
    made = kept_figures(monkeypatch, pl, "_figure")
    pl.animate_wake(ds, tmp_path / "near.gif")
    seg = pl.plate_segments(ds, -1)
    c = float(np.max(np.hypot(*(seg[:, 1] - seg[:, 0]).T)))
    x0, x1 = made[-1].get_axes()[0].get_xlim()
    assert x1 - x0 == pytest.approx(21.0 * c, rel=1e-6) and "near field (20 chords)" in made[-1].get_axes()[0].get_title()
    pl.animate_wake(ds, tmp_path / "all.gif", extent_chords=None)
    _, wx, _, _, _ = pl.an._snapshot(ds, -1)
    assert made[-1].get_axes()[0].get_xlim()[1] >= wx.max()
    for bad in (0, True, float("inf")):
        with pytest.raises(ValueError, match=r"extent_chords must be a finite number in \(0, inf\)"):
            pl.animate_wake(ds, tmp_path / "bad.gif", extent_chords=bad)
    pl.animate_wake(ds, tmp_path / "np.gif", extent_chords=np.int64(20))


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def test_spectrum_plot_marks_sidebands(tmp_path):
    t = np.arange(0.0, 10.0, 1e-3)
    x = np.sin(TWO_PI * 4.0 * t) + 0.2 * np.sin(TWO_PI * 8.0 * t) + 0.1 * np.sin(TWO_PI * 6.0 * t)
    fig = pl.spectrum_plot(x, t, units="deg", title="test signal", path=tmp_path / "s.png")
    assert_labelled(fig)
    texts = [tx.get_text() for tx in fig.get_axes()[0].texts]
    assert any(tx.startswith("f₀ = 4.000") for tx in texts)
    assert "1.5 f₀" in texts and "2 f₀" in texts


def test_spectrum_plot_from_dataset(ds):
    fig = pl.spectrum_plot(ds, var="theta")
    assert_labelled(fig, "d/b = 1")
    assert fig.get_axes()[0].get_ylabel() == "amplitude of pitch θ (deg)"


def test_figures_take_a_result_and_refuse_bad_indices(ds):
    from aeroharvest.results import Result

    res = Result(ds)
    for f in (pl.time_histories, pl.phase_portrait, pl.spectrum_plot, pl.summary):
        assert_labelled(f(res), "d/b = 1")
    with pytest.raises(ValueError, match=r"^harvester must be an integer in \[0, 1\], got 5"):
        pl.spectrum_plot(ds, harvester=5)
    with pytest.raises(ValueError, match=r"^harvesters\[0\] must be an integer in \[0, 1\], got 7"):
        pl.phase_portrait(ds, harvesters=[7])
    with pytest.raises(ValueError, match="variable must be one of"):
        pl.spectrum_plot(ds, var="bound_circulation")


def test_flutter_curve_and_bifurcation(tmp_path):
    db = np.arange(1, 11)
    fig = pl.flutter_curve(db, 9.4 - 1.6 / db, reference=9.451, paper={1: 7.78, 2: 9.00},
                           path=tmp_path / "fc.png")
    assert_labelled(fig, "Flutter")
    labels = [ln.get_label() for ln in fig.get_axes()[0].get_lines()]
    assert any("paper" in lab for lab in labels) and any("single harvester" in lab for lab in labels)
    u = np.linspace(7.8, 9.6, 10)
    amp = np.column_stack([20 * np.sqrt(u - 7.78), 20 * np.sqrt(u - 7.78)])
    fig = pl.bifurcation(u, amp, hopf=7.78, max_power=(8.7, 63.0),
                         paper={"hopf": 7.78, "max": (8.7, 63.049), "unit": " mW"}, ylabel="mean power per harvester (mW)",
                         title="Fig. 12(b): d/b = 1", path=tmp_path / "bif.png")
    assert_labelled(fig, "d/b = 1")
    labels = [ln.get_label() for ln in fig.get_axes()[0].get_lines()]
    assert any("Hopf, 7.78" in lab for lab in labels)
    assert any("paper maximum, 63.049 mW at 8.7 m/s" in lab for lab in labels)
    assert any("maximum mean power, 63 mW at 8.7 m/s" in lab for lab in labels)  # the value with its unit
    with pytest.raises(ValueError, match="one row per speed"):
        pl.bifurcation(u, amp[:-1], ylabel="pitch LCO amplitude (deg)")
    with pytest.raises(TypeError, match="ylabel"):  # SI amplitudes must not be drawn under a deg label
        pl.bifurcation(u, amp)


def test_every_harvester_of_a_large_array_has_its_own_line():
    # 12 harvesters: the colour cycle has 10 entries, so colour and dash pattern together must differ
    import matplotlib.colors as mc

    t = np.arange(50) * 1e-3
    k = 12
    ds = xr.Dataset({v: (("time", "harvester"), np.outer(np.sin(40 * t), np.arange(1, k + 1)), {"units": u})
                     for v, u in (("h", "m"), ("theta", "rad"), ("V", "V"), ("power", "W"))},
                    coords={"time": t, "harvester": np.arange(k)}, attrs={"case": "{}", "status": "completed"})
    fig = pl.time_histories(ds, variables=("h",))
    lines = [ln for ln in fig.get_axes()[0].get_lines() if ln.get_label().startswith("harvester")]
    looks = {(mc.to_hex(ln.get_color()), str(ln.get_linestyle())) for ln in lines}
    assert len(lines) == k and len(looks) == k


def test_plot_result_from_a_saved_file(ds, tmp_path):
    pytest.importorskip("aeroharvest.results")
    from aeroharvest.results import FORMAT_MARK, VARIABLES, Result

    d = ds.copy()
    d.attrs["format"] = FORMAT_MARK
    for name in ("lift", "moment", "bound_circulation", "wake_circulation"):
        d[name] = d["h"] * 0.0
        d[name].attrs["units"] = VARIABLES[name][0]  # not h's m: Result.load checks the units
    d["iterations"] = ("time", np.zeros(d.sizes["time"], dtype=np.int32))
    path = Result(d).save(tmp_path / "run.nc")
    written = pl.plot_result(path, animate=True)
    names = sorted(p.name for p in written)
    assert names[:3] == ["run_phase.png", "run_spectrum.png", "run_summary.png"]
    assert names[3].startswith("run_wake.")
    assert all(p.exists() and p.stat().st_size > 1000 for p in written)


def test_figures_of_a_real_short_run(tmp_path):
    """A real coupled run (2 plates, N = 10, 240 steps): the figures are built from its Dataset."""
    ah = pytest.importorskip("aeroharvest")
    if not hasattr(ah, "simulate"):
        pytest.skip("simulator not available")
    h = ah.Harvester.erturk2010()
    res = ah.simulate(ah.vertical(h, n=2, spacing=h.b), speed=8.7, steps=240, panels=10,
                      q0=[[0.02, 0, 0], [-0.02, 0, 0]], snapshots=[120, 240])
    with pytest.warns(UserWarning, match="only 2 frame.*kept 2 wake snapshot"):  # the run kept 2 snapshots
        written = pl.plot_result(res, out=tmp_path, animate=True)
    assert len(written) == 4
    seg = pl.plate_segments(res.ds, 240)
    # plates keep their chord at any pose
    assert np.hypot(*(seg[:, 1] - seg[:, 0]).T) == pytest.approx([2 * B, 2 * B])


def test_summary_without_wake_and_truncated_run(ds):
    d = ds.drop_vars(["wake_x", "wake_y", "wake_gamma", "wake_plate", "snapshot_step", "snapshot_time"])
    fig = pl.summary(d)
    assert_labelled(fig)
    with pytest.raises(ValueError, match="no wake snapshot"):
        pl.animate_wake(d, "x.gif")
    # a run stopped by a fault keeps its full-length arrays, NaN after the last completed step: only
    # the completed steps are drawn, and the title says so
    assert ds.sizes["time"] > 1201
    d = ds.copy(deep=True)
    for var in ("h", "theta", "V", "power"):
        d[var][1201:] = np.nan
    # a new attrs dict: copy shares the fixture's, which later tests use whole
    d.attrs = {**d.attrs, "status": "plates 0 and 1 touch at step 1200", "steps_completed": 1200}
    fig = pl.time_histories(d)
    assert "stopped at step 1200" in fig._suptitle.get_text()  # above the harvesters' legend
    for ax in fig.get_axes():
        for line in ax.get_lines():
            assert line.get_xdata().size == 1201
            assert np.isfinite(line.get_ydata()).all()
    assert fig.get_axes()[0].get_lines()[0].get_xdata()[-1] == pytest.approx(float(ds["time"][1200]))


def test_summary_shades_and_names_the_mean_power_window():
    from aeroharvest.analysis import mean_power

    ds = synthetic_result()
    fig = pl.summary(ds)
    ax = fig.get_axes()[0]
    mp = mean_power(ds)
    w = mp.window
    assert not mp.detected  # 2 s of a 0.5 s tanh rise: the last quarter, and the legend says so
    name = f"mean-power window {w[0]:.2f}–{w[1]:.2f} s, last quarter (not steady)"  # which window, its bounds
    spans = [p for p in ax.patches if p.get_label() == name]
    assert len(spans) == 1
    span = spans[0]  # a Rectangle (matplotlib >= 3.9) or a Polygon, in data x and axes y
    x = [span.get_x(), span.get_x() + span.get_width()] if hasattr(span, "get_width") else np.asarray(span.get_xy())[:, 0]
    np.testing.assert_allclose([min(x), max(x)], w)
    # the window's long name above the second column, the harvesters above the first
    assert [t.get_text() for t in fig.get_axes()[1].get_legend().get_texts()] == [name]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["harvester 0", "harvester 1"]


def test_sweep_figure_draws_each_output_against_the_swept_speed(tmp_path):
    import json as _json

    speeds, spacings = [8.0, 9.0, 10.0], [1.0, 2.0]
    pts = [(u, d) for u in speeds for d in spacings]
    power = np.array([[1e-3 * u * d, 2e-3 * u * d] for u, d in pts])  # W, per harvester
    power[5] = np.nan  # (10, 2): a run that stopped
    index = xr.Dataset(
        {"mean_power": (("point", "harvester"), power, {"units": "W", "long_name": "mean power"}),
         "window_start": ("point", np.zeros(6), {"units": "s"}),
         "status": ("point", np.array(["completed"] * 5 + ["stopped"], dtype=object))},
        coords={"point": np.arange(6), "harvester": [0, 1],
                "flow.speed": ("point", [u for u, _ in pts], {"units": "m/s", "long_name": "swept flow.speed"}),
                "layout.spacing_b": ("point", [d for _, d in pts], {"units": "1", "long_name": "swept d/b"})},
        attrs={"swept": _json.dumps(["flow.speed", "layout.spacing_b"]), "completed": 5, "stopped": 1})
    fig = pl.sweep_figure(index, path=tmp_path / "s.png")
    (ax,) = fig.get_axes()  # one numeric output (window_start is bookkeeping)
    assert ax.get_xlabel() == "swept flow.speed (m/s)" and ax.get_ylabel() == "mean power (mW)"
    lines = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    assert len(lines) == 5  # 2 spacings × 2 harvesters, and the marked stopped point
    y = lines["layout.spacing_b = 2, harvester 1"].get_ydata()
    np.testing.assert_allclose(y[:2], [2 * 8.0 * 2, 2 * 9.0 * 2])  # in mW
    assert np.isnan(y[2])  # the stopped point is a gap
    assert "1 stopped (gaps, marked in the grey band)" in fig._suptitle.get_text()
    # the stopped point's mark sits in a band below every value, with no tick there: on the values'
    # scale (34 mW, say) it had read as a value
    lo = min(np.nanmin(ln.get_ydata()) for ln in lines.values() if not ln.get_label().startswith("stopped"))
    fig.canvas.draw()
    band = [p for p in ax.patches if p.get_facecolor()[:3] == pytest.approx((0.93, 0.93, 0.93))]
    assert len(band) == 1
    top = band[0].get_extents().transformed(ax.transData.inverted()).y1  # any patch type (mpl 3.8: a Polygon)
    assert ax.get_ylim()[0] < top <= lo * (1 + 1e-9)
    assert all(t >= top for t in ax.get_yticks())
    mark = lines["stopped (layout.spacing_b = 2)"]  # which line the gap is in
    y_mark = ax.transData.inverted().transform(mark.get_transform().transform((mark.get_xdata()[0], 0.05)))[1]
    assert y_mark < top
    with pytest.raises(ValueError, match="numeric swept parameter"):
        pl.sweep_figure(index.assign_coords({"flow.speed": ("point", ["a"] * 6)})
                        .assign_attrs(swept=_json.dumps(["flow.speed"])))


# ------------------------------------------------------------------------------------------------
# walkthrough findings: say what a figure leaves out, and label each run and sweep fully


def _wake_axes(fig):
    return next(ax for ax in fig.get_axes() if ax.get_xlabel() == "x (m), downstream")


def test_wake_panel_says_how_far_the_wake_extends_beyond_the_view(ds):
    # the synthetic wake reaches 0.19 + 8.7 × 1.999 s = 17.6 m; the near field shows ~5 m of it
    fig = pl.wake_snapshot(ds, -1)
    title = fig.get_axes()[0].get_title()
    x1 = fig.get_axes()[0].get_xlim()[1]
    assert f"x ≤ {x1:.3g} m" in title and "the wake extends to x = 17.6 m" in title, title
    assert "vortices beyond the view" in title
    assert "near field" not in pl.wake_snapshot(ds, -1, extent_chords=None).get_axes()[0].get_title()
    assert "the wake extends to x = 17.6 m" in _wake_axes(pl.summary(ds)).get_title()
    # a wake inside the view needs no note
    assert "extends" not in pl.wake_snapshot(ds, 0).get_axes()[0].get_title()


def _stopped(ds, step, snapshots):
    """``ds`` stopped at ``step``: NaN after it, the given snapshots (steps) kept."""
    d = ds.isel(snapshot=[list(ds.snapshot_step.values).index(s) for s in snapshots if s in ds.snapshot_step.values])
    for var in ("h", "theta", "V", "power"):
        d[var] = d[var].where(d["time"] <= float(ds["time"][step]))
    d.attrs = {**ds.attrs, "status": f"harvesters 0 and 1 touch at step {step}", "steps_completed": step}
    return d


def test_summary_of_a_stopped_run_shows_its_last_snapshot_and_where_it_stopped():
    ds = synthetic_result(snapshots=(200, 1000, 1200, 1201))
    # a stop snapshot at the last completed step: drawn, and said to be where the run stopped
    d = _stopped(ds, 1200, (200, 1000, 1200))
    title = _wake_axes(pl.summary(d)).get_title()
    assert "wake at step 1200, t = 1.200 s (the last snapshot; the run stopped at step 1200, t = 1.200 s)" in title
    # an older snapshot is the last one: its step and where the run stopped, later
    d = _stopped(ds, 1200, (200, 1000))
    title = _wake_axes(pl.summary(d)).get_title()
    assert "wake at step 1000, t = 1.000 s (the last snapshot; the run stopped at step 1200" in title
    # a snapshot stored at the step that failed (after the last completed one): the plates are drawn
    # where the run stopped, not refused
    d = _stopped(ds, 1200, (200, 1201))
    title = _wake_axes(pl.summary(d)).get_title()
    assert "wake at step 1201" in title and "the run stopped at step 1200" in title
    # no snapshot at all: the plates at their last pose, and why there is no wake
    d = _stopped(ds, 1200, ()).drop_vars(["wake_x", "wake_y", "wake_gamma", "wake_plate", "snapshot_step",
                                           "snapshot_time"])
    case = json.loads(d.attrs["case"])
    d.attrs["case"] = json.dumps({**case, "snapshots": [1500]})
    ax = _wake_axes(pl.summary(d))
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "the run stopped at step 1200 (t = 1.200 s), before its first requested snapshot (step 1500)" in \
        texts.replace("\n", " ")
    assert len(ax.get_lines()) == 2  # the two plates


def _layout_ds(positions):
    d = synthetic_result(steps=200, k=3, snapshots=(200,))
    case = json.loads(d.attrs["case"])
    case["layout"]["positions"] = positions
    return d.assign_attrs(case=json.dumps(case))


def test_case_title_names_the_gap_of_a_tandem_and_the_stagger_of_a_staggered_layout():
    # tandem, gap 2b from each trailing edge to the next leading edge (b = 0.125 m, chord 0.25 m)
    assert "tandem, gap/b = 2," in pl.case_title(_layout_ds([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]))
    # staggered: d/b = 2 between rows, each 3b downstream of the one below
    title = pl.case_title(_layout_ds([[0.0, -0.25], [0.375, 0.0], [0.75, 0.25]]))
    assert "staggered, d/b = 2, stagger/b = 3," in title
    # uneven spacings: the kind alone
    assert "tandem, U∞" in pl.case_title(_layout_ds([[0.0, 0.0], [0.5, 0.0], [1.2, 0.0]]))
    assert "staggered, U∞" in pl.case_title(_layout_ds([[0.0, -0.25], [0.375, 0.0], [0.5, 0.3]]))


def test_phase_portrait_fits_no_ellipse_to_less_than_one_cycle():
    # stopped at 0.12 s: its last quarter (0.09-0.12 s) holds a sixth of a 5 Hz cycle
    d = _stopped(synthetic_result(), 120, ())
    fig = pl.phase_portrait(d, "theta")
    labels = [ln.get_label() for ax in fig.get_axes() for ln in ax.get_lines()]
    assert not [lab for lab in labels if lab.startswith("fitted ellipse")], labels
    assert labels.count("no ellipse: less than one cycle in the window") == 2


def test_every_figure_of_a_run_uses_the_mean_power_window_and_names_it():
    from aeroharvest.analysis import mean_power, steady_window

    ds = synthetic_result(steps=6000)
    ds["h"] = ds["h"] * np.tanh(ds["time"] / 1.0)  # plunge settles later than pitch
    ds["hdot"] = ds["h"].differentiate("time")
    mp = mean_power(ds)
    w = mp.window  # the steady window of θ
    assert mp.detected and steady_window(ds, "h")[0][0] > w[0] + 0.5  # h alone would give another window
    bounds = f"{w[0]:.2f}–{w[1]:.2f} s"
    for ax in pl.phase_portrait(ds, "h").get_axes():
        assert ax.get_title().endswith(f"steady window of θ\n{bounds}")
    title = pl.spectrum_plot(ds, var="h").get_axes()[0].get_title()
    assert title.endswith(f"harvester 0, steady window of θ {bounds}")
    labels = [p.get_label() for p in pl.summary(ds).get_axes()[0].patches]
    assert f"mean-power window {bounds}, steady limit cycle" in labels


def _sweep_index(x_key, xs, values, status=None, units="1", run_status=None, per_harvester=True, **attrs):
    """A sweep index over one key: ``values`` (points, harvesters) in W."""
    values = np.asarray(values, dtype=float)
    n = len(xs)
    status = status or ["completed"] * n
    data = {"status": ("point", np.array(status, dtype=object)),
            "run_status": ("point", np.array(run_status or ["completed"] * n, dtype=object)),
            "error": ("point", np.array([""] * n, dtype=object))}
    data["mean_power"] = ((("point", "harvester"), values, {"units": "W", "long_name": "mean power"})
                          if per_harvester else (("point",), values, {"units": "W", "long_name": "mean power"}))
    counts = {s: sum(st == s for st in status) for s in ("completed", "stopped", "failed", "pending")}
    coords = {"point": np.arange(n), x_key: ("point", np.asarray(xs), {"units": units, "long_name": f"swept {x_key}"})}
    if per_harvester:
        coords["harvester"] = np.arange(values.shape[1])
    return xr.Dataset(data, coords=coords, attrs={"swept": json.dumps([x_key]), "points": n, **counts, **attrs})


def test_sweep_figure_gives_each_harvester_its_own_look():
    import matplotlib.colors as mc

    index = _sweep_index("layout.n", [4, 5], np.ones((2, 5)) * np.arange(1, 6))
    ax = pl.sweep_figure(index).get_axes()[0]
    lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("harvester")]
    assert len(lines) == 5
    looks = [(mc.to_hex(ln.get_color()), str(ln.get_linestyle()), ln.get_marker()) for ln in lines]
    assert len({c for c, _, _ in looks}) == 5  # one colour each (one line per harvester)
    assert len(set(looks)) == 5 and looks[3][1:] != looks[0][1:]  # harvester 3 no longer draws like 0
    # with another swept parameter the colour is its value's: pattern and marker still tell harvesters apart
    two = xr.Dataset(
        {"mean_power": (("point", "harvester"), np.ones((4, 5)), {"units": "W", "long_name": "mean power"}),
         "status": ("point", np.array(["completed"] * 4, dtype=object))},
        coords={"point": np.arange(4), "harvester": np.arange(5),
                "flow.speed": ("point", [8.0, 8.0, 9.0, 9.0], {"units": "m/s"}),
                "harvester.R": ("point", [1e4, 1e5, 1e4, 1e5], {"units": "ohm"})},
        attrs={"swept": json.dumps(["flow.speed", "harvester.R"]), "completed": 4})
    ax = pl.sweep_figure(two).get_axes()[0]
    looks = {(str(ln.get_linestyle()), ln.get_marker()) for ln in ax.get_lines() if "harvester" in ln.get_label()}
    assert len(looks) == 5


def test_sweep_figure_marks_stopped_points_and_spans_every_swept_value():
    # /tmp/walkA/dsweep: three spacings stopped (plates touched), one completed
    xs = [0.3, 0.6, 1.0, 4.0]
    power = np.array([[np.nan, np.nan]] * 3 + [[0.042, 0.042]])
    why = ["harvesters 0 and 1 touch at step 20 (t = 0.05 s): gap 0.005 m < 0.006 m"] * 3 + ["completed"]
    index = _sweep_index("layout.spacing_b", xs, power, status=["stopped"] * 3 + ["completed"], run_status=why)
    ax = pl.sweep_figure(index).get_axes()[0]
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
    assert sorted(float(m.get_xdata()[0]) for m in marks) == xs[:3]
    assert "stopped: harvesters 0 and 1 touch" in [t.get_text() for t in ax.get_legend().get_texts()]
    lo, hi = ax.get_xlim()
    assert lo < 0.3 and hi > 4.0  # every swept value in view, not only the one with a value


def test_sweep_figure_draws_transient_points_hollow_and_keeps_axis_labels_short():
    # points whose run found no steady limit cycle (steady_detected = 0) are a transient's numbers:
    # hollow markers, said once in the legend; a long long_name keeps its explanation out of the axis
    index = _sweep_index("flow.speed", [8.0, 9.0, 10.0], np.array([[0.01, 0.01], [0.02, 0.02], [0.03, 0.03]]))
    index["steady_detected"] = ("point", np.array([0, 1, -1], dtype=np.int8))
    index["mean_power"].attrs["long_name"] = ("mean harvested power (whole power cycles of the window; the plain "
                                              "mean of its samples where it holds less than one)")
    ax = pl.sweep_figure(index).get_axes()[0]
    hollow = [ln for ln in ax.get_lines() if ln.get_markerfacecolor() == "white"]
    assert len(hollow) == 2 and all(ln.get_xdata().tolist() == [8.0] for ln in hollow)  # per harvester, x = 8 only
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts.count("hollow: no steady state (a transient)") == 1
    assert ax.get_ylabel() == "mean harvested power (mW)"
    # a fixed averaging window is never "detected": that says nothing of the runs, so nothing is hollow
    index.attrs["window"] = "the last 1 s"
    ax = pl.sweep_figure(index).get_axes()[0]
    assert not [ln for ln in ax.get_lines() if ln.get_markerfacecolor() == "white"]


def test_sweep_figure_uses_a_log_axis_over_more_than_a_decade():
    r = _sweep_index("harvester.R", [2e4, 5e4, 1e5, 3e5], np.ones((4, 2)), units="ohm")
    ax = pl.sweep_figure(r).get_axes()[0]
    assert ax.get_xscale() == "log"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["20000", "50000", "100000", "300000"]
    n = _sweep_index("layout.n", [1, 2, 3, 4], np.ones((4, 2)))
    assert pl.sweep_figure(n).get_axes()[0].get_xscale() == "linear"
    neg = _sweep_index("initial.theta", [-1.0, 0.01, 1.0], np.ones((3, 2)))  # not all positive
    assert pl.sweep_figure(neg).get_axes()[0].get_xscale() == "linear"


def test_sweep_figure_title_names_the_case_and_the_speed():
    index = _sweep_index("harvester.R", [2e4, 5e4], np.ones((2, 2)), units="ohm")
    case = {"name": "R-sweep d/b=1", "flow": {"speed": 8.0},
            "layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0}}
    title = pl.sweep_figure(index, case=case)._suptitle.get_text()
    assert title.startswith("R-sweep d/b=1: 2 harvesters, vertical, d/b = 1, U∞ = 8 m/s\n2 points: 2 completed"), title
    # a Sweep (or a Case) gives the same, and the kind; a flutter sweep searches for the speed: none named
    from types import SimpleNamespace

    sweep = SimpleNamespace(kind="flutter", base=SimpleNamespace(data=case))
    title = pl.sweep_figure(index, case=sweep)._suptitle.get_text()
    assert title.startswith("R-sweep d/b=1 (flutter, linear method): 2 harvesters, vertical, d/b = 1\n"), title
    # without a case, what the index says
    title = pl.sweep_figure(index.assign_attrs(case_name="from the index", speed=9.0))._suptitle.get_text()
    assert title.startswith("from the index: U∞ = 9 m/s\n"), title
    # a swept speed is the x axis, not a title
    u = _sweep_index("flow.speed", [8.0, 9.0], np.ones((2, 2)), units="m/s")
    assert "U∞" not in pl.sweep_figure(u, case=case)._suptitle.get_text()
    with pytest.raises(TypeError, match="case must be"):
        pl.sweep_figure(index, case=3)


def test_sweep_figure_without_any_value_says_why_on_the_swept_axis():
    # /tmp/walkA/tandem.sweep: one flutter point, gap_b = 2, no flutter found
    why = "no flutter: no bracket within max_runs = 5 runs: every run was growing (7.31, 7.65 m/s)"
    index = _sweep_index("layout.gap_b", [2.0], [np.nan], run_status=[why], per_harvester=False)
    fig = pl.sweep_figure(index, path=None)
    (ax,) = fig.get_axes()  # one panel, not one empty panel per output
    lo, hi = ax.get_xlim()
    assert lo < 2.0 < hi and hi - lo >= 0.5  # around the swept value, not -0.04..0.04
    text = " ".join(t.get_text() for t in ax.texts).replace("\n", " ")
    assert "no point has a value of mean_power" in text and "1 point: no flutter: no bracket" in text
    assert "no flutter" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_plot_result_refuses_a_non_boolean_animate(ds, tmp_path):
    with pytest.raises(TypeError, match="^animate must be True or False, got 'no'"):
        pl.plot_result(ds, out=tmp_path, animate="no")


# ------------------------------------------------------------------------------------------------
# walkthrough findings: sweep panels read as their values; spectra label only resolved peaks


def test_sweep_figure_shows_a_nearly_flat_output_at_its_magnitude():
    # 88.8868 and 88.8869 mW: not "0.0068 … 0.0080" under a small "+8.886e1", nor round-off filling the axis
    power = np.array([[0.0888868] * 2, [0.0888869] * 2, [0.0888868] * 2])  # W
    fig = pl.sweep_figure(_sweep_index("flow.speed", [8.0, 9.0, 10.0], power, units="m/s"))
    fig.canvas.draw()
    ax = fig.get_axes()[0]
    assert ax.yaxis.get_offset_text().get_text() == ""
    labels = [float(t.get_text().replace("−", "-")) for t in ax.get_yticklabels() if t.get_text()]
    lo, hi = ax.get_ylim()
    assert labels and all(88.0 < v < 90.0 for v in labels), labels
    assert hi - lo == pytest.approx(1e-3 * 88.8869, rel=1e-3) and (lo + hi) / 2 == pytest.approx(88.88685)
    # nor on a swept axis with too many values to label each (its values nearly equal, as here)
    xs = 1000.0 + 1e-3 * np.arange(12)
    fig = pl.sweep_figure(_sweep_index("harvester.C", xs, np.outer(np.arange(1, 13), [1e-3, 2e-3])))
    fig.canvas.draw()
    ax = fig.get_axes()[0]
    assert ax.xaxis.get_offset_text().get_text() == ""
    assert all(999.0 < float(t.get_text().replace("−", "-")) < 1001.0 for t in ax.get_xticklabels() if t.get_text())
    # a panel that varies keeps matplotlib's own limits
    ax = pl.sweep_figure(_sweep_index("flow.speed", [8.0, 9.0], [[0.01, 0.01], [0.02, 0.02]])).get_axes()[0]
    assert ax.get_ylim()[1] - ax.get_ylim()[0] > 10.0


def test_sweep_figure_legend_writes_each_parameter_in_one_format_with_its_units():
    r, db = [5e3, 1e5, 1e6], [1.0, 2.5]
    pts = [(u, R, d) for u in (8.0, 9.0) for R in r for d in db]
    index = xr.Dataset(
        {"mean_power": (("point",), np.ones(len(pts)), {"units": "W", "long_name": "mean power"}),
         "status": ("point", np.array(["completed"] * len(pts), dtype=object))},
        coords={"point": np.arange(len(pts)),
                "flow.speed": ("point", [p[0] for p in pts], {"units": "m/s"}),
                "harvester.R": ("point", [p[1] for p in pts], {"units": "ohm"}),
                "layout.spacing_b": ("point", [p[2] for p in pts], {"units": "1"})},
        attrs={"swept": json.dumps(["flow.speed", "harvester.R", "layout.spacing_b"]), "completed": len(pts)})
    ax = pl.sweep_figure(index).get_axes()[0]
    labels = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    # not "harvester.R = 5000" beside "harvester.R = 1e+06"; d/b is dimensionless: no unit
    assert labels == [f"harvester.R = {R} Ω, layout.spacing_b = {d}"
                      for R in ("5e+03", "1e+05", "1e+06") for d in ("1", "2.5")], labels
    # values that four digits would write alike get the digits that tell them apart
    text = pl._value_text(xr.DataArray(np.array([123456.0, 123457.0, 1e6]), attrs={"units": "ohm"}))
    assert [text(v) for v in (123456.0, 123457.0, 1e6)] == ["1.23456e+05 Ω", "1.23457e+05 Ω", "1e+06 Ω"]
    assert [pl._value_text(xr.DataArray(np.array([1.00001, 1.00002])))(v) for v in (1.00001, 1.00002)] == \
        ["1.00001", "1.00002"]


def test_sweep_figure_without_a_case_titles_it_from_the_stored_base_case():
    from types import SimpleNamespace

    from aeroharvest.case import Case

    case = Case.from_dict({"name": "R-sweep", "flow": {"speed": 9.0},
                           "layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0}})
    index = _sweep_index("harvester.R", [2e4, 5e4], np.ones((2, 2)), units="ohm",
                         base_case=json.dumps(case.to_dict()), sweep_kind="simulate")
    title = pl.sweep_figure(index)._suptitle.get_text()
    # the Case's numerics (its defaults: N = 30, 13,700 steps) say which runs these are
    assert title.startswith("R-sweep (simulate): 2 harvesters, vertical, d/b = 1, U∞ = 9 m/s, N = 30, 13700 steps\n"), \
        title
    # the title the CLI draws, from the Sweep it passes
    cli = pl.sweep_figure(index, case=SimpleNamespace(kind="simulate", base=case))._suptitle.get_text()
    assert title == cli
    # an index without a (readable) base case: as before
    for attrs in ({"sweep_kind": "simulate"}, {"base_case": "not json"}):
        bare = _sweep_index("harvester.R", [2e4, 5e4], np.ones((2, 2)), units="ohm", **attrs)
        assert pl.sweep_figure(bare)._suptitle.get_text().startswith("sweep")


def _spectrum_labels(x, t):
    return [tx.get_text() for tx in pl.spectrum_plot(x, t).get_axes()[0].texts]


def test_spectrum_plot_labels_no_sidelobe_of_a_short_window_as_a_sideband():
    # 0.72 s of a 4.9 Hz sine (resolution 1/0.72 s = 1.39 Hz): with a little noise the taper's first
    # sidelobe, 2.4 bins (3.3 Hz) above f₀, reached the 3 % threshold and was labelled "1.67 f₀"
    t = np.arange(0.0, 0.72, 1e-3)
    for seed in range(40):
        rng = np.random.default_rng(seed)
        texts = _spectrum_labels(np.sin(TWO_PI * 4.9 * t + 1.0) + 0.05 * rng.standard_normal(t.size), t)
        assert len(texts) == 1 and float(texts[0].split()[2]) == pytest.approx(4.9, abs=0.02), (seed, texts)
    # a genuine second tone, well separated over a long window (10 s: 0.1 Hz bins), is still labelled
    t = np.arange(0.0, 10.0, 1e-3)
    noise = 0.05 * np.random.default_rng(0).standard_normal(t.size)
    x = np.sin(TWO_PI * 5.0 * t) + 0.1 * np.sin(TWO_PI * 6.5 * t) + noise
    assert _spectrum_labels(x, t) == ["f₀ = 5.000 Hz", "1.3 f₀"]
    # but not one 2.5 bins from a stronger labelled peak: it cannot be told from that peak's sidelobe
    x = x + 0.05 * np.sin(TWO_PI * 6.75 * t)
    assert _spectrum_labels(x, t) == ["f₀ = 5.000 Hz", "1.3 f₀"]


def test_a_plate_whose_wake_is_round_off_is_drawn_grey(ds):
    # Fig. 14's middle plate at rest sheds |Γ| ~ 1e-10 of its neighbours': its round-off's sign had been
    # drawn red and blue, as strong-looking as a real wake
    d = ds.copy(deep=True)
    one = d["wake_plate"].values == 1
    d["wake_gamma"].values[one] *= 1e-12
    ax = pl.wake_snapshot(d, -1, extent_chords=None).get_axes()[0]
    grey = [c for c in ax.collections if tuple(np.round(c.get_facecolor()[0], 3)) == (0.7, 0.7, 0.7, 1.0)]
    assert len(grey) == 1 and grey[0].get_offsets().shape[0] == int((one[-1] & np.isfinite(d["wake_x"].values[-1])).sum())
    assert any("below 1e-06 of the largest" in t.get_text() for t in ax.get_legend().get_texts())
    # a real wake, whose Γ passes through zero, keeps its colours and its legend
    ax = pl.wake_snapshot(ds, -1, extent_chords=None).get_axes()[0]
    assert len(ax.get_legend().get_texts()) == 3


def test_a_sweep_output_equal_at_every_point_is_said_in_the_title_not_drawn():
    # a flat line on an axis magnified to 1e-3 of its value (ticks 0.9996 ... 1.0004) says nothing
    import json as _json

    index = xr.Dataset(
        {"flutter_speed": ("point", [7.5, 8.7, 9.2], {"units": "m/s", "long_name": "flutter speed"}),
         "plunge_amplitude": (("point", "harvester"), np.ones((3, 2)), {"units": "1", "long_name": "|h| relative"}),
         "status": ("point", np.array(["completed"] * 3, dtype=object))},
        coords={"point": np.arange(3), "harvester": [0, 1],
                "layout.spacing_b": ("point", [1.0, 2.0, 3.0], {"units": "1", "long_name": "swept d/b"})},
        attrs={"swept": _json.dumps(["layout.spacing_b"]), "completed": 3})
    fig = pl.sweep_figure(index)
    (ax,) = fig.get_axes()
    assert ax.get_ylabel() == "flutter speed (m/s)"
    assert "the same at every point: |h| relative = 1" in fig._suptitle.get_text()
    varied = index.assign(plunge_amplitude=(("point", "harvester"), [[1, 1], [1, 0.5], [1, 0.7]],
                                            index.plunge_amplitude.attrs))
    assert len(pl.sweep_figure(varied).get_axes()) == 2


def test_the_band_of_marks_stays_a_strip_with_many_combinations():
    # the band's height had grown with the index of the marked combination: at the 17th of 20 the
    # y-axis was inverted and no value showed
    import json as _json

    pts = [(x, c) for x in (1.0, 2.0, 3.0) for c in range(20)]
    y = np.array([[10.0 + x + c] for x, c in pts])
    status = ["completed"] * len(pts)
    k = pts.index((2.0, 17))
    y[k], status[k] = np.nan, "stopped"
    index = xr.Dataset(
        {"mean_power": (("point", "harvester"), 1e-3 * y, {"units": "W", "long_name": "mean power"}),
         "status": ("point", np.array(status, dtype=object))},
        coords={"point": np.arange(len(pts)), "harvester": [0],
                "layout.spacing_b": ("point", [p[0] for p in pts], {"units": "1"}),
                "harvester.R": ("point", [1e5 * (1 + p[1]) for p in pts], {"units": "ohm"})},
        attrs={"swept": _json.dumps(["layout.spacing_b", "harvester.R"]), "completed": len(pts) - 1, "stopped": 1})
    (ax,) = pl.sweep_figure(index).get_axes()
    lo, hi = ax.get_ylim()
    assert lo < 11.0 and 32.0 < hi  # every value in view
    assert (11.0 - lo) / (hi - lo) < 0.3  # one row of marks: a strip, not most of the panel


# ------------------------------------------------------------------------------------------------
# review of the figures: short windows, subharmonics, gaps per harvester, stops and sweeps named fully


def test_spectrum_of_a_window_shorter_than_two_cycles_labels_no_f0():
    # stopped at 0.12 s: its last quarter (0.03 s, 2/T = 67 Hz) holds a sixth of a 5 Hz cycle. The
    # largest amplitude lies below 2/T; a leakage bump above it had been labelled "f₀ = 63.037 Hz"
    d = _stopped(synthetic_result(), 120, ())
    ax = pl.spectrum_plot(d).get_axes()[0]
    texts = [t.get_text() for t in ax.texts]
    assert not [t for t in texts if t.startswith("f₀")], texts
    said = [" ".join(t.replace("\u00a0", " ").split()) for t in texts]
    assert any(t.startswith("no f₀: the largest amplitude lies below 2/T = ") for t in said), texts
    band = [p for p in ax.patches if p.get_label().startswith("f < 2/T = ")]
    assert len(band) == 1 and "unresolved" in band[0].get_label()
    # a long window keeps its f₀, with the (narrow) unresolved band shaded
    t = np.arange(0.0, 10.0, 1e-3)
    ax = pl.spectrum_plot(np.sin(TWO_PI * 4.0 * t), t).get_axes()[0]
    assert [tx.get_text() for tx in ax.texts] == ["f₀ = 4.000 Hz"]
    assert [tx.get_text() for tx in ax.get_legend().get_texts()] == ["f < 2/T = 0.2 Hz: unresolved (T = 10 s)"]


def test_a_window_of_a_few_samples_gets_no_spectrum_but_a_reason(tmp_path):
    # a 20-step run: its last quarter holds 6 samples, drawn as a "spectrum" without a word
    with pytest.raises(ValueError, match="holds 6 samples, too few for a spectrum"):
        pl.spectrum_plot(np.sin(np.arange(6.0)), np.arange(6.0) * 1e-3)
    d = synthetic_result(steps=20, snapshots=(20,))
    with pytest.warns(UserWarning, match="no spectrum figure: the window holds 6 samples"):
        written = pl.plot_result(d, out=tmp_path)
    assert "result_spectrum.png" not in [p.name for p in written]


def test_spectrum_labels_a_subharmonic_that_a_valley_separates_from_f0():
    # 1.08 s (0.93 Hz bins): a 2.5 Hz subharmonic at 40 % of f₀ is 2.7 bins from it, with a clear dip
    # between; the 3-bin rule had hidden it
    t = np.arange(0.0, 1.08, 1e-3)
    x = np.sin(TWO_PI * 5.0 * t) + 0.4 * np.sin(TWO_PI * 2.5 * t + 0.3)
    texts = _spectrum_labels(x, t)
    assert len(texts) == 2 and float(texts[0].split()[2]) == pytest.approx(5.0, abs=0.02), texts
    assert float(texts[1].split()[0]) == pytest.approx(0.5, abs=0.02)


def test_sweep_log_axis_writes_every_value_in_one_format():
    r = _sweep_index("harvester.R", [1e4, 1e5, 1e6], np.ones((3, 2)), units="ohm")
    ax = pl.sweep_figure(r).get_axes()[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1e+04", "1e+05", "1e+06"]  # not "10000 … 1e+06"


def _one_point_index():
    """/tmp/review_figs/one_point.sweep: one point, two equal powers, LCO amplitudes of harvester 1 only."""
    index = _sweep_index("flow.speed", [8.7], [[0.0548015, 0.0548015]], units="m/s")
    index["lco_h"] = (("point", "harvester"), [[np.nan, 0.0233]], {"units": "m", "long_name": "LCO amplitude of h"})
    return index


def test_a_one_point_sweep_keeps_its_equal_harvesters_output():
    # two harvesters of one point are not "the same at every point": the mean power had been dropped
    fig = pl.sweep_figure(_one_point_index())
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["mean power (mW)", "LCO amplitude of h (mm)"]
    assert "the same at every point" not in fig._suptitle.get_text()


def test_sweep_marks_a_harvester_without_a_value_where_another_has_one():
    fig = pl.sweep_figure(_one_point_index())
    ax = next(a for a in fig.get_axes() if a.get_ylabel() == "LCO amplitude of h (mm)")
    marks = [ln for ln in ax.get_lines() if ln.get_label() == "harvester 0: no value where another has one"]
    assert len(marks) == 1 and marks[0].get_marker() == "o" and marks[0].get_xdata().tolist() == [8.7]
    # at one point of three: marked there only, and only in the panel of the output it lacks
    values = np.array([[0.01, 0.01], [np.nan, 0.02], [0.03, 0.03]])
    ax = pl.sweep_figure(_sweep_index("flow.speed", [8.0, 9.0, 10.0], values)).get_axes()[0]
    marks = [ln for ln in ax.get_lines() if ln.get_label().startswith("harvester 0: no value")]
    assert len(marks) == 1 and marks[0].get_xdata().tolist() == [9.0]
    assert not [ln for a in fig.get_axes() if a.get_ylabel() == "mean power (mW)" for ln in a.get_lines()
                if "no value" in ln.get_label()]


def test_a_missing_point_mark_names_its_combination():
    # demo-sweep: d/b = 1 and 2 at 8.7 and 9.2 m/s; d/b = 1 stopped at 9.2 m/s
    import matplotlib.colors as mc

    pts = [(8.7, 1.0), (8.7, 2.0), (9.2, 1.0), (9.2, 2.0)]
    power = np.array([[0.056, 0.056], [0.053, 0.053], [np.nan, np.nan], [0.065, 0.065]])
    index = xr.Dataset(
        {"mean_power": (("point", "harvester"), power, {"units": "W", "long_name": "mean power"}),
         "status": ("point", np.array(["completed", "completed", "stopped", "completed"], dtype=object)),
         "run_status": ("point", np.array(["completed"] * 2 + ["harvesters 0 and 1 touch at step 40 (t = 0.1 s): gap"]
                                           + ["completed"], dtype=object))},
        coords={"point": np.arange(4), "harvester": [0, 1],
                "flow.speed": ("point", [p[0] for p in pts], {"units": "m/s"}),
                "layout.spacing_b": ("point", [p[1] for p in pts], {"units": "1"})},
        attrs={"swept": json.dumps(["flow.speed", "layout.spacing_b"]), "completed": 3, "stopped": 1})
    ax = pl.sweep_figure(index).get_axes()[0]
    (mark,) = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
    assert mark.get_label() == "stopped: harvesters 0 and 1 touch (layout.spacing_b = 1)"
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "layout.spacing_b = 1, harvester 0")
    assert mc.to_hex(mark.get_markeredgecolor()) == mc.to_hex(line.get_color())  # the edge in its line's colour
    # with one combination the mark needs no name
    one = _sweep_index("flow.speed", [8.7, 9.2], [[0.05, 0.05], [np.nan, np.nan]], status=["completed", "stopped"])
    assert [ln.get_label() for ln in pl.sweep_figure(one).get_axes()[0].get_lines() if ln.get_marker() == "X"] == \
        ["stopped"]


def test_series_without_a_finite_value_get_no_legend_entry():
    fig = pl.flutter_curve([1.0], [np.nan], paper={2.0: np.nan})
    labels = [t.get_text() for t in fig.get_axes()[0].get_legend().get_texts()]
    assert "aeroharvest" not in labels and not [lab for lab in labels if lab.startswith("paper")], labels
    amp = np.column_stack([[0.2, 0.25], [np.nan, np.nan]])
    ax = pl.bifurcation([8.0, 8.5], amp, ylabel="pitch amplitude (deg)").get_axes()[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["harvester 0"]
    d = synthetic_result(steps=200, snapshots=(200,))
    d["h"][:, 1] = np.nan
    ax = pl.time_histories(d, variables=("h",)).get_axes()[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["harvester 0"]


def test_flutter_curve_marks_spacings_without_flutter():
    fig = pl.flutter_curve([1.0], [np.nan], reference=8.9)
    ax = fig.get_axes()[0]
    lo, hi = ax.get_xlim()
    assert lo < 1.0 < hi and hi - lo >= 0.5  # not -0.05 … 0.05
    (mark,) = [ln for ln in ax.get_lines() if ln.get_label() == "no flutter in range"]
    assert mark.get_xdata().tolist() == [1.0]
    assert ax.get_ylabel() == "flutter speed $U_F$ (m/s)"  # mathtext, as Fig. 8
    # among spacings with a speed, in a band above every drawn one
    ax = pl.flutter_curve([1.0, 2.0, 4.0], [7.3, np.nan, 8.8]).get_axes()[0]
    (mark,) = [ln for ln in ax.get_lines() if ln.get_label() == "no flutter in range"]
    assert mark.get_xdata().tolist() == [2.0]
    assert ax.get_ylim()[1] > 8.8 and max(ax.get_yticks()) <= ax.get_ylim()[1]


def test_case_title_says_why_a_run_stopped(ds):
    d = ds.copy()
    d.attrs = {**ds.attrs, "steps_completed": 114,
               "status": "harvesters 0 and 1 touch at step 114 (t = 0.309783 s): gap 0.005415 m < 0.00625 m"}
    assert pl.case_title(d).endswith("stopped at step 114 (harvesters 0 and 1 touch)")
    # the longer title stays inside a two-panel figure (it had run off both sides)
    fig = pl.phase_portrait(_stopped(ds, 114, ()).assign_attrs(status=d.attrs["status"]))
    fig.canvas.draw()
    box = fig._suptitle.get_window_extent()
    assert "(harvesters 0 and 1 touch)" in fig._suptitle.get_text().replace("\n", " ")
    assert 0 <= box.x0 and box.x1 <= fig.bbox.width
    d.attrs["status"] = "corrector did not converge at step 52: residual 1.2e-03 after 20 iterations (tolerance 1e-06)"
    assert pl.case_title(d).endswith("(corrector did not converge)")


def test_plate_labels_of_touching_plates_do_not_overlap(ds):
    # stopped/result.png: the leading edges met, and the labels "0" and "1" sat on each other
    d = ds.copy(deep=True)
    for h, th in (([0.0625, -0.0625], [0.0, 0.0]), ([0.06, -0.06], [0.05, -0.05])):  # coincident; touching
        d["h"].values[1999] = h  # the last snapshot's step
        d["theta"].values[1999] = th
        fig = pl.wake_snapshot(d, -1)
        fig.canvas.draw()
        ax = fig.get_axes()[0]
        boxes = [t.get_window_extent() for t in ax.texts if t.get_text() in ("0", "1")]
        assert len(boxes) == 2 and not boxes[0].overlaps(boxes[1])
    # a tandem row keeps both labels beside their edges
    d = _layout_ds([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    ax = pl.wake_snapshot(d, -1).get_axes()[0]
    assert {t.get_va() for t in ax.texts if t.get_text() in "012"} == {"center"}


def test_a_wake_without_circulation_is_drawn_grey(ds):
    # a plate at rest sheds Γ = 0: np.sign gave neither colour and nothing was drawn
    d = ds.copy(deep=True)
    d["wake_gamma"].values[np.isfinite(d["wake_gamma"].values)] = 0.0
    ax = pl.wake_snapshot(d, -1, extent_chords=None).get_axes()[0]
    drawn = [c for c in ax.collections if c.get_offsets().shape[0]]
    assert len(drawn) == 1 and tuple(np.round(drawn[0].get_facecolor()[0], 3)) == (0.7, 0.7, 0.7, 1.0)
    assert drawn[0].get_offsets().shape[0] == int(np.isfinite(d["wake_x"].values[-1]).sum())
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["Γ = 0", "plates"]


def test_sweep_title_names_the_method_n_and_steps():
    base = {"name": "flutter-time", "layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0},
            "numerics": {"panels": 6, "steps": 13700}}
    index = _sweep_index("layout.spacing_b", [1.0, 3.0], np.ones((2, 2)), base_case=json.dumps(base),
                         sweep_kind="flutter", options=json.dumps({"flutter": {"method": "time"}}))
    title = pl.sweep_figure(index)._suptitle.get_text()
    assert title.startswith("flutter-time (flutter, time method): 2 harvesters, vertical, N = 6\n"), title
    base = {**base, "name": "one-point", "numerics": {"panels": 10, "steps": 400}}
    index = _sweep_index("flow.speed", [8.7, 9.2], np.ones((2, 2)), base_case=json.dumps(base), sweep_kind="simulate")
    title = pl.sweep_figure(index)._suptitle.get_text()
    assert title.startswith("one-point (simulate): 2 harvesters, vertical, d/b = 1, N = 10, 400 steps\n"), title
    # a swept N is the x axis, not a title
    index = _sweep_index("numerics.panels", [10, 20], np.ones((2, 2)), base_case=json.dumps(base),
                         sweep_kind="simulate")
    assert "N =" not in pl.sweep_figure(index)._suptitle.get_text()
    # a [sweep.flutter] panels is the N its points ran at, not the case's (the diff review)
    base = {**base, "name": "flutter-lin", "numerics": {"panels": 30}}
    index = _sweep_index("layout.spacing_b", [1.0, 3.0], np.ones((2, 2)), base_case=json.dumps(base),
                         sweep_kind="flutter", options=json.dumps({"flutter": {"panels": 10}}))
    assert ", N = 10\n" in pl.sweep_figure(index)._suptitle.get_text()


def test_a_run_with_nan_samples_is_not_called_too_short(ds):
    d = ds.copy(deep=True)
    for var in ("h", "theta", "V"):
        d[var].values[700:710, 0] = np.nan
    for f in (pl.phase_portrait, pl.spectrum_plot):
        with pytest.raises(ValueError, match=r"NaN samples") as e:
            f(d)
        assert "too short" not in str(e.value)


def _texts(fig):
    import matplotlib.text

    return " | ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))


def _with_plate_at_rest(ds, i):
    """ds with harvester i moving by round-off only (1e-12 of its motion), as the middle plate of a
    mirror-symmetric three-plate start."""
    d = ds.copy(deep=True)
    for name in ("h", "theta", "V", "hdot", "thetadot", "power"):
        d[name].values[:, i] *= 1e-12
    return d


def test_a_plate_at_rest_has_no_ellipse_and_is_drawn_on_the_others_scale(ds):
    """Review, 2026-12-24: the plate at rest had its own 1e-11 deg axis and a "fitted ellipse" of round-off."""
    fig = pl.phase_portrait(_with_plate_at_rest(ds, 1))
    a0, a1 = [ax for ax in fig.axes if ax.get_visible()]
    assert a1.get_xlim() == a0.get_xlim() and a1.get_ylim() == a0.get_ylim()
    leg0 = " ".join(t.get_text() for t in a0.get_legend().get_texts())
    leg1 = " ".join(t.get_text() for t in a1.get_legend().get_texts())
    assert "fitted ellipse" in leg0 and "at rest" not in leg0
    assert "at rest to round-off" in leg1 and "ellipse" not in leg1
    # the same plate moving (the fixture's own): an ellipse in both
    fig = pl.phase_portrait(ds)
    assert all("fitted ellipse" in " ".join(t.get_text() for t in ax.get_legend().get_texts()) for ax in fig.axes)


def test_phase_portraits_wrap_into_rows_of_four():
    d = synthetic_result(k=3)
    fig = pl.phase_portrait(d)  # 3: one row
    assert len(fig.axes) == 3 and fig.get_size_inches()[1] == pytest.approx(4.2)
    per_harvester = [v for v in d.data_vars if "harvester" in d[v].dims]
    d6 = xr.concat([d[per_harvester], d[per_harvester].assign_coords(harvester=d.harvester + 3)], dim="harvester",
                   data_vars="all")
    d6.attrs = dict(d.attrs)
    case = json.loads(d.attrs["case"])
    case["layout"]["positions"] = [[0.0, 0.1 * i] for i in range(6)]
    case["layout"]["harvesters"] = case["layout"]["harvesters"] * 2
    d6.attrs["case"] = json.dumps(case)
    fig = pl.phase_portrait(d6)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 6 and len({round(ax.get_position().y0, 3) for ax in shown}) == 2  # two rows
    w, h = fig.get_size_inches()
    assert w == pytest.approx(4 * 4.2) and h == pytest.approx(2 * 4.2)


def test_plot_result_draws_the_spectrum_of_the_plate_that_moves(ds, tmp_path):
    """Harvester 0 at rest: the spectrum (of harvester 0 until 2026-12-24) is the moving one's."""
    import matplotlib.image

    d = _with_plate_at_rest(ds, 0)
    out = pl.plot_result(d, out=tmp_path)
    assert sorted(p.name for p in out) == ["result_phase.png", "result_spectrum.png", "result_summary.png"]
    drawn = {k: matplotlib.image.imread(pl.plot_result(d, out=tmp_path / f"h{k}", harvester=k)[-1]) for k in (0, 1)}
    default = matplotlib.image.imread(tmp_path / "result_spectrum.png")
    assert np.array_equal(default, drawn[1]) and not np.array_equal(default, drawn[0])  # the moving one's
    with pytest.raises(ValueError, match="harvester"):
        pl.plot_result(d, out=tmp_path, harvester=2)


def test_plot_result_says_why_a_figure_is_left_out(ds, tmp_path):
    d = ds.drop_vars(["wake_x", "wake_y", "wake_gamma", "wake_plate"]).drop_dims("snapshot", errors="ignore")
    with pytest.warns(UserWarning, match="no wake animation: the result holds no wake snapshot"):
        out = pl.plot_result(d, out=tmp_path, animate=True)
    assert [p.name for p in out] == ["result_summary.png", "result_phase.png", "result_spectrum.png"]
    nan = ds.copy(deep=True)
    nan["theta"].values[500:510, 0] = np.nan
    with pytest.warns(UserWarning, match="no phase or spectrum figure: .*10 NaN samples"):
        assert [p.name for p in pl.plot_result(nan, out=tmp_path / "nan")] == ["result_summary.png"]
    flat = ds.copy(deep=True)
    flat["V"].values[:] = 0.0
    with pytest.warns(UserWarning, match="no phase or spectrum figure: the voltage V is constant"):
        assert len(pl.plot_result(flat, out=tmp_path / "flat", var="V")) == 1
    written = []
    pl.plot_result(ds, out=tmp_path / "w", written=written)
    assert len(written) == 3


def test_the_summary_of_a_stopped_run_does_not_claim_a_steady_cycle():
    """Review, 2026-12-24: `aeroharvest run` called such a run a transient, its figure a steady limit cycle."""
    def labels(d):
        return " | ".join(p.get_label() for p in pl.summary(d).get_axes()[0].patches)

    ds = synthetic_result(steps=6000)
    assert "steady limit cycle" in labels(ds)
    ds.attrs["status"] = "corrector did not converge at step 6000: residual 1e-3"
    assert "steady limit cycle" not in labels(ds) and "before the run stopped: a transient" in labels(ds)


def test_window_bounds_keep_the_digits_that_tell_them_apart():
    from aeroharvest.analysis import _window_text

    assert _window_text((5.53, 8.62)) == "5.53–8.62 s"
    assert _window_text((0.0067, 0.0086), "-") == "0.0067-0.0086 s"  # was "0.01-0.01 s"
    assert _window_text((0.1, 0.15)) == "0.100–0.150 s"


def test_the_title_of_a_vertical_array_listed_out_of_order_names_its_spacing():
    pos = np.array([[0.0, 0.0], [0.0, 0.25], [0.0, -0.25]])
    b = np.full(3, 0.125)
    assert pl._layout_text(pos, b, np.full(3, -0.5)) == "vertical, d/b = 2"
    assert pl._layout_text(pos[[1, 0, 2]], b, np.full(3, -0.5)) == "vertical, d/b = 2"


def test_time_histories_and_summary_check_their_window_and_panels(ds):
    # a window past the run had stretched the time axis to it without a word, a reversed or NaN one
    # was drawn, a number failed inside matplotlib, ncols=0 divided by zero, a string was read
    # letter by letter (a review)
    t = ds["time"].values
    end = float(t[-1])
    for bad, match in [((end + 100, end + 200), "lies outside the run's time range"), ((2.0, 1.0), "finite t0 < t1"),
                       ((0.0, np.nan), "finite t0 < t1"), (0.5, "must be a pair"), ("bad", "must be a pair")]:
        for draw in (pl.time_histories, pl.summary):
            with pytest.raises(ValueError, match=rf"^window .*{match}|^window {match}"):
                draw(ds, window=bad)
    with pytest.raises(ValueError, match=r"^ncols must be an integer in \[1, 4\], got 0"):
        pl.time_histories(ds, ncols=0)
    with pytest.raises(ValueError, match=r"^variables must name at least one of"):
        pl.time_histories(ds, variables=[])
    assert [ax.get_ylabel() for ax in pl.time_histories(ds, variables="theta").get_axes()] == ["pitch θ (deg)"]
    # a window that runs past the end is clipped to the run, and the axis stays on the run
    fig = pl.time_histories(ds, window=(0.5 * end, 10 * end))
    assert fig.get_axes()[0].get_xlim()[1] < 1.1 * end
    with pytest.raises(ValueError, match=r"^harvesters\[1\] must be an integer in \[0, 1\], got 5"):
        pl.phase_portrait(ds, harvesters=[0, 5])


def test_sweep_figure_crosses_a_mean_power_over_less_than_one_voltage_cycle():
    index = _sweep_index("flow.speed", [8.0, 9.0, 10.0], [[0.01, 0.01], [0.02, 0.02], [0.03, 0.0]])
    index["mean_power_cycles"] = (("point", "harvester"), np.array([[3.0, 3.0], [0.0, 2.0], [4.0, 0.0]]),
                                  {"units": "1"})
    fig = pl.sweep_figure(index)
    (ax,) = fig.get_axes()  # the count is bookkeeping, not a panel of its own
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    # harvester 0's plain mean at 9 m/s; harvester 1's at 10 m/s is 0 W (at rest: no cycle, no bias)
    assert [ln.get_xdata().tolist() for ln in crosses] == [[9.0]]
    assert crosses[0].get_label().startswith("×: less than one voltage cycle in the window")
