"""`aeroharvest run`: where its files go, what a case file's [output] asks for, and --resume."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from aeroharvest import cli
from aeroharvest.results import Result

CASE = """
name = "short"
[flow]
speed = 9.6
[numerics]
panels = 10
steps = 60
[layout]
kind = "single"
[initial]
h = 0.001
[output]
{output}
"""


def write_case(tmp_path, output: str):
    p = tmp_path / "case.toml"
    p.write_text(CASE.format(output=output))
    return p


def interrupted_in_step_45(monkeypatch, argv):
    """`aeroharvest run ARGV`, interrupted (as by Ctrl-C) in its 45th step; its exit status."""
    from aeroharvest import aero

    orig, calls = aero.Aerodynamics.convect, {"n": 0}

    def crash(self, dt):
        calls["n"] += 1
        if calls["n"] > 44:
            raise KeyboardInterrupt
        orig(self, dt)

    with monkeypatch.context() as m:
        m.setattr(aero.Aerodynamics, "convect", crash)
        return cli.main(["run", *argv])


def run(argv, capsys):
    rc = cli.main(["run", *argv, "--json"])
    return rc, json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_default_names_in_out_dir(tmp_path, capsys):
    rc, s = run(["--steps", "40", "--out", str(tmp_path)], capsys)
    assert rc == 0 and s["status"] == "completed" and s["steps_completed"] == 40
    assert s["result"] == str(tmp_path / "result.nc") and s["figure"] == str(tmp_path / "result.png")
    assert (tmp_path / "result.png").stat().st_size > 0
    assert not list(tmp_path.glob("*.checkpoint.nc"))  # a finished run leaves no checkpoint
    ds = Result.load(tmp_path / "result.nc").ds
    assert ds.sizes["time"] == 41 and ds.sizes["harvester"] == 2
    assert ds.attrs["title"] == "aeroharvest simulation: paper-default"  # the default case's name
    assert s["mean_power_total_W"] == pytest.approx(sum(s["mean_power_W"]), rel=1e-12)
    # README lists every key of the summary (time_s had been found only in cli.py)
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    said = readme.split("`run`'s: ")[1].split("`sweep`'s")[0]
    assert [k for k in s if f"`{k}`" not in said] == []
    rc = cli.main(["run", "--steps", "40", "--out", str(tmp_path), "--no-plot"])
    lines = capsys.readouterr().out.splitlines()
    per = [float(x.split("mean power ")[1].split(" mW")[0]) for x in lines if x.startswith("harvester ")]
    total = [float(x.split("mean power ")[1].split(" mW")[0]) for x in lines if x.startswith("array: ")]
    assert rc == 0 and len(per) == 2 and total == [pytest.approx(sum(per), abs=2e-3)]


def test_case_output_path_is_relative_to_the_case_file_and_plot_false_is_honoured(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "runs/r.nc"\nplot = false')
    monkeypatch.chdir(tmp_path.parent)
    rc, s = run([str(case)], capsys)
    assert rc == 0 and s["result"] == str(tmp_path / "runs" / "r.nc") and s["figure"] is None
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["r.nc"]
    assert Result.load(tmp_path / "runs" / "r.nc").ds.attrs["title"] == "aeroharvest simulation: short"
    # --out puts the case's file name in another directory; --no-plot is not needed for plot = false
    rc, s = run([str(case), "--out", str(tmp_path / "elsewhere")], capsys)
    assert rc == 0 and s["result"] == str(tmp_path / "elsewhere" / "r.nc")


def test_case_output_path_must_name_a_netcdf_file(tmp_path, capsys):
    case = write_case(tmp_path, 'path = "r.csv"')
    assert cli.main(["run", str(case)]) == 2
    assert "output.path" in capsys.readouterr().err


def test_resume_continues_an_interrupted_run_bit_for_bit(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert run([str(case), "--out", str(whole)], capsys)[0] == 0
    # The same run, crashed (as by Ctrl-C or a killed job) in its 45th step, checkpointed every 20.
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(cut), "--checkpoint-every", "20", "--json"]) == 130
    ck = cut / "r.checkpoint.nc"
    assert ck.is_file() and not (cut / "r.nc").exists()
    err = capsys.readouterr().err
    assert f"aeroharvest run --resume --out {cut}" in err and "up to step 40 of 60" in err
    # --resume finishes the checkpoint's case: a wake option would silently not apply, and steps done
    # cannot be undone
    assert cli.main(["run", "--resume", "--out", str(cut), "--full-wake"]) == 2
    assert "--full-wake cannot change it" in capsys.readouterr().err
    assert cli.main(["run", "--resume", "--out", str(cut), "--steps", "30"]) == 2
    assert "--steps must be at least the checkpoint's step 40" in capsys.readouterr().err
    rc, s = run(["--resume", "--out", str(cut)], capsys)
    assert rc == 0 and s["result"] == str(cut / "r.nc") and s["steps_completed"] == 60
    assert not ck.exists()
    # the case's plot = false holds for the resumed run too (it wrote the summary figure before)
    assert s["figure"] is None and not list(cut.glob("*.png"))
    a, b = xr.load_dataset(whole / "r.nc"), xr.load_dataset(cut / "r.nc")
    for v in ("h", "theta", "V", "power"):
        assert a[v].values.tobytes() == b[v].values.tobytes(), v
    assert a.attrs["case_file"] == b.attrs["case_file"] == str(case.resolve())


def test_a_kept_checkpoint_extends_a_finished_run_bit_for_bit(tmp_path, capsys):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    whole, short = tmp_path / "whole", tmp_path / "short"
    assert run([str(case), "--out", str(whole), "--steps", "90"], capsys)[0] == 0
    rc, s = run([str(case), "--out", str(short), "--keep-checkpoint"], capsys)
    ck = short / "r.checkpoint.nc"
    assert rc == 0 and s["steps_completed"] == 60 and s["checkpoint"] == str(ck) and ck.is_file()
    assert s["checkpoint_step"] == 60
    # a fresh run over it is refused, as over an unfinished one, and says how to extend it
    assert cli.main(["run", str(case), "--out", str(short)]) == 2
    err = capsys.readouterr().err
    assert "finished run's last state (step 60 of 60)" in err and "--resume --steps N" in err
    # Result.load (and `aeroharvest plot`) on it say what it is
    with pytest.raises(ValueError, match="the checkpoint of a finished run, not a result"):
        Result.load(ck)
    # a --resume with nothing to run writes the result again and leaves the kept state as it was
    assert cli.main(["run", "--resume", "--out", str(short)]) == 0
    out = capsys.readouterr().out
    assert "nothing to run" in out and "kept" in out and ck.is_file()
    assert cli.main(["run", "--resume", "--out", str(short), "--steps", "90"]) == 0
    out = capsys.readouterr().out
    assert "step 60 of 60, run to step 90 instead" in out
    assert not ck.exists()  # extended without --keep-checkpoint: deleted as after any finished run
    a, b = xr.load_dataset(whole / "r.nc"), xr.load_dataset(short / "r.nc")
    assert b.attrs["steps_completed"] == 90
    for v in ("h", "theta", "V", "power"):
        assert a[v].values.tobytes() == b[v].values.tobytes(), v
    assert a["snapshot_step"].values.tolist() == [90] and b["snapshot_step"].values.tolist() == [60, 90]
    for v in ("wake_x", "wake_y", "wake_gamma"):  # the final wake, for the figure
        assert a[v].isel(snapshot=-1).values.tobytes() == b[v].isel(snapshot=-1).values.tobytes(), v


@pytest.mark.parametrize("make", [0, 2])
def test_resume_needs_exactly_one_checkpoint(tmp_path, capsys, make):
    for i in range(make):
        (tmp_path / f"r{i}.checkpoint.nc").write_bytes(b"")
    assert cli.main(["run", "--resume", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and ("no checkpoint" in err if make == 0 else "2 checkpoints" in err)


@pytest.mark.parametrize("steps", ["0", "-3", "20000000"])
def test_a_bad_steps_flag_is_named_as_the_flag(tmp_path, capsys, steps):
    case = write_case(tmp_path, "")
    assert cli.main(["run", str(case), "--steps", steps]) == 2
    err = capsys.readouterr().err
    assert "--steps must be an integer in [1, 10000000]" in err and "numerics.steps" not in err


def test_flutter_refuses_a_spacing_for_one_harvester(capsys):
    assert cli.main(["flutter", "--n", "1", "--spacing-b", "3"]) == 2
    assert "--spacing-b" in capsys.readouterr().err


@pytest.mark.parametrize("argv,said", [
    (["--spacing-b", "0.1"], "--spacing-b 0.1 (semichords): harvesters 0 and 1 are 0.0125 m apart"),
    (["--method", "time", "--mode-phase", "in-phase"], "(from --method, --mode-phase)"),
    (["--method", "theodorsen", "--wake-chords", "100"], "(from --method, --wake-chords)"),
    (["--rho", "-1"], "(from --rho)"),
])
def test_flutter_errors_name_the_flags_given(argv, said, capsys):
    # they had named the Python arguments (mode_phase, wake_chords) and metres for a flag in semichords
    assert cli.main(["flutter", *argv]) == 2
    assert said in capsys.readouterr().err


def test_resume_refuses_a_case_file(tmp_path, capsys):
    case = write_case(tmp_path, "")
    assert cli.main(["run", str(case), "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_plot_refuses_an_unknown_variable_before_writing_anything(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["plot", str(tmp_path / "run.nc"), "--var", "hdot", "--out", str(tmp_path)])
    assert e.value.code == 2 and "--var: invalid choice: 'hdot'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_resume_from_a_damaged_checkpoint_is_a_message(tmp_path, capsys):
    (tmp_path / "result.checkpoint.nc").write_bytes(b"garbage")
    assert cli.main(["run", "--resume", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"cannot resume: {tmp_path / 'result.checkpoint.nc'}: no checksum trailer" in err


def test_a_stopped_run_says_its_power_is_a_transient_and_draws_its_last_wake(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(output='path = "r.nc"').replace("speed = 9.6", "speed = 14.0")
                    .replace("steps = 60", "steps = 150") + "[limits]\nmax_plunge = 0.0015\n")
    assert cli.main(["run", str(case), "--out", str(tmp_path), "--checkpoint-every", "10"]) == 3
    out = capsys.readouterr()
    assert "run stopped" in out.err and "a transient, not a steady yield" in out.out
    ds = xr.load_dataset(tmp_path / "r.nc")
    assert ds.snapshot_step.values.tolist() == [int(ds.attrs["steps_completed"])]
    assert (tmp_path / "r.png").stat().st_size > 0
    # its checkpoint would only replay the same stop, and a later run would call it unfinished
    assert not (tmp_path / "r.checkpoint.nc").exists()
    assert out.out.index("harvester 0: mean power") < out.out.index("wrote " + str(tmp_path / "r.png"))


def test_an_output_directory_that_cannot_be_written_is_bad_input(tmp_path, capsys, monkeypatch):
    # (as root every directory is writable: the check is what is tested)
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    monkeypatch.setattr(cli.os, "access", lambda p, mode: False)
    assert cli.main(["run", str(case), "--out", str(tmp_path / "ro")]) == 2
    assert f"error: --out: the directory {tmp_path / 'ro'} is not writable" in capsys.readouterr().err


def test_a_second_run_into_the_same_output_is_refused_while_the_first_runs(tmp_path, capsys):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    held = cli._lock_run(tmp_path / "r.nc")  # as another process's run would hold it
    try:
        assert cli.main(["run", str(case), "--out", str(tmp_path)]) == 2
    finally:
        cli._unlock_run(held)
    assert f"error: another aeroharvest run is writing {tmp_path / 'r.nc'}" in capsys.readouterr().err
    assert cli.main(["run", str(case), "--out", str(tmp_path)]) == 0 and not (tmp_path / ".r.nc.lock").exists()


def test_a_figure_that_cannot_be_written_keeps_the_result_and_the_numbers(tmp_path, capsys):
    case = write_case(tmp_path, 'path = "r.nc"')
    (tmp_path / "r.png").mkdir()  # not a file the figure can replace
    assert cli.main(["run", str(case), "--out", str(tmp_path)]) == 4
    out = capsys.readouterr()
    assert "harvester 0: mean power" in out.out and Result.load(tmp_path / "r.nc").completed
    assert f"error: could not write {tmp_path / 'r.png'}" in out.err and "aeroharvest plot" in out.err
    assert not list(tmp_path.glob(".r.png.*.tmp"))  # the atomic write left no temporary


def test_no_plot_holds_for_one_command_and_not_for_its_resume(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "r.nc"')  # the case asks for the figure
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(tmp_path), "--checkpoint-every", "20",
                                                "--no-plot"]) == 130
    capsys.readouterr()
    rc, s = run(["--resume", "--out", str(tmp_path)], capsys)
    assert rc == 0 and s["figure"] == str(tmp_path / "r.png")


@pytest.mark.parametrize("initial, expect", [("h = 0.001", "the motion decays (plunge growth rate -"),
                                             ("", "nothing moved: the harvesters start at rest")])
def test_a_run_without_a_limit_cycle_says_why(tmp_path, capsys, initial, expect):
    case = tmp_path / "below.toml"
    case.write_text(f"""
