"""The coupled simulator: flutter onset in the time domain, coupling iterations, faults, results."""

import json
import re
import warnings

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.structure import ArrayStructure
from scipy.integrate import trapezoid

H = ah.Harvester.erturk2010()


def envelope_ratio(h, n):
    """Peak |h| over the last n samples against the first n samples after the start transient."""
    return np.abs(h[-n:]).max() / np.abs(h[200 : 200 + n]).max()


@pytest.mark.parametrize("speed,grows", [(8.8, False), (9.3, True)])
def test_single_harvester_flutter_onset_n10(speed, grows):
    # The paper's flutter speed for N = 10 is 9.055 m/s: below it the plunge decays, above it grows.
    r = ah.simulate(ah.single(H), speed, 2000, panels=10, q0=[[1e-3, 0.0, 0.0]])
    ratio = envelope_ratio(r["h"].values[:, 0], 500)
    assert (ratio > 1.05) if grows else (ratio < 0.95), ratio


@pytest.mark.parametrize("panels,layout", [(30, "pair"), (10, "single")])
def test_coupling_iterations_after_impulsive_start(panels, layout):
    # The paper reports three to four iterations to 1e-10, past the first 20 steps of the impulsive
    # start (which take up to 7; measured 2–3 and 4 after them); a single plate passing through zero
    # plunge or pitch must not inflate the count (the tolerance is relative to the amplitude).
    if layout == "pair":
        r = ah.simulate(ah.vertical(H, 2, H.b), 8.7, 300, panels=panels, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    else:
        r = ah.simulate(ah.single(H), 9.3, 400, panels=panels, q0=[[1e-3, 0, 0]])
    it = r["iterations"].values
    assert it[21:].max() <= 4, it[21:].max()


def test_two_plates_started_apart_collide_and_stop_with_partial_result(tmp_path):
    layout = ah.vertical(H, 2, H.b)
    with pytest.raises(ah.SimulationError, match=r"harvesters 0 and 1 touch at step 3[0-9]{2} \(t = ") as ei:
        ah.simulate(layout, 9.4, 600, panels=30, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    res = ei.value.result
    step = int(str(ei.value).split("step ")[1].split()[0])
    assert 340 <= step <= 380  # MODEL.md: near step 360
    assert res.ds.sizes["time"] == step + 1
    assert np.all(np.isfinite(res["h"].values))
    path = res.save(tmp_path / "partial.nc")
    back = ah.Result.load(path)
    assert "touch" in back.ds.attrs["status"]


def test_out_of_bounds_pitch_stops_run():
    with pytest.raises(ah.SimulationError, match=r"harvester 0 out of bounds at step \d+ .*pitch") as ei:
        ah.simulate(ah.single(H), 12.0, 3000, panels=10, q0=[[0.0, 0.05, 0.0]], max_pitch=np.radians(5.0))
    assert np.all(np.abs(ei.value.result["theta"].values[:-1]) <= np.radians(5.0))


def test_nan_state_stops_at_first_bad_step(monkeypatch):
    calls = {"n": 0}
    orig = ArrayStructure.rhs

    def poisoned(self, y, lift, moment):
        calls["n"] += 1
        out = orig(self, y, lift, moment)
        if calls["n"] > 200:
            out = out.copy()
            out[1, 0] = np.nan
        return out

    monkeypatch.setattr(ArrayStructure, "rhs", poisoned)
    with pytest.raises(ah.SimulationError, match=r"NaN or inf at step \d+ .* in harvester 1") as ei:
        ah.simulate(ah.vertical(H, 2, 2 * H.b), 8.0, 100, panels=10)
    ds = ei.value.result.ds
    assert np.all(np.isfinite(ds["h"].values))
    assert ds.sizes["time"] > 10


def test_result_round_trip_and_case_rerun(tmp_path):
    layout = ah.vertical(H.replace(R=5e4), 2, 1.5 * H.b)
    r = ah.simulate(layout, 8.0, 60, panels=10, q0=[[1e-3, 0, 0], [0, 0.01, 0]], snapshots=[0, 30, 60])
    path = r.save(tmp_path / "r.nc")
    back = ah.Result.load(path)
    for v in ("h", "theta", "V", "hdot", "thetadot", "lift", "moment", "power"):
        np.testing.assert_array_equal(back[v].values, r[v].values)
        assert back[v].attrs["units"]
    assert back["wake_x"].shape[0] == 3
    assert int(np.sum(back["wake_plate"].values[2] >= 0)) == 2 * 60
    case = back.case
    assert case["layout"]["harvesters"][0]["R"] == 5e4
    # The saved case alone reruns the run, bit for bit.
    lay = ah.Layout([ah.Harvester(**d) for d in case["layout"]["harvesters"]], case["layout"]["positions"])
    again = ah.simulate(lay, case["speed"], case["steps"], panels=case["panels"], q0=case["q0"], qdot0=case["qdot0"])
    np.testing.assert_array_equal(again["V"].values, r["V"].values)
    json.dumps(case)


def test_circuit_energy_balance_and_mean_power_window():
    # C_eq V̇ + V/R + λḣ = 0 gives ∫V²/R dt = −∫λḣV dt − ½C_eq(V(T)² − V(0)²): the energy the
    # piezo delivers goes to the load and the capacitance. Checked on the recorded histories.
    r = ah.simulate(ah.single(H), 9.3, 600, panels=10, q0=[[1e-3, 0, 0]])
    t, v, hd = r["time"].values, r["V"].values[:, 0], r["hdot"].values[:, 0]
    dissipated = trapezoid(r["power"].values[:, 0], t)
    delivered = -trapezoid(H.lam * hd * v, t) - 0.5 * H.C_eq * (v[-1] ** 2 - v[0] ** 2)
    assert dissipated > 0
    assert dissipated == pytest.approx(delivered, rel=1e-4)
    plain = r.mean_power((t[100], t[-1]), whole_cycles=False)
    assert plain.attrs["units"] == "W"
    assert plain["harvester"].attrs == r.ds["harvester"].attrs and plain["harvester"].attrs["units"] == "1"
    assert float(plain[0]) == pytest.approx(trapezoid(v[100:] ** 2, t[100:]) / H.R / (t[-1] - t[100]), rel=1e-12)
    # Over whole cycles of V only: between its first and last upward (or downward) crossings of its
    # mean, whichever span more cycles; here the voltage's spans, written out (no hysteresis needed:
    # the run's V is smooth).
    p, vw, tw = v[100:] ** 2 / H.R, v[100:], t[100:]
    spans = []
    for x in (vw, -vw):
        c = np.flatnonzero((x[:-1] < x.mean()) & (x[1:] >= x.mean())) + 1
        spans.append((c.size - 1, c))
    assert min(n for n, _ in spans) >= 2
    (na, a), (nb, b) = spans
    def over(c):
        return trapezoid(p[c[0] : c[-1] + 1], tw[c[0] : c[-1] + 1]) / (tw[c[-1]] - tw[c[0]])
    ref = 0.5 * (over(a) + over(b)) if na == nb else over(a if na > nb else b)
    whole = float(r.mean_power((t[100], t[-1]))[0])
    assert whole == pytest.approx(ref, rel=1e-12)
    for bad, what in (((1.0, 0.5), "t0 < t1"), ((-1.0, t[-1]), "within the run"), (100.0, "run's length"), (0.0, "window")):
        with pytest.raises(ValueError, match=what):
            r.mean_power(bad)


def test_corrupted_result_file_is_a_clear_error(tmp_path):
    r = ah.simulate(ah.single(H), 9.0, 20, panels=10)
    path = r.save(tmp_path / "r.nc")
    data = path.read_bytes()
    (tmp_path / "trunc.nc").write_bytes(data[: len(data) // 2])
    with pytest.raises(ah.results.ResultFileError, match="trunc.nc"):
        ah.Result.load(tmp_path / "trunc.nc")
    (tmp_path / "junk.nc").write_bytes(b"not a netcdf file")
    with pytest.raises(ah.results.ResultFileError, match="junk.nc"):
        ah.Result.load(tmp_path / "junk.nc")


def test_a_hand_edited_result_that_the_figures_would_misread_is_refused(tmp_path):
    """Review, 2026-12-24: a result without its case, with a time that goes back, or a variable
    converted to mm loaded, then failed in the figures (a traceback) or was drawn 1000x too large."""
    import xarray as xr

    r = ah.simulate(ah.single(H), 9.0, 20, panels=10)
    ah.Result.load(r.save(tmp_path / "ok.nc"))  # the file as written loads

    def edited(name, change):
        ds = r.ds.copy(deep=True)
        change(ds)
        path = tmp_path / f"{name}.nc"
        ah.Result(ds).save(path)
        return path

    cases = {
        "no_case": (lambda ds: ds.attrs.pop("case"), "attribute 'case' .* is missing"),
        "bad_json": (lambda ds: ds.attrs.update(case="{not json"), "'case' is not valid JSON"),
        "no_layout": (lambda ds: ds.attrs.update(case=json.dumps({"speed": 9.0})), "no layout positions"),
        "time_back": (lambda ds: ds.update({"time": ("time", np.where(np.arange(ds.sizes["time"]) == 5, ds["time"].values[3],
                                                                     ds["time"].values), ds["time"].attrs)}),
                      r"time does not increase \(sample 5"),
        # a sample repeated (not only one going back), and a unit spelt with a space (a review's mutants)
        "time_repeated": (lambda ds: ds.update({"time": ("time", np.where(np.arange(ds.sizes["time"]) == 5,
                                                                         ds["time"].values[4], ds["time"].values),
                                                         ds["time"].attrs)}), r"time does not increase \(sample 5"),
        "h_in_mm_spaced": (lambda ds: ds["h"].attrs.update(units=" mm "), "h is in ' mm ', not 'm'"),
        "h_in_mm": (lambda ds: ds["h"].attrs.update(units="mm"), "h is in 'mm', not 'm'"),
        "t_in_ms": (lambda ds: ds["time"].attrs.update(units="ms"), "time is in 'ms', not 's'"),
        "deg": (lambda ds: ds["theta"].attrs.update(units="degrees"), "theta is in 'degrees', not 'rad'"),
        "mW": (lambda ds: ds["power"].attrs.update(units="mW"), "power is in 'mW', not 'W'"),
    }
    for name, (change, match) in cases.items():
        with pytest.raises(ah.results.ResultFileError, match=match):
            ah.Result.load(edited(name, change))
    # units left out (an attribute dropped), or SI spelt another way, are read as SI, as before
    ah.Result.load(edited("no_units", lambda ds: ds["h"].attrs.pop("units")))
    ah.Result.load(edited("spelt", lambda ds: (ds["h"].attrs.update(units="meter"), ds["time"].attrs.update(units="second"))))
    assert isinstance(xr.load_dataset(tmp_path / "h_in_mm.nc", engine="h5netcdf"), xr.Dataset)  # xarray still reads it


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"speed": -1.0}, "speed"),
        ({"speed": float("nan")}, "speed"),
        ({"steps": 0}, "steps"),
        ({"panels": 0}, "panels"),
        ({"dt": 0.0}, "dt"),
        ({"delta": -1.0}, "delta"),
        ({"rho": 0.0}, "rho"),
        ({"q0": [[0.0, 0.0]]}, "q0"),
        ({"qdot0": [[np.inf, 0.0]]}, "qdot0"),
        ({"tol": 0.0}, "tol"),
        ({"snapshots": [5000]}, "snapshots"),
    ],
)
def test_bad_input_is_rejected_before_any_step(kwargs, match):
    args = {"speed": 9.0, "steps": 100}
    args.update(kwargs)
    speed, steps = args.pop("speed"), args.pop("steps")
    with pytest.raises(ValueError, match=match):
        ah.simulate(ah.single(H), speed, steps, panels=args.pop("panels", 10), **args)


