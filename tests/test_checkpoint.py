"""Checkpoint and restart of one simulation, and end-to-end determinism across thread counts."""

import os
import subprocess
import sys

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.checkpoint import CheckpointError, load_checkpoint
from interrupts import crash_after_convections

H = ah.Harvester.erturk2010()
CASE = {"panels": 12, "q0": [[0.01, 0.0, 0.0], [-0.01, 0.02, 0.0]], "snapshots": [0, 50, 150, 240]}
VARS = ("h", "theta", "V", "hdot", "thetadot", "lift", "moment", "power", "bound_circulation",
        "wake_circulation", "iterations", "wake_x", "wake_y", "wake_gamma", "wake_plate")



@pytest.mark.parametrize("crash_after,every", [(3, 2), (37, 5)])
def test_resume_with_exact_circuit_and_far_wake_cutoff(tmp_path, monkeypatch, crash_after, every):
    # Exercises the far vortices, the exact-circuit path and a crash inside the RK4 start.
    lay = ah.vertical(H.replace(R=2e3), 2, 1.5 * H.b)
    kw = {"panels": 10, "q0": [[0.01, 0.0, 0.0], [-0.01, 0.02, 0.0]], "wake_chords": 2.0, "snapshots": [40]}
    full = ah.simulate(lay, 9.0, 80, **kw)
    assert full.case["circuit_exact"] == [True, True]
    ck = tmp_path / "ck.nc"
    crash_after_convections(
        monkeypatch, crash_after, lambda: ah.simulate(lay, 9.0, 80, checkpoint=ck, checkpoint_every=every, **kw)
    )
    again = ah.resume(ck)
    assert_identical(full, again)
    assert np.abs(full["wake_circulation"].values[-1]).max() > 0


def layout():
    return ah.vertical(H, 2, 1.5 * H.b)


def assert_identical(a, b):
    for v in VARS:
        assert a[v].values.tobytes() == b[v].values.tobytes(), v


def test_resumed_run_is_bit_identical(tmp_path, monkeypatch):
    full = ah.simulate(layout(), 9.0, 240, **CASE)
    ck = tmp_path / "ck.nc"
    # Interrupt after step 130 by making the 131st convection raise, as a crash would.
    crash_after_convections(
        monkeypatch, 130, lambda: ah.simulate(layout(), 9.0, 240, checkpoint=ck, checkpoint_every=25, **CASE)
    )
    assert load_checkpoint(ck).step == 125
    again = ah.resume(ck)
    assert again.completed
    assert_identical(full, again)


def test_a_finished_run_extended_is_bit_identical_to_the_longer_run(tmp_path):
    full = ah.simulate(layout(), 9.0, 240, **CASE)
    ck = tmp_path / "ck.nc"
    short = ah.simulate(layout(), 9.0, 150, checkpoint=ck, checkpoint_every=1000, **dict(CASE, snapshots=[0, 50, 150]))
    assert short.completed
    assert load_checkpoint(ck).step == 150  # the last step, not the last periodic write (none here)
    again = ah.resume(ck)  # nothing left to run: the same result
    assert_identical(short, again)
    longer = ah.resume(ck, steps=240)  # the final wake is kept at the new last step, as the case kept it at 150
    assert longer.completed
    assert list(longer.ds["snapshot_step"].values) == [0, 50, 150, 240]
    assert_identical(full, longer)
    assert load_checkpoint(ck).step == 240
    with pytest.raises(ValueError, match=r"steps \(the checkpoint is at step 240\) must be .*\[240, 10000000\]"):
        ah.resume(ck, steps=200)


def test_an_unfinished_run_told_to_stop_at_its_checkpoint_keeps_that_steps_wake(tmp_path, monkeypatch):
    ck = tmp_path / "ck.nc"
    kw = dict(CASE, snapshots=[0, 240])
    crash_after_convections(
        monkeypatch, 130, lambda: ah.simulate(layout(), 9.0, 240, checkpoint=ck, checkpoint_every=25, **kw)
    )
    assert load_checkpoint(ck).step == 125
    here = ah.resume(ck, steps=125)  # no step to run: the final wake is the checkpoint's own
    assert here.completed and list(here.ds["snapshot_step"].values) == [0, 125]
    short = ah.simulate(layout(), 9.0, 125, **dict(CASE, snapshots=[0, 125]))
    assert_identical(short, here)
    assert load_checkpoint(ck).case["steps"] == 125  # the checkpoint now says where the run ended