[flow]
speed = 6.0
[numerics]
panels = 10
steps = 700
wake_chords = 20
[layout]
kind = "single"
[initial]
{initial}
[output]
path = "b.nc"
plot = false
""")
    assert cli.main(["run", str(case)]) == 0
    out = capsys.readouterr().out
    assert "no steady state detected" in out and expect in out


@pytest.mark.parametrize("flag, value, what", [
    ("--checkpoint-every", "0", "--checkpoint-every must be an integer in [1, 10000000]"),
    ("--checkpoint-seconds", "-1", "--checkpoint-seconds must be a finite number > 0"),
    ("--checkpoint-seconds", "nan", "--checkpoint-seconds must be a finite number > 0"),
])
def test_bad_checkpoint_flags_are_messages_not_tracebacks(tmp_path, capsys, flag, value, what):
    case = write_case(tmp_path, "plot = false")
    assert cli.main(["run", str(case), flag, value]) == 2
    assert what in capsys.readouterr().err


def test_an_out_that_cannot_be_a_directory_is_a_message(tmp_path, capsys):
    case = write_case(tmp_path, "plot = false")
    assert cli.main(["run", str(case), "--out", str(case)]) == 2  # a file, not a directory
    assert f"error: --out: cannot make the directory {case}" in capsys.readouterr().err


def test_a_new_run_over_an_unfinished_one_needs_restart_and_clears_stale_temporaries(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    out = tmp_path / "o"
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(out), "--checkpoint-every", "20"]) == 130
    capsys.readouterr()
    # what a writer killed mid-write leaves beside its file (integrity.write_netcdf's temporaries)
    stale = [out / ".r.checkpoint.nc.k1ll3d.tmp", out / ".r.nc.x0x0x0.tmp"]
    other = out / ".other.nc.abcdef.tmp"
    for f in (*stale, other):
        f.write_bytes(b"")
        os.utime(f, (1e9, 1e9))  # long ago: a leftover, not a live writer's
    live = out / ".r.nc.l1v3ly.tmp"
    live.write_bytes(b"")  # just made: another run may be writing it
    (out / "data.nc").write_bytes(b"not HDF5")  # not a result of ours
    # a forgotten --resume must not throw the unfinished run away (its first checkpoint would)
    before = (out / "r.checkpoint.nc").read_bytes()
    assert cli.main(["run", str(case), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert (f"error: {out / 'r.checkpoint.nc'} holds an unfinished run (step 40 of 60): continue it with "
            f"`aeroharvest run --resume --out {out}`, or give --restart to replace it") in err
    assert (out / "r.checkpoint.nc").read_bytes() == before
    assert cli.main(["run", str(case), "--out", str(out), "--restart", "--resume"]) == 2
    assert "give one" in capsys.readouterr().err
    assert cli.main(["run", str(case), "--out", str(out), "--restart"]) == 0
    err = capsys.readouterr().err
    assert f"note: {out / 'r.checkpoint.nc'} held an unfinished run (step 40 of 60); --restart replaces it" in err
    assert not (out / "r.checkpoint.nc").exists()  # replaced, and this run finished: no checkpoint left
    assert not (out / ".r.nc.lock").exists()  # the run's lock is gone with it
    assert not any(f.exists() for f in stale) and other.exists() and live.exists()  # only this run's, only old
    # nothing left to resume: the directory's finished result is named
    assert cli.main(["run", "--resume", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "r.nc is a finished result" in err and "data.nc" not in err
    assert cli.main(["run", "--resume", str(out / "r.nc")]) == 2  # a result named in place of a checkpoint
    assert f"{out / 'r.nc'} is a result (a finished run has no checkpoint)" in capsys.readouterr().err


@pytest.mark.parametrize("name, status, said", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated (SIGTERM)"),
                                                ("SIGHUP", 129, "terminated (SIGHUP)")])
def test_ctrl_c_or_sigterm_finishes_the_step_and_checkpoints_it(tmp_path, capsys, monkeypatch, name, status, said):
    # a real signal in the 45th step: the step is finished and checkpointed (not the one at 40 only),
    # and the resumed run is bit-identical to an uninterrupted one. SIGTERM (a batch scheduler's time
    # limit, kill) and SIGHUP (a closed terminal) had ended the run at its last periodic checkpoint.
    import os
    import signal

    from aeroharvest import aero

    sig = getattr(signal, name)
    before = signal.getsignal(sig)
    if before is not (signal.default_int_handler if name == "SIGINT" else signal.SIG_DFL):
        pytest.skip(f"{name} has a handler of its own here, or is ignored (a process started in the background); "
                    "the run leaves such handlers alone")

    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert run([str(case), "--out", str(whole)], capsys)[0] == 0
    orig, calls = aero.Aerodynamics.convect, {"n": 0}

    def ctrl_c(self, dt):
        calls["n"] += 1
        if calls["n"] == 45:
            os.kill(os.getpid(), sig)
        orig(self, dt)

    with monkeypatch.context() as m:
        m.setattr(aero.Aerodynamics, "convect", ctrl_c)
        assert cli.main(["run", str(case), "--out", str(cut), "--checkpoint-every", "20"]) == status
    err = capsys.readouterr().err
    assert f"{said}: {cut / 'r.checkpoint.nc'} holds the run up to step 45 of 60" in err
    assert signal.getsignal(sig) is before  # put back
    rc, s = run(["--resume", "--out", str(cut)], capsys)
    assert rc == 0 and s["steps_completed"] == 60
    a, b = xr.load_dataset(whole / "r.nc"), xr.load_dataset(cut / "r.nc")
    for v in ("h", "theta", "V", "power"):
        assert a[v].values.tobytes() == b[v].values.tobytes(), v


def test_resume_takes_one_named_checkpoint_among_several(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    for name in ("a", "b"):
        case = tmp_path / f"{name}.toml"
        case.write_text(CASE.format(output=f'path = "{name}.nc"\nplot = false'))
        assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(out), "--checkpoint-every", "20"]) == 130
    capsys.readouterr()
    assert cli.main(["run", "--resume", "--out", str(out)]) == 2
    assert f"name one (`aeroharvest run --resume {out / 'a.checkpoint.nc'}`)" in capsys.readouterr().err
    rc, s = run(["--resume", str(out / "b.checkpoint.nc")], capsys)
    assert rc == 0 and s["result"] == str(out / "b.nc") and s["steps_completed"] == 60
    assert (out / "a.checkpoint.nc").is_file() and not (out / "b.checkpoint.nc").exists()
    assert cli.main(["run", "--resume", str(out / "c.checkpoint.nc")]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_a_case_name_a_file_cannot_hold_is_left_out_of_the_title(tmp_path, capsys):
    # TOML allows a NUL in a string, a NetCDF attribute does not: the run had crashed (status 1)
    case = write_case(tmp_path, "")
    case.write_text(case.read_text().replace('name = "short"', 'name = "a\\u0000b"'))
    assert cli.main(["run", str(case), "--out", str(tmp_path), "--no-plot", "--steps", "3"]) == 0
    assert Result.load(tmp_path / "result.nc").ds.attrs["title"] == "aeroharvest simulation"


def test_flutter_help_gives_the_flutter_methods_defaults(capsys):
    from aeroharvest.flutter import DEFAULT_SPEED_RANGE, DEFAULT_WAKE_CHORDS

    with pytest.raises(SystemExit):
        cli.main(["flutter", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert f"linear method; default {DEFAULT_WAKE_CHORDS:g})" in out  # 160, not the run command's 40
    assert "default {:g} {:g})".format(*DEFAULT_SPEED_RANGE) in out


def test_help_lists_the_exit_statuses_the_commands_return(capsys):
    # the statuses tested above (0, 2, 3, 130) and the sweep's 1 and the write failure's 4, each listed
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    listed = [int(line.split()[0]) for line in out.split("exit status:")[1].splitlines() if line[:4].strip().isdigit()]
    assert listed == [0, 1, 2, 3, 4, 129, 130, 141, 143]
    import inspect
    import re

    # every status the module can return: `return N ...` and the run's `status = N`
    # `return N`, `return None, N` (the figure's), `status = N` and the stop's tuple `..., status, ... = ..., N, ...`
    src = inspect.getsource(cli)
    returned = {int(m) for m in re.findall(r"(?:return|return None,|status =) (\d+)\b", src)}
    returned |= {int(m) for m in re.findall(r"res, status, replays = e\.result, (\d+),", src)}
    import signal

    from aeroharvest.simulate import RunTerminated

    # and the run's 128 + signal of a SIGTERM or SIGHUP (RunTerminated's status)
    returned |= {RunTerminated(sig, "ck").code for sig in (signal.SIGTERM, signal.SIGHUP)}
    assert returned == set(listed), returned


def test_a_run_the_machinery_stopped_keeps_its_checkpoint_and_says_so(tmp_path, capsys, monkeypatch):
    # out of memory (or a core failure) is no outcome of the flow: the checkpoint stays for a retry
    from aeroharvest import aero

    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    calls, orig = {"n": 0}, aero.Aerodynamics.convect

    def no_memory(self, dt):
        calls["n"] += 1
        if calls["n"] == 45:
            raise MemoryError
        orig(self, dt)

    monkeypatch.setattr(aero.Aerodynamics, "convect", no_memory)
    assert cli.main(["run", str(case), "--out", str(tmp_path), "--checkpoint-every", "20"]) == 3
    monkeypatch.setattr(aero.Aerodynamics, "convect", orig)
    err = capsys.readouterr().err
    assert f"{tmp_path / 'r.checkpoint.nc'} holds the run up to step 40 of 60; retry it with" in err
    rc, s = run(["--resume", "--out", str(tmp_path)], capsys)
    assert rc == 0 and s["steps_completed"] == 60


def test_a_file_system_without_locks_runs_unlocked_with_a_warning(tmp_path, monkeypatch):
    # only a lock held by another run refuses one (ENOSYS, as on Lustre without -o flock, had read so)
    import errno
    import fcntl

    def no_locks(fd, op):
        raise OSError(errno.ENOSYS, "Function not implemented")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    with pytest.warns(RuntimeWarning, match="cannot lock"):
        fh = cli._lock_run(tmp_path / "r.nc")
    assert fh is not None
    cli._unlock_run(fh)


def test_resume_says_when_the_case_file_was_edited_since_the_run_started(tmp_path, capsys, monkeypatch):
    # the resumed run is the checkpoint's case; an edit of the file had passed in silence
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(tmp_path), "--checkpoint-every", "20"]) == 130
    capsys.readouterr()
    case.write_text(case.read_text().replace("speed = 9.6", "speed = 9.5"))
    assert cli.main(["run", "--resume", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert f"note: {case.resolve()} has changed since this run started; --resume finishes the run as it started" in err
    assert Result.load(tmp_path / "r.nc").case["speed"] == 9.6  # as it started


def test_resume_of_an_unedited_case_says_nothing_of_it(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(tmp_path), "--checkpoint-every", "20"]) == 130
    capsys.readouterr()
    assert cli.main(["run", "--resume", "--out", str(tmp_path)]) == 0
    assert "has changed" not in capsys.readouterr().err


def test_an_interrupted_json_run_says_where_it_stands_on_stdout(tmp_path, capsys, monkeypatch):
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(tmp_path), "--checkpoint-every", "20",
                                                "--json"]) == 130
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert s == {"status": "interrupted", "checkpoint": str(tmp_path / "r.checkpoint.nc"),
                 "checkpoint_at": "step 40 of 60", "checkpoint_step": 40}


def test_ctrl_c_in_any_command_is_status_130_without_a_traceback(capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt  # as Ctrl-C while a command imports its modules

    monkeypatch.setattr(cli, "_info", interrupted)
    assert cli.main(["info"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"


def test_the_command_line_process_ends_by_sigint_after_its_ctrl_c(tmp_path):
    # a shell loop (`for c in *.toml; do aeroharvest flutter $c; done`) stops at one Ctrl-C only for a
    # child that SIGINT ended; its status, as the shell reports it, is still 130
    import signal
    import subprocess
    import sys

    code = ("import sys\nfrom aeroharvest import cli\n"
            "def interrupted(args):\n    raise KeyboardInterrupt\n"
            "cli._info = interrupted\nsys.argv = ['aeroharvest', 'info']\nsys.exit(cli.main())\n")
    p = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    assert p.returncode == -signal.SIGINT and p.stderr.strip() == "interrupted"
    p = subprocess.run(["bash", "-c", f"{sys.executable} -c \"$0\"; echo status $?", code], check=False, capture_output=True,
                       text=True, timeout=60)
    assert "status 130" in p.stdout


def test_a_decaying_run_from_a_mirror_symmetric_start_says_it_excites_only_anti_phase_modes(tmp_path, capsys):
    # d/b = 5 at 9.2 m/s is above the in-phase flutter (8.88 m/s at N = 10), but the start h = ±20 mm
    # excites only the anti-phase modes, which decay there: the run had said only "below flutter it
    # decays to rest"
    case = tmp_path / "db5.toml"
    case.write_text('[flow]\nspeed = 9.2\n[numerics]\npanels = 10\nsteps = 2500\nwake_chords = 40\n[layout]\n'
                    'kind = "vertical"\nn = 2\nspacing_b = 5\n[initial]\nh = [0.02, -0.02]\n[output]\nplot = false\n')
    assert cli.main(["run", str(case), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "the motion decays" in out and "note: the start is mirror-symmetric" in out
    rc, s = run([str(case), "--out", str(tmp_path / "j")], capsys)
    assert rc == 0 and not s["steady_state_detected"] and all(g < 0 for g in s["growth_rate_per_s"])
    case.write_text(case.read_text().replace("h = [0.02, -0.02]", "h = [0.02, -0.019]").replace("9.2", "8.0"))
    assert cli.main(["run", str(case), "--out", str(tmp_path / "b")]) == 0  # below every flutter: it decays
    out = capsys.readouterr().out
    assert "the motion decays" in out and "mirror-symmetric" not in out


def test_a_closed_stdout_ends_quietly_with_status_141(tmp_path):
    # `aeroharvest flutter | head -1` had ended in a BrokenPipeError traceback, and a run piped into
    # a reader that left stopped before writing its result (tqdm flushes stdout as it starts)
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # a shell's usual buffering
    case = write_case(tmp_path, "plot = false")
    for argv in (["flutter", "--panels", "4", "--n", "1"], ["run", str(case), "--out", str(tmp_path / "out")]):
        p = subprocess.Popen([sys.executable, "-m", "aeroharvest.cli", *argv], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, env=env)
        p.stdout.close()  # the reader is gone before the first line
        err = p.stderr.read().decode()
        assert p.wait(timeout=120) == 141, err
        assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err
    assert (tmp_path / "out" / "result.nc").is_file()  # the run did its work


def test_set_changes_keys_of_the_case_as_a_case_file_would(tmp_path, capsys):
    # a new user had to write a TOML file for every change of speed or load
    case = write_case(tmp_path, 'path = "r.nc"\nplot = false')
    rc, s = run([str(case), "--out", str(tmp_path / "a"), "--set", "flow.speed=9.0", "--set", "harvester.R=2e5",
                 "--set", "initial.h=[0.002]", "--steps", "30"], capsys)
    assert rc == 0 and s["steps_completed"] == 30
    got = Result.load(tmp_path / "a" / "r.nc").case
    assert got["speed"] == 9.0 and got["layout"]["harvesters"][0]["R"] == 2e5 and got["q0"][0][0] == 0.002
    for bad, said in ((["--set", "flow.speed=1e9"], "--set: flow.speed: must be a number in [0.001, 10000] (m/s)"),
                      (["--set", "flow.sped=3"], "--set: flow.sped: unknown key"),
                      (["--set", "speed"], "--set: speed: must be KEY=VALUE")):
        assert cli.main(["run", str(case), "--out", str(tmp_path / "b"), *bad]) == 2
        assert said in capsys.readouterr().err
    assert cli.main(["run", "--resume", "--out", str(tmp_path / "a"), "--set", "flow.speed=9.5"]) == 2
    assert "--set cannot change it" in capsys.readouterr().err
    # output.path stays relative to the case file, numerics.steps acts as --steps, an empty value
    # removes a key, and the result says what was set
    sub = tmp_path / "cases"
    sub.mkdir()
    shipped = sub / "c.toml"
    shipped.write_text(CASE.format(output='path = "r.nc"\nplot = false\nsnapshots = [60]'))
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        rc, s = run([str(shipped), "--set", "numerics.steps=20", "--set", "harvester.R=3e5"], capsys)
    finally:
        os.chdir(here)
    assert rc == 0 and s["result"] == str(sub / "r.nc") and s["steps_completed"] == 20
    assert json.loads(Result.load(sub / "r.nc").ds.attrs["case_overrides"]) == ["numerics.steps=20", "harvester.R=3e5"]
    rc, s = run([str(case), "--out", str(tmp_path / "c"), "--set", "layout.kind=vertical", "--set", "layout.n=2",
                 "--set", "layout.spacing_b=2", "--set", "initial.h=", "--steps", "10"], capsys)
    got = Result.load(tmp_path / "c" / "r.nc").case
    assert rc == 0 and len(got["layout"]["positions"]) == 2 and got["q0"] == [[0.0, 0.0, 0.0]] * 2


def test_plot_of_an_odd_result_is_a_message_not_a_traceback(tmp_path, capsys, monkeypatch):
    """Review, 2026-12-24: --animate on a result without snapshots, an --out that cannot be made and a
    full disk each ended in a traceback (exit 1)."""
    import aeroharvest as ah
    from aeroharvest import plotting

    res = ah.simulate(ah.single(ah.Harvester.erturk2010()), 9.6, 40, panels=8, q0=[[0.002, 0, 0]])
    path = res.save(tmp_path / "r.nc")
    assert cli.main(["plot", str(path), "--out", "/proc/no/such/dir"]) == 2
    assert "--out: cannot make the directory /proc/no/such/dir" in capsys.readouterr().err
    assert cli.main(["plot", str(path), "--harvester", "1"]) == 2
    assert "--harvester must be in [0, 0] (the result has 1 harvester), got 1" in capsys.readouterr().err
    assert cli.main(["plot", str(path), "--animate", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr()
    assert "no wake animation: the result holds no wake snapshot" in out.err
    assert f"wrote {tmp_path / 'a' / 'r_summary.png'}" in out.out

    real, calls = plotting.save, []

    def full_disk(fig, p, *a, **k):
        calls.append(p)
        if len(calls) > 1:
            raise OSError(28, "No space left on device")
        return real(fig, p, *a, **k)

    monkeypatch.setattr(plotting, "save", full_disk)
    assert cli.main(["plot", str(path), "--out", str(tmp_path / "b")]) == 4
    out = capsys.readouterr()
    assert f"wrote {tmp_path / 'b' / 'r_summary.png'}" in out.out  # what was written before the failure
    assert "could not write a figure into" in out.err and "No space left on device" in out.err


def test_run_lines_for_a_short_run_a_plate_at_rest_and_a_tiny_power(tmp_path, capsys):
    from types import SimpleNamespace

    assert cli.main(["run", "--out", str(tmp_path), "--set", "numerics.panels=8", "--steps", "3", "--no-plot"]) == 0
    assert "no mean power: the run has 4 samples (a mean power needs 9 or more)" in capsys.readouterr().out
    assert cli.main(["run", "--out", str(tmp_path / "j"), "--set", "numerics.panels=8", "--steps", "3", "--no-plot",
                     "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mean_power_W"] is None and summary["mean_power_note"].startswith("no mean power")
    # under one voltage cycle: a plain mean, said in the JSON as in the text (it had been null)
    assert cli.main(["run", "--out", str(tmp_path / "p"), "--set", "numerics.panels=6", "--steps", "60", "--no-plot",
                     "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mean_power_cycles"] == [0, 0] and "less than one voltage cycle" in summary["mean_power_note"]
    # a short circuit's yield is not "0.000 mW"; the README's digits stay
    assert cli._milliwatts(4.63e-9) == "4.63e-06 mW" and cli._milliwatts(0.063023) == "63.023 mW"
    assert cli._milliwatts(0.0) == "0.000 mW"
    # the middle plate of a mirror-symmetric start: at rest, not "still growing: run longer"
    t = np.linspace(0.0, 1.0, 200)
    h = 0.01 * np.sin(30 * t)[:, None] * np.array([1.0, 1e-12, -1.0])
    ds = xr.Dataset({"h": (("time", "harvester"), h)}, coords={"time": t})
    grows = SimpleNamespace(sigma=0.585, stderr=0.01)
    note = cli._at_rest_note(ds, 1, grows)
    assert "at rest to round-off" in note and "0.585 1/s" in note
    assert "mirror-symmetric" not in note  # this Dataset says nothing of its start
    assert cli._at_rest_note(ds, 0, grows) == "" and "still grows" in cli._trend(ds, 0, grows)


def test_a_resume_to_the_checkpoint_step_says_the_run_now_ends_there(tmp_path, capsys, monkeypatch):
    """Review, 2026-12-24: `--resume --steps K` at the checkpoint's step said "its result is written
    again" (none had been) and moved the run's end without a word."""
    case = write_case(tmp_path, "plot = false")
    assert interrupted_in_step_45(monkeypatch, [str(case), "--out", str(tmp_path), "--checkpoint-every", "20"]) == 130
    capsys.readouterr()
    with xr.open_dataset(tmp_path / "result.checkpoint.nc", engine="h5netcdf") as ck:
        step, target = int(ck.attrs["step"]), json.loads(ck.attrs["case"])["steps"]
    assert target == 60 and 0 < step < 60
    assert cli.main(["run", "--resume", "--out", str(tmp_path), "--steps", str(step)]) == 0
    out = capsys.readouterr().out
    assert "written again" not in out
    assert f"the run now ends at step {step}; `--resume --steps 60` goes on to its first end" in out
    assert Result.load(tmp_path / "result.nc").ds.attrs["steps_completed"] == step