def test_plates_crossing_inside_a_step_are_reported_as_touching():
    # At 9.2 m/s the plates meet at their leading edges with 44° of pitch; the trial states of the
    # coupling iteration cross before any accepted state is closer than the gap. Their overlapping
    # plates give infinite loads, which the diagnosis covers: no numpy warning besides it.
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(ah.SimulationError, match=r"harvesters 0 and 1 touch at step \d+ .*coupling iteration"):
            ah.simulate(ah.vertical(H, 2, H.b), 9.2, 600, panels=30, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    assert not [str(w.message) for w in seen]


def test_a_failure_inside_a_step_keeps_the_run_so_far(monkeypatch):
    from aeroharvest import aero

    calls = {"n": 0}
    real = aero.Aerodynamics.commit

    def flaky(self):
        calls["n"] += 1
        if calls["n"] == 31:
            raise RuntimeError("singular system (simulated)")
        return real(self)

    monkeypatch.setattr(aero.Aerodynamics, "commit", flaky)
    with pytest.raises(ah.SimulationError, match=r"step 31 .* failed: RuntimeError: singular system") as e:
        ah.simulate(ah.single(H), 8.7, 50, panels=6, q0=[[1e-3, 0, 0]])
    res = e.value.result
    assert res.ds.attrs["steps_completed"] == 30 and res.ds.sizes["time"] == 31
    assert np.all(np.isfinite(res["h"].values))


def test_a_zero_gap_is_refused():
    # Plates are checked once per step; with min_gap = 0 two that pass through each other within a
    # step were never caught (at d/b = 1, 9.4 m/s the run ended in "corrector did not converge").
    with pytest.raises(ValueError, match=r"^min_gap must be a finite number in \(0, inf\) m, got 0.0"):
        ah.simulate(ah.vertical(H, 2, H.b), 9.4, 10, panels=10, min_gap=0.0)


def test_a_checkpoint_that_cannot_be_written_does_not_end_the_run(tmp_path, monkeypatch):
    import importlib

    sim = importlib.import_module("aeroharvest.simulate")

    def full_disk(self, run, step):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sim._Checkpointer, "write", full_disk)
    with pytest.warns(RuntimeWarning, match=r"checkpoint not written at step (10|20): .*No space left"):
        r = ah.simulate(ah.single(H), 8.7, 25, panels=6, checkpoint=tmp_path / "c.checkpoint.nc", checkpoint_every=10)
    assert r.completed and r.ds.sizes["time"] == 26


