"""Sweeps: grids, the hashed store, failures, corruption, kill-and-resume, and Dask against the local pool."""

from __future__ import annotations

import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import aeroharvest
import numpy as np
import pytest
import sweep_points
import xarray as xr
from aeroharvest import cli
from aeroharvest.case import Case, CaseError, load_case
from aeroharvest.sweep import (
    ResultFileError,
    StoreError,
    Sweep,
    SweepStore,
    _payload_digest,
    as_grid,
    available_cores,
    load_result_checked,
    load_sweep,
    local_executor,
    open_sweep,
    point_hash,
    run_sweep,
)

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
# The aeroharvest that this process imported (installed or editable), not the source tree, which has
# no compiled core after a plain `pip install .`.
PYTHONPATH = os.pathsep.join([str(Path(aeroharvest.__file__).resolve().parent.parent), str(TESTS)])


@pytest.fixture(autouse=True)
def _workers_find_the_helpers(monkeypatch):
    # Spawned pool workers and dask worker processes import sweep_points and this tree's aeroharvest.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([PYTHONPATH, os.environ.get("PYTHONPATH", "")]))


def base_case() -> Case:
    return Case.from_dict({"layout": {"n": 2, "spacing_b": 1.0}, "numerics": {"panels": 20, "steps": 100}})


def small_sweep(n_speeds: int = 3) -> Sweep:
    return Sweep.grid(
        base_case(),
        {"flow.speed": [8.0 + 0.5 * i for i in range(n_speeds)], "layout.spacing_b": [1.0, 2.0]},
    )


def store_files(root: Path) -> list[str]:
    """The store's files but its lock (``.lock``, held by a running sweep, kept between runs)."""
    return sorted(p.name for p in root.iterdir() if p.name != ".lock")


def assert_same_points(a: Path, b: Path) -> None:
    """Two stores hold the same points, with identical contents bit for bit."""
    sa, sb = SweepStore(a), SweepStore(b)
    assert sa.finished() == sb.finished()
    for h in sa.finished():
        da, db = sa.load_point(h), sb.load_point(h)
        xr.testing.assert_identical(da.drop_attrs(), db.drop_attrs())
        # (attributes may differ: kernel_point records the worker's rayon thread count)
        assert _payload_digest(da.drop_attrs()) == _payload_digest(db.drop_attrs())
        for v in da.data_vars:
            assert da[v].values.tobytes() == db[v].values.tobytes()


# --- sweep definitions -----------------------------------------------------------------------------


def test_grid_is_the_cartesian_product_in_order():
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0], "harvester.R": [1e4, 1e5, 1e6]})
    assert sw.points == tuple({"flow.speed": s, "harvester.R": r} for s in (8.0, 9.0) for r in (1e4, 1e5, 1e6))
    cases = sw.cases()
    assert [c.speed for c in cases] == [8.0] * 3 + [9.0] * 3
    assert [c.harvesters()[1].R for c in cases] == [1e4, 1e5, 1e6] * 2


def test_numpy_values_are_accepted_and_hash_as_python_numbers():
    a = Sweep.grid(base_case(), {"flow.speed": np.linspace(8.0, 9.0, 3), "layout.n": np.arange(1, 3)})
    b = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0], "layout.n": [1, 2]})
    assert [point_hash(p) for p in a.point_params()] == [point_hash(p) for p in b.point_params()]
    assert json.dumps(a.point_params())  # plain JSON all the way down


def test_grid_times_explicit_points():
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]}, points=[{"layout.n": 1}, {"layout.n": 3, "initial.h": 0.01}])
    assert len(sw.points) == 4
    assert [c.n for c in sw.cases()] == [1, 3, 1, 3]


def test_hash_depends_on_the_full_parameters_only():
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]})
    p0, p1 = sw.point_params()
    assert point_hash(p0) != point_hash(p1)
    # The same case reached through other overrides, or with keys in another order, hashes the same.
    same = dict(p0, overrides={"something": "else"})
    assert point_hash(same) == point_hash(p0)
    reordered = json.loads(json.dumps(p0, sort_keys=False))
    reordered["case"] = dict(reversed(list(reordered["case"].items())))
    assert point_hash(reordered) == point_hash(p0)
    assert len(point_hash(p0)) == 64


def test_sweep_file_errors_name_file_and_key(tmp_path):
    def bad(text: str, *fragments: str) -> None:
        p = tmp_path / "s.toml"
        p.write_text(text)
        with pytest.raises(CaseError) as e:
            load_sweep(p)
        for f in (str(p), *fragments):
            assert f in str(e.value), str(e.value)

    layout = "[layout]\nspacing_b = 1\n"
    bad(layout, "[sweep]")
    bad(layout + "[sweep]\nkind = 'sim'\n", "sweep.kind", "'simulate', 'flutter'")
    bad(layout + "[sweep]\nkinds = 'simulate'\n", "sweep.kinds", "unknown key")
    bad(layout + "[sweep]\noutputs = ['flutter_speed']\n", "sweep.outputs", "mean_power")
    bad(layout + "[sweep.grid]\n'flow.sped' = [1, 2]\n", "sweep.grid.flow.sped", "not a case key")
    bad(layout + "[sweep.grid]\n'flow.speed' = 3\n", "sweep.grid.flow.speed", "non-empty list")
    bad(layout + "[sweep.grid]\n'flow.speed' = [8.0, -1.0]\n", "point 1", "flow.speed", "[0.001, 10000]")
    bad(layout + "[sweep.grid]\n'layout.spacing_b' = [1.0, 0.1]\n", "point 1", "harvesters 0 and 1")
    # NaN and inf are named by the value check (they had crashed the message's JSON)
    bad(layout + "[sweep.grid]\n'flow.speed' = [inf]\n", "point 0", "flow.speed", "[0.001, 10000]", "got inf")
    bad(layout + "[sweep.grid]\n'flow.rho' = [nan]\n", "point 0", "flow.rho", "got nan")
    # both halves of a metres/semichords pair: in one point, and across points
    bad(layout + "[sweep.grid]\n'layout.spacing_b' = [2.0]\n'layout.spacing' = [0.3]\n", "layout.spacing_b",
        "give layout.spacing (m) or layout.spacing_b (semichords), not both")
    bad(layout + "[[sweep.points]]\n'layout.spacing_b' = 3.0\n[[sweep.points]]\n'layout.spacing' = 0.5\n",
        "some points set layout.spacing (m) and some layout.spacing_b")
    # a flutter sweep over a key the flutter search does not read
    bad(layout + "[sweep]\nkind = 'flutter'\n[sweep.grid]\n'flow.speed' = [8.0, 9.0]\n", "point 0", "flow.speed",
        "the linear flutter search does not read it")
    bad(layout + "[sweep]\nkind = 'flutter'\n[sweep.grid]\n'numerics.steps' = [100, 200]\n", "numerics.steps",
        "does not read it")
    bad("[layout]\nkind = 'single'\n[sweep]\nkind = 'flutter'\n[sweep.flutter]\nmethod = 'theodorsen'\n"
        "[sweep.grid]\n'numerics.panels' = [10, 20]\n", "numerics.panels", "theodorsen flutter search does not read it")
    bad(layout + "[sweep]\nwindow = -2\n", "sweep.window")
    bad(layout + "[sweep]\nfunction = 'nope:f'\n", "sweep.function")
    bad(layout + "[sweep\n", "invalid TOML", "line 3")


def test_sweep_file_with_nested_grid_and_base(tmp_path):
    (tmp_path / "base.toml").write_text("[layout]\nspacing_b = 1.0\n[numerics]\npanels = 10\n")
    p = tmp_path / "s.toml"
    p.write_text(
        "[sweep]\nbase = 'base.toml'\nfunction = 'sweep_points:kernel_point'\n"
        "[sweep.grid.flow]\nspeed = [8.0, 9.0]\n[sweep.grid.harvester]\nR = [1e4, 2e4]\n"
    )
    sw = load_sweep(p)
    assert sw.swept_keys() == ["flow.speed", "harvester.R"]
    assert sw.base == load_case(tmp_path / "base.toml")
    assert sw.store == tmp_path / "s.sweep"
    assert len(sw.points) == 4


def test_a_window_longer_than_a_points_run_is_refused_before_any_point_runs(tmp_path):
    from aeroharvest.simulate import default_dt

    # The 50-step point runs 50 Δx/U∞ = 0.21 s, shorter than the 0.5 s window: the sweep file is
    # refused when read, naming the point, the range and the value (it had simulated every point
    # and then recorded this one as failed, again on every rerun).
    p = tmp_path / "s.toml"
    p.write_text("[layout]\nkind = 'single'\n[numerics]\npanels = 6\n[flow]\nspeed = 9.0\n"
                 "[sweep]\nwindow = 0.5\nstore = 'out'\n[sweep.grid]\n'numerics.steps' = [400, 50]\n")
    with pytest.raises(CaseError) as e:
        load_sweep(p)
    short = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 50}, "flow": {"speed": 9.0}})
    dt = default_dt(short.layout(), 9.0, 6)
    for fragment in ("sweep.window", 'point 1: {"numerics.steps":50}', f"(0, {50 * dt:g}] s", "got 0.5"):
        assert fragment in str(e.value), str(e.value)
    assert not (tmp_path / "out").exists()
    # An explicit Δt counts as given: 100 steps of 1 ms are 0.1 s. A Sweep built directly (not by
    # Sweep.grid) is refused by run_sweep before any point runs.
    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 100, "dt": 1e-3}})
    with pytest.raises(CaseError, match=r"sweep\.window: must be in \(0, 0\.1\] s .* got 0\.2"):
        Sweep.grid(base, {"flow.speed": [9.0]}, options={"window": 0.2})
    direct = Sweep(base, ({"flow.speed": 9.0},), options={"window": 0.2})
    with pytest.raises(CaseError, match="sweep.window"):
        run_sweep(direct, tmp_path / "direct", executor=_Inline(), func=_speed_times_one, progress=False)
    assert not SweepStore(tmp_path / "direct").finished()
    # The window may be the whole run: the early check and run_point's own agree to the last bit.
    whole = Sweep.grid(short, {"flow.speed": [9.0]}, options={"window": 50 * dt})
    from aeroharvest.sweep import run_point

    ds = run_point(whole.point_params()[0])
    assert ds.window_start.item() == 0.0 and np.isfinite(ds.mean_power).all()
    # "auto" (the detected steady window) has no fixed length to check.
    Sweep.grid(base, {"flow.speed": [9.0]}, options={"window": "auto"})


def test_swept_steps_drop_the_snapshots_past_the_end_as_run_steps_does():
    base = load_case(ROOT / "cases" / "paper-default.toml")  # snapshots 470, 3390, 13700
    sw = Sweep.grid(base, {"numerics.steps": [1500, 3390, 20000], "flow.speed": [8.7]})
    snaps = [c.data["output"]["snapshots"] for c in sw.cases()]
    assert snaps == [[470, 1500], [470, 3390], [470, 3390, 13700]]
    assert sw.cases() == [base.with_overrides({"flow.speed": 8.7}).with_steps(s) for s in (1500, 3390, 20000)]
    # A point whose snapshots all fit is the case it always was (its stored points keep their hash).
    assert sw.cases()[2] == base.with_overrides(sw.points[2])
    # Snapshots the sweep sets itself are checked as given.
    with pytest.raises(CaseError, match=r"output\.snapshots: item 1 = 3390 must be in \[0, 1500\]"):
        Sweep.grid(base, {"numerics.steps": [1500]}, points=[{"output.snapshots": [470, 3390]}])
    with pytest.raises(CaseError, match="output.snapshots"):
        Sweep.grid(base, {"numerics.steps": [1500], "output.snapshots": [[100, 2000]]})
    with pytest.raises(CaseError, match="numerics.steps"):  # a bad step count still names itself
        Sweep.grid(base, {"numerics.steps": [0]})


# --- running on the local pool ---------------------------------------------------------------------


def test_local_sweep_stores_every_point_and_rerun_skips(tmp_path):
    sw = small_sweep()
    rep = run_sweep(sw, tmp_path / "st", func=sweep_points.kernel_point, workers=2, progress=False)
    assert (rep.total, rep.computed, rep.skipped, rep.failed) == (6, 6, 0, 0)
    params = sw.point_params()
    st = SweepStore(tmp_path / "st")
    assert st.finished() == sorted(point_hash(p) for p in params)
    # Each stored point equals the point function run here, bit for bit.
    for p in params:
        stored = st.load_point(point_hash(p))
        direct = sweep_points.kernel_point(p)
        for v in direct.data_vars:
            assert stored[v].values.tobytes() == direct[v].values.tobytes()
        assert json.loads(stored.attrs["sweep_params"]) == p
    # The index: one entry per point, the swept parameters as coordinates.
    index = xr.open_dataset(tmp_path / "st" / "index.nc", engine="h5netcdf").load()
    assert index.sizes["point"] == 6
    np.testing.assert_array_equal(index["flow.speed"], [8.0, 8.0, 8.5, 8.5, 9.0, 9.0])
    np.testing.assert_array_equal(index["layout.spacing_b"], [1.0, 2.0] * 3)
    assert list(index.status.values) == ["completed"] * 6
    for i, p in enumerate(params):
        assert index.speed_sum[i].item() == sweep_points.kernel_point(p).speed_sum.item()
    assert index.downwash.dims == ("point", "harvester")
    assert "field" not in index  # only scalar and per-harvester outputs go into the index
    # Rerun: nothing computed, nothing changed.
    before = {n: (tmp_path / "st" / n).read_bytes() for n in store_files(tmp_path / "st") if n != "index.nc"}
    rep2 = run_sweep(sw, tmp_path / "st", func=sweep_points.kernel_point, workers=1, progress=False)
    assert (rep2.computed, rep2.skipped) == (0, 6)
    after = {n: (tmp_path / "st" / n).read_bytes() for n in store_files(tmp_path / "st") if n != "index.nc"}
    assert before == after