def test_damaged_checkpoint_is_a_clear_error(tmp_path):
    ck = tmp_path / "ck.nc"
    ah.simulate(layout(), 9.0, 60, checkpoint=ck, checkpoint_every=20, **dict(CASE, snapshots=[0, 50]))
    data = ck.read_bytes()
    (tmp_path / "cut.nc").write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match="cut.nc"):
        ah.resume(tmp_path / "cut.nc")
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        ah.resume(tmp_path / "missing.nc")
    r = ah.simulate(ah.single(H), 9.0, 10, panels=8)
    r.save(tmp_path / "result.nc")
    # a result is said to be one (it had been "not an aeroharvest checkpoint (format attribute missing)")
    with pytest.raises(CheckpointError, match=r"result.nc: a result, not a checkpoint: resume reads the file"):
        ah.resume(tmp_path / "result.nc")
    import xarray as xr
    from aeroharvest.integrity import write_netcdf

    write_netcdf(xr.Dataset(attrs={"format": "someone-else-2"}), tmp_path / "other.nc")
    with pytest.raises(CheckpointError, match=r"not an aeroharvest checkpoint \(format 'someone-else-2'\)"):
        ah.resume(tmp_path / "other.nc")


def test_a_checkpoint_short_of_a_variable_or_of_iterations_is_a_clear_error(tmp_path):
    # A well-formed file (valid checksum) whose content is incomplete: a CheckpointError naming what is
    # wrong, not a KeyError or a run resumed with a record of the wrong length (a review's mutants).
    import io

    import xarray as xr
    from aeroharvest.integrity import write_netcdf

    ck = tmp_path / "ck.nc"
    ah.simulate(layout(), 9.0, 60, checkpoint=ck, checkpoint_every=20, **dict(CASE, snapshots=[0, 50]))
    with xr.open_dataset(io.BytesIO(ck.read_bytes().split(b"\naeroharvest-sha256:")[0]), engine="h5netcdf") as ds:
        ds = ds.load()
    write_netcdf(ds.drop_vars("wake_gamma"), tmp_path / "no_gamma.nc")
    with pytest.raises(CheckpointError, match=r"no_gamma.nc: incomplete checkpoint, missing \['wake_gamma'\]"):
        load_checkpoint(tmp_path / "no_gamma.nc")
    short = ds.assign(iterations=(("it",), ds["iterations"].values[:-1]))  # on "time" with the records: cut alone
    write_netcdf(short, tmp_path / "short.nc")
    with pytest.raises(CheckpointError, match="records do not match the checkpoint step"):
        load_checkpoint(tmp_path / "short.nc")
    assert load_checkpoint(ck).step == 60  # the intact file loads


SCRIPT = """
import sys, aeroharvest as ah
h = ah.Harvester.erturk2010()
r = ah.simulate(ah.vertical(h, 2, h.b), 9.0, 150, panels=20, q0=[[0.01, 0, 0], [-0.01, 0, 0]], snapshots=[150])
r.save(sys.argv[1])
"""


def test_full_run_bit_identical_for_one_and_two_threads(tmp_path):
    out = {}
    for n in (1, 2):
        path = tmp_path / f"r{n}.nc"
        env = dict(os.environ, RAYON_NUM_THREADS=str(n))
        subprocess.run([sys.executable, "-c", SCRIPT, str(path)], env=env, check=True)
        out[n] = ah.Result.load(path)
    assert_identical(out[1], out[2])
    assert np.abs(out[1]["h"].values).max() > 0


def test_resume_is_bit_identical_with_the_fmm(tmp_path, monkeypatch):
    # The FMM's convection reuses the step's plate tree; after a restart it must rebuild the very
    # same tree, or the last bits (and, in this amplifying flow, soon more) would differ.
    kw = dict(CASE, wake_solver="fmm", wake_tol=1e-10, snapshots=[700])
    full = ah.simulate(layout(), 9.0, 700, **kw)
    ck = tmp_path / "ck.nc"
    crash_after_convections(
        monkeypatch, 360, lambda: ah.simulate(layout(), 9.0, 700, checkpoint=ck, checkpoint_every=350, **kw)
    )
    assert load_checkpoint(ck).step == 350
    again = ah.resume(ck)
    assert again.completed
    assert_identical(full, again)