def test_user_attributes_reach_the_file_and_survive_a_resume(tmp_path):
    lay = ah.single(ah.Harvester.erturk2010())
    attrs = {"label": "run 7", "seed": 7, "u_nominal": 8.5}
    whole = ah.simulate(lay, 8.5, 12, panels=6, attrs=attrs)
    assert {k: whole.ds.attrs[k] for k in attrs} == attrs
    path = whole.save(tmp_path / "r.nc")
    assert {k: ah.Result.load(path).ds.attrs[k] for k in attrs} == attrs
    ck = tmp_path / "r.checkpoint.nc"
    ah.simulate(lay, 8.5, 12, panels=6, attrs=attrs, checkpoint=ck, checkpoint_every=4)
    # the last checkpoint (step 8) holds the attributes, and the resumed run's file has them
    from aeroharvest.checkpoint import load_checkpoint
    assert load_checkpoint(ck).case["attrs"] == attrs
    resumed = ah.resume(ck)
    assert {k: resumed.ds.attrs[k] for k in attrs} == attrs
    assert resumed["h"].values.tobytes() == whole["h"].values.tobytes()


def test_result_files_describe_themselves_for_netcdf_tools():
    # The CF global attributes (a claim cfchecker's CF-1.8 rules accept for these files); the caller's
    # own title replaces the generic one.
    lay = ah.single(ah.Harvester.erturk2010())
    r = ah.simulate(lay, 8.5, 3, panels=6)
    assert r.ds.attrs["Conventions"] == "CF-1.8" and r.ds.attrs["title"] == "aeroharvest simulation"
    assert r.ds.attrs["source"].startswith(f"aeroharvest {ah.__version__}: 2D unsteady vortex-lattice")
    assert "doi:10.1177/1045389X20930093" in r.ds.attrs["references"]
    assert "history" not in r.ds.attrs  # no timestamp: equal runs write equal files
    mine = ah.simulate(lay, 8.5, 3, panels=6, attrs={"title": "gust study", "source": "lab 3"}).ds.attrs
    assert (mine["title"], mine["source"]) == ("gust study", "lab 3")