def test_extended_sweep_computes_only_the_new_points(tmp_path):
    run_sweep(small_sweep(2), tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    rep = run_sweep(small_sweep(3), tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    assert (rep.skipped, rep.computed) == (4, 2)


def test_failed_points_are_recorded_and_the_sweep_goes_on(tmp_path):
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.5, 8.5, 10.0]})
    rep = run_sweep(sw, tmp_path, func=sweep_points.failing_point, workers=2, progress=False)
    assert (rep.computed, rep.failed) == (2, 2)
    index = rep.index
    assert list(index.status.values) == ["completed", "failed", "completed", "failed"]
    assert "FloatingPointError: diverged at speed 9.5" in index.error[1].item()
    assert np.isnan(index.speed_sum[1]) and np.isfinite(index.speed_sum[0])
    hashes = [point_hash(p) for p in sw.point_params()]
    err = json.loads((tmp_path / f"{hashes[3]}.error.json").read_text())
    assert "diverged at speed 10.0" in err["error"] and "Traceback" in err["error"]
    assert err["params"]["case"]["flow"]["speed"] == 10.0
    assert not (tmp_path / f"{hashes[1]}.nc").exists()
    # Rerun without retry: the failures stay recorded; with retry they run again (and fail again).
    rep2 = run_sweep(sw, tmp_path, func=sweep_points.failing_point, retry_failed=False, progress=False)
    assert (rep2.skipped, rep2.computed, rep2.failed) == (4, 0, 0)
    rep3 = run_sweep(sw, tmp_path, func=sweep_points.failing_point, workers=1, progress=False)
    assert (rep3.skipped, rep3.failed) == (2, 2)
    # Once the point function works, the retried points succeed and their error records go away.
    # (Another function, by name, also recomputes the points the first one stored.)
    rep4 = run_sweep(sw, tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    assert rep4.computed == 4 and int(rep4.index.attrs["failed"]) == 0
    assert not list(tmp_path.glob("*.error.json"))


def test_a_point_function_that_returns_no_dataset_is_a_failure(tmp_path):
    rep = run_sweep(small_sweep(1), tmp_path, func=sweep_points.not_a_dataset, workers=1, progress=False)
    assert rep.failed == 2
    assert "not an xarray.Dataset" in rep.index.error[0].item()


def test_local_pool_splits_the_cores_between_workers_and_rayon(tmp_path):
    cores = available_cores()
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.1, 8.2, 8.3]})
    for workers in sorted({1, cores}):
        st = tmp_path / f"w{workers}"
        run_sweep(sw, st, func=sweep_points.threads_point, workers=workers, progress=False)
        idx = xr.open_dataset(st / "index.nc", engine="h5netcdf").load()
        threads = set(idx.rayon_threads.values.tolist())
        assert threads == {cores // workers}
        assert workers * max(threads) <= cores
    with pytest.raises(ValueError, match="workers must be in"):
        local_executor(workers=cores + 1)
    with pytest.raises(ValueError, match="must not exceed"):
        local_executor(workers=1, threads=cores + 1)


def test_zero_workers_or_threads_is_an_error_not_the_default(tmp_path, capsys):
    # `workers or cores` had made 0 the default, while -3 was an error; None is the default.
    cores = available_cores()
    with pytest.raises(ValueError, match=rf"workers must be in \[1, {cores}\].*got 0"):
        local_executor(workers=0)
    with pytest.raises(ValueError, match=rf"threads must be in \[1, {cores}\].*got 0"):
        local_executor(workers=1, threads=0)
    with pytest.raises(ValueError, match="threads must be in"):
        local_executor(threads=-2)
    with pytest.raises(ValueError, match="workers must be in"):  # refused before the store is touched
        run_sweep(small_sweep(1), tmp_path / "st", func=sweep_points.kernel_point, workers=0, progress=False)
    assert not (tmp_path / "st").exists()
    p = tmp_path / "s.toml"
    p.write_text("[layout]\nspacing_b = 1.0\n[numerics]\npanels = 6\n"
                 "[sweep]\nfunction = 'sweep_points:kernel_point'\n[sweep.grid]\n'flow.speed' = [8.0]\n")
    for flag in ("--workers", "--threads"):
        assert cli.main(["sweep", str(p), flag, "0", "--no-progress", "--no-plot"]) == 2
        assert f"{flag[2:]} must be in [1, " in capsys.readouterr().err
    pytest.importorskip("distributed")
    from aeroharvest.sweep import dask_executor

    for bad in (0, "2", 1.5, 10_000):
        with pytest.raises(ValueError, match=r"workers \(local dask worker processes\) must be an integer in \[1, "):
            dask_executor(workers=bad)
    # the local pool's rule (a walkthrough's --dask --threads 100 had run), and a scheduler's workers
    # are sized where they start: --workers/--threads with --scheduler, or an empty address, are errors
    with pytest.raises(ValueError, match=r"must not exceed the|threads \(Rust threads per local dask worker\)"):
        dask_executor(workers=available_cores(), threads=2)
    for kw, said in (({"address": ""}, "scheduler: give an address"),
                     ({"address": "tcp://127.0.0.1:1", "workers": 1}, "a scheduler's workers are sized where"),
                     ({"address": "tcp://127.0.0.1:1", "threads": 1}, "a scheduler's workers are sized where")):
        with pytest.raises(ValueError, match=said):
            dask_executor(**kw)
    assert cli.main(["sweep", str(p), "--scheduler", "", "--no-progress", "--no-plot"]) == 2
    assert "scheduler: give an address" in capsys.readouterr().err


def test_pool_uses_spawn():
    ex = local_executor(workers=1)
    try:
        assert ex._mp_context.get_start_method() == "spawn"
    finally:
        ex.shutdown()


# --- corrupted files -------------------------------------------------------------------------------


@pytest.fixture
def finished_store(tmp_path):
    sw = small_sweep(1)
    run_sweep(sw, tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    return sw, SweepStore(tmp_path)


def test_the_index_says_which_window_its_steady_flag_reads(tmp_path):
    sw = small_sweep(1)
    rep = run_sweep(sw, tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    assert rep.index.attrs["window"] == "auto"
    from aeroharvest.sweep import build_index

    p = dict(sw.point_params()[0], options={"window": 2.5})
    assert build_index([p], ["h"], {}, {}).attrs["window"] == "the last 2.5 s"


def test_store_files_get_the_modes_open_would_give(tmp_path, monkeypatch):
    # mkstemp makes private (0600) files; the store's points and index are the user's like any output
    # (the mode is the umask's, read once at import; 0o644 here so that 0600 cannot pass)
    from aeroharvest import integrity

    umask = os.umask(0o022)
    os.umask(umask)
    assert integrity.FILE_MODE == 0o666 & ~umask
    monkeypatch.setattr(integrity, "FILE_MODE", 0o644)  # the one atomic writer the store shares
    run_sweep(small_sweep(1), tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    st = SweepStore(tmp_path)
    for path in (st.point_path(st.finished()[0]), st.index_path):
        assert path.stat().st_mode & 0o777 == 0o644, path


def test_a_point_file_read_as_a_result_says_what_it_is(finished_store):
    from aeroharvest.results import Result, ResultFileError

    _, st = finished_store
    with pytest.raises(ResultFileError, match=r"a sweep point file holding the sweep's outputs.*index\.nc"):
        Result.load(st.point_path(st.finished()[0]))


def test_truncated_point_file_is_an_error_and_is_recomputed(finished_store):
    sw, st = finished_store
    h = st.finished()[0]
    good = st.load_point(h)
    path = st.point_path(h)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(StoreError, match=r"no checksum trailer; the file is truncated") as e:
        st.load_point(h)
    assert h in str(e.value)
    with pytest.warns(UserWarning, match="moved aside"):
        rep = run_sweep(sw, st.root, func=sweep_points.kernel_point, workers=1, progress=False)
    assert (rep.recomputed_corrupt, rep.computed, rep.skipped) == (1, 1, 1)
    xr.testing.assert_identical(st.load_point(h).drop_attrs(), good.drop_attrs())
    assert (st.root / f"{h}.nc.corrupt").exists()


def test_a_point_file_annotated_by_another_tool_says_so_and_is_recomputed(finished_store):
    # HDF5 opened for writing (h5py, netCDF4 in "a" mode) cuts the file at its own end: the trailer
    # goes, and the message says who did it rather than "truncated".
    import h5py

    sw, st = finished_store
    h = st.finished()[0]
    with h5py.File(st.point_path(h), "a") as f:
        f.attrs["comment"] = "my note"
    with pytest.raises(StoreError, match="rewritten by another tool .*annotate a copy instead"):
        st.load_point(h)
    with pytest.warns(UserWarning, match="rewritten by another tool"):
        rep = run_sweep(sw, st.root, func=sweep_points.kernel_point, workers=1, progress=False)
    assert (rep.recomputed_corrupt, rep.computed) == (1, 1)


def test_store_coordinates_have_no_fill_value(finished_store):
    # CF allows no missing values in coordinates; the store's writer follows write_netcdf's rule.
    import h5py

    _, st = finished_store
    for path in (st.index_path, *map(st.point_path, st.finished())):
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            floats = [n for n, c in ds.coords.items() if c.dtype.kind == "f"]
        assert floats or path != st.index_path  # the index's swept parameters
        with h5py.File(path, "r") as f:
            assert all("_FillValue" not in f[n].attrs for n in floats), (path, floats)


def test_flipped_bytes_in_the_data_are_detected(finished_store):
    """A bit flip inside a value array leaves a readable HDF5 file: the checksums catch it."""
    _, st = finished_store
    h = st.finished()[0]
    ds = st.load_point(h)
    path = st.point_path(h)
    raw = bytearray(path.read_bytes())
    needle = ds["field"].values.tobytes()[:16]
    at = bytes(raw).find(needle)
    assert at > 0, "the field's bytes are stored uncompressed"
    raw[at + 3] ^= 0x40
    path.write_bytes(bytes(raw))
    with pytest.raises(StoreError, match="checksum mismatch"):
        st.load_point(h)
    # Without the file checksum, the digest of the decoded contents still sees it.
    with pytest.raises(ResultFileError, match="payload_sha256"):
        load_result_checked(path, variables=(), marker="payload_sha256", checksum="none")


def test_a_point_file_under_the_wrong_name_is_rejected(finished_store):
    _, st = finished_store
    a, b = st.finished()
    os.replace(st.point_path(a), st.point_path(b))
    with pytest.raises(StoreError, match="holds point"):
        st.load_point(b)


def test_load_result_checked(tmp_path):
    t = np.arange(4.0)
    full = xr.Dataset(
        {v: (("time", "harvester"), np.ones((4, 2))) for v in ("h", "theta", "V", "hdot", "thetadot", "lift", "moment", "power")},
        coords={"time": t},
        attrs={"status": "completed", "steps_completed": 3},
    )
    full.to_netcdf(tmp_path / "ok.nc", engine="h5netcdf")
    ds = load_result_checked(tmp_path / "ok.nc", require_completed=True)
    np.testing.assert_array_equal(ds.h.values, 1.0)

    full.drop_vars("lift").to_netcdf(tmp_path / "nolift.nc", engine="h5netcdf")
    with pytest.raises(ResultFileError, match="missing variables lift"):
        load_result_checked(tmp_path / "nolift.nc")

    full.drop_attrs().to_netcdf(tmp_path / "nomark.nc", engine="h5netcdf")
    with pytest.raises(ResultFileError, match="no completion marker attribute 'status'"):
        load_result_checked(tmp_path / "nomark.nc")

    diverged = full.copy()
    diverged.attrs["status"] = "diverged at step 2"
    diverged.to_netcdf(tmp_path / "div.nc", engine="h5netcdf")
    assert load_result_checked(tmp_path / "div.nc").attrs["status"] == "diverged at step 2"
    with pytest.raises(ResultFileError, match="did not complete"):
        load_result_checked(tmp_path / "div.nc", require_completed=True)

    data = (tmp_path / "ok.nc").read_bytes()
    for cut in (0, 10, len(data) // 3, len(data) - 100):
        (tmp_path / "cut.nc").write_bytes(data[:cut])
        with pytest.raises(ResultFileError, match="truncated or corrupted"):
            load_result_checked(tmp_path / "cut.nc")
    (tmp_path / "text.nc").write_text("not netcdf")
    with pytest.raises(ResultFileError):
        load_result_checked(tmp_path / "text.nc")
    with pytest.raises(ResultFileError, match="no such result file"):
        load_result_checked(tmp_path / "missing.nc")


def test_payload_digest_sees_values_and_shapes():
    a = xr.Dataset({"x": ("n", np.array([1.0, 2.0]))})
    assert _payload_digest(a) == _payload_digest(a.copy(deep=True))
    assert _payload_digest(a) != _payload_digest(xr.Dataset({"x": ("n", np.array([1.0, np.nextafter(2.0, 3.0)]))}))
    assert _payload_digest(a) != _payload_digest(xr.Dataset({"x": (("n", "m"), np.array([[1.0, 2.0]]))}))


# --- kill and resume -------------------------------------------------------------------------------

KILLED_SWEEP = textwrap.dedent(
    """
    import sys
    from aeroharvest.case import Case
    from aeroharvest.sweep import Sweep, run_sweep
    import sweep_points

    base = Case.from_dict({"layout": {"n": 2, "spacing_b": 1.0}, "numerics": {"panels": 20}})
    sw = Sweep.grid(base, {"flow.speed": [8.0 + 0.1 * i for i in range(6)], "layout.spacing_b": [1.0, 2.0]})
    if __name__ == "__main__":
        run_sweep(sw, sys.argv[1], func=getattr(sweep_points, sys.argv[2]), workers=int(sys.argv[3]),
                  progress=False, index_interval=0.0)
    """
)


def test_sigkill_mid_sweep_then_resume(tmp_path, monkeypatch):
    script = tmp_path / "killed_sweep.py"
    script.write_text(KILLED_SWEEP)
    store = tmp_path / "store"
    env = dict(os.environ, SWEEP_TEST_SLEEP="0.4")
    proc = subprocess.Popen(
        [sys.executable, str(script), str(store), "slow_point", "2"], env=env, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if store.exists() and len(SweepStore(store).finished()) >= 3:
                break
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.02)
        else:
            pytest.fail("no point was written within 120 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers: one process group
        proc.wait()
    done_at_kill = len(SweepStore(store).finished())
    assert 3 <= done_at_kill < 12, done_at_kill

    # A writer killed in the middle of a write leaves only a temporary file: make sure one is there.
    (store / ".tmp-killed.nc").write_bytes(b"\x89HDF\r\n\x1a\n partial")

    # Resume (no pause now) and compare with an uninterrupted sweep.
    monkeypatch.setenv("SWEEP_TEST_SLEEP", "0")
    ns: dict = {"__name__": "killed_sweep"}
    exec(compile(KILLED_SWEEP, "killed_sweep", "exec"), ns)  # noqa: S102 (the test's own script, run as a user's would be)
    sw = ns["sw"]
    rep = run_sweep(sw, store, func=sweep_points.slow_point, workers=2, progress=False)
    assert rep.skipped == done_at_kill and rep.computed == 12 - done_at_kill and rep.failed == 0
    ref = tmp_path / "ref"
    run_sweep(sw, ref, func=sweep_points.kernel_point, workers=2, progress=False)

    hashes = sorted(point_hash(p) for p in sw.point_params())
    assert store_files(store) == sorted([f"{h}.nc" for h in hashes] + ["index.nc"])  # each point once, no debris
    for h in hashes:
        load_result_checked(store / f"{h}.nc", variables=("speed_sum", "downwash", "field"), marker="payload_sha256")
    assert_same_points(store, ref)
    a = xr.open_dataset(store / "index.nc", engine="h5netcdf").load()
    b = xr.open_dataset(ref / "index.nc", engine="h5netcdf").load()
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


# --- dask ---------------------------------------------------------------------------------------------


def test_dask_local_cluster_matches_the_local_pool_bit_for_bit(tmp_path):
    pytest.importorskip("distributed")
    sw = small_sweep(3)
    run_sweep(sw, tmp_path / "pool", func=sweep_points.kernel_point, workers=2, progress=False)
    import signal

    from aeroharvest.sweep import dask_executor

    handler = signal.getsignal(signal.SIGINT)
    executor, close = dask_executor(workers=2, threads=1)  # the --dask cluster
    try:
        assert signal.getsignal(signal.SIGINT) is handler  # ours is back
        rep = run_sweep(sw, tmp_path / "dask", executor=executor, func=sweep_points.kernel_point, progress=False)
        pids = set(executor._client.run(os.getpid).values())
        if Path("/proc/self/status").exists():  # Linux: the workers ignore SIGINT (the sweep handles Ctrl-C)
            for pid in pids:
                ign = next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines() if ln.startswith("SigIgn"))
                assert int(ign.split()[1], 16) >> (signal.SIGINT - 1) & 1, pid
        # with a Client active in this process, a result is saved and read back (its in-memory
        # serialisation had taken a distributed lock named after a BytesIO: RuntimeError, or a hang)
        import aeroharvest as ah
        from aeroharvest.integrity import netcdf_bytes

        res = ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.0, 5, panels=6)
        assert netcdf_bytes(res.ds) is not None  # in memory (the safe path on a full disk), with a plain lock
        assert ah.Result.load(res.save(tmp_path / "with_client.nc")).ds["h"].equals(res.ds["h"])
    finally:
        close()
    assert rep.computed == 6 and rep.failed == 0
    assert os.getpid() not in pids and len(pids) == 2  # the points really ran in 2 worker processes
    assert_same_points(tmp_path / "pool", tmp_path / "dask")


def test_real_flutter_sweep_is_bit_identical_on_the_pool_and_on_dask(tmp_path):
    # The linear flutter points go through LAPACK (mode shapes), whose last bits depend on its thread
    # count: both executors must run it with one BLAS thread per worker.
    distributed = pytest.importorskip("distributed")
    (tmp_path / "f.toml").write_text(
        "[layout]\nkind = 'vertical'\nn = 2\nspacing_b = 1.0\n[numerics]\npanels = 10\n"
        "[sweep]\nkind = 'flutter'\noutputs = ['flutter_speed']\n[sweep.flutter]\nmethod = 'linear'\n"
        "[sweep.grid]\n'layout.spacing_b' = [1.0, 2.0, 5.0]\n"
    )
    sw = load_sweep(tmp_path / "f.toml")
    run_sweep(sw, tmp_path / "pool", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, env={"RAYON_NUM_THREADS": "1"}
    ) as cluster, distributed.Client(cluster) as client:
        run_sweep(sw, tmp_path / "dask", executor=client.get_executor(), progress=False)
    a = xr.load_dataset(tmp_path / "pool" / "index.nc")
    b = xr.load_dataset(tmp_path / "dask" / "index.nc")
    assert np.all(np.isfinite(a["flutter_speed"].values))
    for name in a.data_vars:
        if a[name].dtype.kind == "f":
            assert a[name].values.tobytes() == b[name].values.tobytes(), name


# --- command line -----------------------------------------------------------------------------------


def test_cli_sweep(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(
        "[layout]\nspacing_b = 1.0\n[numerics]\npanels = 10\n"
        "[sweep]\nfunction = 'sweep_points:failing_point'\nstore = 'out'\n"
        "[sweep.grid]\n'flow.speed' = [8.0, 9.5]\n"
    )
    rc = cli.main(["sweep", str(p), "--workers", "1", "--no-progress", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1  # one point failed
    assert out["points"] == 2 and out["computed"] == 1 and out["failed"] == 1
    assert list(out["failed_points"]) == ["1"] and out["failed_points"]["1"]  # why, as the text output says
    assert Path(out["store"]) == tmp_path / "out"
    assert out["figure"] == str(tmp_path / "out" / "index.png") and (tmp_path / "out" / "index.png").stat().st_size
    rc = cli.main(["sweep", str(p), "--no-progress", "--skip-failed"])
    assert rc == 1 and "failed point 1" in capsys.readouterr().out
    assert cli.main(["sweep", str(p), "--workers", "999", "--no-progress"]) == 2
    assert "workers must be in" in capsys.readouterr().err
    (tmp_path / "bad.toml").write_text("[sweep]\nkind = 3\n")
    assert cli.main(["sweep", str(tmp_path / "bad.toml")]) == 2
    assert "sweep.kind" in capsys.readouterr().err


# --- the default point function, against stand-ins for simulate and flutter_speed -------------------


class _FakeResult:
    def __init__(self, ds: xr.Dataset) -> None:
        self.ds = ds

    def mean_power(self, window=None):
        p = self.ds.power
        if window is not None:
            p = p.sel(time=slice(float(self.ds.time[-1]) - window, None))
        return p.mean("time").values


def _fake_simulate(calls):
    def simulate(layout, speed, steps, *, panels, dt, delta, rho, q0, qdot0, tol, max_iterations, snapshots, **other):
        calls.append({"layout": layout, "speed": speed, "steps": steps, "panels": panels, "q0": q0, "rho": rho, "dt": dt})
        t = np.linspace(0.0, 10.0, 1001)
        k = layout.n
        amp = np.arange(1, k + 1) * 0.01
        h = amp * np.sin(2 * np.pi * t)[:, None]
        hdot = amp * 2 * np.pi * np.cos(2 * np.pi * t)[:, None]
        V = 10.0 * np.sin(2 * np.pi * t)[:, None] * np.ones(k)
        R = np.array([x.R for x in layout.harvesters])
        ds = xr.Dataset(
            {"h": (("time", "harvester"), h), "hdot": (("time", "harvester"), hdot),
             "theta": (("time", "harvester"), 2 * h), "thetadot": (("time", "harvester"), 2 * hdot),
             "V": (("time", "harvester"), V), "power": (("time", "harvester"), V**2 / R)},
            coords={"time": t, "harvester": np.arange(k)},
            attrs={"status": "completed", "case": "{}"},
        )
        return _FakeResult(ds)

    return simulate


def test_run_point_simulate_passes_the_case_and_keeps_the_outputs(monkeypatch):
    import aeroharvest
    from aeroharvest.sweep import run_point

    calls: list = []
    monkeypatch.setattr(aeroharvest, "simulate", _fake_simulate(calls), raising=False)
    sw = Sweep.grid(load_case(ROOT / "cases" / "paper-default.toml"), {"harvester.R": [5e4, 2e5]},
                    outputs=["mean_power", "lco_amplitude"], options={"window": 5.0})
    p = sw.point_params()[1]
    ds = run_point(p)
    (call,) = calls
    assert call["speed"] == 8.7 and call["steps"] == 13700 and call["panels"] == 30 and call["dt"] is None
    np.testing.assert_array_equal(call["q0"][:, 0], [0.02, -0.02])
    assert all(h.R == 2e5 for h in call["layout"].harvesters)
    # V = 10 sin(2πt) over whole periods: mean power V0²/(2R).
    np.testing.assert_allclose(ds.mean_power, 100 / (2 * 2e5), rtol=2e-3)
    np.testing.assert_allclose(ds.lco_h, [0.01, 0.02], rtol=1e-6)
    np.testing.assert_allclose(ds.lco_theta, [0.02, 0.04], rtol=1e-6)
    assert (ds.window_start.item(), ds.window_end.item(), ds.steady_detected.item()) == (5.0, 10.0, False)
    assert ds.window_start.attrs["units"] == "s"
    # the stand-in's amplitudes are constant: a limit cycle's growth rate, 0
    np.testing.assert_allclose(ds.growth_rate, 0.0, atol=1e-9)
    assert ds.growth_rate.attrs["units"] == "1/s"
    # "auto": the detected steady window; the stand-in's 10 cycles hold only 8 between upward
    # crossings, fewer than steady_state's 10, so it falls back to the last quarter, flagged.
    auto = run_point(dict(p, options={"window": "auto"}))
    assert (auto.window_start.item(), auto.window_end.item(), auto.steady_detected.item()) == (7.5, 10.0, False)
    np.testing.assert_allclose(auto.mean_power, 100 / (2 * 2e5), rtol=2e-3)
    np.testing.assert_allclose(auto.lco_h, [0.01, 0.02], rtol=1e-6)
    with pytest.raises(ValueError, match="sweep.window"):
        run_point(dict(p, options={"window": 20.0}))  # longer than the 10 s run
    assert "h" not in ds  # "result" not asked for: only the outputs are kept
    full = run_point(dict(p, outputs=["result"]))
    assert "h" in full and full.sizes["time"] == 1001


def test_run_point_says_a_mean_power_over_less_than_one_voltage_cycle(monkeypatch, recwarn):
    """A fresh user's review, 2026-12-25: the demo sweep's windows held less than one voltage cycle,
    and the only sign was a worker's UserWarning on stderr naming no point; the index had no count."""
    import aeroharvest
    from aeroharvest.sweep import build_index, point_variables, run_point

    monkeypatch.setattr(aeroharvest, "simulate", _fake_simulate([]), raising=False)
    sw = Sweep.grid(load_case(ROOT / "cases" / "paper-default.toml"), {"harvester.R": [5e4, 2e5]},
                    outputs=["mean_power"], options={"window": 5.0})
    p = sw.point_params()[1]
    whole, short = run_point(p), run_point(dict(p, options={"window": 0.5}))  # V's period is 1 s
    assert whole.mean_power_cycles.values.tolist() == [4.0, 4.0] and "mean_power_note" not in whole.attrs
    assert short.mean_power_cycles.values.tolist() == [0.0, 0.0]
    assert "less than one whole voltage cycle of harvesters 0, 1" in short.attrs["mean_power_note"]
    assert short.mean_power_cycles.attrs["units"] == "1" and "biased" in short.mean_power_cycles.attrs["comment"]
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]  # said by the point, not warned
    old = whole.drop_vars("mean_power_cycles")  # a point stored before the count existed
    index = build_index([p, p, p], ["a", "b", "c"], {"a": whole, "b": short, "c": old}, {},
                        expected=point_variables("simulate", ["mean_power"]), harvesters=2)
    np.testing.assert_array_equal(index.mean_power_cycles.values, [[4.0, 4.0], [0.0, 0.0], [np.nan, np.nan]])
    from aeroharvest.cli import _partial_cycle_points, _uncounted_points

    assert _partial_cycle_points(index) == [1] and _uncounted_points(index) == [2]


def test_run_point_flutter(monkeypatch):
    import dataclasses

    import aeroharvest
    from aeroharvest.sweep import run_point

    @dataclasses.dataclass
    class FR:
        speed: float | None
        frequency: float | None
        pitch_plunge: tuple = (0.55, 0.56)
        diagnostics: dict = dataclasses.field(default_factory=lambda: {"uncertainty": 0.043})

    seen = {}

    def flutter_speed(layout, panels, rho, method="linear"):
        seen.update(n=layout.n, panels=panels, rho=rho, method=method)
        return FR(None, None) if np.ptp(layout.positions[:, 1]) > 2.0 else FR(7.78, 5.0)

    monkeypatch.setattr(aeroharvest, "flutter_speed", flutter_speed, raising=False)
    sw = load_sweep(ROOT / "cases" / "fig8-time.toml")
    ds = run_point(sw.point_params()[0])
    assert seen == {"n": 2, "panels": 30, "rho": 1.225, "method": "time"}
    assert ds.flutter_speed.item() == 7.78 and ds.flutter_frequency.item() == 5.0
    # the time method's ± is kept (a walkthrough found it only in `aeroharvest flutter`'s output)
    assert ds.flutter_speed_uncertainty.item() == 0.043 and ds.flutter_speed_uncertainty.attrs["units"] == "m/s"
    from aeroharvest.sweep import point_variables

    assert "flutter_speed_uncertainty" in point_variables("flutter", [], "time")
    assert "flutter_speed_uncertainty" not in point_variables("flutter", [], "linear")
    np.testing.assert_array_equal(ds.pitch_plunge, [0.55, 0.56])
    assert "voltage_plunge" not in ds
    far = Sweep.grid(sw.base, {"layout.spacing_b": [20.0]}, kind="flutter", options=sw.options).point_params()[0]
    ds = run_point(far)
    assert np.isnan(ds.flutter_speed.item()) and ds.attrs["status"].startswith("no flutter")
    assert np.isnan(ds.flutter_speed_uncertainty.item())


def test_a_flutter_index_tells_a_static_divergence_from_flutter():
    """An API user's review, 2026-12-25: a divergence point (flutter_speed at 0 Hz) was "completed" in
    the index like a flutter point; only its point file's attribute said which."""
    from aeroharvest import plotting as pl
    from aeroharvest.sweep import build_index, run_point

    base = Case.from_dict({"numerics": {"panels": 8}, "layout": {"kind": "vertical", "n": 2, "spacing_b": 2.0}},
                          for_simulation=False)
    sw = Sweep.grid(base, {"harvester.a": [-0.5, 0.5]}, kind="flutter",
                    options={"flutter": {"speed_range": [2.0, 12.0], "convergence_check": False}})
    params = sw.point_params()
    outs = {str(i): run_point(p) for i, p in enumerate(params)}
    index = build_index(params, ["0", "1"], outs, {})
    assert index.flutter_status.values.tolist() == ["flutter", "divergence"]
    assert index.flutter_frequency.values[0] > 0 and index.flutter_frequency.values[1] == 0.0
    assert "static divergence" in index.flutter_status.attrs["comment"]
    fig = pl.sweep_figure(index)
    ax = next(a for a in fig.get_axes() if a.get_ylabel().startswith("flutter speed"))
    (ring,) = [ln for ln in ax.get_lines() if ln.get_marker() == "D"]
    assert ring.get_xdata().tolist() == [0.5] and "static divergence" in ring.get_label()


def test_a_flutter_point_keeps_the_modes_shape():
    # the paper's pair flutters anti-phase with equal plunges: the index can tell the mode family
    from aeroharvest.sweep import run_point

    sw = load_sweep(ROOT / "cases" / "fig8-time.toml")
    base = sw.base.with_overrides({"numerics.panels": 10})
    p = Sweep.grid(base, {"layout.spacing_b": [1.0]}, kind="flutter").point_params()[0]
    ds = run_point(dict(p, options={"flutter": {"method": "linear"}}))
    import aeroharvest

    direct = aeroharvest.flutter_speed(base.layout(), panels=10)
    assert ds.flutter_speed.item() == direct.speed  # the point is flutter_speed's own answer
    np.testing.assert_allclose(ds.plunge_amplitude, [1.0, 1.0], rtol=1e-9)
    assert sorted(abs(ds.plunge_phase.values).round(6).tolist()) == [0.0, 180.0]
    assert ds.plunge_phase.attrs["units"] == "degree" and ds.plunge_amplitude.attrs["units"] == "1"


def test_a_flutter_point_keeps_the_results_status_and_caveat():
    # a divergence whose flutter search a 1-chord wake stopped short of it: the point says so beside
    # its number (a sweep had kept the speed alone)
    from aeroharvest.sweep import run_point

    base = Case.from_dict({"layout": {"kind": "vertical", "spacing_b": 1.0}, "harvester": {"d_h": 200.0}},
                          for_simulation=False)
    p = Sweep.grid(base, {"layout.spacing_b": [1.0]}, kind="flutter").point_params()[0]
    ds = run_point(dict(p, options={"flutter": {"wake_chords": 1.0}}))
    assert ds.flutter_speed.item() == pytest.approx(18.5181, abs=1e-4) and ds.flutter_frequency.item() == 0.0
    assert ds.attrs["flutter_status"] == "divergence"
    assert ds.attrs["flutter_note"].startswith("flutter searched up to 16.5376 m/s only")


def test_missing_simulator_fails_before_any_point(tmp_path, monkeypatch):
    import aeroharvest

    monkeypatch.delattr(aeroharvest, "simulate", raising=False)
    with pytest.raises(RuntimeError, match="aeroharvest.simulate"):
        run_sweep(small_sweep(1), tmp_path, progress=False)


def test_index_pads_per_harvester_outputs_and_keeps_list_parameters(tmp_path):
    sw = Sweep.grid(
        base_case(),
        points=[{"layout.n": 1, "initial.h": [0.01]}, {"layout.n": 3, "initial.h": [0.01, 0.0, -0.01]}],
    )
    rep = run_sweep(sw, tmp_path, func=sweep_points.kernel_point, workers=1, progress=False)
    index = xr.open_dataset(tmp_path / "index.nc", engine="h5netcdf").load()
    assert index.downwash.shape == (2, 3)
    assert np.isfinite(index.downwash[0, 0]) and np.isnan(index.downwash[0, 1:]).all()
    assert np.isfinite(index.downwash[1]).all()
    np.testing.assert_array_equal(index["layout.n"], [1, 3])
    assert [json.loads(s) for s in index["initial.h"].values] == [[0.01], [0.01, 0.0, -0.01]]
    xr.testing.assert_identical(index.drop_attrs(), rep.index.drop_attrs())


def test_progress_bar_shows_done_failed_left(tmp_path, capsys):
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.5, 8.5]})
    run_sweep(sw, tmp_path, func=sweep_points.failing_point, workers=1, progress=True)
    err = capsys.readouterr().err
    assert "3/3" in err and "done=2" in err and "failed=1" in err and "left=0" in err
    assert "point/s" in err or "s/point" in err  # the rate tqdm uses for its ETA


def test_real_simulate_sweep_on_the_pool(tmp_path):
    """run_point with the real simulator, in spawned workers: a stopped run is an outcome, not a failure."""
    import aeroharvest as ah
    from aeroharvest.sweep import run_point

    base = Case.from_dict(
        {
            "layout": {"kind": "single"},
            "numerics": {"panels": 8, "steps": 150},
            "initial": {"h": 0.001},
            "limits": {"max_plunge": 0.0015},
        }
    )
    # 8 m/s decays (below flutter); 14 m/s grows past the 1.5 mm bound and stops near step 86.
    sw = Sweep.grid(base, {"flow.speed": [8.0, 14.0]}, outputs=["mean_power", "result"], options={"window": 0.1})
    rep = run_sweep(sw, tmp_path, workers=2, progress=False)
    assert (rep.computed, rep.failed) == (2, 0)
    idx = rep.index
    assert idx["flow.speed"].attrs["units"] == "m/s"  # the swept key carries the schema's units
    assert idx.run_status[0].item() == "completed"
    assert "out of bounds" in idx.run_status[1].item()
    # the index's status tells the stopped run (NaN outputs) from the completed one
    assert list(idx.status.values) == ["completed", "stopped"]
    assert (idx.attrs["completed"], idx.attrs["stopped"], idx.attrs["failed"]) == (1, 1, 0)
    assert rep.stopped_points == {1: idx.run_status[1].item()}  # why it stopped, in the summary
    assert np.isfinite(idx.mean_power[0, 0]) and np.isnan(idx.mean_power[1, 0])
    st = SweepStore(tmp_path)
    p0, p1 = sw.point_params()
    slow = st.load_point(point_hash(p0))
    # The stored Result equals a run here, bit for bit, and its mean power is Result.mean_power's.
    here = ah.simulate(*sw.cases()[0].simulate_args(), **sw.cases()[0].simulate_kwargs())
    assert slow["h"].values.tobytes() == here.ds["h"].values.tobytes()
    assert idx.mean_power[0, 0].item() == float(here.mean_power(0.1)[0])  # whole cycles of the last 0.1 s
    stopped = st.load_point(point_hash(p1))
    assert stopped.attrs["steps_completed"] < 150 and np.all(np.isfinite(stopped["h"].values))
    xr.testing.assert_identical(run_point(p1).drop_attrs(), stopped.drop_attrs())


def test_cli_sweep_on_a_scheduler_address_matches_the_local_pool(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    p = tmp_path / "s.toml"
    p.write_text(
        "[layout]\nspacing_b = 1.0\n[numerics]\npanels = 12\n"
        "[sweep]\nfunction = 'sweep_points:kernel_point'\n"
        "[sweep.grid]\n'flow.speed' = [8.0, 9.0]\n'harvester.R' = [1e4, 1e5]\n"
    )
    assert cli.main(["sweep", str(p), "--store", str(tmp_path / "pool"), "--workers", "2", "--no-progress"]) == 0
    # Default RAYON_NUM_THREADS in these workers (2 threads each, unlike the pool's 1): the Rust core's
    # results do not depend on the thread count, so the points still agree bit for bit.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        rc = cli.main(["sweep", str(p), "--store", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address,
                       "--no-progress", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["computed"] == 4
    assert_same_points(tmp_path / "pool", tmp_path / "dask")


def test_a_worker_that_dies_fails_only_its_own_point(tmp_path):
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.5, 9.0, 8.2, 8.7]})
    rep = run_sweep(sw, tmp_path, func=sweep_points.crashing_point, workers=2, progress=False)
    status = dict(zip(rep.index["flow.speed"].values.tolist(), rep.index.status.values.tolist()))
    assert status == {8.0: "completed", 8.5: "completed", 9.5: "failed", 9.0: "completed", 8.2: "completed", 8.7: "completed"}
    assert "died while running this point alone" in rep.index.error.values[2]
    assert (rep.computed, rep.failed) == (5, 1)


from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # h5netcdf's __del__ after a failed open
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    n=st.integers(1, 50),
    seed=st.integers(0, 2**32 - 1),
    where=st.floats(0.0, 1.0, exclude_max=True),
    bit=st.integers(0, 7),
)
def test_any_flipped_bit_is_detected_or_harmless(tmp_path_factory, n, seed, where, bit):
    """Property: after one bit of a point file is flipped anywhere, the reader raises StoreError
    (some flips make HDF5 itself hang, so the file's checksum is checked before HDF5 reads it)."""
    rng = np.random.default_rng(seed)
    ds = xr.Dataset(
        {"x": ("i", rng.standard_normal(n)), "k": ("i", rng.integers(-5, 5, n)), "s": ((), float(rng.random()))},
        attrs={"note": "abc", "steps": n},
    )
    st_ = SweepStore(tmp_path_factory.mktemp("flip"))
    st_.write_point("p", {"seed": seed}, ds)
    good = st_.load_point("p")
    np.testing.assert_array_equal(good["x"].values, ds["x"].values)  # the intact file reads back
    path = st_.point_path("p")
    raw = bytearray(path.read_bytes())
    raw[int(where * len(raw))] ^= 1 << bit
    path.write_bytes(bytes(raw))
    with pytest.raises(StoreError, match="checksum"):  # every flip, before HDF5 parses the file
        st_.load_point("p")


