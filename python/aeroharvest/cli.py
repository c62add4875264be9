"""aeroharvest: flutter onset and harvested power of arrays of piezoelectric flutter harvesters
(2D unsteady vortex lattice with free wakes). Run the paper's default case with `aeroharvest run`."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

from . import __version__, _core
from .flutter import DEFAULT_SPEED_RANGE
from .flutter import DEFAULT_WAKE_CHORDS as FLUTTER_WAKE_CHORDS


def _info(args: argparse.Namespace) -> int:
    info = {"version": __version__, "core": _core.__file__, "threads": _core.thread_count(),
            "simd": _core.simd_level()}
    if args.json:
        print(json.dumps(info))
    else:
        for k, v in info.items():
            print(f"{k}: {v}")
    return 0


#: The paper's default case (MODEL.md, cases/paper-default.toml): two vertical harvesters at d/b = 1,
#: 8.7 m/s, N = 30, started anti-phase at h = ±20 mm (harvester 0, the lower one, pushed down, so the
#: plates first move apart), 13,700 steps as in the paper's Table 4.
PAPER_DEFAULT = {
    "name": "paper-default",
    "flow": {"speed": 8.7, "rho": 1.225},
    "numerics": {"panels": 30, "steps": 13700},
    "layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0},
    "initial": {"h": [0.02, -0.02]},
    "output": {"snapshots": [470, 3390, 13700]},
}
#: Far-wake cutoff of the default run (chords). It changes the mean power of the last 8 s by +0.027 % over
#: whole voltage cycles (+0.012 % as a plain mean; REPRODUCTION.md) and makes the 13,700-step run take
#: about half a minute instead of two; --full-wake keeps the whole wake of MODEL.md.
DEFAULT_WAKE_CHORDS = 40.0


def _checkpoint_step_number(ck) -> int | None:
    """The step the checkpoint ``ck`` holds, or None (none, or unreadable)."""
    from .checkpoint import CheckpointError, load_checkpoint

    try:
        return int(load_checkpoint(ck).step) if Path(ck).is_file() else None
    except (CheckpointError, OSError):
        return None


def _checkpoint_finished(ck) -> bool:
    """Whether the checkpoint ``ck`` holds the last step of its case (a run kept by --keep-checkpoint)."""
    from .checkpoint import CheckpointError, load_checkpoint

    try:
        st = load_checkpoint(ck)
        return st.step == st.case["steps"]
    except (CheckpointError, OSError, KeyError):
        return False


def _checkpoint_step(ck) -> str:
    """Where the checkpoint ``ck`` stands, e.g. "step 4000 of 13700", for messages."""
    from .checkpoint import CheckpointError, load_checkpoint

    try:
        st = load_checkpoint(ck)
        return f"step {st.step} of {st.case['steps']}"
    except (CheckpointError, OSError, KeyError):
        return "its last checkpoint"


@contextlib.contextmanager
def _warnings_as_notes():
    """Warnings raised inside print as ``note:`` lines on stderr as they come (a run's start warnings
    before its progress bar), the CLI's style, not as Python's warning line with its source."""
    import warnings

    from tqdm import tqdm

    def note(message, category, filename, lineno, file=None, line=None):
        tqdm.write(f"note: {message}", file=sys.stderr)  # above a running progress bar, not across it

    with warnings.catch_warnings():  # restores showwarning too
        warnings.simplefilter("always", UserWarning)
        warnings.showwarning = note
        yield


def _is_sweep_index(path) -> bool:
    """Whether ``path`` is a sweep's index (its attributes, read after its checksum), under any name."""
    from .sweep import _sweep_index_kind

    return _sweep_index_kind(Path(path)) == "index"


def _is_result(path) -> bool:
    """Whether ``path`` is an aeroharvest result file (its format attribute; no data is read)."""
    from .results import FORMAT_MARK

    try:
        import h5py

        with h5py.File(path, "r") as f:
            mark = f.attrs.get("format")
        return (mark.decode() if isinstance(mark, bytes) else str(mark)) == FORMAT_MARK
    except Exception:  # not HDF5, unreadable: not a result of ours  # noqa: BLE001
        return False


def _run(args: argparse.Namespace) -> int:
    """`aeroharvest run`; the output's lock (if taken) is released on return."""
    held: list = []
    try:
        return _run_command(args, held)
    finally:
        for fh in held:
            _unlock_run(fh)