def test_a_failed_write_leaves_nothing_behind_and_the_old_file_intact(tmp_path, monkeypatch):
    import xarray as xr
    from aeroharvest import integrity

    path = tmp_path / "f.nc"
    integrity.write_netcdf(xr.Dataset({"a": ("x", np.arange(3.0))}), path)
    before = path.read_bytes()
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() creates files, not mkstemp's 0600

    def full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(integrity.os, "replace", full)
    with pytest.raises(OSError, match="No space left"):
        integrity.write_netcdf(xr.Dataset({"a": ("x", np.arange(5.0))}), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.nc"]  # no temporary file left


def test_run_keeps_its_checkpoint_when_the_result_cannot_be_written(tmp_path, monkeypatch, capsys):
    from aeroharvest import cli
    from aeroharvest.results import Result

    case = tmp_path / "c.toml"
    case.write_text('[layout]\nkind = "single"\n[numerics]\npanels = 6\nsteps = 60\n[initial]\nh = 0.001\n'
                    '[output]\nplot = false\n')

    def full(self, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Result, "save", full)
    assert cli.main(["run", str(case), "--checkpoint-every", "20"]) == 4
    err = capsys.readouterr().err
    assert "could not write" in err and "--resume" in err
    assert (tmp_path / "result.checkpoint.nc").is_file()
    monkeypatch.undo()
    # the completed run had checkpointed its last step: the resume runs nothing, writes the result and
    # leaves the state as it found it (it cannot tell a failed write's from one kept on purpose)
    assert cli.main(["run", "--resume", "--out", str(tmp_path)]) == 0
    assert "nothing to run" in capsys.readouterr().out
    assert (tmp_path / "result.nc").is_file() and (tmp_path / "result.checkpoint.nc").is_file()
    assert Result.load(tmp_path / "result.nc").ds.attrs["steps_completed"] == 60


def test_a_checkpoint_records_its_version_and_another_version_is_warned_on_resume(tmp_path, monkeypatch):
    import warnings

    from aeroharvest import checkpoint as ckm

    ck = tmp_path / "r.checkpoint.nc"
    lay = ah.single(ah.Harvester.erturk2010())
    ah.simulate(lay, 9.6, 30, panels=6, checkpoint=ck, checkpoint_every=10, q0=[[0.001, 0, 0]])
    # a completed run leaves its last step in the checkpoint: resuming it runs no step, but reads the version
    st = ckm.load_checkpoint(ck)
    assert st.version == ah.__version__
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same version: no warning
        ah.resume(ck)
    st.version = "0.0.1"
    monkeypatch.setattr(ckm, "__version__", "0.0.1")
    ckm.save_checkpoint(ck, st)
    monkeypatch.undo()
    with pytest.warns(UserWarning, match=r"written by aeroharvest 0\.0\.1, and is resumed by .*need not be bit-identical"):
        ah.resume(ck)


def test_a_checkpoint_loaded_as_a_result_says_what_it_is(tmp_path):
    from aeroharvest.results import Result, ResultFileError

    ck = tmp_path / "r.checkpoint.nc"
    ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.6, 12, panels=6, checkpoint=ck, checkpoint_every=5)
    with pytest.raises(ResultFileError, match=r"the checkpoint of a finished run, not a result \(the result is beside "
                                              r"it; `aeroharvest run --resume --steps N"):
        Result.load(ck)
    from aeroharvest.checkpoint import load_checkpoint, save_checkpoint

    st = load_checkpoint(ck)
    st.case["steps"] = 20  # as if the 20-step run had stopped at step 12
    save_checkpoint(ck, st)
    with pytest.raises(ResultFileError, match=r"a checkpoint of an unfinished run, not a result; finish the run with "
                                              r"`aeroharvest run --resume"):
        Result.load(ck)