def test_a_file_that_hangs_hdf5_is_refused_before_hdf5_reads_it(tmp_path):
    """tests/data/hdf5-attribute-hang.nc makes HDF5 loop forever on its attributes; with the checksum
    required it is refused at once (as a store file without a trailer, or with a wrong one)."""
    bad = (TESTS / "data" / "hdf5-attribute-hang.nc").read_bytes()
    p = tmp_path / "bad.nc"
    p.write_bytes(bad)
    t = time.perf_counter()
    with pytest.raises(ResultFileError, match="no checksum trailer"):
        load_result_checked(p, variables=(), checksum="required")
    p.write_bytes(bad + b"\naeroharvest-sha256:" + b"0" * 64 + b"\n")
    with pytest.raises(ResultFileError, match="checksum mismatch"):
        load_result_checked(p, variables=())
    assert time.perf_counter() - t < 5.0


def test_a_machinery_failure_is_a_failed_point_not_an_outcome(monkeypatch):
    import aeroharvest
    from aeroharvest.results import Result
    from aeroharvest.sweep import run_point

    ds = xr.Dataset({"h": (("time", "harvester"), np.zeros((3, 1)))},
                    coords={"time": [0.0, 1.0, 2.0], "harvester": [0]}, attrs={"status": "x"})

    def broken(*a, **k):
        raise aeroharvest.SimulationError("step 2 failed: MemoryError: ", Result(ds), physical=False)

    monkeypatch.setattr(aeroharvest, "simulate", broken, raising=False)
    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    p = Sweep.grid(base, {"flow.speed": [9.0]}, outputs=["mean_power"]).point_params()[0]
    with pytest.raises(aeroharvest.SimulationError, match="MemoryError"):
        run_point(p)  # the sweep records it as failed and retries it on the next run