@pytest.mark.parametrize("attrs,match", [
    ({"status": "x"}, "reserved"),
    ({"my label": "x"}, "identifiers"),
    ({"flag": True}, "str, int or float"),
    ({"x": [1, 2]}, "str, int or float"),
    ({"x": float("nan")}, "finite"),
    (["a"], "mapping"),
    ([], "mapping"),
    ({"_NCProperties": "x"}, "not starting with _"),
    ({"coordinates": "h"}, "reserved"),  # xarray would make variable h a coordinate on reading
    ({"Conventions": "CF-1.11"}, "reserved"),
    ({"CLASS": "x"}, "reserved"),
    ({"seed": 2**70}, "64-bit"),
    ({"s": "\ud800"}, "UTF-8"),
])
def test_bad_user_attributes_are_refused_before_any_step(attrs, match):
    with pytest.raises(ValueError, match=match):
        ah.simulate(ah.single(ah.Harvester.erturk2010()), 8.5, 5, panels=6, attrs=attrs)


def test_result_file_reads_in_plain_xarray_with_units_and_positions(tmp_path):
    import xarray as xr

    lay = ah.vertical(ah.Harvester.erturk2010(), 2, spacing=0.25)
    r = ah.simulate(lay, 8.5, 6, panels=6, snapshots=[6])
    ds = xr.open_dataset(r.save(tmp_path / "r.nc"), engine="h5netcdf")
    for name, v in {**ds.data_vars, **ds.coords}.items():
        assert "long_name" in v.attrs and "units" in v.attrs, name
        if name in ds.coords:
            assert "_FillValue" not in v.encoding, name  # CF: coordinates have no fill value
    np.testing.assert_array_equal(np.column_stack([ds.x_ref, ds.y_ref]), lay.positions)
    assert "sign_conventions" in ds.attrs and "conventions" not in ds.attrs
    ds.close()