@pytest.mark.parametrize("signum, status", [(15, 143), (1, 129)])
def test_reproduce_and_sweep_return_the_signals_exit_status(tmp_path, capsys, monkeypatch, signum, status):
    # A SIGTERM (SIGHUP) that stopped the reproduction's or a sweep's runs is the command's exit status
    # 128 + signal (a review's mutants that returned 1 or 130 had passed); a full disk is 4.

    from aeroharvest import reproduce, sweep
    from aeroharvest.sweep import StoreWriteError, SweepTerminated

    def terminated(*args, **kwargs):
        raise SweepTerminated(signum)

    monkeypatch.setattr(reproduce, "table3", terminated)
    assert cli.main(["reproduce", "table3", "--out", str(tmp_path / "r")]) == status
    assert "terminated (SIG" in capsys.readouterr().err
    sweep_file = Path(__file__).resolve().parents[1] / "cases" / "demo-sweep.toml"
    monkeypatch.setattr(sweep, "run_sweep", terminated)
    assert cli.main(["sweep", str(sweep_file), "--store", str(tmp_path / "s"), "--no-progress"]) == status
    assert "the finished points are in the store" in capsys.readouterr().err

    def full(*args, **kwargs):
        raise StoreWriteError("no space left on device")

    monkeypatch.setattr(sweep, "run_sweep", full)
    assert cli.main(["sweep", str(sweep_file), "--store", str(tmp_path / "s"), "--no-progress"]) == 4
    assert "the points written before are kept" in capsys.readouterr().err

    def disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(reproduce, "table3", disk)
    assert cli.main(["reproduce", "table3", "--out", str(tmp_path / "r")]) == 4