def test_pool_workers_die_with_the_sweep():
    # Linux: a worker asks to be killed when its parent dies (a SIGKILLed sweep left them running).
    import subprocess
    import sys

    code = ("import ctypes; from aeroharvest.sweep import _die_with_parent; _die_with_parent(); "
            "s = ctypes.c_int(); ctypes.CDLL(None).prctl(2, ctypes.byref(s), 0, 0, 0); print(s.value)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "9"  # PR_GET_PDEATHSIG: SIGKILL


def test_one_sweep_at_a_time_per_store(tmp_path):
    from aeroharvest.sweep import StoreError, SweepStore

    held = SweepStore(tmp_path).lock()
    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0]}, outputs=["mean_power"])
    with pytest.raises(StoreError, match="in use by another running sweep"):
        run_sweep(sw, tmp_path, func=lambda p: xr.Dataset(), progress=False)
    held.close()


def test_a_locked_store_is_refused_before_a_dask_cluster_starts(tmp_path, monkeypatch, capsys):
    # A second --dask sweep on a store in use had started its cluster before run_sweep refused it.
    from aeroharvest import sweep as sweep_mod
    from aeroharvest.sweep import SweepStore

    started = []
    monkeypatch.setattr(sweep_mod, "dask_executor", lambda *a, **k: started.append(a) or (None, None))
    p = tmp_path / "s.toml"
    p.write_text("[layout]\nspacing_b = 1.0\n[numerics]\npanels = 6\n"
                 "[sweep]\nfunction = 'sweep_points:kernel_point'\n[sweep.grid]\n'flow.speed' = [8.0]\n")
    held = SweepStore(tmp_path / "st").lock()
    try:
        rc = cli.main(["sweep", str(p), "--store", str(tmp_path / "st"), "--dask", "--no-progress", "--no-plot"])
    finally:
        held.close()
    assert rc == 2 and started == []
    assert "in use by another running sweep" in capsys.readouterr().err