def test_a_stopped_run_keeps_the_wake_where_it_stopped():
    # 14 m/s grows past a 1.5 mm bound (as in the sweep tests); the final-step snapshot asked for
    # is never reached, so the wake of the stopping step is kept instead
    lay = ah.single(ah.Harvester.erturk2010())
    with pytest.raises(ah.SimulationError) as e:
        ah.simulate(lay, 14.0, 150, panels=8, q0=[[1e-3, 0.0, 0.0]], max_plunge=1.5e-3, snapshots=[150])
    ds = e.value.result.ds
    stop = int(ds.attrs["steps_completed"])
    assert stop < 150 and ds.snapshot_step.values.tolist() == [stop]
    assert np.isfinite(ds.wake_x.values).sum() == stop  # one vortex shed per step
    # a snapshot asked for at the very step it stops is kept, once (a second mutation review's mutant
    # that kept only later ones had passed)
    with pytest.raises(ah.SimulationError) as e:
        ah.simulate(lay, 14.0, 150, panels=8, q0=[[1e-3, 0.0, 0.0]], max_plunge=1.5e-3, snapshots=[stop])
    assert e.value.result.ds.snapshot_step.values.tolist() == [stop]


def test_result_files_carry_the_main_inputs_with_units(tmp_path):
    import json

    lay = ah.vertical(H.replace(R=2.5e5), 2, H.b)
    r = ah.simulate(lay, 8.7, 20, panels=10, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    case = json.loads(r.ds.attrs["case"])
    back = ah.Result.load(r.save(tmp_path / "r.nc")).ds
    for name, units in (("speed", "m/s"), ("dt", "s"), ("panels", "1"), ("delta", "m"), ("rho", "kg/m^3")):
        assert back[name].attrs["units"] == units and back[name].ndim == 0
        assert back[name].item() == case[name]
    assert back["speed"].item() == 8.7 and back["panels"].item() == 10
    assert back["delta"].item() == pytest.approx(H.chord / 10)  # δ = Δx
    assert back["load_resistance"].attrs["units"] == "ohm"
    np.testing.assert_array_equal(back["load_resistance"].values, [2.5e5, 2.5e5])
    # files written before these coordinates existed still load
    old = r.ds.drop_vars(["speed", "dt", "panels", "delta", "rho", "load_resistance"])
    ah.Result(old).save(tmp_path / "old.nc")
    assert "speed" not in ah.Result.load(tmp_path / "old.nc").ds


def test_step_loop_helpers_agree_with_their_plain_formulas():
    """The per-step fast paths (finite check by a sum, masked divide, take) give the plain answers."""
    from aeroharvest.aero import poses
    from aeroharvest.simulate import _first_bad_row, _StateScale

    rng = np.random.default_rng(3)
    y = rng.standard_normal((3, 5))
    lift, moment = rng.standard_normal(3), rng.standard_normal(3)
    assert _first_bad_row(y, lift, moment) is None
    # finite values whose sum overflows are not a fault
    assert _first_bad_row(np.full((3, 5), 1e308), lift, moment) is None
    for arr, row in ((y, 2), (lift, 1), (moment, 0)):
        bad = arr.copy()
        bad[row] = np.nan if arr is not lift else -np.inf
        args = [bad if a is arr else a for a in (y, lift, moment)]
        assert _first_bad_row(*args) == row

    y0 = np.zeros((2, 5))
    y0[:, 0] = [1e-3, -2e-3]  # only h is non-zero at the start: θ, V, ḣ, θ̇ have no scale yet
    s = _StateScale(y0)
    yt, delta = np.zeros((2, 5)), np.zeros((2, 5))
    delta[1, 0], delta[0, 2] = 1e-9, 3e-6  # V's scale is 0: its change counts absolutely
    assert s(delta, yt) == 3e-6
    yt[0, 2] = 1e-2
    assert s(delta, yt) == pytest.approx(3e-4, rel=1e-15)
    delta[0, 2] = 0.0
    assert s(delta, yt) == pytest.approx(1e-9 / 2e-3, rel=1e-15)

    p = poses(y)
    assert p.flags.c_contiguous and np.array_equal(p, y[:, [0, 1, 3, 4]])
    assert np.array_equal(poses(y.tolist()), p)


def test_flags_and_checkpoint_options_are_checked():
    h = ah.Harvester.erturk2010()
    with pytest.raises(TypeError, match="progress must be True or False"):
        ah.simulate(ah.single(h), 9.0, 5, panels=4, progress="yes")
    with pytest.raises(ValueError, match="checkpoint_every and checkpoint_seconds need checkpoint="):
        ah.simulate(ah.single(h), 9.0, 5, panels=4, checkpoint_every=2)


def test_a_run_too_long_for_the_memory_is_refused_before_it_allocates():
    h = ah.Harvester.erturk2010()
    with pytest.raises(ValueError, match=r"steps = 10000000 with 256 harvester\(s\) needs .* GiB"):
        ah.simulate(ah.tandem(h, 256, 0.2 * h.chord), 9.0, 10_000_000, panels=4)


def test_too_few_steps_per_structural_period_warns_and_marks_the_stop():
    """At 0.3 m/s the default dt = dx/U is 0.083 s, 2.2 steps per period of the fastest mode (0.184 s):
    the run warns, and the corrector failure that follows says the stop may be numerical; it keeps
    the wake where it stopped."""
    from aeroharvest.simulate import shortest_period

    h = ah.Harvester.erturk2010()
    lay = ah.single(h)
    m, k = h.M[:2, :2], h.K[:2, :2]
    w = np.sqrt(np.linalg.eigvals(np.linalg.solve(m, k)).real.max())
    assert shortest_period(lay) == pytest.approx(2 * np.pi / w, rel=1e-12)
    assert 0.15 < shortest_period(lay) < 0.25
    with pytest.warns(UserWarning, match="steps per period of the fastest structural mode"), \
            pytest.raises(ah.SimulationError, match="the stop may be numerical") as e:
        ah.simulate(lay, 0.3, 600, panels=10, q0=[[0.01, 0, 0]], snapshots=[600])
    ds = e.value.result.ds
    assert "corrector did not converge" in str(e.value)
    assert ds["snapshot_step"].values.tolist() == [int(ds.attrs["steps_completed"]) + 1]
    # the same speed with a fine dt neither warns nor stops
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ah.simulate(lay, 0.3, 40, panels=10, q0=[[0.01, 0, 0]], dt=0.005)


def test_a_speed_beyond_the_incompressible_model_warns():
    h = ah.Harvester.erturk2010()
    with pytest.warns(UserWarning, match=r"speed = 150 m/s is beyond Mach 0.3"):
        ah.simulate(ah.single(h), 150.0, 3, panels=4, q0=[[1e-4, 0, 0]])


def test_check_arguments_refuses_a_run_too_long_for_the_memory():
    from aeroharvest.simulate import check_arguments

    h = ah.Harvester.erturk2010()
    with pytest.raises(ValueError, match="GiB for the time histories"):
        check_arguments(ah.tandem(h, 256, 0.2 * h.chord), 9.0, 10_000_000, panels=4)


def test_a_tandem_rows_failed_coupling_names_the_wake_and_the_plate_core():
    # A run that stopped at "corrector did not converge" in a tandem row said nothing of why; the
    # time flutter method's hint (a wake passing a plate; delta_plate) was only in its own messages.
    h = ah.Harvester.erturk2010()
    lay = ah.tandem(h, 2, gap=2 * h.b)
    for delta_plate, hinted in ((0.0, True), (1e-3, False)):  # a core given already: no hint
        with pytest.raises(ah.SimulationError, match="corrector did not converge") as e:
            ah.simulate(lay, 9.0, 10, panels=6, max_iterations=1, delta_plate=delta_plate, q0=[[0.01, 0, 0]] * 2)
        assert ("The wake of harvester 0 passes harvester 1" in str(e.value)) is hinted, str(e.value)
    with pytest.raises(ah.SimulationError) as e:  # side by side: no wake passes a plate
        ah.simulate(ah.vertical(h, 2, spacing=h.b), 9.0, 10, panels=6, max_iterations=1, q0=[[0.01, 0, 0]] * 2)
    assert "did not converge" in str(e.value) and "passes harvester" not in str(e.value)


def test_a_results_timing_is_said_by_the_run_and_none_once_loaded(tmp_path):
    r = ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.0, 5, panels=6, q0=[[0.01, 0, 0]])
    assert r.timing.steps == 5 and r.timing.total >= r.timing.core > 0
    r.save(tmp_path / "r.nc")
    assert ah.Result.load(tmp_path / "r.nc").timing is None  # it had been an AttributeError