def test_a_second_ctrl_c_before_the_first_checkpoint_says_nothing_was_saved(tmp_path, monkeypatch):
    # Two Ctrl-C within one step, before any checkpoint: the message had said the file "holds the run up
    # to its last checkpoint", and resume then found no file (a stress test)
    import signal

    from aeroharvest import aero

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT has a handler of its own here, or is ignored (a process started in the background)")
    ck = tmp_path / "ck.nc"
    calls, orig = {"n": 0}, aero.Aerodynamics.convect

    def twice(self, dt):
        calls["n"] += 1
        if calls["n"] == 5:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
        orig(self, dt)

    monkeypatch.setattr(aero.Aerodynamics, "convect", twice)
    kw = {**CASE, "snapshots": [0, 20]}
    with pytest.raises(KeyboardInterrupt) as info:
        ah.simulate(layout(), 9.0, 60, checkpoint=ck, checkpoint_every=20, **kw)
    assert str(info.value) == f"the run stopped before its first checkpoint: {ck} was not written, so there is nothing to resume"
    assert not ck.exists()
    monkeypatch.setattr(aero.Aerodynamics, "convect", orig)
    ah.simulate(layout(), 9.0, 30, checkpoint=ck, checkpoint_every=20, **kw)  # after one: it holds the run
    calls["n"] = 0
    monkeypatch.setattr(aero.Aerodynamics, "convect", twice)
    with pytest.raises(KeyboardInterrupt, match=r"holds the run up to its last checkpoint"):
        ah.resume(ck, steps=60)
    calls["n"] = 0  # a fresh run over an older checkpoint: that file still holds the older run
    with pytest.raises(KeyboardInterrupt) as info:
        ah.simulate(layout(), 9.0, 60, checkpoint=ck, checkpoint_every=20, **kw)
    assert str(info.value) == f"the run stopped before its first checkpoint: {ck} still holds an earlier run, not this one"


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_in_a_python_run_checkpoints_the_step_and_says_where(tmp_path, monkeypatch, name):
    # simulate() from Python: Ctrl-C raises KeyboardInterrupt naming the checkpoint and its step (it had
    # no message); SIGTERM raises RunTerminated, a SystemExit of status 143; resume is bit-identical
    import signal

    from aeroharvest import aero
    from aeroharvest.simulate import RunTerminated

    sig = getattr(signal, name)
    if signal.getsignal(sig) is not (signal.default_int_handler if name == "SIGINT" else signal.SIG_DFL):
        pytest.skip(f"{name} has a handler of its own here, or is ignored (a process started in the background)")
    kw = {**CASE, "snapshots": [0, 50]}
    full = ah.simulate(layout(), 9.0, 60, **kw)
    ck = tmp_path / "ck.nc"
    calls, orig = {"n": 0}, aero.Aerodynamics.convect

    def signalled(self, dt):
        calls["n"] += 1
        if calls["n"] == 45:
            os.kill(os.getpid(), sig)
        orig(self, dt)

    monkeypatch.setattr(aero.Aerodynamics, "convect", signalled)
    expected = KeyboardInterrupt if name == "SIGINT" else RunTerminated
    with pytest.raises(expected) as info:
        ah.simulate(layout(), 9.0, 60, checkpoint=ck, checkpoint_every=20, **kw)
    monkeypatch.setattr(aero.Aerodynamics, "convect", orig)
    if name == "SIGINT":
        assert str(info.value) == f"{ck} holds the run up to step 45; aeroharvest.resume() continues it"
    else:
        assert info.value.code == 143 and info.value.checkpoint == str(ck) and isinstance(info.value, SystemExit)
    assert load_checkpoint(ck).step == 45
    assert_identical(full, ah.resume(ck))