def test_a_point_function_given_to_run_sweep_is_part_of_the_hash(tmp_path):
    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0, 10.0]}, outputs=["mean_power"])
    one = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False)
    two = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_two, progress=False)
    assert (one.computed, two.computed, two.skipped) == (2, 2, 0)  # not the first function's points
    np.testing.assert_allclose(two.index["v"].values, [18.0, 20.0])


class _Inline(concurrent.futures.Executor):
    def submit(self, fn, *args, **kwargs):
        f = concurrent.futures.Future()
        f.set_result(fn(*args, **kwargs))
        return f


def _speed_times_one(p):
    return xr.Dataset({"v": ((), float(p["case"]["flow"]["speed"]))})


def _speed_times_two(p):
    return xr.Dataset({"v": ((), 2 * float(p["case"]["flow"]["speed"]))})


_CTRL_C = {"at": 9.0}


def _speed_until_nine(p):
    if p["case"]["flow"]["speed"] >= _CTRL_C["at"]:
        raise KeyboardInterrupt  # Ctrl-C while this point runs
    return _speed_times_one(p)


def test_an_interrupted_sweep_leaves_an_index_of_what_it_finished(tmp_path):
    # Ctrl-C had left no index.nc (or the one of 5 s before), so open_sweep showed nothing or a stale
    # picture of a store that held the finished points.
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0, 9.5]})
    _CTRL_C["at"] = 9.0
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_until_nine, progress=False, index_interval=1e9,
                  max_pending=1)
    idx, _ = open_sweep(tmp_path)
    assert list(idx.status.values) == ["completed", "completed", "pending", "pending"]
    assert idx.v.values[:2].tolist() == [8.0, 8.5]
    # and a rerun goes on from the store
    _CTRL_C["at"] = np.inf
    rep = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_until_nine, progress=False)
    assert rep.skipped == 2 and list(rep.index.status.values) == ["completed"] * 4


def test_index_coordinates_are_what_each_point_ran_with(tmp_path):
    # Explicit points that sweep different keys: a point that leaves a key alone ran with the base
    # case's value, and the index says so (it had said "null", turning the column into strings).
    base = Case.from_dict({"flow": {"speed": 9.5}, "layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, points=[{"flow.speed": 9.0}, {"numerics.panels": 8}, {"flow.speed": 10.0, "harvester.R": 5e4}])
    idx = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False).index
    np.testing.assert_array_equal(idx["flow.speed"].values, [9.0, 9.5, 10.0])
    np.testing.assert_array_equal(idx["numerics.panels"].values, [6, 8, 6])
    np.testing.assert_array_equal(idx["harvester.R"].values, [1e5, 1e5, 5e4])  # Table 2's R where not set
    np.testing.assert_array_equal(idx["v"].values, [9.0, 9.5, 10.0])
    assert idx["flow.speed"].attrs["units"] == "m/s" and idx["harvester.R"].attrs["units"] == "ohm"


def test_points_of_another_aeroharvest_version_are_recomputed_unless_kept(tmp_path, monkeypatch):
    import aeroharvest as ah

    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0, 10.0]}, outputs=["mean_power"])
    first = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False)
    assert first.computed == 2
    monkeypatch.setattr(ah, "__version__", "99.0")  # an upgrade between two runs of the sweep
    kept = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False,
                     reuse_other_versions=True)
    assert (kept.computed, kept.skipped, kept.recomputed_other_version) == (0, 2, 0)
    with pytest.warns(UserWarning, match=r"another aeroharvest version \(2 by .*this is 99.0\) are recomputed"):
        redone = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False)
    assert (redone.computed, redone.skipped, redone.recomputed_other_version) == (2, 0, 2)
    again = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False)
    assert (again.computed, again.skipped) == (0, 2)  # now of this version


def test_index_as_a_grid_and_the_units_of_indexed_and_relative_keys(tmp_path):
    from aeroharvest.sweep import as_grid

    base = Case.from_dict({"layout": {"kind": "vertical", "n": 2, "spacing_b": 2.0},
                           "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0, 10.0, 11.0], "layout.spacing_b": [2.0, 4.0],
                           "harvesters.1.R": [5e4]}, outputs=["mean_power"])
    idx = run_sweep(sw, tmp_path, executor=_Inline(), func=_speed_times_one, progress=False).index
    assert idx["harvesters.1.R"].attrs == {"units": "ohm", "long_name": "load resistance R of harvester 1",
                                           "symbol": "R of harvester 1", "case_key": "harvesters.1.R"}
    assert idx["flow.speed"].attrs["long_name"] == "free-stream speed U∞"  # the quantity, not the key
    assert idx["layout.spacing_b"].attrs["units"] == "1"  # semichords are not a UDUNITS unit
    assert idx["layout.spacing_b"].attrs["long_name"] == "spacing d/b, b of harvester 0"
    g = as_grid(idx)
    assert g["v"].dims == ("flow.speed", "layout.spacing_b", "harvesters.1.R")
    assert g["v"].sel({"flow.speed": 10.0, "layout.spacing_b": 4.0}).item() == 10.0
    assert g["flow.speed"].attrs["units"] == "m/s"
    # the figure names the quantities, not the keys: the axis by long_name, a legend by symbol
    from aeroharvest.plotting import sweep_figure

    fig = sweep_figure(idx)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "free-stream speed U∞ (m/s)"
    labels = ax.get_legend_handles_labels()[1]
    assert "d/b = 2, R of harvester 1 = 5e+04 Ω" in labels, labels


def test_index_as_a_grid_with_one_swept_key_and_custom_statuses(tmp_path):
    from aeroharvest.sweep import as_grid

    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0, 10.0]}, outputs=["mean_power"])
    idx = run_sweep(sw, tmp_path, executor=_Inline(), func=_own_status, progress=False).index
    g = as_grid(idx)
    assert g["v"].dims == ("flow.speed",) and g["v"].sel({"flow.speed": 10.0}).item() == 10.0
    # a point function's own status is not the simulator's "stopped"
    assert list(idx.status.values) == ["completed", "completed"] and list(idx.run_status.values) == ["ok", "ok"]


def test_as_grid_of_explicit_points_keeps_flags_and_text():
    # combinations not swept had turned the int8 steady_detected into float NaN (breaking its
    # flag_values) and status into NaN objects
    from aeroharvest.sweep import as_grid, build_index

    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, points=[{"flow.speed": 8.0, "harvester.R": 1e4}, {"flow.speed": 9.0, "harvester.R": 1e5}],
                    outputs=["mean_power"])
    params = sw.point_params()
    hashes = [point_hash(p) for p in params]
    part = xr.Dataset({"steady_detected": ((), True), "mean_power": (("harvester",), [1.0])}, coords={"harvester": [0]})
    idx = build_index(params, hashes, {hashes[0]: part}, {}, None, 1)
    g = as_grid(idx)
    assert g.steady_detected.dtype == np.int8
    assert g.steady_detected.sel({"flow.speed": 8.0, "harvester.R": 1e4}).item() == 1
    assert g.steady_detected.sel({"flow.speed": 8.0, "harvester.R": 1e5}).item() == -1  # not swept
    assert g.status.sel({"flow.speed": 9.0, "harvester.R": 1e5}).item() == "pending"
    assert g.status.sel({"flow.speed": 9.0, "harvester.R": 1e4}).item() == ""
    assert np.isnan(g.mean_power.sel({"flow.speed": 9.0, "harvester.R": 1e4}).values).all()


def _own_status(p):
    return xr.Dataset({"v": ((), float(p["case"]["flow"]["speed"]))}, attrs={"status": "ok"})


def _stops_above_9_5(p):
    speed = float(p["case"]["flow"]["speed"])
    if speed <= 9.5:
        return xr.Dataset({"v": ((), speed)}, attrs={"status": "completed"})
    return xr.Dataset({"v": ((), np.nan)}, attrs={"status": f"plates touched at step {int(10 * speed)}", "run_stopped": 1})


def test_the_report_says_why_each_stopped_point_stopped(tmp_path):
    # The summary had counted the stopped points ("stopped: 1") without saying why, unlike failures.
    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 2}})
    sw = Sweep.grid(base, {"flow.speed": [9.0, 11.4, 9.5, 12.0]}, outputs=["mean_power"])
    rep = run_sweep(sw, tmp_path, executor=_Inline(), func=_stops_above_9_5, progress=False)
    assert rep.stopped_points == {1: "plates touched at step 114", 3: "plates touched at step 120"}
    assert int(rep.index.attrs["stopped"]) == len(rep.stopped_points)
    again = run_sweep(sw, tmp_path, executor=_Inline(), func=_stops_above_9_5, progress=False)
    assert (again.skipped, again.stopped_points) == (4, rep.stopped_points)  # stored points say it too


# --- walkthrough fixes: harvester keys, options checked up front, the index of failed points, guards ---


def _harvester_R(p):
    """The load resistance each harvester of the point's case runs with (what simulate would get)."""
    return xr.Dataset({"R": ("harvester", [h.R for h in Case.from_dict(p["case"]).harvesters()])})


def test_a_harvester_sweep_sets_every_harvester_and_the_index_says_what_ran(tmp_path):
    # The base case's [[harvesters]] R = [1e5, 2e5] had won over the swept harvester.R: both points
    # ran with [1e5, 2e5] and the index labelled them 5e4 and 3e5.
    p = tmp_path / "hr.toml"
    p.write_text("[numerics]\npanels = 10\nsteps = 50\n[layout]\nkind = 'vertical'\nspacing_b = 1.0\n"
                 "[initial]\nh = [0.02, -0.02]\n[[harvesters]]\nR = 1e5\n[[harvesters]]\nR = 2e5\n"
                 "[sweep]\noutputs = ['mean_power']\n[sweep.grid]\n'harvester.R' = [5e4, 3e5]\n")
    sw = load_sweep(p)
    assert [[h.R for h in c.harvesters()] for c in sw.cases()] == [[5e4, 5e4], [3e5, 3e5]]
    idx = run_sweep(sw, tmp_path / "st", executor=_Inline(), func=_harvester_R, progress=False).index
    np.testing.assert_array_equal(idx["harvester.R"].values, [5e4, 3e5])
    np.testing.assert_array_equal(idx["R"].values, [[5e4, 5e4], [3e5, 3e5]])
    # A point that leaves the key alone is labelled with what its harvesters ran with: here they
    # differ, so the list of them; harvesters.I.R likewise from the per-harvester tables.
    base = sw.base
    mixed = Sweep.grid(base, points=[{"harvester.R": 5e4}, {"flow.speed": 9.0}, {"harvesters.0.R": 4e4}])
    idx = run_sweep(mixed, tmp_path / "mixed", executor=_Inline(), func=_harvester_R, progress=False).index
    assert [json.loads(v) for v in idx["harvester.R"].values] == [5e4, [1e5, 2e5], [4e4, 2e5]]
    np.testing.assert_array_equal(idx["harvesters.0.R"].values, [5e4, 1e5, 4e4])
    np.testing.assert_array_equal(idx["R"].values, [[5e4, 5e4], [1e5, 2e5], [4e4, 2e5]])