def test_the_at_rest_switch_is_the_threads_and_not_the_processes():
    # A sweep quiets AtRestWarning for its own points. A warning filter would be the process's: while
    # one thread's point ran under it, another thread's run (a threaded Dask worker) would be silenced.
    import threading

    from aeroharvest.simulate import AtRestWarning, at_rest_said

    inside, done = threading.Event(), threading.Event()
    errors = []

    def quiet():
        try:
            with at_rest_said():
                ah.simulate(ah.single(H), 9.0, 2, panels=4)
                inside.set()
                done.wait(60)
        except BaseException as e:  # pragma: no cover - said below  # noqa: BLE001
            errors.append(e)
            inside.set()

    def loud():
        inside.wait(60)
        try:
            ah.simulate(ah.single(H), 9.0, 2, panels=4)
        finally:
            done.set()

    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        a, b = threading.Thread(target=quiet), threading.Thread(target=loud)
        a.start(), b.start()
        a.join(120), b.join(120)
    assert not errors
    said = [w for w in got if issubclass(w.category, AtRestWarning)]
    assert len(said) == 1  # the other thread's run, while the quiet one was inside its switch
    with warnings.catch_warnings(record=True) as got:  # and the switch is off again after it
        warnings.simplefilter("always")
        ah.simulate(ah.single(H), 9.0, 2, panels=4)
    assert sum(issubclass(w.category, AtRestWarning) for w in got) == 1