def _run_command(args: argparse.Namespace, held: list) -> int:
    from pathlib import Path

    from .case import Case, CaseError, load_case
    from .checkpoint import SUFFIX, checkpoint_for, result_for
    from .integrity import remove_stale_temporaries
    from .simulate import RunTerminated, SimulationError, resume, simulate

    ck_args = {"checkpoint_every": args.checkpoint_every, "checkpoint_seconds": args.checkpoint_seconds}
    plot = not args.no_plot
    finished_as_is = False  # a --resume with no step left to run
    if args.steps is not None and not 1 <= args.steps <= 10_000_000:
        print(f"error: --steps must be an integer in [1, 10000000], got {args.steps}", file=sys.stderr)
        return 2
    if not 1 <= args.checkpoint_every <= 10_000_000:
        print(f"error: --checkpoint-every must be an integer in [1, 10000000] (steps), got {args.checkpoint_every}",
              file=sys.stderr)
        return 2
    if not (math.isfinite(args.checkpoint_seconds) and args.checkpoint_seconds > 0):
        print(f"error: --checkpoint-seconds must be a finite number > 0 (s), got {args.checkpoint_seconds}",
              file=sys.stderr)
        return 2
    if args.restart and args.resume:
        print("error: --restart starts the case afresh; --resume continues its checkpoint: give one", file=sys.stderr)
        return 2
    if args.resume:
        named = args.case is not None and args.case.endswith(SUFFIX)  # one checkpoint among several, by name
        if args.case and not named:
            what = (f"{args.case} is a result (a finished run has no checkpoint)"
                    if args.case.endswith(".nc") and Path(args.case).is_file() and _is_result(Path(args.case))
                    else "do not give a case file")
            print(f"error: --resume continues the checkpoint in --out (or the *{SUFFIX} file given); {what}",
                  file=sys.stderr)
            return 2
        given = [flag for flag, on in (("--full-wake", args.full_wake), ("--set", bool(args.set))) if on]
        if given:
            print(f"error: --resume finishes the run as its checkpoint's case describes it; {' and '.join(given)} "
                  f"cannot change it (start a new run instead)", file=sys.stderr)
            return 2
        if named and not Path(args.case).is_file():
            print(f"error: --resume: no checkpoint {args.case}", file=sys.stderr)
            return 2
        out = Path(args.case).parent if named else Path(args.out or ".")
        found = [Path(args.case)] if named else sorted(out.glob("*" + SUFFIX))
        if len(found) != 1:
            what = f"no checkpoint (*{SUFFIX})" if not found else \
                f"{len(found)} checkpoints ({', '.join(f.name for f in found)}); name one (`aeroharvest run " \
                f"--resume {found[0]}`)"
            done = sorted(f.name for f in out.glob("*.nc") if not f.name.endswith(SUFFIX) and _is_result(f)) \
                if not found else []
            # a finished run deletes its checkpoint once its result is written, unless --keep-checkpoint
            after = f"; {', '.join(done)} {'is a finished result' if len(done) == 1 else 'are finished results'} " \
                f"(to extend a run later, run it with --keep-checkpoint)" if done else ""
            print(f"error: --resume: {what} in {out}{after}", file=sys.stderr)
            return 2
        ck = found[0]
        path = result_for(ck)
        from .checkpoint import CheckpointError, load_checkpoint

        try:
            st = load_checkpoint(ck)
        except (CheckpointError, OSError):
            pass  # resume() below reports what is wrong with it
        else:
            if args.steps is not None and args.steps < st.step:
                print(f"error: --steps must be at least the checkpoint's step {st.step} (it can extend the run or "
                      f"finish it earlier, not undo steps), got {args.steps}", file=sys.stderr)
                return 2
            finished_as_is = st.step == (st.case["steps"] if args.steps is None else args.steps)
            if not args.json:
                to = "" if args.steps in (None, st.case["steps"]) else f", run to step {args.steps} instead"
                done = ""
                if finished_as_is and st.step == st.case["steps"]:
                    done = " (nothing to run: its result is written again; --steps N extends it)"
                elif finished_as_is:  # the run up to here as a result; the checkpoint now ends there too
                    done = (f" (nothing to run: the result up to here is written, and the run now ends at step "
                            f"{st.step}; `--resume --steps {st.case['steps']}` goes on to its first end)")
                print(f"resuming {ck}: step {st.step} of {st.case['steps']}{to}{done}")
            _say_if_case_file_changed(st.case.get("attrs", {}))  # stderr, so also with --json
    else:
        overrides: dict = {}
        try:
            if args.case:
                case = load_case(args.case)
            else:
                d = json.loads(json.dumps(PAPER_DEFAULT))
                if not args.full_wake:
                    d["numerics"]["wake_chords"] = DEFAULT_WAKE_CHORDS
                case = Case.from_dict(d, source="<paper default case>")
            overrides = _set_overrides(args.set)
            if args.full_wake and overrides.get("numerics.wake_chords", "none") not in (None, "none"):
                print(f"error: --full-wake keeps the whole wake, and --set numerics.wake_chords="
                      f"{overrides['numerics.wake_chords']!r} merges it beyond that many chords: give one",
                      file=sys.stderr)
                return 2
            if args.full_wake:
                case = case.with_overrides({"numerics.wake_chords": None})
            set_steps = overrides.pop("numerics.steps", None)
            if overrides:  # errors say --set; output.path stays relative to the case file
                case = dataclasses.replace(case.with_overrides(overrides, source="--set"), source=case.source)
            if set_steps is not None:  # as --steps: the case's snapshots past it dropped (checked by the schema)
                case = dataclasses.replace(case.with_steps(set_steps, source="--set"), source=case.source)
            if args.steps is not None:
                case = case.with_steps(args.steps)
            layout, speed, steps = case.simulate_args()
            kwargs = case.simulate_kwargs()
        except CaseError as e:
            print(f"error: {e}", file=sys.stderr)
            if e.source == "--set" and (e.key or "").startswith(("layout.", "initial.")) \
                    and any(k in ("layout.kind", "layout.n") for k in overrides) \
                    and ("is not used by kind" in str(e) or "values but the layout has" in str(e)):
                base = (f"{args.case}'s" if args.case else "the built-in default case's (two vertical harvesters, "
                        "spacing_b = 1, initial.h = [0.02, -0.02])")
                fix = (f"remove it with an empty value (--set {e.key}=)" if "is not used by kind" in str(e)
                       else f"give {e.key} one value per harvester, or one number for all")
                example = "" if args.case else ("; e.g. --set layout.spacing_b= --set layout.kind=single --set "
                                                "layout.n=1 --set initial.h=0.01, or a case file (cases/single.toml)")
                print(f"note: --set changes only the keys it names, and {base} other layout and initial keys "
                      f"stay: {fix}{example}",
                      file=sys.stderr)
            return 2
        # output.path names the result (relative to the case file); --out DIR puts it in DIR instead.
        path = case.output_path() if args.out is None else Path(args.out) / case.output_path().name
        if path.suffix != ".nc":
            print(f"error: output.path = {str(path)!r} must name a .nc file", file=sys.stderr)
            return 2
        if os.path.lexists(path) and not (path.is_file() and _is_result(path)):
            # a rerun replaces its own earlier result; anything else there is somebody's file
            what = "a directory" if path.is_dir() else "not an aeroharvest result"
            print(f"error: {path} exists and is {what}, which the run's result would replace: move it, or name "
                  "another result (--out DIR, or the case's output.path)", file=sys.stderr)
            return 2
        case_plot = bool(case.data["output"]["plot"])
        plot = plot and case_plot
        ck = checkpoint_for(path)
        if not args.json:
            cut = kwargs.get("wake_chords")
            name = case.data.get("name")
            label = name if name and name != "case" else (args.case or "paper default")  # "case": the unnamed default
            print(f"case {label}: {layout.n} harvester(s), U = {speed} m/s, "
                  f"N = {kwargs.get('panels', 30)}, {steps} steps"
                  + (f", far wake merged beyond {cut:g} chords (--full-wake to keep it all)" if cut else ", full wake"))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"error: --out: cannot make the directory {path.parent}: {e.strerror or e}", file=sys.stderr)
        return 2
    if not os.access(path.parent, os.W_OK):
        print(f"error: --out: the directory {path.parent} is not writable (the result and its checkpoint go there)",
              file=sys.stderr)
        return 2
    lock = _lock_run(path)
    if lock is not None:
        held.append(lock)
    else:
        print(f"error: another aeroharvest run is writing {path} (it holds {_lock_path(path)}); wait for it, "
              f"or give another --out", file=sys.stderr)
        return 2
    for f in (path, ck, path.with_suffix(".png")):
        remove_stale_temporaries(f)
    if not args.resume and ck.is_file():
        kind, how = ("a finished run's last state", ("extend it with `aeroharvest run --resume --steps N --out "
                                                     f"{ck.parent}`")) if _checkpoint_finished(ck) else \
            ("an unfinished run", f"continue it with `aeroharvest run --resume --out {ck.parent}`")
        if not args.restart:
            print(f"error: {ck} holds {kind} ({_checkpoint_step(ck)}): {how}, or give --restart to replace it",
                  file=sys.stderr)
            return 2
        if not args.json:
            print(f"note: {ck} held {kind} ({_checkpoint_step(ck)}); --restart replaces it", file=sys.stderr)
        ck.unlink()  # asked for: an interrupt before this run's first checkpoint must not point back to it
    status, replays = 0, False
    try:
        if args.resume:
            from .checkpoint import CheckpointError

            try:
                with _warnings_as_notes():  # another version's checkpoint
                    res = resume(ck, steps=args.steps, progress=not args.json, **ck_args)
            except CheckpointError as e:
                print(f"error: cannot resume: {e}", file=sys.stderr)
                return 2
        else:
            # The summary figure shows the final wake, so always keep that snapshot.
            kwargs["snapshots"] = sorted(set(kwargs.get("snapshots", ())) | {steps})
            # What the CLI decided is kept in the run, so that --resume finishes it the same way.
            attrs = {"case_file": str(Path(args.case).resolve()) if args.case else "<paper default case>",
                     "output_plot": int(case_plot)}  # the case's choice; --no-plot holds for one command
            if args.case:  # so that --resume can tell an edited case file
                with contextlib.suppress(OSError):
                    attrs["case_file_sha256"] = _file_sha256(Path(args.case))
            if args.set:  # the result says the case file was not run as it stands
                attrs["case_overrides"] = json.dumps(args.set)
            name = case.data.get("name", "case")
            if name != "case" and name.isprintable():  # "case": the unnamed default; a NUL cannot be stored
                attrs["title"] = f"aeroharvest simulation: {name}"
            with _warnings_as_notes():  # a start at rest, a coarse Δt, a speed beyond Mach 0.3
                res = simulate(layout, speed, steps, progress=not args.json, checkpoint=ck, attrs=attrs, **ck_args,
                               **kwargs)
    except SimulationError as e:
        res, status, replays = e.result, 3, e.physical
        print(f"run stopped: {e}", file=sys.stderr)
        if not replays and ck.is_file():  # the machinery failed (memory, the core), not the flow: retry
            print(f"{ck} holds the run up to {_checkpoint_step(ck)}; retry it with "
                  f"`aeroharvest run --resume --out {ck.parent}`", file=sys.stderr)
    except (KeyboardInterrupt, RunTerminated) as e:
        what = "interrupted" if isinstance(e, KeyboardInterrupt) else f"terminated ({_signal_name(e.signal)})"
        with contextlib.suppress(OSError):  # a closed terminal (SIGHUP) cannot take the message
            if args.json:  # a script reading stdout learns where the run stands
                print(json.dumps({"status": what, "checkpoint": str(ck) if ck.is_file() else None,
                                  "checkpoint_at": _checkpoint_step(ck) if ck.is_file() else None,
                                  "checkpoint_step": _checkpoint_step_number(ck)}))
            if ck.is_file():
                print(f"\n{what}: {ck} holds the run up to {_checkpoint_step(ck)}; continue it with "
                      f"`aeroharvest run --resume --out {ck.parent}`", file=sys.stderr)
            else:
                print(f"\n{what} before the first checkpoint", file=sys.stderr)
        return 130 if isinstance(e, KeyboardInterrupt) else int(e.code)
    except ValueError as e:  # an argument the case could not check (the checkpoint's directory)
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        path = res.save(path)
    except OSError as e:  # a full disk: the checkpoint (if any) still holds the run
        kept = f"; {ck} holds the run up to {_checkpoint_step(ck)} (`aeroharvest run --resume --out {ck.parent}`)" \
            if ck.is_file() else ""
        print(f"error: could not write {path}: {e}{kept}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:  # the result's write is atomic: the file is whole or absent
        kept = f"; {ck} holds the run up to {_checkpoint_step(ck)}" if ck.is_file() else ""
        print(f"\ninterrupted while writing {path}{kept}", file=sys.stderr)
        return 130
    # Only once the result is safely on disk. A run the flow stopped (a bound, touching plates ...)
    # would replay the same stop from its checkpoint; one the machinery stopped may be retried.
    # --keep-checkpoint keeps it whatever happened, and a resume with nothing to run (a kept finished
    # run's result written again) leaves it as it found it.
    if ((res.completed and not finished_as_is) or (status == 3 and replays)) and not args.keep_checkpoint:
        ck.unlink(missing_ok=True)
    if args.resume:  # output.plot of the case file the run started from (recorded by this command)
        plot = plot and bool(res.ds.attrs.get("output_plot", 1))
    from .analysis import (
        _window_text,
        mean_power,
        mirror_symmetric_start,
        plunge_growth_rates,
    )

    t = res.ds["time"].values
    import warnings

    with warnings.catch_warnings():  # a window of less than one voltage cycle is said in the lines below
        warnings.simplefilter("ignore", UserWarning)
        mp = mean_power(res.ds) if len(t) > 8 else None
    no_power = None if mp is not None else \
        f"no mean power: the run has {len(t)} samples (a mean power needs 9 or more)"
    if mp is not None and mp.partial is not None and np.any(mp.partial):  # as the text lines say it
        plain = ", ".join(str(i) for i in np.flatnonzero(mp.partial))
        no_power = (f"harvester(s) {plain}: less than one voltage cycle in the window, so a plain mean of its "
                    "samples (biased by the partial cycle); run longer")
    rates = None if mp is None else plunge_growth_rates(res.ds, mp.window)
    summary = {
        "status": res.ds.attrs["status"],
        "steps_completed": int(res.ds.attrs["steps_completed"]),
        "time_s": float(t[-1]),
        "mean_power_W": None if mp is None else [float(x) for x in mp.per_harvester],
        "mean_power_total_W": None if mp is None else float(mp.total),
        "mean_power_window_s": None if mp is None else list(map(float, mp.window)),
        "steady_state_detected": None if mp is None else bool(mp.detected),
        "mean_power_cycles": None if mp is None or mp.cycles is None else [int(c) for c in mp.cycles],
        "mean_power_note": no_power,  # why there is none, or why it is a plain mean (else null)
        # about 0 on a limit cycle, < 0 a transient dying out (below flutter), > 0 one still growing
        "growth_rate_per_s": None if rates is None else [None if g is None else float(g.sigma) for g in rates],
        "result": str(path),
        "figure": None,
        "checkpoint": str(ck) if ck.is_file() else None,  # kept by --keep-checkpoint (or a stop to retry)
        "checkpoint_step": _checkpoint_step_number(ck),
    }
    if args.json:
        png, failed = _draw_summary(res, path, plot)  # the figure's path is part of the summary
        summary["figure"] = None if png is None else str(png)
        print(json.dumps(summary))
    else:
        print(f"wrote {path}")
        if mp is not None:
            how = "steady limit cycle" if mp.detected else "no steady state detected; last quarter"
            if not res.completed:  # the run stopped itself: what it had is a transient, not a yield
                how = f"the run stopped after step {int(res.ds.attrs['steps_completed'])}: a transient, not a steady yield"
            decayed = False
            for i, p in enumerate(mp.per_harvester):
                unsettled = not mp.detected and res.completed
                rest = _at_rest_note(res.ds, i, rates[i])
                trend = rest or (_trend(res.ds, i, rates[i]) if unsettled else "")
                decayed = decayed or (unsettled and not rest and _decays(rates[i]))
                if mp.partial is not None and mp.partial[i]:
                    trend += "; less than one voltage cycle in the window: a plain mean of its samples"
                # the mean runs over the whole voltage cycles inside the window: say how many
                c = 0 if mp.cycles is None else int(mp.cycles[i])
                span = (f"{c} whole voltage cycle{'s' if c != 1 else ''} in " if c > 0 else "") + \
                    _window_text(mp.window, '-')
                print(f"harvester {i}: mean power {_milliwatts(p)} over {span} ({how}){trend}")
            if len(mp.per_harvester) > 1:
                print(f"array: mean power {_milliwatts(mp.total)} in all")
            if decayed and mirror_symmetric_start(res.ds):
                n = len(mp.per_harvester)
                hint = "initial.h = [0.02, -0.01]" if n == 2 else \
                    "an initial.h of one harvester that is not its mirror image's negative"
                print("note: the start is mirror-symmetric (each harvester starts as its mirror image's negative), "
                      "which excites only the anti-phase modes: if an in-phase mode flutters at this speed (the "
                      "first to at wider spacings; `aeroharvest flutter` says which), it grows from round-off "
                      f"only; break the symmetry to excite it, e.g. {hint}")
        if no_power is not None:
            print(no_power)
        png, failed = _draw_summary(res, path, plot)  # after the numbers: a figure that fails loses none
        if png is not None:
            print(f"wrote {png}")
        if res.completed and ck.is_file() and (args.keep_checkpoint or finished_as_is):
            print(f"kept {ck} ({_checkpoint_step(ck)}): `aeroharvest run --resume --steps N --out {ck.parent}` "
                  f"extends the run")
    return status if failed is None or status else failed  # a stop (3) says more than a figure's failure


def _draw_summary(res, path, plot: bool):
    """The run's summary figure beside its result: (its path or None, None or the exit status of a
    failure, which is said here)."""
    if not plot:
        return None, None
    from . import plotting

    png = path.with_suffix(".png")
    then = f"the result {path} is written (`aeroharvest plot {path}` draws the figure)"
    try:
        return plotting.save(plotting.summary(res.ds), png, dpi=110), None
    except OSError as e:
        print(f"error: could not write {png}: {e.strerror or e}; {then}", file=sys.stderr)
        return None, 4
    except KeyboardInterrupt:
        print(f"\ninterrupted while drawing {png}; {then}", file=sys.stderr)
        return None, 130


def _set_overrides(items: list[str]) -> dict:
    """``--set KEY=VALUE`` pairs as case overrides: VALUE is read as a TOML value (9.2, 2e5, true,
    [0.02, -0.01], "auto"), or taken as text when it is none (auto); an empty VALUE removes the key
    (``--set layout.spacing_b=`` before ``--set layout.kind=single``)."""
    import tomllib

    from .case import CaseError

    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CaseError("--set", item, "must be KEY=VALUE, e.g. --set flow.speed=9.2 or --set harvester.R=2e5")
        if not text.strip():
            out[key] = None
            continue
        try:
            out[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text.strip()
    return out


def _milliwatts(p: float) -> str:
    """A power (W) in mW, to the digit the README quotes (63.023 mW), or to 3 significant figures
    where that would round a real yield to 0.000 (a short circuit's 4.63e-06 mW)."""
    mw = 1e3 * p
    return f"{mw:.3f} mW" if mw == 0.0 or abs(mw) >= 0.01 or not np.isfinite(mw) else f"{mw:.3g} mW"


def _at_rest_note(ds, i: int, g) -> str:
    """For the power line of a harvester that moves by round-off only beside moving ones (the middle
    plate of a mirror-symmetric start), whatever the window: it is at rest, not "still growing"."""
    from .analysis import REST_SWING, mirror_symmetric_start, resting

    h = np.asarray(ds["h"].values, dtype=float)
    if not np.any(h[:, i]) or not resting(h)[i]:
        return ""
    why = "; a mirror-symmetric start keeps it there" if mirror_symmetric_start(ds) else ""
    grows = "" if g is None else f" (round-off grows on it at {g.sigma:.3g} 1/s)"
    return f"; at rest to round-off (its plunge swings at most {REST_SWING:g} of the largest){why}{grows}"


def _decays(g) -> bool:
    """Whether a growth rate (or None: too few cycles) says the motion decays, beyond 3 standard errors."""
    return g is not None and g.sigma + 3.0 * g.stderr < 0.0


def _trend(ds, i: int, g) -> str:
    """What a run without a steady state did, for its power line: no motion, decay, growth; ``g`` is
    harvester i's plunge growth rate over the window (None: too few cycles to tell)."""
    if not np.any(ds["h"].values[:, i]):
        return ("; nothing moved: the harvesters start at rest in a uniform stream, which exerts no load; "
                "give an initial plunge (initial.h)")
    if g is None:
        return ""
    if _decays(g):
        # a decay is either the run being below flutter or, above it, a large start settling onto a smaller
        # limit cycle: only the cut-in speed tells which
        return (f"; the motion decays (plunge growth rate {g.sigma:.3g} 1/s), so this is a transient: below "
                f"flutter it decays to rest, above it onto a smaller limit cycle (run longer); "
                f"`aeroharvest flutter` gives the cut-in speed")
    if g.sigma - 3.0 * g.stderr > 0.0:
        return f"; the motion still grows (plunge growth rate {g.sigma:.3g} 1/s): run longer to reach the limit cycle"
    return ""


def _flutter_layout(args: argparse.Namespace):
    """The layout for ``aeroharvest flutter``: a case file, or --n vertical Erturk harvesters --spacing-b
    apart; by default the paper's default case's two at d/b = 1, as ``aeroharvest run`` (--n 1: one)."""
    from . import Harvester, single, vertical

    if args.case:
        from .flutter_case import load_flutter_case

        if args.n is not None or args.spacing_b is not None:
            raise ValueError("--n and --spacing-b describe the layout without a case file; the case file "
                             f"{args.case} has its own [layout]")
        return load_flutter_case(args.case, method=args.method, overrides=_set_overrides(args.set))
    if args.set:
        raise ValueError("--set changes keys of a case file: give one (e.g. cases/paper-default.toml); without "
                         "it, --n and --spacing-b set the layout")
    n = int(PAPER_DEFAULT["layout"]["n"]) if args.n is None else args.n
    spacing_b = float(PAPER_DEFAULT["layout"]["spacing_b"]) if args.spacing_b is None else args.spacing_b
    if n < 1:
        raise ValueError(f"--n must be an integer >= 1, got {n}")
    if not 0.0 < spacing_b < float("inf"):
        raise ValueError(f"--spacing-b must be a finite number >= 0.2 (semichords: plates at least 0.1 chord apart), "
                         f"got {spacing_b}")
    h = Harvester.erturk2010()
    if n == 1:
        if args.spacing_b is not None:
            raise ValueError("--spacing-b is the distance between harvesters; --n 1 has none")
        return single(h), {}
    try:
        return vertical(h, n, spacing_b * h.b), {}
    except ValueError as e:  # plates too close: in the flag's own unit
        why = f"{e}; 0.1 chord is 0.2 semichords" if "apart at rest" in str(e) else str(e)
        raise ValueError(f"--spacing-b {spacing_b:g} (semichords): {why}") from None


def _degrees_said(phase: float) -> int:
    """A phase (deg) rounded to a whole degree in (−180, 180]: −179.6 rounds to −180, said as +180,
    as the flutter result says ±180 exactly."""
    deg = round(phase) + 0
    return -deg if deg == -180 else deg


def _flutter(args: argparse.Namespace) -> int:
    from .flutter import UnsupportedLayoutError, flutter_speed

    try:
        with _warnings_as_notes():  # a case file's [flutter] options left out
            layout, opts = _flutter_layout(args)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if (args.method or opts.get("method")) == "theodorsen" and args.panels is not None:
        print("error: --panels is the lattice's (methods linear and time); method theodorsen has none", file=sys.stderr)
        return 2
    for k in ("panels", "wake_chords", "rho", "mode_phase"):
        if getattr(args, k) is not None:
            opts[k] = getattr(args, k)
    if args.speed_range is not None:
        opts["speed_range"] = tuple(args.speed_range)
    if args.method is not None:  # the command line wins over the case file's [flutter] method
        opts["method"] = args.method
    opts.setdefault("method", "linear")
    if opts["method"] == "time" and not args.json:
        opts.setdefault("progress", True)  # a minute or more of coupled runs
    try:
        with _warnings_as_notes():  # a fixed dt too coarse at the speed found: a note, not Python's warning line
            res = flutter_speed(layout, **opts)
    except UnsupportedLayoutError as e:  # the layout rules the method out: no option is to blame
        # in the command line's words: --method X, not Python's method='X' (also when the case's
        # [flutter] chose the method: the flag is what the user would type next)
        msg = re.sub(r"method='(\w+)'", r"--method \1", str(e))
        print(f"error: {msg}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as e:  # a bad option (from the command line or the case's [flutter])
        # the options the message names that came from flags, as the flags
        flags = [f"--{k.replace('_', '-')}" for k in ("method", "panels", "wake_chords", "rho", "mode_phase",
                                                       "speed_range")
                 if getattr(args, k) is not None and re.search(rf"\b{k}\b", str(e))]
        where = f" (from {', '.join(flags)})" if flags else ""
        if args.case and not flags:
            where = f" (an option of the command line or of [flutter] in {args.case})"
        print(f"error: {e}{where}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # the eigen-solver found no answer at these settings
        print(f"error: flutter_speed failed: {e}", file=sys.stderr)
        return 3
    # a tracked mode that jumped across the bracket: the eigen-solver found no neutral speed (exit 3)
    status = 3 if res.status == "no_neutral_speed" else 0
    if args.json:
        print(json.dumps(res.to_dict()))
        return status
    print(f"{res.method}: {res.message}")
    if status:
        return status
    if res.found:
        amp, phase = res.diagnostics.get("plunge_amplitude"), res.diagnostics.get("plunge_phase_deg")
        for i in range(layout.n):
            # the mode's shape across the array: the ratios per mm of a plate's own plunge hide that one
            # plate may move (and harvest) far less than another
            shape = (f"; mode: plunge amplitude {amp[i]:.3g} of the largest, phase {_degrees_said(phase[i]):+d} deg"
                     if layout.n > 1 and amp is not None and phase is not None else "")
            print(f"harvester {i}: pitch/plunge {res.pitch_plunge[i]:.6f} deg/mm, voltage/plunge "
                  f"{res.voltage_plunge[i]:.6f} V/mm, P/h^2 {res.power_plunge[i]:.6f} mW/mm^2{shape}")
        ch = res.diagnostics.get("wake_doubling_change")
        u_map = res.diagnostics.get("map_divergence_speed")
        if res.frequency == 0.0 and res.method == "linear":
            print("a steady state, whose starting vortex is infinitely far: no wake length changes it"
                  + (f" (the step map with its {res.diagnostics['wake_chords']:g}-chord wake crosses at {u_map:.6g} m/s, "
                     f"{100 * (u_map / res.speed - 1):+.3g} %)" if u_map else ""))
            if "note" in res.diagnostics:  # the search for flutter stopped short of the divergence
                print(res.diagnostics["note"])
        elif isinstance(ch, float) and math.isfinite(ch):
            print(f"wake {res.diagnostics['wake_chords']:g} chords; doubling it changes U_F by {100 * ch:+.2e} %")
        elif isinstance(ch, float):
            print(f"wake {res.diagnostics['wake_chords']:g} chords: {res.diagnostics.get('note', 'not converged')}")
    return 0


POSTFLUTTER = ("fig10", "fig11", "fig12", "fig13", "fig14", "sensitivity")


def _reproduce(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from . import postflutter, reproduce

    out = Path(args.out)
    if args.replot:  # redraw from the files of an earlier run: no simulation
        if args.quick or args.panels is not None:
            print("note: --replot redraws from the files as they are; --quick and --panels do not apply",
                  file=sys.stderr)
        if args.what not in ("fig10", "fig12"):
            print("error: --replot redraws fig10 or fig12 from their CSV and summary files", file=sys.stderr)
            return 2
        try:
            files = postflutter.replot(out, args.what)
        except (ValueError, OSError, KeyError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print("wrote " + ", ".join(str(f) for f in files))
        return 0
    todo = ("table3", "fig8", "postflutter") if args.what == "all" else (args.what,)
    if args.quick and args.what in ("table3", "fig8"):  # no simulation runs to shorten
        print(f"note: --quick shortens the post-flutter runs only; {args.what} runs in full", file=sys.stderr)
    if args.panels is not None and args.what not in ("fig8", "all"):
        print("error: --panels sets fig8's elements per plate; it does not apply to " + args.what, file=sys.stderr)
        return 2
    from .layout import MAX_PANELS

    panels = 30 if args.panels is None else args.panels
    if not 2 <= panels <= MAX_PANELS:  # before any work (and before --out is made)
        print(f"error: --panels must be an integer in [2, {MAX_PANELS}], got {panels}", file=sys.stderr)
        return 2
    if args.quick and (clash := _full_summaries(out, todo)):
        print(f"error: --out {out} holds the full runs' {', '.join(clash)}, which --quick's placeholders would "
              f"replace; give --quick another --out", file=sys.stderr)
        return 2
    if not _made_out(out):
        return 2
    t_all = time.perf_counter()
    kept = (f"the runs done are kept in {out}/runs/ (and the checkpoints of those in flight); the same "
            "command continues from them")
    what = todo[0]
    try:
        for what in todo:
            t0, started = time.perf_counter(), time.time()
            if what == "table3":
                reproduce.table3(out)
                print((out / "table3.md").read_text())
            elif what == "fig8":
                rows = reproduce.fig8(out, panels=panels)
                print(f"wrote {out}/fig8.csv and {out}/fig8.png ({len(rows)} spacings)")
            elif what == "postflutter":  # figs 10-14 and the sensitivity study, on one process pool
                s = postflutter.reproduce_all(out, quick=args.quick)
                print(f"wrote figs 10-14 and the sensitivity study into {out}/ (table: {out}/reproduction_table.md; "
                      f"{s['distinct_runs']} distinct runs)")
            else:
                fn = postflutter.sensitivity if what == "sensitivity" else getattr(postflutter, f"reproduce_{what}")
                s = fn(out, quick=args.quick)
                print(f"wrote {what} into {out}/ (summary in {out}/{what}_summary.json; {s['runs']} runs, "
                      f"{s['runs_from_cache']} of them from {out}/runs/)")
            print(f"{what}: {time.perf_counter() - t0:.1f} s")
    except KeyboardInterrupt:
        runs = what not in ("table3", "fig8")  # interrupted in the post-flutter figures' simulation runs
        done = {"table3": "meshes", "fig8": "spacings"}.get(what)
        part = reproduce.partial_csv(out / f"{what}.csv")  # after each row: this command's if newer than its start
        fresh = part.is_file() and part.stat().st_mtime >= started
        print(f"\ninterrupted: {kept}" if runs else f"\ninterrupted in {what}" + (
            f" (the {done} done are in {part}; the same command computes them again)" if fresh else ""),
            file=sys.stderr)
        return 130
    except SystemExit as e:  # SIGTERM / SIGHUP while the runs went on (or a worker's run's own)
        from .simulate import RunTerminated
        from .sweep import SweepTerminated

        if not isinstance(e, (SweepTerminated, RunTerminated)):
            raise
        print(f"terminated ({_signal_name(e.signal)}): {kept}", file=sys.stderr)
        return int(e.code)
    except OSError as e:  # a full disk, a file that cannot be written
        print(f"error: {e}", file=sys.stderr)
        return 4
    if args.what == "all":
        print(f"all: {time.perf_counter() - t_all:.1f} s")
    return 0


def _full_summaries(out, todo) -> list[str]:
    """The summaries in ``out`` of full post-flutter runs that ``todo`` with --quick would overwrite."""
    names = {"postflutter": ["fig10", "fig12", "fig11", "fig13", "fig14", "sensitivity"]}
    found = []
    for what in (n for w in todo for n in names.get(w, [w])):
        f = out / f"{what}_summary.json"
        try:
            if json.loads(f.read_text()).get("quick") is False:
                found.append(f.name)
        except (OSError, ValueError, AttributeError):  # absent or not a summary: nothing to keep
            pass
    return found


def _plot(args: argparse.Namespace) -> int:
    from . import plotting
    from .results import Result, ResultFileError

    given = Path(args.result)
    if given.is_dir() and (given / "index.nc").is_file():  # a sweep store: its index
        given = given / "index.nc"
    if given.is_file() and not _is_result(given) and (given.name == "index.nc" or _is_sweep_index(given)):
        return _plot_sweep_index(given, args)  # a sweep's: its figure again
    try:
        res = Result.load(args.result)
    except ResultFileError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path(args.result).parent
    if not _made_out(out):
        return 2
    if args.harvester is not None:
        k = res.ds.sizes["harvester"]
        if not 0 <= args.harvester < k:
            print(f"error: --harvester must be in [0, {k - 1}] (the result has {k} harvester{'s' * (k != 1)}), got "
                  f"{args.harvester}", file=sys.stderr)
            return 2
    written: list[Path] = []
    try:
        with _warnings_as_notes():
            written = plotting.plot_result(args.result, out=out, animate=args.animate, var=args.var,
                                           harvester=args.harvester, written=written)
    except OSError as e:  # a full disk, a read-only directory: what was written stays, and is listed
        for path in written:
            print(f"wrote {path}")
        print(f"error: could not write a figure into {out}: {e.strerror or e}", file=sys.stderr)
        return 4
    for path in written:
        print(f"wrote {path}")
    return 0


def _made_out(out: Path) -> bool:
    """`plot --out`'s directory made, or False after saying why (the argument is at fault: exit 2)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        return True
    except OSError as e:
        print(f"error: --out: cannot make the directory {out}: {e.strerror or e}", file=sys.stderr)
        return False


def _plot_sweep_index(index_path: Path, args: argparse.Namespace) -> int:
    """`aeroharvest plot STORE/index.nc`: the sweep's figure again (index.png beside it, or in --out)."""
    from . import plotting
    from .sweep import StoreError, SweepStore, load_result_checked

    try:
        index = SweepStore(index_path.parent).load_index() if index_path.name == "index.nc" else \
            load_result_checked(index_path, variables=("status",), marker="payload_sha256", checksum="required")
    except (StoreError, OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.animate or args.var != "theta" or args.harvester is not None:
        print("error: --animate, --var and --harvester draw a simulation result; a sweep's index has one figure",
              file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else index_path.parent
    png = out / f"{index_path.stem}.png"  # index.png beside index.nc; a copy's beside it
    if not _made_out(out):
        return 2
    try:
        png = plotting.save(plotting.sweep_figure(index), png, dpi=110)
    except ValueError as e:  # nothing numeric to draw
        print(f"error: no sweep figure: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: could not write {png}: {e.strerror or e}", file=sys.stderr)
        return 4
    print(f"wrote {png}")
    return 0


def _file_sha256(path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _say_if_case_file_changed(attrs: dict) -> None:
    """A note when the case file a run started from was edited since: --resume finishes the run as
    it started (the checkpoint holds its case), not as the file now says."""
    f, digest = attrs.get("case_file"), attrs.get("case_file_sha256")
    if not (f and digest) or not Path(f).is_file():
        return
    try:
        now = _file_sha256(f)
    except OSError:
        return
    if now != digest:
        print(f"note: {f} has changed since this run started; --resume finishes the run as it started (its "
              f"checkpoint holds the case), so the edits do not apply (`--restart` runs the edited case afresh)",
              file=sys.stderr)


def _lock_path(result):
    return result.with_name(f".{result.name}.lock")


def _lock_run(result):
    """An exclusive lock on a run's output (a hidden ``.NAME.lock`` beside it, held until
    :func:`_unlock_run` or the process ends), or None when another run holds it: two runs into one
    --out would overwrite each other's checkpoint."""
    from .integrity import try_lock

    where = _lock_path(result)
    for _ in range(3):
        fh = try_lock(where, "the run's output against a second run")
        if fh is None:  # held by another run
            return None
        try:  # the lock file a finishing run unlinked after we opened it is no lock: take the new one
            if os.stat(where).st_ino == os.fstat(fh.fileno()).st_ino:
                return fh
        except FileNotFoundError:
            pass
        fh.close()
    return None


def _unlock_run(fh) -> None:
    """Remove the lock file (while still holding it) and release it."""
    with contextlib.suppress(OSError):
        os.unlink(fh.name)
    fh.close()


def _signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _check_store_free(store) -> None:
    """Raise the store's StoreError if another sweep holds its lock (no store given: run_sweep says so)."""
    from .sweep import SweepStore

    if store is not None:
        SweepStore(store).lock().close()


def _sweep(args: argparse.Namespace) -> int:
    """`aeroharvest sweep SWEEP.toml`: run (or resume) a sweep; see aeroharvest.sweep."""
    from .case import CaseError
    from .sweep import (
        StoreWriteError,
        SweepTerminated,
        dask_executor,
        load_sweep,
        run_sweep,
    )

    try:
        sweep = load_sweep(args.sweep)
    except CaseError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    executor, close = None, None
    try:
        if args.scheduler and not args.json:  # a scheduler that does not answer takes dask's 30 s to say so
            print(f"connecting to the dask scheduler at {args.scheduler} ...", file=sys.stderr)
        if args.scheduler is not None or args.dask:  # an empty --scheduler is an error, not the local pool
            # A store another sweep holds is refused before a cluster starts (run_sweep takes the lock
            # for the run itself).
            _check_store_free(args.store if args.store is not None else sweep.store)
            executor, close = dask_executor(args.scheduler, workers=args.workers, threads=args.threads)
        report = run_sweep(
            sweep,
            store=args.store,
            executor=executor,
            workers=args.workers,
            threads=args.threads,
            retry_failed=not args.skip_failed,
            progress=not args.no_progress,
            reuse_other_versions=args.reuse_other_versions,
        )
    except StoreWriteError as e:  # a full disk: the sweep stopped, its points so far are kept
        print(f"error: {e}; the points written before are kept: make room (or make the store writable) and run "
              f"the same command again to go on", file=sys.stderr)
        return 4
    except (RuntimeError, ImportError, ValueError, OSError) as e:  # no simulator, no dask, bad --workers ...
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: the finished points are in the store; run the same command again to go on",
              file=sys.stderr)
        return 130
    except SweepTerminated as e:
        with contextlib.suppress(OSError):  # a closed terminal (SIGHUP) cannot take the message
            print(f"\nterminated ({_signal_name(e.signal)}): the finished points are in the store and its index; "
                  f"run the same command again to go on", file=sys.stderr)
        return int(e.code)
    finally:
        if close is not None:
            close()
    figure = None
    if not args.no_plot:
        from . import plotting

        try:
            figure = str(plotting.save(plotting.sweep_figure(report.index, case=sweep), report.store / "index.png", dpi=110))
        except ValueError as e:  # nothing numeric to draw (e.g. only a layout kind swept)
            print(f"no sweep figure: {e}", file=sys.stderr)
    summary = {
        "store": str(report.store),
        "index": str(report.store / "index.nc"),
        "figure": figure,
        "points": report.total,
        "skipped": report.skipped,
        "computed": report.computed,
        "stopped": int(report.index.attrs["stopped"]),
        "failed": int(report.index.attrs["failed"]),
        "recomputed_corrupt": report.recomputed_corrupt,
        "recomputed_other_version": report.recomputed_other_version,
        "seconds": round(report.seconds, 3),
        "stopped_points": {str(i): m for i, m in report.stopped_points.items()},
        "failed_points": {str(i): str(report.index.error[i].values) for i in range(report.total)
                          if str(report.index.status[i].values) == "failed"},
        # mean powers that are plain means over less than one whole voltage cycle (biased)
        "partial_cycle_points": _partial_cycle_points(report.index),
        # points stored before the count existed (reused, not recomputed): unchecked
        "points_without_cycle_count": _uncounted_points(report.index),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        for k, v in summary.items():
            if k not in ("stopped_points", "failed_points", "partial_cycle_points", "points_without_cycle_count") \
                    and not (k == "figure" and v is None):  # listed below
                print(f"{k}: {v}")
        for i in range(report.total):
            if str(report.index.status[i].values) == "failed":
                print(f"failed point {i} ({report.index.point_hash[i].values}): {report.index.error[i].values}")
            elif str(report.index.status[i].values) == "stopped":
                print(f"stopped point {i} ({report.index.point_hash[i].values}): {report.stopped_points[i]}")
        if summary["partial_cycle_points"]:
            pts = ", ".join(map(str, summary["partial_cycle_points"]))
            print(f"note: at point(s) {pts} the averaging window holds less than one whole voltage cycle, so "
                  "mean_power there is a plain mean of its samples, biased by the partial cycle "
                  "(mean_power_cycles = 0 in the index, crossed in its figure): lengthen the runs "
                  "(numerics.steps) or sweep.window")
        if summary["points_without_cycle_count"]:
            pts = ", ".join(map(str, summary["points_without_cycle_count"]))
            print(f"note: point(s) {pts} were stored before points counted their voltage cycles (mean_power_cycles "
                  "NaN), so whether their mean_power spans whole cycles is not checked; a sweep into a new store "
                  "computes them again with the count")
    return 1 if summary["failed"] else 0


def _uncounted_points(index) -> list[int]:
    """Completed points with a mean power but no ``mean_power_cycles`` (stored before it existed)."""
    if "mean_power" not in index:
        return []
    p = np.asarray(index["mean_power"].values, dtype=float)
    c = np.asarray(index["mean_power_cycles"].values, dtype=float) if "mean_power_cycles" in index \
        else np.full_like(p, np.nan)
    return _points_where(np.isfinite(p) & np.isnan(c))


def _points_where(bad: np.ndarray) -> list[int]:
    """The point indices (the index's first axis) where ``bad`` holds for some harvester."""
    return [int(i) for i in np.flatnonzero(bad.reshape(bad.shape[0], -1).any(axis=1))]


def _partial_cycle_points(index) -> list[int]:
    """The points whose mean power (of some harvester) is a plain mean over less than one whole voltage
    cycle: ``mean_power_cycles`` 0 with a power that is not 0 (a plate at rest has no cycle and no bias)."""
    if "mean_power_cycles" not in index or "mean_power" not in index:
        return []
    c, p = (np.asarray(index[v].values, dtype=float) for v in ("mean_power_cycles", "mean_power"))
    return _points_where((c == 0) & np.isfinite(p) & (p != 0))


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="run or resume a sweep over case parameters (SWEEP.toml)")
    sw.add_argument("sweep", help="sweep file: a case plus a [sweep] table")
    sw.add_argument("--store", help="result directory (default: sweep.store of the file)")
    sw.add_argument("--workers", type=int, help="worker processes of the local pool or --dask cluster, 1 to the cores available (default: one per core; not with --scheduler)")
    sw.add_argument("--threads", type=int, help="RAYON_NUM_THREADS per worker of the local pool or --dask cluster, 1 to cores / workers "
                         "(default: cores / workers; not with --scheduler)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask.distributed scheduler")
    where.add_argument("--dask", action="store_true", help="run on a local dask.distributed cluster")
    sw.add_argument("--skip-failed", action="store_true", help="do not retry points that failed before")
    sw.add_argument("--reuse-other-versions", action="store_true",
                    help="keep stored points computed by another aeroharvest version (default: recompute them)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--no-plot", action="store_true",
                    help="do not write index.png (each output against the swept parameters)")
    sw.add_argument("--json", action="store_true", help="machine-readable summary")
    sw.set_defaults(func=_sweep)


#: What the commands' exit status means (``aeroharvest --help`` and the README say it).
EXIT_CODES = """exit status:
  0    done
  1    sweep: some points failed (their errors in the store and in --json's failed_points);
       also Python's status for an internal error (a traceback: please report it)
  2    bad input: a case, sweep or result file, or an argument (the message names it); sweep:
       an optional dependency missing (dask)
  3    run: the run stopped (diverged, passed a bound, plates touched, no convergence); what it
       had is written. flutter: the eigen-solver found no answer at these settings (also a tracked
       mode that jumped instead of crossing neutral), or a run of --method time stopped (the
       message says why)
  4    run: the result or its figure could not be written (the checkpoint, if any, still holds
       the run; a figure's failure comes after the result is written). sweep: a point or the index
       could not be written (the points before are kept; rerun to go on). plot: a figure could not
       be written (those before are listed). reproduce: a file could not be written
  129  run: SIGHUP (a closed terminal), after checkpointing the step; continue with --resume.
       sweep: SIGHUP, after writing the index; rerun to go on. reproduce: as for 143
  130  interrupted (Ctrl-C); run: continue with --resume. reproduce: the runs in flight
       checkpointed; the same command goes on
  141  the output was closed by its reader (e.g. piped into head); the command still did its work
       (a run wrote its result)
  143  run: SIGTERM (a scheduler's time limit, kill), after checkpointing the step; continue with
       --resume. sweep: SIGTERM, after writing the index; rerun to go on. reproduce: SIGTERM,
       after the runs in flight checkpointed; the same command goes on"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aeroharvest", description=__doc__, epilog=EXIT_CODES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"aeroharvest {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="version, core build and thread count")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    info.set_defaults(func=_info)
    run = sub.add_parser("run", help="simulate a case (default: the paper's two harvesters at d/b = 1, 8.7 m/s)")
    run.add_argument("case", nargs="?", help="TOML case file (default: the paper's case)")
    run.add_argument("--steps", type=int, default=None,
                     help="override the number of steps, 1 to 10,000,000 (the case's wake snapshots past it are dropped, and the "
                          "last step is snapshotted instead); with --resume, the step to run on to (extends a run "
                          "kept by --keep-checkpoint)")
    run.add_argument("--out", default=None, metavar="DIR",
                     help="directory for the result (default: the case's output.path, result.nc in the current "
                          "directory), its figure (.png) and its checkpoint (.checkpoint.nc)")
    run.add_argument("--no-plot", action="store_true", help="do not write the figure (as output.plot = false)")
    run.add_argument("--json", action="store_true", help="print a machine-readable summary")
    run.add_argument("--full-wake", action="store_true", help="keep the whole wake (no far-wake cutoff)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="set a key of the case (repeatable), as in a case file or a sweep: --set flow.speed=9.2 "
                          "--set harvester.R=2e5 --set layout.spacing_b=2 --set numerics.panels=20 "
                          "--set 'initial.h=[0.02, -0.01]'")
    run.add_argument("--resume", action="store_true",
                     help="continue the interrupted run in --out (default: the current directory) from its checkpoint "
                          "(or name the checkpoint in place of the case: run --resume DIR/r.checkpoint.nc); with "
                          "--steps N, run to step N instead (extends a run kept by --keep-checkpoint)")
    run.add_argument("--restart", action="store_true",
                     help="start the case afresh even though --out holds a run's checkpoint, unfinished or kept "
                          "by --keep-checkpoint (it replaces it); without it such a run is refused, so that a "
                          "forgotten --resume loses nothing")
    run.add_argument("--keep-checkpoint", action="store_true",
                     help="keep the checkpoint when the run completes (it then holds the last step), so that "
                          "`run --resume --steps N` can extend the run later; by default it is deleted")
    run.add_argument("--checkpoint-every", type=int, default=500, metavar="K",
                     help="save the full state every K steps, 1 to 10,000,000 (default 500)")
    run.add_argument("--checkpoint-seconds", type=float, default=120.0, metavar="T",
                     help="and at least every T seconds of wall time, finite T > 0 (default 120)")
    run.set_defaults(func=_run)
    fl = sub.add_parser("flutter", help="flutter (cut-in) speed; default: the paper's default case (two Erturk "
                                        "harvesters at d/b = 1), linear UVLM")
    fl.add_argument("case", nargs="?", help="TOML case file with [layout] and [harvester] tables (optional)")
    fl.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="with a case file: set a key of it (repeatable), e.g. --set harvester.R=2e5 --set "
                         "layout.spacing_b=3 --set flutter.speed_range=[5,12]")
    fl.add_argument("--method", choices=("linear", "time", "theodorsen"), default=None,
                    help="linear (default), time or theodorsen; overrides the case file's [flutter] method")
    fl.add_argument("--n", type=int, default=None, help="number of vertical harvesters without a case file, 1 to 256 (default 2, as the paper's default case)")
    fl.add_argument("--spacing-b", type=float, default=None,
                    help="vertical spacing d/b without a case file, >= 0.2 (plates at least 0.1 chord apart; default 1)")
    fl.add_argument("--mode-phase", choices=("in-phase", "anti-phase"), default=None,
                    help="two harvesters, linear method: the flutter of that mode family only")
    fl.add_argument("--panels", type=int, default=None,
                    help="elements per plate, 2 to 1000; linear method: panels x wake chords <= 50,000 (equal "
                         "plates, default dt; default 30)")
    fl.add_argument("--wake-chords", type=float, default=None,
                    help=f"linearised wake length in chords, > 0, at least 2 wake vortices per plate at the top speed "
                         f"(linear method; default {FLUTTER_WAKE_CHORDS:g})")
    fl.add_argument("--rho", type=float, default=None, help="air density (kg/m^3), in (0, 100000]; default 1.225")
    fl.add_argument("--speed-range", type=float, nargs=2, metavar=("LO", "HI"),
                    help="speeds searched (m/s), 0.001 <= LO < HI <= 10000 (default {:g} {:g})".format(*DEFAULT_SPEED_RANGE))
    fl.add_argument("--json", action="store_true", help="print the result as JSON")
    fl.set_defaults(func=_flutter)
    rep = sub.add_parser("reproduce", help="reproduce the paper's tables and figures (paper beside ours)",
                         description="The paper's tables and figures, paper beside ours, into --out. The post-flutter "
                                     "runs are cached in OUT/runs/ (reused by the same version); Ctrl-C or SIGTERM lets "
                                     "the runs in flight write their checkpoints, and the same command goes on from them.")
    rep.add_argument("what", choices=("table3", "fig8") + POSTFLUTTER + ("all",))
    rep.add_argument("--quick", action="store_true",
                     help="short, coarse post-flutter runs (N = 10, 600 steps) to check the pipeline")
    rep.add_argument("--out", default="out", help="output directory (default out/)")
    rep.add_argument("--panels", type=int, default=None, help="elements per plate for fig8 and all (2 to 1000; default 30)")
    rep.add_argument("--replot", action="store_true",
                     help="fig10, fig12: redraw the figures from the CSV and summary files in --out (no runs)")
    rep.set_defaults(func=_reproduce)
    plot = sub.add_parser("plot", help="figures of a saved result (time histories, phase portrait, spectrum, wake), "
                                       "or a sweep's figure again from its STORE/index.nc")
    plot.add_argument("result", help="result.nc written by `aeroharvest run`, or a sweep store's index.nc")
    plot.add_argument("--out", default=None, help="output directory (default: beside the file)")
    plot.add_argument("--animate", action="store_true", help="also write an animation of the wake (MP4 if ffmpeg is installed, else GIF)")
    plot.add_argument("--var", default="theta", choices=("h", "theta", "V"),
                      help="variable for the phase portrait and spectrum (default theta)")
    plot.add_argument("--harvester", type=int, default=None, metavar="K",
                      help="harvester whose spectrum is drawn (default: the one that swings most)")
    plot.set_defaults(func=_plot)
    _add_sweep_parser(sub)
    return p


class _ReaderGone:
    """The command line's stdout: once its reader has gone (`aeroharvest run | head -1`), what is
    written to it is dropped, and the command goes on (a run still writes its result) instead of
    ending in a BrokenPipeError at its next line or flush (tqdm flushes stdout too)."""

    def __init__(self, inner) -> None:
        self.inner, self.gone = inner, False

    def _drop(self) -> None:
        self.gone = True
        with contextlib.suppress(OSError, ValueError, AttributeError):  # Python's flush at exit then succeeds
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.inner.fileno())

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self.inner.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self.inner.flush()
            except BrokenPipeError:
                self._drop()

    def __getattr__(self, name):  # fileno, isatty, encoding ...: the real stream's
        return getattr(self.inner, name)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    guard = None
    if argv is None:  # the command line's own process (a program calling main(argv) keeps its stdout)
        guard = sys.stdout = _ReaderGone(sys.stdout)
    try:
        status = args.func(args)
        if guard is not None:
            guard.flush()  # here, not at exit, where a closed pipe would print "Exception ignored"
    except KeyboardInterrupt:  # one the commands do not handle themselves (e.g. while they import)
        with contextlib.suppress(OSError):
            print("\ninterrupted", file=sys.stderr)
        status = 130
    finally:
        if guard is not None:
            sys.stdout = guard.inner
    if guard is not None and guard.gone and status == 0:
        status = 141  # as a shell reports a process that SIGPIPE ended; the work itself is done
    if status == 130 and argv is None:
        _end_by_sigint()
    return status


def _end_by_sigint() -> None:
    """End the command-line process by SIGINT itself, once its Ctrl-C is handled (messages, the
    checkpoint): a shell stops a loop of commands only for a child that SIGINT ended, and it still
    reports status 130. (Not from ``main(argv)`` in a program of its own, which gets 130 back.)"""
    import signal

    if not hasattr(signal, "SIGINT") or os.name != "posix":
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