def test_sweep_flutter_options_are_checked_when_the_file_loads(tmp_path):
    # They had failed every point at run time (a TypeError, or max_runs refused by each point).
    def bad(table: str, *fragments: str) -> None:
        p = tmp_path / "sf.toml"
        p.write_text("[numerics]\npanels = 10\n[layout]\nkind = 'vertical'\nspacing_b = 1.0\n"
                     f"[sweep]\nkind = 'flutter'\nstore = 'out'\n[sweep.flutter]\n{table}\n"
                     "[sweep.grid]\n'layout.spacing_b' = [4.0]\n")
        with pytest.raises(CaseError) as e:
            load_sweep(p)
        for f in (str(p), *fragments):
            assert f in str(e.value), str(e.value)
        assert not (tmp_path / "out").exists()

    bad("mode_phse = 'anti-phase'", "sweep.flutter.mode_phse", "unknown option", "mode_phase")
    bad("method = 'time'\nbogus_key = 3", "sweep.flutter.bogus_key", "unknown option", "max_runs")
    bad("method = 'time'\nmax_runs = 1", "sweep.flutter.max_runs", "an integer in [2, 1000]", "got 1")
    bad("method = 'time'\nmax_runs = 3.0", "sweep.flutter.max_runs", "an integer")
    bad("method = 'lin'", "sweep.flutter.method", "'linear', 'time', 'theodorsen'")
    bad("mode_phase = 'anti'", "sweep.flutter.mode_phase", "'in-phase', 'anti-phase'")
    bad("method = 'time'\nmode_phase = 'anti-phase'", "sweep.flutter.mode_phase", "method = 'linear' only")
    bad("max_runs = 4", "sweep.flutter.max_runs", "method = 'time' only", "method = 'linear'")
    bad("method = 'time'\ngrid = 10", "sweep.flutter.grid", "method = 'linear' only")
    bad("method = 'theodorsen'\npanels = 10", "sweep.flutter.panels", "'linear' or 'time' only")
    bad("speed_range = [9.0, 3.0]", "sweep.flutter.speed_range", "0.001 <= lo < hi")
    bad("rho = 0", "sweep.flutter.rho", "(0, 100000]")
    bad("convergence_check = 1", "sweep.flutter.convergence_check", "true or false")
    bad("grid = 5\nxtol = 5.0", "sweep.flutter.xtol", "at most the grid spacing")
    bad("method = 'time'\nguess = 25.0", "sweep.flutter.guess", "within speed_range [2, 20]")
    bad("method = 'time'\nduration = 0.5", "sweep.flutter.duration", "longer than skip = 1 s")
    bad("method = 'time'\nq0 = [[0.001, 0.0]]", "sweep.flutter.q0", "[h (m), theta (rad), V (V)]")
    # the boundaries (a review's mutants): a NaN in q0 and a duration equal to skip are refused
    bad("method = 'time'\nq0 = [[nan, 0.0, 0.0], [0.0, 0.0, 0.0]]", "sweep.flutter.q0", "finite numbers")
    bad("method = 'time'\nduration = 1.0", "sweep.flutter.duration", "longer than skip = 1 s")
    bad("grid = 25\nxtol = 0.7500001", "sweep.flutter.xtol", "at most the grid spacing")
    bad("method = 'time'\nguess = 20.000001", "sweep.flutter.guess", "within speed_range [2, 20]")
    # and against each point's case
    bad("method = 'time'\nq0 = [[0.001, 0.0, 0.0]]", "point 0", "sweep.flutter.q0", "n = 2")
    bad("method = 'theodorsen'", "point 0", "one harvester", "n = 2")
    p = tmp_path / "sf.toml"
    p.write_text("[layout]\nkind = 'vertical'\nspacing_b = 1.0\n[sweep]\nkind = 'flutter'\n[sweep.flutter]\npanels = 8\n"
                 "[sweep.grid]\n'numerics.panels' = [10, 20]\n")
    with pytest.raises(CaseError, match=r"point 0.*sweep\.flutter\.panels: is set, and so is the swept numerics\.panels"):
        load_sweep(p)  # the option would have won: every point labelled with a panel count it did not run
    p.write_text("[layout]\nkind = 'single'\n[sweep]\nwindow = 2.0\nkind = 'flutter'\n[sweep.grid]\n'flow.rho' = [1.2]\n")
    with pytest.raises(CaseError, match=r"sweep\.window: .* for kind = 'simulate' only"):
        load_sweep(p)
    p.write_text("[layout]\nspacing_b = 1.0\n[flutter]\nmethod = 'time'\n[sweep]\nkind = 'flutter'\n"
                 "[sweep.grid]\n'layout.spacing_b' = [1.0]\n")
    with pytest.raises(CaseError, match=r"flutter: a sweep file takes flutter_speed options in \[sweep\.flutter\]"):
        load_sweep(p)
    p.write_text("[layout]\nspacing_b = 1.0\n[flutter]\nmethod = 'time'\n")
    with pytest.raises(CaseError, match="this is a flutter case .* `aeroharvest flutter "):
        load_sweep(p)
    # ... and what lies on them is accepted: a guess at the range's end, an xtol of the grid's spacing
    for ok in ("method = 'time'\nguess = 20.0", "grid = 25\nxtol = 0.75", "method = 'time'\nduration = 1.5"):
        p.write_text("[numerics]\npanels = 10\n[layout]\nkind = 'vertical'\nspacing_b = 1.0\n"
                     f"[sweep]\nkind = 'flutter'\nstore = 'out'\n[sweep.flutter]\n{ok}\n"
                     "[sweep.grid]\n'layout.spacing_b' = [4.0]\n")
        assert load_sweep(p).kind == "flutter", ok
    # Good tables load (the shipped fig8 files: tests/test_case.py), with None for a default from Python.
    base = Case.from_dict({"layout": {"kind": "vertical", "spacing_b": 1.0}, "numerics": {"panels": 10}}, for_simulation=False)
    sw = Sweep.grid(base, {"layout.spacing_b": [1.0, 2.0]}, kind="flutter",
                    options={"flutter": {"method": "time", "max_runs": 4, "duration": 3.0, "skip": 0.5, "guess": 8.0,
                                         "q0": [[0.001, 0.0, 0.0], [-0.001, 0.0, 0.0]], "rho": 1.2}})
    assert sw.options["flutter"]["max_runs"] == 4
    Sweep.grid(base, {"layout.spacing_b": [1.0]}, kind="flutter", options={"flutter": {"mode_phase": None, "dt": None}})


def test_every_sweep_flutter_option_is_one_flutter_speed_takes():
    # The table of [sweep.flutter] keys against flutter_speed's and time_flutter's own signatures.
    import inspect

    from aeroharvest.flutter import flutter_speed
    from aeroharvest.flutter_case import FLUTTER_OPTIONS as _FLUTTER_OPTIONS
    from aeroharvest.flutter_time import TIME_SIM_OPTIONS, time_flutter

    linear = set(inspect.signature(flutter_speed).parameters) - {"layout", "time_options"}
    time_ = (linear | set(inspect.signature(time_flutter).parameters) - {"layout", "sim_kwargs", "progress"}
             | set(TIME_SIM_OPTIONS))  # the simulator's options that the time method passes on
    for key, (_, methods) in _FLUTTER_OPTIONS.items():
        assert key in (time_ if methods == ("time",) else linear), key


def test_options_given_in_python_are_checked_like_the_files(tmp_path):
    # Sweep.grid had taken window = "last" (every point ran, then failed) and a misspelt "windw"
    # (silently ignored); the same keys in a sweep file were refused.
    base = base_case()
    for options, fragments in (
        ({"window": "last"}, ("sweep.window", '"auto"', "seconds > 0", "'last'")),
        ({"window": -1.0}, ("sweep.window", "got -1.0")),
        ({"windw": 0.1}, ("sweep.windw", "unknown option", "window, function")),
        ({"flutter": {"method": "time"}}, ("sweep.flutter", "kind = 'flutter' only")),
        ({"function": "nope:f"}, ("sweep.function", "module:name")),
    ):
        with pytest.raises(ValueError) as e:
            Sweep.grid(base, grid={"flow.speed": [8.0]}, options=options)
        for f in fragments:
            assert f in str(e.value), str(e.value)
    with pytest.raises(CaseError, match=r"sweep\.flutter\.max_runs: must be an integer in \[2, 1000\]"):
        Sweep.grid(base, {"flow.speed": [8.0]}, kind="flutter", options={"flutter": {"method": "time", "max_runs": 1}})
    # A Sweep built directly is refused by run_sweep before the store is touched.
    direct = Sweep(base, ({"flow.speed": 8.0},), options={"window": "last"})
    with pytest.raises(CaseError, match="sweep.window"):
        run_sweep(direct, tmp_path / "st", executor=_Inline(), func=_speed_times_one, progress=False)
    assert not (tmp_path / "st").exists()
    assert Sweep.grid(base, {"flow.speed": [8.0]}, options={"window": np.float64(0.01)}).options == {"window": 0.01}


class _InlineCatching(concurrent.futures.Executor):
    """Runs each point at once in this process; a point's exception goes into its future, as a pool's."""

    def submit(self, fn, *args, **kwargs):
        f = concurrent.futures.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except Exception as e:  # noqa: BLE001 (any failure of the loader is reported below)
            f.set_exception(e)
        return f


def _pretend_simulate(monkeypatch):
    """aeroharvest.simulate: completes at 8 m/s, stops itself (a bound) at 9, fails (not a run's own
    stop) at 10; the stand-in's run lasts 10 s."""
    import aeroharvest as ah
    from aeroharvest.results import Result

    complete = _fake_simulate([])

    def simulate(layout, speed, steps, **kw):
        res = complete(layout, speed, steps, **kw)
        if speed == 9.0:
            raise ah.SimulationError("out of bounds at step 3", Result(res.ds.isel(time=slice(0, 4))))
        if speed == 10.0:
            raise RuntimeError("the core failed")
        return res

    monkeypatch.setattr(ah, "simulate", simulate, raising=False)


def test_the_index_has_its_outputs_when_every_point_failed(tmp_path, monkeypatch):
    # index.nc had no output variable at all, and report.index.window_start an AttributeError.
    _pretend_simulate(monkeypatch)
    base = load_case(ROOT / "cases" / "paper-default.toml")
    sw = Sweep.grid(base, {"flow.speed": [10.0]}, points=[{"layout.n": 2}, {"layout.n": 3, "initial.h": 0.01}],
                    outputs=["mean_power", "lco_amplitude"], options={"window": 5.0})
    rep = run_sweep(sw, tmp_path, executor=_InlineCatching(), progress=False)
    assert rep.failed == 2 and list(rep.index.status.values) == ["failed", "failed"]
    on_disk = xr.open_dataset(tmp_path / "index.nc", engine="h5netcdf").load()
    for idx in (rep.index, on_disk):
        assert np.isnan(idx.window_start.values).all() and np.isnan(idx.window_end.values).all()
        assert idx.mean_power.dims == ("point", "harvester") and idx.mean_power.shape == (2, 3)  # the most harvesters
        assert np.isnan(idx.mean_power.values).all() and np.isnan(idx.lco_h.values).all()
        assert idx.mean_power.attrs["units"] == "W" and idx.lco_theta.attrs["units"] == "rad"
        assert idx.steady_detected.dtype == np.int8 and list(idx.steady_detected.values) == [-1, -1]
        # the coordinates say what they are, as a result's harvester does (they had no attributes)
        assert idx.point.attrs["units"] == idx.harvester.attrs["units"] == "1"
        assert "layout order" in idx.harvester.attrs["long_name"] and "hash" in idx.point_hash.attrs["long_name"]
    fl = Sweep.grid(Case.from_dict(base.to_dict(), for_simulation=False), {"flow.rho": [1.225]}, kind="flutter")
    import aeroharvest as ah

    monkeypatch.setattr(ah, "flutter_speed", lambda *a, **k: 1 / 0, raising=False)
    idx = run_sweep(fl, tmp_path / "fl", executor=_InlineCatching(), progress=False).index
    assert np.isnan(idx.flutter_speed.item(0)) and idx.flutter_frequency.attrs["units"] == "Hz"
    # the index says what kind of sweep it is; a flutter sweep has no window (it had said "auto")
    assert idx.attrs["sweep_kind"] == "flutter" and "window" not in idx.attrs
    # and what every point ran with: the base case, the outputs and the options
    assert Case.from_dict(json.loads(idx.attrs["base_case"]), for_simulation=False) == fl.base
    assert json.loads(idx.attrs["outputs"]) == ["flutter_speed"] and json.loads(idx.attrs["options"]) == fl.options
    assert rep.index.attrs["sweep_kind"] == "simulate" and rep.index.attrs["window"] == "the last 5 s"
    with pytest.raises(CaseError, match=r"sweep\.outputs: must name at least one output"):
        Sweep.grid(base, {"flow.speed": [10.0]}, outputs=[])  # it had meant the default, silently