def test_a_fluid_whose_added_inertia_passes_the_plates_is_said_at_the_start_and_at_the_stop():
    # At ρ = 30 kg/m³ (a stress test) the run stopped at step 4 with a bare "corrector did not converge",
    # and in water as a physical fault (|θ| = 764° at step 2): MODEL.md's partitioned coupling turns
    # unstable as the fluid's apparent inertia nears the plate's (measured: from about 0.9 of it).
    from aeroharvest.simulate import _heavy_fluid

    ratio, why = _heavy_fluid(ah.single(H), 30.0)
    # thin-aerofoil theory's apparent inertia about the reference point, ρπb⁴(1/8 + a²), over I_p
    assert ratio == pytest.approx(30.0 * np.pi * H.b**4 * (1 / 8 + H.a**2) / H.I_p, rel=1e-14)
    assert "in pitch" in why and _heavy_fluid(ah.single(H), 1.225) is None  # air: 0.05
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        with pytest.raises(ah.SimulationError, match=r"the fluid is heavy for the coupling iteration, so the stop may "
                                                     r"be numerical: the fluid's added inertia is 1.22 x harvester 0"):
            ah.simulate(ah.single(H), 5.0, 300, panels=10, rho=30.0, q0=[[0.01, 0, 0]])
    assert any("added inertia is 1.22 x" in str(w.message) for w in got)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # air: no such warning
        ah.simulate(ah.single(H), 5.0, 20, panels=10, q0=[[0.01, 0, 0]])


def test_a_strong_coupling_counts_in_the_fastest_period_and_a_stiff_circuit_in_the_stop_message():
    # λ = 1 N/V stiffens the open-circuit plunge to a 3.1 ms period, under one default step: the run had
    # stopped "out of bounds" with no word of the step (a stress test)
    from aeroharvest.simulate import shortest_period

    strong = H.replace(lam=1.0)
    k_open = H.k_h + 1.0 / (H.span * H.C_eq)
    assert shortest_period(ah.single(strong)) < 2 * np.pi * np.sqrt((H.m + H.m_f) / k_open) * 1.01
    sc = shortest_period(ah.single(H.replace(lam=0.0)))
    assert shortest_period(ah.single(H)) == sc  # Erturk's own: R C_eq ω = 0.4, the short circuit's period
    with pytest.warns(UserWarning, match="steps per period of the fastest structural mode"), \
            pytest.raises(ah.SimulationError, match="the time step is coarse"):
        ah.simulate(ah.single(strong), 5.0, 200, panels=10, q0=[[0.01, 0, 0]])
    # dt/(R C_eq) = 1 under circuit="hamming": the corrector needs more than the default 20 passes
    R = 0.005 / H.C_eq
    with pytest.raises(ah.SimulationError, match=r"circuit of harvester 0 is stiff for the corrector \(dt/\(R C_eq\) = 1: "
                                                 r"each pass shrinks its change only by 0.375\): use circuit='auto' or "
                                                 r"'exact', or max_iterations >= 26"):
        ah.simulate(ah.single(H.replace(R=R)), 5.0, 50, panels=10, q0=[[0.005, 0, 0]], circuit="hamming")
    r = ah.simulate(ah.single(H.replace(R=R)), 5.0, 50, panels=10, q0=[[0.005, 0, 0]], circuit="hamming",
                    max_iterations=26)
    assert int(r.ds["iterations"].max()) <= 26
    # where the default passes suffice for the circuit (dt/(R C_eq) = 0.6 needs 18), a failure for another
    # reason (a heavy fluid here) does not blame it
    with pytest.raises(ah.SimulationError) as info, pytest.warns(UserWarning, match="added inertia"):
        ah.simulate(ah.single(H.replace(R=0.005 / 0.6 / H.C_eq)), 5.0, 300, panels=10, rho=30.0,
                    q0=[[0.01, 0, 0]], circuit="hamming")
    assert "stiff for the corrector" not in str(info.value) and "the fluid is heavy" in str(info.value)