def test_a_checkpoint_path_that_holds_a_result_or_another_file_is_refused(tmp_path):
    # checkpoint="run.nc" had overwritten the result run.nc without a word, and loading it then said the
    # result was "beside it" (a stress test); an old checkpoint is still replaced, as by a rerun
    kw = {**CASE, "snapshots": [0]}
    res = tmp_path / "run.nc"
    ah.simulate(layout(), 9.0, 5, **kw).save(res)
    other = tmp_path / "notes.txt"
    other.write_text("mine")
    for path in (res, other):
        before = path.read_bytes()
        with pytest.raises(ValueError, match=r"checkpoint: .* exists and is not an aeroharvest checkpoint"):
            ah.simulate(layout(), 9.0, 5, checkpoint=path, **kw)
        assert path.read_bytes() == before
    ck = tmp_path / "run.checkpoint.nc"
    ah.simulate(layout(), 9.0, 5, checkpoint=ck, **kw)
    ah.simulate(layout(), 9.0, 8, checkpoint=ck, **kw)
    assert load_checkpoint(ck).step == 8
    # a damaged checkpoint is not taken for one (parsing damaged HDF5 could hang; the checksum goes
    # first), nor is a FIFO opened (it would block)
    from aeroharvest.checkpoint import is_checkpoint

    bad = tmp_path / "bad.checkpoint.nc"
    data = bytearray(ck.read_bytes())
    data[1316] ^= 0b100
    bad.write_bytes(bytes(data))
    fifo = tmp_path / "fifo.nc"
    os.mkfifo(fifo)
    assert is_checkpoint(ck) and not is_checkpoint(bad) and not is_checkpoint(fifo) and not is_checkpoint(res)
    with pytest.raises(ValueError, match=r"exists and is not an aeroharvest checkpoint"):
        ah.simulate(layout(), 9.0, 5, checkpoint=fifo, **kw)


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGXFSZ"), reason="needs RLIMIT_FSIZE and SIGXFSZ (POSIX)")
def test_a_write_that_hits_a_full_disk_fails_cleanly_and_the_process_goes_on(tmp_path):
    """A file-size limit stands in for a full disk. HDF5 writing to the disk itself had crashed the
    process in a later write (a half-written file's finaliser; review of 2026-12-24, exit 139): results
    and sweep points are made in memory and written with one plain write."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import resource, signal
        import numpy as np, xarray as xr
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        from aeroharvest.integrity import write_netcdf
        from aeroharvest.sweep import SweepStore, StoreWriteError
        big = xr.Dataset({{"a": ("x", np.random.default_rng(0).random(200_000))}}, attrs={{"status": "completed"}})
        small = xr.Dataset({{"a": ("x", np.arange(10.0))}}, attrs={{"status": "completed"}})
        store = SweepStore({str(tmp_path / "store")!r})
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))
        for i in range(4):
            try:
                write_netcdf(big, {str(tmp_path)!r} + f"/big{{i}}.nc")
                raise SystemExit("a 1.6 MB file past a 100 kB limit")
            except OSError as e:
                assert e.errno == 27, e
            try:
                store.write_point("a" * 64, {{"i": i}}, big)
                raise SystemExit("a point past the limit")
            except StoreWriteError:
                pass
            write_netcdf(small, {str(tmp_path)!r} + f"/small{{i}}.nc")
            store.write_point("b" * 64, {{"i": i}}, small)
        print("went on")
    """)
    r = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "went on" in r.stdout, (r.returncode, r.stderr[-2000:])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small0.nc", "small1.nc", "small2.nc", "small3.nc", "store"]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc, a directory that refuses new files")
def test_a_checkpoint_directory_that_refuses_new_files_is_refused_before_step_1(tmp_path):
    # os.access(W_OK) says yes to root and to /proc: the run went to its end with only a warning that
    # no checkpoint was written (a review); the check now makes a file there
    with pytest.raises(ValueError, match=r"checkpoint: directory '/proc' is not writable"):
        ah.simulate(layout(), 9.0, 5, checkpoint="/proc/run.checkpoint.nc", **{**CASE, "snapshots": [0]})
    ah.simulate(layout(), 9.0, 5, checkpoint=tmp_path / "run.checkpoint.nc", **{**CASE, "snapshots": [0]})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.checkpoint.nc"]  # the probe is gone


def test_resume_to_fewer_steps_than_done_names_the_checkpoint_step(tmp_path):
    ck = tmp_path / "run.checkpoint.nc"
    ah.simulate(layout(), 9.0, 6, checkpoint=ck, **{**CASE, "snapshots": [0]})
    with pytest.raises(ValueError, match=r"steps \(the checkpoint is at step 6\) must be an integer in \[6, "):
        ah.resume(ck, steps=3)


def test_a_checkpoint_name_too_long_for_the_file_system_is_said_so(tmp_path):
    with pytest.raises(ValueError, match=r"^checkpoint: the file name 'a{245}\.nc' \(248 characters\) is too long"):
        ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.0, 3, panels=4, q0=[[0.01, 0, 0]],
                    checkpoint=tmp_path / ("a" * 245 + ".nc"))