def test_steady_detected_is_a_flag_with_no_value_for_stopped_and_failed_points(tmp_path, monkeypatch):
    # It had been float64 0.0 in index.nc for a stopped point (no window at all), like a point whose
    # window was not detected.
    _pretend_simulate(monkeypatch)
    base = load_case(ROOT / "cases" / "paper-default.toml")
    sw = Sweep.grid(base, {"flow.speed": [8.0, 9.0, 10.0]}, outputs=["mean_power"], options={"window": 5.0})
    rep = run_sweep(sw, tmp_path, executor=_InlineCatching(), progress=False)
    assert list(rep.index.status.values) == ["completed", "stopped", "failed"]
    on_disk = xr.open_dataset(tmp_path / "index.nc", engine="h5netcdf").load()
    for idx in (rep.index, on_disk):
        flag = idx.steady_detected
        assert flag.dtype == np.int8 and list(flag.values) == [0, -1, -1]  # a fixed window: not detected
        assert list(flag.attrs["flag_values"]) == [-1, 0, 1]
        assert flag.attrs["flag_meanings"] == "no_window not_detected detected"
        assert "stopped" in flag.attrs["comment"]
        assert np.isfinite(idx.window_start[0]) and np.isnan(idx.window_start[1:]).all()
    # the point files keep their bool
    st = SweepStore(tmp_path)
    stored = st.load_point(point_hash(sw.point_params()[1]))
    assert stored.steady_detected.dtype == bool and not stored.steady_detected.item()
    assert stored.attrs["run_stopped"] == 1


UNGUARDED_SWEEP = textwrap.dedent(
    """
    import sys
    from aeroharvest.case import Case
    from aeroharvest.sweep import Sweep, run_sweep
    import sweep_points

    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 20}})
    sw = Sweep.grid(base, {"flow.speed": [8.0, 9.0, 10.0]})
    report = run_sweep(sw, sys.argv[1], func=sweep_points.kernel_point, workers=1, progress=False)
    print("statuses", list(report.index.status.values))
    """
)


def test_a_script_without_a_main_guard_is_told_so_instead_of_failing_every_point(tmp_path):
    # Each spawned worker re-ran the script (and its sweep) and died: every point had been recorded
    # as "BrokenProcessPool: the worker process died" after ~25 s of restarting the pool.
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED_SWEEP)
    store = tmp_path / "store"
    t = time.perf_counter()
    out = subprocess.run([sys.executable, str(script), str(store)], check=False, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "statuses" not in out.stdout, out.stdout + out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: the sweep's worker processes died before running any point"), last
    assert f"{script}:9 calls run_sweep" in last and 'if __name__ == "__main__":' in last
    assert "nothing was recorded as failed" in last
    # nothing recorded but the index of the points, every one pending
    assert not list(store.glob("*.error.json")) and [p.name for p in store.glob("*.nc")] == ["index.nc"]
    # each worker says it too, in its own traceback
    assert "run_sweep was called while this process, a worker of a sweep's process pool, imports the main" in out.stderr
    assert time.perf_counter() - t < 120
    # with the guard the same script runs
    script.write_text(UNGUARDED_SWEEP.replace("report = run_sweep", 'if __name__ == "__main__":\n    report = run_sweep')
                      .replace('print("statuses"', '    print("statuses"'))
    out = subprocess.run([sys.executable, str(script), str(store)], check=False, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "statuses ['completed', 'completed', 'completed']" in out.stdout, out.stderr


def test_lco_amplitude_of_a_window_without_a_whole_cycle_is_nan():
    import xarray as xr
    from aeroharvest.sweep import _lco

    def window(t):
        w = 2 * np.pi * 5.0
        h = 0.02 * np.sin(w * t)[:, None]
        return xr.Dataset({"h": (("time", "harvester"), h), "hdot": (("time", "harvester"), 0.02 * w * np.cos(w * t)[:, None])},
                          coords={"time": t})
    assert np.isnan(_lco(window(np.linspace(0.0, 0.15, 300)), "h", "hdot", 0))  # 3/4 of a cycle
    assert _lco(window(np.linspace(0.0, 1.0, 2000)), "h", "hdot", 0) == pytest.approx(0.02, rel=1e-3)


def test_time_flutter_sweeps_take_the_simulators_options_and_refuse_a_clash_with_the_grid():
    from aeroharvest.case import Case
    from aeroharvest.sweep import check_options

    ok = check_options("flutter", {"flutter": {"method": "time", "tol": 1e-9, "max_iterations": 40,
                                               "max_runs": None, "wake_solver": "direct"}})
    assert ok["flutter"]["tol"] == 1e-9
    with pytest.raises(CaseError, match="sweep.flutter.tol: applies to method = 'time' only"):
        check_options("flutter", {"flutter": {"method": "linear", "tol": 1e-9}})
    base = Case.from_dict({"layout": {"kind": "tandem", "n": 2, "gap_b": 2.0}}, for_simulation=False)
    with pytest.raises(CaseError, match="sweep.flutter.max_iterations: is set, and so is the swept numerics.max_iterations"):
        Sweep.grid(base, {"numerics.max_iterations": [30, 40]}, kind="flutter",
                   options={"flutter": {"method": "time", "max_iterations": 50}})


def test_a_sweep_whose_points_start_at_rest_says_so_once(tmp_path):
    # A walkthrough's sweep from the default (zero) initial state gave 0 W at every point, above
    # flutter too, and said nothing; a run from rest now warns, and a sweep says it once for all points.
    import warnings

    base = Case.from_dict({"layout": {"kind": "single"}, "numerics": {"panels": 6, "steps": 20}})
    for initial, expected in (({}, 1), ({"initial.h": 0.01}, 0)):
        sw = Sweep.grid(base.with_overrides(initial) if initial else base, {"flow.speed": [8.0, 9.0]},
                        outputs=["mean_power"])
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            run_sweep(sw, tmp_path / f"st{expected}", executor=_Inline(), progress=False)
        said = [str(w.message) for w in got if "at rest" in str(w.message) or "qdot0 are zero" in str(w.message)]
        assert len(said) == expected, said
        assert all(s.startswith("2 of 2 points start at rest") for s in said)
    # counted among the points a call computes: a point named twice once, a finished sweep's resume never
    twice = Sweep.grid(base, points=[{"flow.speed": 8.0}, {"flow.speed": 8.0}, {"flow.speed": 8.5}],
                       outputs=["mean_power"])
    for store, expected in ((tmp_path / "st1", ["1 of 1 points"]), (tmp_path / "st2", ["2 of 2 points"]),
                            (tmp_path / "st2", [])):
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            run_sweep(twice, store, executor=_Inline(), progress=False)
        said = [str(w.message)[:13] for w in got if "start at rest" in str(w.message)]
        assert said == expected, said
    with pytest.warns(UserWarning, match=r"q0 and qdot0 are zero: .*nothing will move at any speed \(0 W\)"):
        aeroharvest.simulate(base.layout(), 9.0, 2, panels=6)


def test_ctrl_c_stops_the_local_pool_at_once_and_keeps_what_finished(tmp_path):
    # Ctrl-C had waited for every point handed to the pool (48-91 s in a walkthrough), computing them
    # for nobody, and a second Ctrl-C hung at exit. Now the workers stop at once.
    import signal
    import threading

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("Ctrl-C is ignored in this process (started in the background) or handled by another")
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0, 9.5, 10.0, 10.5]})
    # a real SIGINT (it wakes the wait for the pool), after the spawned workers have started
    timer = threading.Timer(8.0, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(sw, tmp_path, func=sweep_points.slow_above_nine, workers=2, threads=1, progress=False)
    finally:
        timer.cancel()
    assert time.perf_counter() - t0 < 25.0  # not the 30 s of a point in flight, let alone 90
    idx, _ = open_sweep(tmp_path)
    assert list(idx.status.values) == ["completed"] * 2 + ["pending"] * 4
    import multiprocessing

    assert not multiprocessing.active_children()


def test_a_points_growth_rate_tells_a_dying_transient_from_a_growing_one():
    # a sweep point without a steady limit cycle: below flutter its motion dies out (< 0), above it
    # a small start still grows (> 0); the index says which (it had only steady_detected = 0)
    from aeroharvest.analysis import plunge_growth_rates

    t = np.linspace(0.0, 10.0, 4001)
    for sigma in (-0.3, 0.0, 0.2):
        h = 0.01 * np.exp(sigma * t) * np.sin(2 * np.pi * 3.0 * t)
        ds = xr.Dataset({"h": (("time", "harvester"), np.column_stack([h, -h]))}, coords={"time": t})
        assert [g.sigma for g in plunge_growth_rates(ds, (5.0, 10.0))] == pytest.approx([sigma, sigma], abs=1e-3)
    assert plunge_growth_rates(ds, (9.9, 10.0)) == [None, None]  # under one cycle: cannot tell


def test_plot_redraws_a_sweeps_figure_from_its_index(tmp_path, capsys):
    # `aeroharvest plot STORE/index.nc` had answered "not an aeroharvest result"
    import json as _json

    from aeroharvest import cli
    from aeroharvest.sweep import SweepStore

    index = xr.Dataset(
        {"flutter_speed": ("point", [7.5, 8.7, 9.2], {"units": "m/s", "long_name": "flutter speed"}),
         "status": ("point", np.array(["completed"] * 3, dtype=object))},
        coords={"point": np.arange(3),
                "layout.spacing_b": ("point", [1.0, 2.0, 3.0], {"units": "1", "long_name": "swept d/b"})},
        attrs={"swept": _json.dumps(["layout.spacing_b"]), "completed": 3})
    SweepStore(tmp_path / "s").write_index(index)
    assert cli.main(["plot", str(tmp_path / "s" / "index.nc")]) == 0
    assert (tmp_path / "s" / "index.png").stat().st_size > 10_000
    assert f"wrote {tmp_path / 's' / 'index.png'}" in capsys.readouterr().out
    assert cli.main(["plot", str(tmp_path / "s" / "index.nc"), "--var", "h"]) == 2
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "index.nc").write_bytes(b"not a store's index")
    assert cli.main(["plot", str(tmp_path / "t" / "index.nc")]) == 2
    assert "error:" in capsys.readouterr().err


def test_lco_amplitudes_of_a_mirror_pair_are_alike_on_a_short_window():
    # A window of 1.6 cycles holds two up-crossings of h for one plate of a mirror pair and one for the
    # other (two of its down-crossings): the sweep's lco_h had been NaN for one plate only (a review).
    from aeroharvest.sweep import _lco

    t = np.linspace(0.0, 1.6, 801)
    x = 0.02 * np.sin(2 * np.pi * t + 0.5 * np.pi)  # starts at its top: down-crossing first
    xd = np.gradient(x, t)
    ds = xr.Dataset({"h": (("time", "harvester"), np.c_[x, -x]), "hdot": (("time", "harvester"), np.c_[xd, -xd])},
                    coords={"time": t})
    a0, a1 = _lco(ds, "h", "hdot", 0), _lco(ds, "h", "hdot", 1)
    assert a0 == pytest.approx(0.02, rel=1e-3) and a1 == pytest.approx(a0, rel=1e-12)
    short = ds.isel(time=slice(0, 300))  # 0.6 cycle: no whole cycle for either
    assert np.isnan(_lco(short, "h", "hdot", 0)) and np.isnan(_lco(short, "h", "hdot", 1))


# --- review of 2026-12-24: odd sweeps and stores ---------------------------------------------------------


def _threads(n: int = 1) -> concurrent.futures.ThreadPoolExecutor:
    return concurrent.futures.ThreadPoolExecutor(n)  # cheap: no spawned interpreter


def test_a_one_key_grid_listed_out_of_order_is_indexed_and_drawn_in_order(tmp_path):
    from aeroharvest import plotting

    sw = Sweep.grid(base_case(), {"flow.speed": [9.0, 8.0, 8.5]})
    with _threads() as ex:
        rep = run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False)
    grid = as_grid(rep.index)
    assert grid["flow.speed"].values.tolist() == [8.0, 8.5, 9.0]  # was 9.0, 8.5, 8.7 as listed
    assert grid.downwash.sel({"flow.speed": slice(8.2, 9.5)}).sizes["flow.speed"] == 2  # had been a KeyError
    line = plotting.sweep_figure(rep.index).axes[0].get_lines()[0]
    assert np.all(np.diff(line.get_xdata()) > 0)  # a line that does not double back


def test_a_point_that_sets_a_swept_key_is_refused():
    with pytest.raises(CaseError, match=r"sweep\.points\.0\.flow\.speed.*swept by \[sweep\.grid\] too"):
        Sweep.grid(base_case(), {"flow.speed": [8.5, 9.0]}, [{"flow.speed": 8.7}])
    Sweep.grid(base_case(), {"flow.speed": [8.5, 9.0]}, [{"layout.spacing_b": 2.0}])  # other keys: fine


def test_spellings_of_one_meaning_hash_alike():
    """Review, 2026-12-24: reordered outputs, window = 1 against 1.0 ... had recomputed every point."""
    def h(**kw):
        return point_hash(Sweep.grid(base_case().with_steps(1000), {"flow.speed": [9.0]}, **kw).point_params()[0])

    assert h(outputs=["mean_power", "lco_amplitude"]) == h(outputs=["lco_amplitude", "mean_power"]) \
        == h(outputs=["mean_power", "lco_amplitude", "mean_power"])
    assert h(options={"window": 1}) == h(options={"window": 1.0}) != h(options={"window": 1.25})
    assert h(options={"window": "auto"}) == h()
    assert h(outputs=["lco_amplitude"]) != h()

    def hf(**fl):
        return point_hash(Sweep.grid(base_case(), {"layout.spacing_b": [1.0]}, kind="flutter",
                                     options={"flutter": fl}).point_params()[0])

    assert hf(method="linear") == hf() and hf(speed_range=[2, 20]) == hf(speed_range=[2.0, 20.0])
    assert hf(method="time") != hf() and hf(speed_range=[2.0, 19.0]) != hf(speed_range=[2.0, 20.0])