def test_run_line_says_over_how_many_whole_voltage_cycles_the_mean_runs(tmp_path, capsys):
    """The mean is over the whole voltage cycles inside the window, not the window's samples: the line
    says how many, as the JSON's mean_power_cycles does (it had named the window alone)."""
    case = tmp_path / "case.toml"
    case.write_text(CASE.replace("panels = 10", "panels = 6").replace("steps = 60", "steps = 600").format(output=""))
    rc, s = run([str(case), "--out", str(tmp_path / "j"), "--no-plot"], capsys)
    (c,) = s["mean_power_cycles"]
    assert rc == 0 and c >= 2
    assert cli.main(["run", str(case), "--out", str(tmp_path / "t"), "--no-plot"]) == 0
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("harvester 0: ")]
    t0, t1 = s["mean_power_window_s"]
    assert f" over {c} whole voltage cycles in {t0:.2f}-{t1:.2f} s (" in line


def test_run_set_errors_are_clean_and_full_wake_does_not_lose_to_a_set_wake_length(tmp_path, capsys):
    """A fresh user's review, 2026-12-25: --set numerics.steps='100' was a TypeError traceback, and
    --full-wake with --set numerics.wake_chords=40 ran with 40 chords (the header then advised --full-wake)."""
    for value in ("'100'", "abc", "[10]", "0"):
        assert cli.main(["run", "--steps", "3", "--set", f"numerics.steps={value}", "--no-plot",
                         "--out", str(tmp_path)]) == 2
        assert "error: --set: numerics.steps: must be an integer in [1, 1e+07], got" in capsys.readouterr().err
    assert cli.main(["run", "--steps", "3", "--full-wake", "--set", "numerics.wake_chords=40", "--no-plot",
                     "--out", str(tmp_path)]) == 2
    assert "--full-wake keeps the whole wake, and --set numerics.wake_chords=40" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # refused before any run
    for agrees in ("none", ""):  # the whole wake too: no conflict
        assert cli.main(["run", "--steps", "3", "--full-wake", "--set", f"numerics.wake_chords={agrees}", "--no-plot",
                         "--out", str(tmp_path / "w")]) == 0
        assert Result.load(tmp_path / "w" / "result.nc").case["wake_chords"] is None
    # another layout kind on the built-in default: the keys it keeps are said, with what works
    assert cli.main(["run", "--steps", "3", "--set", "layout.kind=single", "--no-plot", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "layout.spacing_b: is not used by kind = 'single'" in err and "built-in default case's" in err
    assert "remove it with an empty value (--set layout.spacing_b=)" in err
    works = err.split("e.g. ")[1].split(", or a case file")[0].split()
    assert works[::2] == ["--set"] * 4
    assert cli.main(["run", "--steps", "3", *works, "--no-plot", "--out", str(tmp_path)]) == 0
    assert Result.load(tmp_path / "result.nc").ds.sizes["harvester"] == 1
    # a case file's own keys: the note names the key the error names, and gives no built-in example
    case = tmp_path / "vm.toml"
    case.write_text('[layout]\nkind = "vertical"\nn = 2\nspacing = 0.05\n[initial]\ntheta = [0, 0.01]\n')
    assert cli.main(["run", str(case), "--set", "layout.kind=tandem", "--no-plot", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "remove it with an empty value (--set layout.spacing=)" in err and "e.g." not in err
    assert cli.main(["run", str(case), "--set", "layout.n=1", "--no-plot", "--out", str(tmp_path)]) == 2
    assert "give initial.theta one value per harvester, or one number for all" in capsys.readouterr().err


def test_python_dash_m_aeroharvest_is_the_command():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "aeroharvest", "run", "--help"], capture_output=True, text=True,
                       check=False)
    assert p.returncode == 0 and "usage: aeroharvest run" in p.stdout


def test_run_refuses_to_replace_a_file_that_is_not_a_result(tmp_path, capsys):
    """A fresh user's review, 2026-12-25: a text file named result.nc in --out was replaced without a
    word. A rerun still replaces its own earlier result."""
    mine = tmp_path / "result.nc"
    mine.write_text("my precious data")
    assert cli.main(["run", "--steps", "3", "--no-plot", "--out", str(tmp_path)]) == 2
    assert f"error: {mine} exists and is not an aeroharvest result" in capsys.readouterr().err
    assert mine.read_text() == "my precious data" and sorted(p.name for p in tmp_path.iterdir()) == ["result.nc"]
    mine.unlink()
    mine.mkdir()
    assert cli.main(["run", "--steps", "3", "--no-plot", "--out", str(tmp_path)]) == 2
    assert "exists and is a directory" in capsys.readouterr().err
    mine.rmdir()
    for steps in ("3", "4"):  # a first run, then a rerun over its result
        assert cli.main(["run", "--steps", steps, "--no-plot", "--out", str(tmp_path)]) == 0
    assert Result.load(mine).ds.sizes["time"] == 5