def test_result_edges_say_what_is_wrong(tmp_path):
    # Result.save("") said "Device or resource busy: '.'", Result(None) failed later in repr, a 1-step
    # run's analysis spoke of an internal "x", the documented exception classes were not in the
    # package (a review)
    import aeroharvest.analysis as an

    r1 = ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.8, 1, panels=10, q0=[[0.01, 0, 0]])
    for f in (an.mean_power, an.lco_summary, an.steady_window):
        with pytest.raises(ValueError, match=r"^the run has 2 time samples \(1 step\): a steady window needs at least 3"):
            f(r1)
    for bad in ("", "."):
        with pytest.raises(ValueError, match=rf"^path must name a file, got '{re.escape(bad)}'"):
            r1.save(bad)
    with pytest.raises(TypeError, match="Result wraps an xarray Dataset"):
        ah.Result(None)
    for name in ("AtRestWarning", "CheckpointError", "ResultFileError"):
        assert name in ah.__all__ and issubclass(getattr(ah, name), Exception)
    with pytest.raises(ah.CheckpointError):
        ah.resume(tmp_path / "missing.checkpoint.nc")
    assert {"analysis", "plotting", "simulate"} <= set(dir(ah))


def test_every_number_of_the_case_attribute_has_its_unit():
    """case_units names the unit of each input a result records (the case's ~30 numbers had none)."""
    import json

    r = ah.simulate(ah.tandem(H, 2, gap=0.5), 9.0, 3, panels=4, q0=[[0.01, 0, 0], [0, 0, 0]], wake_chords=10,
                    attrs={"label": "x"})
    case, units = json.loads(r.ds.attrs["case"]), json.loads(r.ds.attrs["case_units"])
    numeric = {k for k, v in case.items() if k not in ("layout", "attrs")
               and isinstance(v, (int, float, list)) or k in ("wake_solver", "wake_chords")}
    assert numeric <= set(units), numeric - set(units)
    assert {f"layout.harvesters[].{f}" for f in case["layout"]["harvesters"][0]} <= set(units)
    assert units["speed"] == "m/s" and units["layout.harvesters[].k_theta"] == "N" and units["max_pitch"] == "rad"
    assert "attrs" not in units and "layout.positions" in units


def test_snapshots_are_timed_by_their_step_and_the_wake_circulation_is_the_shed_vortices():
    # A second mutation review (physics modules): a snapshot's time at (step - 1)·dt, and the bound
    # and wake circulation records swapped, had passed every test (the Kelvin checks see the sum only)
    h = ah.Harvester.erturk2010()
    r = ah.simulate(ah.vertical(h, 2, h.b), 9.0, 30, panels=6, q0=[[0.01, 0, 0], [-0.01, 0, 0]], snapshots=[20])
    ds = r.ds
    dt = float(ds["time"].values[1] - ds["time"].values[0])
    assert ds.snapshot_step.values.tolist() == [20]
    assert ds.snapshot_time.values[0] == pytest.approx(20 * dt, rel=1e-12)
    assert ds.snapshot_time.values[0] == pytest.approx(float(ds["time"].values[20]), rel=1e-12)
    g, plate = ds["wake_gamma"].values[0], ds["wake_plate"].values[0]
    for k in range(2):  # each plate's wake circulation at step 20 is the sum of the vortices it shed
        shed = float(np.nansum(g[plate == k]))
        assert ds["wake_circulation"].values[20, k] == pytest.approx(shed, rel=1e-9, abs=1e-15)
        assert abs(shed) > 0.0
        # Kelvin: bound + wake = 0 per plate (each starts from rest)
        assert ds["bound_circulation"].values[20, k] == pytest.approx(-shed, rel=1e-9)


def test_hammings_circuit_limit_is_a_sharp_bound():
    # circuit="hamming" is refused from dt/(R C_eq) = HAMMING_STABLE_DT_OVER_TAU on, and runs below it
    # (a review's mutant that doubled the bound had passed: only dt/RC = 8 was tried)
    from aeroharvest.simulate import HAMMING_STABLE_DT_OVER_TAU as Z

    h0 = ah.Harvester.erturk2010()
    dt = 1e-3
    for z, refused in ((1.001 * Z, True), (0.999 * Z, False), (1.3 * Z, True)):
        h = h0.replace(R=dt / (z * h0.C_eq))
        if refused:
            with pytest.raises(ValueError, match="stiff for Hamming's method"):
                ah.simulate(ah.single(h), 9.0, 2, panels=4, dt=dt, circuit="hamming")
        else:
            assert ah.simulate(ah.single(h), 9.0, 2, panels=4, dt=dt, circuit="hamming").ds.sizes["time"] == 3