def test_a_grid_of_more_points_than_any_sweep_takes_is_refused_at_once():
    from aeroharvest.sweep import MAX_POINTS

    t0 = time.perf_counter()
    values = list(np.linspace(8.0, 9.0, 50))
    with pytest.raises(CaseError, match=r"sweep\.grid.*makes 125,000 points \(50 × 50 × 50\), more than 100,000"):
        Sweep.grid(base_case(), {"flow.speed": values, "harvester.R": [1e5 + i for i in range(50)],
                                 "layout.spacing_b": [1.0 + 0.01 * i for i in range(50)]})
    assert time.perf_counter() - t0 < 5.0 and MAX_POINTS == 100_000  # before 125,000 cases are built
    with pytest.raises(CaseError, match=r"sweep\.points: makes 100,001 points \(100001 points\)"):
        Sweep.grid(base_case(), None, [{"flow.speed": 8.0 + 1e-6 * i} for i in range(100_001)])


def test_a_store_in_a_directory_of_other_files_is_refused_and_their_temporaries_kept(tmp_path):
    from aeroharvest.sweep import StoreError

    sw = Sweep.grid(base_case(), {"flow.speed": [9.0]})
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    with pytest.raises(StoreError, match="holds other files \\(notes.txt\\) and no sweep store"):
        run_sweep(sw, mine, func=sweep_points.kernel_point, progress=False)
    with pytest.raises(StoreError, match="holds other files"):  # the lock (--dask's check takes it first)
        SweepStore(mine).lock()
    assert not (mine / ".lock").exists()  # which would have marked it a store
    finder = tmp_path / "finder"
    finder.mkdir()
    (finder / ".DS_Store").write_bytes(b"\0")  # hidden files are not in the way
    SweepStore(finder).lock().close()
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "index.nc").write_bytes(b"\x89HDF\r\n\x1a\n truncated")
    with pytest.raises(StoreError, match="its index.nc is damaged, and no point of a sweep is beside it"):
        SweepStore(damaged).lock()
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(theirs / "index.nc", engine="h5netcdf")
    with pytest.raises(StoreError, match="its index.nc is not a sweep's index"):
        run_sweep(sw, theirs, func=sweep_points.kernel_point, progress=False)
    # a new store, then the same store again (a rerun), with a user's .tmp- file beside its own
    store = tmp_path / "store"
    with _threads() as ex:
        run_sweep(sw, store, executor=ex, func=sweep_points.kernel_point, progress=False)
    (store / ".tmp-mydata").write_text("keep")
    (store / ".tmp-abc123.nc").write_bytes(b"half a point")  # a killed writer's
    with _threads() as ex:
        rep = run_sweep(sw, store, executor=ex, func=sweep_points.kernel_point, progress=False)
    assert rep.skipped == 1 and (store / ".tmp-mydata").read_text() == "keep"
    assert not (store / ".tmp-abc123.nc").exists()
    bad = tmp_path / "s.toml"
    bad.write_text('[sweep]\nkind = "simulate"\nstore = ""\n[sweep.grid]\n"flow.speed" = [9.0]\n'
                   '[layout]\nkind = "single"\n')
    with pytest.raises(CaseError, match="sweep.store.*non-empty"):
        load_sweep(bad)


def test_a_full_disk_stops_the_sweep_and_keeps_the_points_written(tmp_path, monkeypatch):
    """Review, 2026-12-24: a failed write was recorded as a failed point, and the next write crashed
    the process (a half-written HDF5 file's finaliser)."""
    from aeroharvest import sweep as sweep_module
    from aeroharvest.sweep import StoreWriteError

    real, calls = sweep_module.write_atomically, []

    def fill_up(path, write, **kw):
        calls.append(Path(path).name)
        if len([c for c in calls if c != "index.nc"]) > 2:
            raise OSError(28, "No space left on device")
        return real(path, write, **kw)

    monkeypatch.setattr(sweep_module, "write_atomically", fill_up)
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0, 9.5]})
    with _threads() as ex, pytest.raises(StoreWriteError, match="could not write .*No space left on device"):
        run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False)
    st = SweepStore(tmp_path / "s")
    assert len(st.finished()) == 2 and not list((tmp_path / "s").glob("*.error.json"))  # no point blamed
    monkeypatch.undo()
    with _threads() as ex:
        rep = run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False)
    assert rep.skipped == 2 and rep.computed == 2 and rep.failed == 0


def test_sigterm_stops_a_sweep_with_its_index_written(tmp_path, monkeypatch):
    from aeroharvest.sweep import SweepTerminated

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0 + 0.1 * i for i in range(12)]})

    def third_is_killed(params):  # as a scheduler's time limit would, while the third point runs
        if params["case"]["flow"]["speed"] == pytest.approx(8.2):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(2.0)
        return sweep_points.kernel_point(params)

    with _threads() as ex, pytest.raises(SweepTerminated) as e:
        run_sweep(sw, tmp_path / "s", executor=ex, func=third_is_killed, progress=False, index_interval=1e9)
    assert e.value.code == 128 + signal.SIGTERM and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    index = SweepStore(tmp_path / "s").load_index()
    done = len(SweepStore(tmp_path / "s").finished())
    assert 0 < done < 12 and int(index.attrs["completed"]) == done  # the index as the store, not stale


def test_sigterm_is_seen_within_a_second_while_long_points_run(tmp_path):
    # The wait for points has a 1 s timeout so that a recorded SIGTERM stops the sweep at once, not
    # when the next (long) point ends: a scheduler's kill grace is short (a review's mutant of 30 s)
    from aeroharvest.sweep import SweepTerminated

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0]})
    sent = []

    def long_point(params):
        if not sent:
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5.0)
        return sweep_points.kernel_point(params)

    with _threads(2) as ex:
        with pytest.raises(SweepTerminated):
            run_sweep(sw, tmp_path / "s", executor=ex, func=long_point, progress=False)
        took = time.monotonic() - sent[0]
    assert took < 4.0, took  # about 1 s; the 5 s points still ran on in the caller's threads


def test_ctrl_c_keeps_the_points_that_finished_while_it_waited(tmp_path, monkeypatch):
    # Ctrl-C lands in the wait for points: those that finished meanwhile are stored, not dropped with
    # the interrupt (a review's mutant that skipped them had passed)
    import concurrent.futures

    from aeroharvest import sweep as sweep_mod

    def wait_then_interrupt(fs, timeout=None, return_when=None):
        concurrent.futures.wait(fs)  # every point in flight has finished ...
        raise KeyboardInterrupt  # ... when Ctrl-C arrives

    monkeypatch.setattr(sweep_mod, "wait", wait_then_interrupt)
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0]})
    with _threads(3) as ex, pytest.raises(KeyboardInterrupt):
        run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False)
    st = SweepStore(tmp_path / "s")
    assert len(st.finished()) == 3 and int(st.load_index().attrs["completed"]) == 3


def test_a_programs_own_sigterm_handler_is_left_in_place_by_a_sweep(tmp_path):
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    seen = []

    def mine(signum, frame):
        seen.append(signum)

    def point(params):
        seen.append(signal.getsignal(signal.SIGTERM) is mine)
        return sweep_points.kernel_point(params)

    signal.signal(signal.SIGTERM, mine)
    try:
        with _threads() as ex:
            run_sweep(Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]}), tmp_path / "s", executor=ex, func=point,
                      progress=False)
        assert seen == [True, True] and signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_a_rerun_that_reuses_no_stored_point_says_so(tmp_path):
    with _threads() as ex:
        run_sweep(Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]}), tmp_path / "s", executor=ex,
                  func=sweep_points.kernel_point, progress=False)
        edited = Sweep.grid(base_case().with_overrides({"numerics.panels": 7}), {"flow.speed": [8.0, 9.0]})
        with pytest.warns(UserWarning, match="none of its 2 stored point files is a point of this sweep"):
            run_sweep(edited, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False)


def test_plot_finds_a_sweep_index_by_its_attributes_or_its_store(tmp_path, capsys):
    import shutil

    with _threads() as ex:
        run_sweep(Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]}), tmp_path / "s", executor=ex,
                  func=sweep_points.kernel_point, progress=False)
    shutil.copy(tmp_path / "s" / "index.nc", tmp_path / "copy.nc")
    assert cli.main(["plot", str(tmp_path / "copy.nc")]) == 0  # had been "not an aeroharvest result"
    assert (tmp_path / "copy.png").stat().st_size > 0
    assert cli.main(["plot", str(tmp_path / "s"), "--out", str(tmp_path / "o")]) == 0  # the store itself
    assert (tmp_path / "o" / "index.png").stat().st_size > 0
    (tmp_path / "afile").write_text("")
    from aeroharvest.sweep import StoreError

    with pytest.raises(StoreError, match="not a directory"):
        SweepStore(tmp_path / "afile")


def test_a_missing_base_case_names_sweep_base(tmp_path):
    for base, what in (("nope.toml", "is no such file"), (".", "is a directory")):
        f = tmp_path / "s.toml"
        f.write_text(f'[sweep]\nbase = "{base}"\n[sweep.grid]\n"flow.speed" = [9.0]\n')
        with pytest.raises(CaseError, match=f"sweep.base: must be the path of a case file.*{what}"):
            load_sweep(f)


def test_sigterm_after_the_last_point_still_writes_the_whole_index(tmp_path, monkeypatch):
    """Review of the diff, 2026-12-24: the default handler came back before the final index."""
    from aeroharvest.sweep import SweepTerminated

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    real, calls = SweepStore.write_index, []

    def signalled(self, index):
        calls.append(int(index.attrs["completed"]))
        if len(calls) == 1:  # the final write (index_interval is never reached): a SIGTERM arrives
            os.kill(os.getpid(), signal.SIGTERM)
        return real(self, index)

    monkeypatch.setattr(SweepStore, "write_index", signalled)
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 8.5, 9.0]})
    with _threads() as ex, pytest.raises(SweepTerminated):
        run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=False, index_interval=1e9)
    assert calls == [3, 3] and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert int(SweepStore(tmp_path / "s").load_index().attrs["completed"]) == 3


def test_sigterm_while_the_sweep_closes_down_is_still_said(tmp_path, monkeypatch):
    # After the final index and its check, the progress bar closes and the pool shuts down before the
    # default handler comes back: a SIGTERM there is recorded, and the sweep, done, still raises it
    # (a review's mutant without the last check returned normally: exit 0 for a killed job)
    import tqdm.std
    from aeroharvest.sweep import SweepTerminated

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    real, sent = tqdm.std.tqdm.close, []

    def close(self):
        if not sent and getattr(self, "desc", "") == "sweep":
            sent.append(1)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.2)
        return real(self)

    monkeypatch.setattr(tqdm.std.tqdm, "close", close)
    sw = Sweep.grid(base_case(), {"flow.speed": [8.0, 9.0]})
    with _threads() as ex, pytest.raises(SweepTerminated):
        run_sweep(sw, tmp_path / "s", executor=ex, func=sweep_points.kernel_point, progress=True)
    assert sent and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert int(SweepStore(tmp_path / "s").load_index().attrs["completed"]) == 2  # all done and indexed


def test_a_termination_is_recorded_by_the_handler_and_raised_where_the_loop_checks():
    """CI, 2026-12-24: a SweepTerminated raised by the handler itself was swallowed by a weakref
    callback and the sweep went on; the handler now only records the signal."""
    from aeroharvest.sweep import (
        SweepTerminated,
        _check_terminated,
        _terminations_recorded,
    )

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler in this process")
    with _terminations_recorded() as asked:
        _check_terminated(asked)  # nothing asked yet
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.5)  # the handler runs here, and raises nothing
        assert asked["signal"] == signal.SIGTERM
        with pytest.raises(SweepTerminated) as e:
            _check_terminated(asked)
    assert e.value.code == 128 + signal.SIGTERM and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL



def test_as_grid_selects_a_swept_text_by_its_value():
    """An API user's review, 2026-12-25: a swept string's coordinate held JSON text ('"fmm"'), so
    as_grid(index).sel({"numerics.wake_solver": "fmm"}) was a KeyError."""
    from aeroharvest.sweep import as_grid, build_index

    base = load_case(ROOT / "cases" / "paper-default.toml")
    sw = Sweep.grid(base, {"numerics.wake_solver": ["direct", "fmm"], "initial.h": [[0.02, -0.02], [0.01, -0.01]]})
    params = sw.point_params()
    hashes = [str(i) for i in range(len(params))]
    outs = {h: xr.Dataset({"mean_power": ("harvester", [float(i), float(i)], {"units": "W"})},
                          attrs={"status": "completed"}) for i, h in enumerate(hashes)}
    grid = as_grid(build_index(params, hashes, outs, {}))
    fmm = grid.mean_power.sel({"numerics.wake_solver": "fmm", "initial.h": "[0.01,-0.01]"})
    (i,) = [k for k, p in enumerate(params) if p["overrides"] == {"numerics.wake_solver": "fmm",
                                                                    "initial.h": [0.01, -0.01]}]
    assert fmm.values.tolist() == [float(i), float(i)]
    assert "comment" not in grid["numerics.wake_solver"].attrs
    assert "JSON text" in grid["initial.h"].attrs["comment"]
    # titled and sourced as a result file is (no CF claim: dotted names are no CF names)
    index = build_index(params, hashes, outs, {}, base=base)
    assert index.attrs["title"] == f"aeroharvest sweep: {base.data['name']}" and "Conventions" not in index.attrs
    assert index.attrs["source"].startswith(f"aeroharvest {index.attrs['aeroharvest_version']}: ")
