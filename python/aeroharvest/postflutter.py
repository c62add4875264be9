"""Reproduction of the paper's post-flutter study (§5.2, Figs 10–14) and the δ/N sensitivity study.

Each ``reproduce_figNN(out, quick=False)`` runs the simulator (through :func:`run_many`, a spawn
process pool until the sweep machinery replaces it), writes PNGs, CSVs and a machine-readable
``figNN_summary.json`` into ``out``, and returns the key numbers as a dict. ``quick=True`` runs tiny
versions (N = 10, a few hundred steps) that exercise the whole pipeline in seconds; their numbers are
placeholders, not a reproduction.

Every run is cached in ``out/runs/<name>.nc`` keyed by its full specification, so Fig. 10 and Fig. 12
(and Fig. 11 and Fig. 13) share their runs, and an interrupted study restarts where it stopped (a run
in progress continues from its checkpoint). Runs that stop on a fault (plates touching, a bound
exceeded, divergence) are kept and reported as such, never dropped.

Numbering: the paper's harvesters 1, 2, 3 are our harvesters 0, 1, 2, with harvester 0 at the
bottom of a vertical stack (:func:`aeroharvest.vertical`). Units: SI in the data and CSVs (m, rad, V,
W, s) unless the column name says otherwise (``_deg``, ``_mW``).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import multiprocessing
import os
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats

from . import analysis as an
from ._json import jsonable
from ._version import __version__

__all__ = [
    "PAPER",
    "LandauFit",
    "RunSpec",
    "choose_delta",
    "landau_fit",
    "reproduce_all",
    "reproduce_fig10",
    "reproduce_fig11",
    "reproduce_fig12",
    "reproduce_fig13",
    "reproduce_fig14",
    "reproduction_table",
    "run_many",
    "run_point",
    "sensitivity",
    "worker_info",
]

#: The paper's numbers (Roccia et al. 2020, §5.2) and MODEL.md's linear flutter speeds (N = 30).
PAPER: dict[str, Any] = {
    "flutter_speed": {1: 7.78, 2: 9.00},  # m/s, two vertical harvesters, by d/b
    "max_power": {1: (8.7, 63.049e-3), 2: (10.5, 320.277e-3)},  # (m/s, W per harvester), by d/b
    "sideband_ratios": (2.0, 1.5),  # Fig. 11(c): sidebands at 2 and 3/2 of the fundamental
    "fig13_steps": (470, 3390, 4570, 5510, 6930, 8220, 9280),
    # MODEL.md's independent implementation at d/b = 1, 8.7 m/s, N = 30: peak values |θ| and |V| of
    # the limit cycle (not ellipse amplitudes: θ swings about a mean of ±4°), and the plain mean power
    # over the last 8 s.
    "model_md_8p7": {"pitch_max_abs_deg": 17.0, "voltage_max_abs_V": 113.0, "mean_power_W": 62.9e-3},
}

FULL_PANELS, FULL_STEPS = 30, 13_700
#: Far-wake cutoff (chords) of the full runs. At d/b = 1, 8.7 m/s, 13,700 steps it changes the mean
#: power by a measured 0.1 % or less against the whole wake (REPRODUCTION.md) and makes the ~40 runs
#: of the study take minutes instead of hours. Quick runs keep the whole wake.
FULL_WAKE_CHORDS = 40.0
QUICK_PANELS, QUICK_STEPS = 10, 600
#: Speed grids (m/s) of the bifurcation diagrams, dense near the linear flutter speeds for the Hopf fit.
SPEEDS = {
    1: (7.6, 7.7, 7.8, 7.85, 7.9, 8.0, 8.1, 8.2, 8.4, 8.6, 8.7, 8.8, 9.0, 9.2, 9.4, 9.6),
    2: (8.8, 8.9, 9.0, 9.05, 9.1, 9.2, 9.3, 9.5, 9.75, 10.0, 10.25, 10.5, 10.75, 11.0, 11.25, 11.5),
}
QUICK_SPEEDS = {1: (8.0, 8.7, 9.4), 2: (9.5, 10.5)}
#: MODEL.md's anti-phase start: harvester 0 (bottom) pushed down, harvester 1 up, so they move apart.
ANTI_PHASE_Q0 = ((0.02, 0.0, 0.0), (-0.02, 0.0, 0.0))
#: The paper's Fig. 13 start: q1(0) = 0, q2(0) = (−1 mm, 0, 0).
FIG13_Q0 = ((0.0, 0.0, 0.0), (-1.0e-3, 0.0, 0.0))
#: Fig. 14: θ0 is not given in the paper; this choice (2°) is ours.
FIG14_THETA0 = math.radians(2.0)
DELTAS = (0.5, 1.0, 2.0, 5.0)  # Krasny δ / Δx of the sensitivity study (10× span)
PANELS_STUDY = (20, 30, 40)
QUICK_PANELS_STUDY = (8, 10, 12)
SENSITIVITY_SPEED = 8.7


# --------------------------------------------------------------------------------------------------
# one run


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run of the study (JSON-able; the cache key).

    ``d_over_b``: vertical spacing d/b of ``n`` harvesters (Harvester.erturk2010()); ``speed`` m/s;
    ``delta_over_dx``: Krasny core δ in element lengths Δx = c/N; ``q0`` (K, 3) in (m, rad, V);
    ``snapshots``: steps at which the wake is stored.
    """

    tag: str
    n: int
    d_over_b: float
    speed: float
    steps: int
    panels: int
    delta_over_dx: float = 1.0
    q0: tuple = ANTI_PHASE_Q0
    snapshots: tuple = ()
    wake_chords: float | None = None

    def to_json(self) -> str:
        d = asdict(self)
        d["q0"] = [list(map(float, r)) for r in self.q0]
        d["snapshots"] = [int(s) for s in self.snapshots]
        return json.dumps(d, sort_keys=True)

    @property
    def name(self) -> str:
        key = hashlib.sha1(self.to_json().encode()).hexdigest()[:8]
        return (f"{self.tag}_n{self.n}_db{self.d_over_b:g}_U{self.speed:g}_N{self.panels}"
                f"_d{self.delta_over_dx:g}_s{self.steps}_{key}")


def _layout(spec: RunSpec):
    from .harvester import Harvester
    from .layout import vertical

    h = Harvester.erturk2010()
    return vertical(h, spec.n, spec.d_over_b * h.b), h


def _status(message: str) -> str:
    if message == "completed":
        return "completed"
    return "collided" if " touch " in message else "fault"


def _load_cached(path: Path, spec: RunSpec):
    from .results import Result, ResultFileError

    if not path.is_file():
        return None
    try:
        res = Result.load(path)
    except ResultFileError:
        return None
    # another version's run may differ in its numbers: computed again, as a sweep store does
    same = res.ds.attrs.get("postflutter_spec") == spec.to_json() and res.ds.attrs.get("aeroharvest_version") == __version__
    return res if same else None


def _same_version_checkpoint(ck: Path) -> bool:
    """Whether this version wrote the checkpoint ``ck`` (False for another's, or one unreadable)."""
    from .checkpoint import CheckpointError, load_checkpoint

    try:
        return load_checkpoint(ck).version == __version__
    except (CheckpointError, OSError):
        return False


def _simulate(spec: RunSpec, path: Path):
    """Run (or continue from the checkpoint) and save the result, faults included."""
    from .checkpoint import checkpoint_for
    from .simulate import SimulationError, resume, simulate

    layout, h = _layout(spec)
    dx = h.chord / spec.panels
    ck = checkpoint_for(path)
    if ck.is_file() and not _same_version_checkpoint(ck):
        ck.unlink()  # another version's start: computed again, as a cached run of it is (_load_cached)
    try:
        if ck.is_file():
            res = resume(ck, checkpoint_seconds=300.0)
        else:
            res = simulate(layout, spec.speed, spec.steps, panels=spec.panels, delta=spec.delta_over_dx * dx,
                           q0=[list(r) for r in spec.q0], snapshots=list(spec.snapshots),
                           checkpoint=ck, checkpoint_seconds=300.0, wake_chords=spec.wake_chords)
    except SimulationError as e:
        res = e.result
    res.ds.attrs["postflutter_spec"] = spec.to_json()
    res.save(path)
    ck.unlink(missing_ok=True)
    return res


def _late_growth_rate(x: np.ndarray, t: np.ndarray) -> float:
    """Growth rate (1/s) of the cycle amplitudes over the second half of the run (nan if too short)."""
    try:
        return an.growth_rate(x, t, window=(t[0] + 0.5 * (t[-1] - t[0]), t[-1])).sigma
    except ValueError:
        return float("nan")


def summarise(ds: Any, spec: RunSpec | None = None) -> dict[str, Any]:
    """The JSON-able record of one run: status, classification, LCO numbers per harvester.

    ``classification``: ``lco`` (a steady limit cycle was detected), ``decaying`` or ``growing``
    (not settled; sign of the late growth rate), ``collided`` (plates touched: the model has no
    contact), ``fault`` (another fault), ``short`` (too few cycles to analyse).
    """
    n = an._completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    theta = np.asarray(ds["theta"].values[:n], dtype=float)
    status_msg = str(ds.attrs.get("status"))
    rec: dict[str, Any] = {
        "status": _status(status_msg),
        "message": status_msg,
        "steps_completed": int(ds.attrs.get("steps_completed", n - 1)),
        "time_s": float(t[-1]),
        "max_abs_pitch_deg": np.degrees(np.max(np.abs(theta), axis=0)).tolist(),
    }
    if spec is not None:
        rec.update(name=spec.name, spec=json.loads(spec.to_json()), speed=spec.speed, d_over_b=spec.d_over_b)
    else:
        rec["speed"] = an._case(ds).get("speed")
    k = theta.shape[1]
    nan = [float("nan")] * k
    rec.update(steady=False, window=None, pitch_amplitude_deg=nan, pitch_peak_deg=nan, pitch_max_abs_deg=nan,
               voltage_amplitude_V=nan, frequency_Hz=nan, mean_power_W=nan, late_growth_rate=float("nan"),
               landau=None)
    if rec["status"] != "completed":
        rec["classification"] = rec["status"]
        return rec
    try:
        try:
            s = an.lco_summary(ds, "theta")
        except ValueError:
            # no steady window, and the last quarter holds under two cycles (a quick run): the last half
            s = an.lco_summary(ds, "theta", fraction=0.5)
    except ValueError as e:
        rec["classification"] = "short"
        rec["analysis_error"] = str(e)
        return rec
    rec.update(
        steady=bool(s.steady), window=[float(w) for w in s.window],
        pitch_amplitude_deg=np.degrees(s.amplitude).tolist(), pitch_peak_deg=np.degrees(s.amplitude_peak).tolist(),
        voltage_amplitude_V=np.asarray(s.voltage_amplitude).tolist(), frequency_Hz=np.asarray(s.frequency).tolist(),
        mean_power_W=np.asarray(s.mean_power).tolist(),
    )
    # the largest |θ| over the window: what MODEL.md quotes as the pitch amplitude (17°)
    in_window = (t >= s.window[0]) & (t <= s.window[1])
    rec["pitch_max_abs_deg"] = np.degrees(np.max(np.abs(theta[in_window]), axis=0)).tolist()
    rec["late_growth_rate"] = _late_growth_rate(theta[:, 0], t)
    try:
        lf = landau_fit(theta[:, 0], t, window=(t[0] + 0.1 * (t[-1] - t[0]), t[-1]))
        rec["landau"] = {"sigma": lf.sigma, "beta": lf.beta, "amplitude_deg": math.degrees(lf.amplitude),
                         "n": lf.n}
    except ValueError:
        pass
    if s.steady:
        rec["classification"] = "lco"
    elif np.isfinite(rec["late_growth_rate"]):
        rec["classification"] = "decaying" if rec["late_growth_rate"] < 0 else "growing"
    else:
        rec["classification"] = "short"
    return rec


def run_point(spec: RunSpec, runs_dir: str | os.PathLike) -> dict[str, Any]:
    """Run one case (or take it from the cache in ``runs_dir``) and return its :func:`summarise`
    record, with ``path`` (the NetCDF result), ``cached`` and ``wall_s`` (s of wall time)."""
    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    path = runs_dir / f"{spec.name}.nc"
    t0 = time.perf_counter()
    res = _load_cached(path, spec)
    cached = res is not None
    if res is None:
        res = _simulate(spec, path)
        res.ds.attrs["postflutter_wall_s"] = time.perf_counter() - t0
        res.save(path)
    rec = summarise(res.ds, spec)
    rec.update(path=str(path), cached=cached, wall_s=float(res.ds.attrs.get("postflutter_wall_s", float("nan"))))
    return rec


# --------------------------------------------------------------------------------------------------
# running many


#: In a worker of our pool (:func:`_own_pool`): the pool's shared stop flag (a lock-free byte).
_POOL_STOPPING: Any = None


def _worker_init(stopping: Any = None) -> None:
    # Each worker runs the Rust core on one thread: 2 workers on 2 cores, no oversubscription (set
    # before the first kernel call, which is when rayon sizes its global pool), and ends with its
    # parent, as a sweep's worker does
    global _POOL_STOPPING
    from .sweep import _init_worker

    _init_worker(1)
    _stop_signals(ignored=True)
    _POOL_STOPPING = stopping


def _stop_signals(ignored: bool) -> None:
    """SIGINT, SIGTERM and SIGHUP ignored (an idle worker) or at Python's defaults (a run).

    An idle worker that the terminal's Ctrl-C (or a group's SIGTERM) ended had the standard pool
    declare itself broken and SIGTERM every other worker: a second signal to the runs writing their
    checkpoints, which stops them at once (a review). So a worker takes the signals only while it runs
    a point (:func:`_in_worker`), and the pool's stop kills it once it is idle (sweep._stop_pool)."""
    import signal

    sigs = [getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
    for sig in sigs:
        default = signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL
        signal.signal(sig, signal.SIG_IGN if ignored else default)


class _PoolStopped(Exception):
    """A point that reached a worker after its pool began to stop: not started."""


def _in_worker(func: Callable[[Any], Any], point: Any) -> Any:
    """``func(point)`` in one of our pool's workers, taking the stop signals for the call only; not
    started once the pool stops (the points already in its call queue, which no cancel reaches, had
    started after the stop's SIGTERM and run until the pool's grace ran out)."""
    if _POOL_STOPPING is not None and _POOL_STOPPING.value:
        raise _PoolStopped("the pool is stopping")
    _stop_signals(ignored=False)
    try:
        return func(point)
    except (KeyboardInterrupt, SystemExit):
        # the stop's signal reached this worker too (a group's Ctrl-C or SIGTERM): the points queued
        # behind it must not start, and the parent, whose handler may run in another thread, could
        # raise the flag only at its next poll, after this worker had taken one (CI)
        if _POOL_STOPPING is not None:
            _POOL_STOPPING.value = 1
        raise
    finally:
        _stop_signals(ignored=True)


@contextlib.contextmanager
def _own_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A spawn pool of ``workers`` processes set up by :func:`_worker_init`, whose points run_many
    runs through :func:`_in_worker`; shut down at the end, and stopped at once (its workers
    terminated: sweep._stop_pool) when the block raises (Ctrl-C, SIGTERM, a failed run)."""
    from .sweep import _stop_pool

    ctx = multiprocessing.get_context("spawn")
    stopping = ctx.RawValue("b", 0)  # no lock: a worker killed while reading it leaves none held
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(stopping,))
    ex._aeroharvest_stopping = stopping  # type: ignore[attr-defined]
    try:
        yield ex
    except BaseException:
        _stop_pool(ex)
        raise
    ex.shutdown(wait=True)


def worker_info(_: Any = None) -> dict[str, Any]:
    """(pid, RAYON_NUM_THREADS, the core's thread count) of the calling process: a pool probe."""
    from . import _core

    return {"pid": os.getpid(), "RAYON_NUM_THREADS": os.environ.get("RAYON_NUM_THREADS"),
            "threads": int(_core.thread_count())}


def run_many(
    func: Callable[[Any], Any], points: Iterable[Any], executor: Executor | None = None, workers: int = 2,
    progress: bool = True, desc: str = "runs",
) -> list[Any]:
    """``[func(p) for p in points]``, in order, computed in parallel, with a progress bar (``progress``).

    Without ``executor``: a spawn ``ProcessPoolExecutor`` with ``workers`` (default 2) processes, each
    with RAYON_NUM_THREADS=1. Any ``concurrent.futures.Executor`` (e.g. a Dask client's
    ``get_executor()`` or the sweep module's) may be passed instead. ``func`` and the points must be
    picklable (module-level functions, ``functools.partial`` of them). A script that calls this must
    guard its entry point with ``if __name__ == "__main__":`` (spawn re-imports it).

    An exception in ``func``, Ctrl-C, SIGTERM or SIGHUP (the last two as the sweep's
    ``SweepTerminated``, a SystemExit of status 143 / 129) stops it at once: the points not started
    are cancelled, and the own pool's workers are terminated mid-run (a simulation checkpoints on
    SIGTERM, and :func:`run_point` resumes it next time); results already cached by :func:`run_point`
    are kept. (The pool had run its queued points to the end after a Ctrl-C, and a SIGTERM had left
    its workers running without a parent: a review.)
    """
    points = list(points)
    if not points:
        return []
    if executor is not None:
        return _gather(executor, func, points, progress, desc)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers}")
    with _own_pool(min(int(workers), len(points))) as ex:
        return _gather(ex, func, points, progress, desc)


def _gather(ex: Executor, func: Callable[[Any], Any], points: list, progress: bool, desc: str) -> list[Any]:
    """The results of ``func`` over ``points`` on ``ex``, in order; on any exception (SIGTERM and
    SIGHUP included, recorded while it waits and raised as SweepTerminated) the futures not started
    are cancelled and the exception raised."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from tqdm.auto import tqdm

    from .sweep import SweepTerminated, _check_terminated, _terminations_recorded

    results: list[Any] = [None] * len(points)
    futures: dict = {}
    stopping = getattr(ex, "_aeroharvest_stopping", None)

    def stop_flag() -> None:  # in the signal's handler: the loop sees the signal up to 0.25 s later, and a
        stopping.value = 1  # worker freed meanwhile had taken a queued point from the call queue (CI)

    with _terminations_recorded(stop_flag if stopping is not None else None) as asked, \
            tqdm(total=len(points), desc=desc, unit="run", disable=not progress, leave=False) as bar:
        if stopping is not None:
            func = partial(_in_worker, func)
        try:
            futures = {ex.submit(func, p): i for i, p in enumerate(points)}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)  # a signal: seen soon
                _check_terminated(asked)  # first: the workers' own RunTerminated follows the signal
                for f in done:
                    results[futures[f]] = f.result()
                    bar.update()
        except BaseException as e:
            if stopping is not None:
                stopping.value = 1
            for f in futures:
                f.cancel()
            if isinstance(e, (KeyboardInterrupt, SystemExit)):  # Ctrl-C, SIGTERM, SIGHUP
                _let_checkpoints_finish(ex, futures, CHECKPOINT_GRACE_S if isinstance(e, KeyboardInterrupt)
                                        else TERMINATION_GRACE_S)
            if asked["signal"] is not None and not isinstance(e, (KeyboardInterrupt, SweepTerminated)):
                # the signal also reached a worker, whose end (a broken pool, its RunTerminated) came first
                raise SweepTerminated(asked["signal"]) from e
            raise
    _check_terminated(asked)
    return results


#: After a Ctrl-C (which the terminal sends to the workers too), how long (s) the runs it interrupted
#: may take to write their checkpoints before the pool is stopped (a second Ctrl-C stops it at once).
CHECKPOINT_GRACE_S = 10.0
#: The same after SIGTERM or SIGHUP, which may have reached the main process alone (``kill PID``):
#: then the wait is for nothing, and the pool's stop (SIGTERM to each worker) has them checkpoint.
TERMINATION_GRACE_S = 3.0


def _let_checkpoints_finish(ex: Executor, futures: dict, grace_s: float) -> None:
    """Wait until the runs in flight have ended (each interrupted run writes its checkpoint, then
    ends; on another executor, as many as it has workers) or ``grace_s`` has passed. Without it the pool's stop signalled them a
    second time in the middle of their checkpoints, which stops a run at once, and the minutes since
    the last were lost."""
    from concurrent.futures import FIRST_COMPLETED, wait

    running = [f for f in futures if f.running()]  # also points queued for a worker, not yet started
    # our pool ends its queued points at once (_PoolStopped), so all of them are awaited: counting
    # those as runs ended had cut the wait short while a run still wrote its checkpoint
    ours = getattr(ex, "_aeroharvest_stopping", None) is not None
    want = len(running) if ours else min(len(running), int(getattr(ex, "_max_workers", 1) or 1))
    deadline = time.monotonic() + grace_s
    with contextlib.suppress(KeyboardInterrupt):
        while sum(f.done() for f in running) < want and (left := deadline - time.monotonic()) > 0:
            wait([f for f in running if not f.done()], timeout=left, return_when=FIRST_COMPLETED)


def _run_specs(specs: Sequence[RunSpec], out: Path, executor: Executor | None) -> list[dict[str, Any]]:
    recs = run_many(partial(run_point, runs_dir=str(out / "runs")), specs, executor)
    for r in recs:
        if r["status"] == "fault":
            warnings.warn(f"run {r['name']} stopped: {r['message']}", stacklevel=3)
    return recs


# --------------------------------------------------------------------------------------------------
# Stuart–Landau fit of a transient (LCO amplitude and linear growth rate without waiting for steady)


@dataclass(frozen=True)
class LandauFit:
    """dA/dt = σA − βA³ fitted to the cycle amplitudes A(t) of a transient.

    ``sigma`` (1/s) is the linear growth rate at zero amplitude, ``beta`` (1/(s·unit²)) the cubic
    saturation; ``amplitude`` = sqrt(σ/β) is the LCO amplitude it predicts (0 when σ ≤ 0, nan when
    β ≤ 0 < σ: no saturation seen). Valid near a supercritical Hopf point only.
    """

    sigma: float
    beta: float
    amplitude: float
    n: int


def landau_fit(x: Any, t: Any, window: tuple[float, float] | None = None) -> LandauFit:
    """Fit d ln A/dt = σ − βA² to the cycle amplitudes of ``x`` within ``window`` (s).

    The amplitude rate comes from centred differences of ln A over one whole cycle (amplitudes two
    half-cycles apart), so an offset of the signal, which makes consecutive half-cycle amplitudes
    alternate, cancels.
    """
    tm, a = an.cycle_amplitudes(x, t, window)
    ok = a > 0
    tm, a = tm[ok], a[ok]
    if a.size < 7:
        raise ValueError(f"landau_fit needs at least 7 cycle amplitudes (3 cycles), got {a.size}")
    la = np.log(a)
    rate = (la[4:] - la[:-4]) / (tm[4:] - tm[:-4])  # over two cycles, centred on sample i+2
    # the mean A² over the same two cycles (Simpson's rule on the 5 half-cycle samples): the rate over
    # the interval is σ − β⟨A²⟩ exactly, which the end-point average would bias when A changes fast
    a2 = (a[:-4] ** 2 + 4 * a[1:-3] ** 2 + 2 * a[2:-2] ** 2 + 4 * a[3:-1] ** 2 + a[4:] ** 2) / 12.0
    # a (nearly) constant amplitude leaves the slope undetermined: report a steady orbit instead
    if np.ptp(a2) <= 1e-6 * a2.mean():
        raise ValueError("the amplitude does not change within the window: no Landau fit (steady already?)")
    fit = scipy.stats.linregress(a2, rate)
    sigma, beta = float(fit.intercept), float(-fit.slope)
    if sigma <= 0:
        amp = 0.0
    elif beta <= 0:
        amp = float("nan")
    else:
        amp = math.sqrt(sigma / beta)
    return LandauFit(sigma, beta, amp, int(rate.size))


# --------------------------------------------------------------------------------------------------
# output helpers


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Rows of flat values; list values are expanded into ``name_0, name_1, ...`` columns."""
    flat = []
    for r in rows:
        d: dict[str, Any] = {}
        for k, v in r.items():
            if isinstance(v, (list, tuple, np.ndarray)):
                for i, x in enumerate(v):
                    d[f"{k}_{i}"] = x
            elif isinstance(v, dict) or k in ("spec", "_lco"):
                continue
            else:
                d[k] = v
        flat.append(d)
    cols: list[str] = []
    for d in flat:
        cols += [c for c in d if c not in cols]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(flat)
    return path


def _write_summary(out: Path, name: str, summary: dict[str, Any]) -> Path:
    path = out / f"{name}_summary.json"
    path.write_text(json.dumps(jsonable(summary), indent=2, sort_keys=False) + "\n")
    return path


def _chords(quick: bool) -> float | None:
    return None if quick else FULL_WAKE_CHORDS


def _settings(quick: bool) -> tuple[int, int]:
    return (QUICK_PANELS, QUICK_STEPS) if quick else (FULL_PANELS, FULL_STEPS)


def _header(name: str, quick: bool, t0: float, files: list[Path], recs: Sequence[dict[str, Any]] = (),
            **kw: Any) -> dict[str, Any]:
    """The summary's common part. ``wall_s`` is this call's time (seconds when the runs come from the
    cache); ``runs_compute_s`` the distinct runs' own wall time when they were computed (each run file
    records it; a run resumed from a checkpoint records its resumed part only), so the figure's cold
    cost whether or not this call ran them; ``runs_without_time`` counts runs that record none."""
    panels, steps = _settings(quick)
    # each run once (the sensitivity study's baseline is the middle of both its δ and its N series)
    distinct = list({r.get("path", id(r)): r for r in recs}.values())
    own = [float(r.get("wall_s", float("nan"))) for r in distinct]
    return {
        "figure": name,
        "quick": quick,
        "placeholder": quick,
        "note": "quick run (N = 10, few hundred steps): pipeline check, NOT a reproduction" if quick else
                "full run",
        "command": f"aeroharvest reproduce {name}" + (" --quick" if quick else ""),
        "wall_s": time.perf_counter() - t0,
        "runs": len(distinct),
        "runs_from_cache": sum(bool(r.get("cached")) for r in distinct),
        "runs_compute_s": float(np.nansum(own)) if own else 0.0,
        "runs_without_time": int(np.sum(~np.isfinite(own))) if own else 0,
        "run_compute_s": {Path(r["path"]).name: w for r, w in zip(distinct, own) if "path" in r},
        "panels": panels,
        "steps": steps,
        "files": [str(p.name) for p in files],
        **kw,
    }


def _new_figure(**kw: Any):
    from . import plotting as pl

    return pl._figure(**kw)


# --------------------------------------------------------------------------------------------------
# bifurcation diagrams (Figs 10 and 12)


def _bifurcation_specs(d_over_b: int, quick: bool) -> list[RunSpec]:
    panels, steps = _settings(quick)
    speeds = (QUICK_SPEEDS if quick else SPEEDS)[d_over_b]
    return [RunSpec("bif", 2, float(d_over_b), float(u), steps, panels, wake_chords=_chords(quick)) for u in speeds]


def _linear_flutter(d_over_b: float, panels: int) -> float | None:
    """The linear flutter speed of the pair (aeroharvest.flutter_speed), for the Hopf check."""
    from .flutter import flutter_speed

    layout, _ = _layout(RunSpec("lin", 2, float(d_over_b), 1.0, 1, panels))
    res = flutter_speed(layout, panels=panels)
    return None if res.speed is None else float(res.speed)


def _bifurcation_numbers(recs: Sequence[dict[str, Any]], d_over_b: int, panels: int = FULL_PANELS) -> dict[str, Any]:
    """Hopf speed (A² fit over steady LCOs; and the zero of the Landau σ(U)), maximum mean power."""
    lco = [r for r in recs if r["classification"] == "lco"]
    completed = [r for r in recs if r["status"] == "completed" and r["classification"] != "short"]
    out: dict[str, Any] = {
        "d_over_b": d_over_b,
        "runs": len(recs),
        "lco_runs": len(lco),
        "classification": {f"{r['speed']:g}": r["classification"] for r in recs},
        "collided_speeds": [r["speed"] for r in recs if r["status"] == "collided"],
        "fault_speeds": [r["speed"] for r in recs if r["status"] == "fault"],
        "paper_flutter_speed": PAPER["flutter_speed"][d_over_b],
        "paper_max_power_speed": PAPER["max_power"][d_over_b][0],
        "paper_max_power_mW": round(1e3 * PAPER["max_power"][d_over_b][1], 6),
    }
    uf = PAPER["flutter_speed"][d_over_b]
    hopf = None
    if len(lco) >= 2:
        try:
            hopf = an.hopf_speed([r["speed"] for r in lco], [_nanmean(r["pitch_amplitude_deg"]) for r in lco])
        except ValueError as e:
            out["hopf_error"] = str(e)
    out["hopf_speed"] = None if hopf is None else hopf.speed
    out["hopf_stderr"] = None if hopf is None else hopf.stderr
    out["hopf_points"] = sorted(r["speed"] for r in lco)[:4]
    if hopf is not None:
        out["hopf_rel_diff"] = hopf.speed / uf - 1.0
        out["hopf_within_0p5pct"] = bool(abs(hopf.speed / uf - 1.0) <= 0.005)
    # runs that have not settled: the A² fit over the LCO amplitudes their Landau fits predict
    la = [(r["speed"], r["landau"]["amplitude_deg"]) for r in completed
          if r.get("landau") and r["landau"]["amplitude_deg"] is not None and r["landau"]["amplitude_deg"] > 0
          and math.isfinite(r["landau"]["amplitude_deg"])]
    out["landau_amplitude_hopf_speed"] = None
    if len(la) >= 2:
        try:
            out["landau_amplitude_hopf_speed"] = an.hopf_speed(*zip(*la)).speed
        except ValueError:
            pass
    # independent estimate: where the Landau fits' linear growth rate σ(U) crosses zero
    out["landau_hopf_speed"] = out["landau_hopf_stderr"] = None
    lf = [(r["speed"], r["landau"]["sigma"]) for r in completed if r.get("landau")]
    if len(lf) >= 2:
        try:
            est = an.hopf_from_growth_rates(*zip(*lf), points=6)
            out["landau_hopf_speed"], out["landau_hopf_stderr"] = est.speed, est.stderr
        except ValueError:
            pass
    # The Hopf speed proper is where small motions stop decaying: the zero of the growth rate σ(U).
    # The A² ∝ (U − U_H) fit is kept as a second estimate; it assumes the parabolic branch of a
    # weakly nonlinear Hopf, which the d/b = 1 branch leaves within a few tenths of a m/s of onset.
    out["hopf_speed_a2"], out["hopf_stderr_a2"] = out.pop("hopf_speed"), out.pop("hopf_stderr")
    out.pop("hopf_rel_diff", None)
    out.pop("hopf_within_0p5pct", None)
    out["hopf_speed"] = out["landau_hopf_speed"] if out["landau_hopf_speed"] is not None else out["hopf_speed_a2"]
    out["hopf_method"] = "growth rate σ(U) = 0" if out["landau_hopf_speed"] is not None else "A² fit"
    out["hopf_stderr"] = out["landau_hopf_stderr"] if out["landau_hopf_speed"] is not None else out["hopf_stderr_a2"]
    if out["hopf_speed"] is not None:
        out["hopf_rel_diff"] = out["hopf_speed"] / uf - 1.0
        lin = _linear_flutter(d_over_b, panels)
        out["linear_flutter_speed"] = lin
        if lin is not None:
            out["hopf_rel_diff_linear"] = out["hopf_speed"] / lin - 1.0
            out["hopf_within_0p5pct"] = bool(abs(out["hopf_speed"] / lin - 1.0) <= 0.005)
    pool, steady_only = (lco, True) if lco else (completed, False)
    if pool:
        us, pw = an.max_power_speed([r["speed"] for r in pool], [_nanmean(r["mean_power_W"]) for r in pool])
        out.update(max_power_speed=us, max_power_mW=1e3 * pw, max_power_from_steady_runs=steady_only)
        p0 = PAPER["max_power"][d_over_b][1]
        out["max_power_rel_diff"] = pw / p0 - 1.0
    return out


def _bifurcation_study(out: Path, quick: bool, executor: Executor | None) -> dict[int, list[dict[str, Any]]]:
    specs = {d: _bifurcation_specs(d, quick) for d in (1, 2)}
    flat = [s for d in (1, 2) for s in specs[d]]
    recs = _run_specs(flat, out, executor)
    res, i = {}, 0
    for d in (1, 2):
        res[d] = recs[i:i + len(specs[d])]
        i += len(specs[d])
    return res


def _case_text(d_over_b: float, quick: bool, start: str = "h = ±20 mm anti-phase start") -> str:
    panels, steps = _settings(quick)
    q = " [QUICK placeholder]" if quick else ""
    return f"2 vertical harvesters, d/b = {d_over_b:g}, N = {panels}, δ = Δx, {steps} steps,\n{start}{q}"


def _diagram(recs, d_over_b, quick, key, scale, ylabel, what, paper=None, max_power=None, hopf=None):
    """A bifurcation figure via plotting.bifurcation, with unsettled and faulted runs added."""
    from . import plotting as pl

    lco = [r for r in recs if r["classification"] == "lco"]
    k = 2
    if lco:
        u = [r["speed"] for r in lco]
        y = scale * np.array([r[key] for r in lco], dtype=float)
    else:
        u, y = [np.nan], np.full((1, k), np.nan)
    # (no steady LCO: bifurcation gives its all-NaN branches no legend entry)
    fig = pl.bifurcation(u, y, hopf=hopf, max_power=max_power, paper=paper, ylabel=ylabel,
                         title=f"{what}\n{_case_text(d_over_b, quick)}",
                         labels=[f"harvester {i} (steady LCO)" for i in range(k)])
    ax = fig.axes[0]
    unsettled = [r for r in recs if r["classification"] in ("decaying", "growing")]
    # below the Hopf speed a run only decays towards rest (no branch there): drawn apart
    below = [r for r in unsettled if hopf is not None and r["speed"] < hopf and r["classification"] == "decaying"]
    for group, marker, label in (([r for r in unsettled if r not in below], "o", "not settled (last quarter of run)"),
                                 (below, "v", "decaying to rest, below the Hopf speed (last quarter of run)")):
        if group:
            uu = [r["speed"] for r in group]
            yy = scale * np.nanmean(np.array([r[key] for r in group], dtype=float), axis=1)
            ax.plot(uu, yy, marker, mfc="none", color="0.4", ms=6, label=label)
    bad = [r for r in recs if r["status"] != "completed"]
    if bad:
        # in a band below the values, not at a value: a run that stopped has no LCO (its peak |θ|
        # before the contact, 25–44°, had squeezed the branch into a third of the axes)
        lab = "stopped: plates touch / fault (no LCO value)"
        if key == "pitch_amplitude_deg":
            lab += "; peak |θ| before the stop " + ", ".join(f"{max(r['max_abs_pitch_deg']):.0f}°" for r in bad)
        _mark_without_value(ax, [r["speed"] for r in bad], lab)
    if quick:  # a Hopf speed or maximum from a few short, coarse runs is a check of the pipeline, not a result
        for ln in ax.get_lines():
            if ln.get_label().startswith(("Hopf,", "maximum mean power")):
                ln.set_label(f"{ln.get_label()} (quick: a placeholder)")
                ln.set_alpha(0.45)
    pl._legend_outside(ax, "x-small")
    return fig


def _mark_without_value(ax, x, label: str) -> None:
    """Red crosses at ``x`` for runs without a value, in a grey band of their own below the values
    (plotting's sweep figures do the same): along the bare bottom edge a cross had read as a value,
    e.g. −1 mW of power or the 17° reference line's pitch."""
    from matplotlib.transforms import blended_transform_factory

    from . import plotting as pl

    pl._band_below(ax, 1)
    ax.plot(x, [0.05] * len(x), "x", color="tab:red", ms=8, mew=2, label=label, clip_on=False,
            transform=blended_transform_factory(ax.transData, ax.transAxes))


def _records_rows(recs):
    rows = []
    for r in recs:
        row = {k: r[k] for k in ("speed", "d_over_b", "status", "classification", "steady", "steps_completed",
                                 "time_s", "wall_s", "late_growth_rate")}
        row["window"] = r["window"] or [float("nan"), float("nan")]
        for k in ("pitch_amplitude_deg", "pitch_peak_deg", "voltage_amplitude_V", "frequency_Hz",
                  "max_abs_pitch_deg"):
            row[k] = r[k]
        row["mean_power_mW"] = [1e3 * p for p in r["mean_power_W"]]
        row["landau_amplitude_deg"] = r["landau"]["amplitude_deg"] if r.get("landau") else float("nan")
        row["landau_sigma"] = r["landau"]["sigma"] if r.get("landau") else float("nan")
        row["message"] = r["message"]
        row["file"] = Path(r["path"]).name
        rows.append(row)
    return rows


def _fig10_figures(recs, d, nums, quick, out: Path) -> list[Path]:
    from . import plotting as pl

    fig = _diagram(recs, d, quick, "pitch_amplitude_deg", 1.0, "pitch LCO amplitude (deg)",
                   "Fig. 10: pitch LCO amplitude (ellipse fit)",
                   paper={"hopf": PAPER["flutter_speed"][d], "max": PAPER["max_power"][d][0]},
                   hopf=nums["hopf_speed"], max_power=nums.get("max_power_speed"))
    return [pl.save(fig, out / f"fig10_db{d}.png")]


def _fig12_figures(recs, d, nums, quick, out: Path) -> list[Path]:
    from . import plotting as pl

    hopf = nums["hopf_speed"]
    mp = (nums["max_power_speed"], nums["max_power_mW"]) if "max_power_speed" in nums else None
    pu, pp = PAPER["max_power"][d]
    fig = _diagram(recs, d, quick, "voltage_amplitude_V", 1.0, "voltage LCO amplitude (V)",
                   "Fig. 12(a): voltage LCO amplitude", paper={"hopf": PAPER["flutter_speed"][d], "max": pu}, hopf=hopf,
                   max_power=None if mp is None else mp[0])
    files = [pl.save(fig, out / f"fig12_db{d}_voltage.png")]
    fig = _diagram(recs, d, quick, "mean_power_W", 1e3, "mean power per harvester (mW)",
                   "Fig. 12(b): mean harvested power",
                   paper={"hopf": PAPER["flutter_speed"][d], "max": (pu, 1e3 * pp), "unit": " mW"},
                   hopf=hopf, max_power=mp)
    return files + [pl.save(fig, out / f"fig12_db{d}_power.png")]


def _records_from_csv(path: Path) -> list[dict[str, Any]]:
    """What :func:`_diagram` draws of each run, read back from a study's CSV (:func:`_records_rows`);
    a ValueError naming the file when it is empty, cut short or not such a CSV."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))

    def pair(r, k):
        return [float(r[f"{k}_0"]), float(r[f"{k}_1"])]

    if not rows:
        raise ValueError(f"--replot: {path} holds no runs (empty or cut short); run `aeroharvest reproduce "
                         f"{path.name.split('_')[0]}` again")
    try:
        return [{"speed": float(r["speed"]), "classification": r["classification"], "status": r["status"],
                 "pitch_amplitude_deg": pair(r, "pitch_amplitude_deg"), "voltage_amplitude_V": pair(r, "voltage_amplitude_V"),
                 "mean_power_W": [1e-3 * p for p in pair(r, "mean_power_mW")],
                 "max_abs_pitch_deg": pair(r, "max_abs_pitch_deg")} for r in rows]
    except KeyError as e:
        raise ValueError(f"--replot: {path} is not a study's CSV (no column {e.args[0]!r})") from None
    except (TypeError, ValueError) as e:  # a value that is no number, a row cut short (None)
        raise ValueError(f"--replot: {path} has a value that is not a number ({e})") from None


def replot(out: str | os.PathLike, what: str) -> list[Path]:
    """Redraw Fig. 10 or Fig. 12 from the CSV and summary files a run of it wrote into ``out``
    (``aeroharvest reproduce fig10 --replot``): no simulation; the CSV and JSON files are left as they
    are. Every file is read and checked before a figure is drawn, so a damaged one replaces none."""
    draw = {"fig10": _fig10_figures, "fig12": _fig12_figures}
    if what not in draw:
        raise ValueError(f"replot draws fig10 or fig12, got {what!r}")
    out = Path(out)
    summary_path = out / f"{what}_summary.json"
    if not summary_path.is_file():
        raise ValueError(f"--replot: no {summary_path.name} in {out}; run `aeroharvest reproduce {what}` first")
    try:
        summary = json.loads(summary_path.read_text())
        cases = {d: summary["cases"][f"d/b={d}"] for d in (1, 2)}
        quick = summary["quick"]
        if not isinstance(quick, bool) or not all(isinstance(c, dict) for c in cases.values()):
            raise TypeError
        for c in cases.values():  # what the figures read of it (_fig10_figures, _fig12_figures)
            float(c["hopf_speed"])
            if "max_power_speed" in c:
                float(c["max_power_speed"]), float(c["max_power_mW"])
    except json.JSONDecodeError as e:
        raise ValueError(f"--replot: {summary_path} is not JSON ({e})") from None
    except (KeyError, TypeError, ValueError):  # ValueError: a hopf_speed that is no number
        raise ValueError(f"--replot: {summary_path} is not a {what} summary (it needs 'quick', and 'cases' with "
                         f"'d/b=1' and 'd/b=2', each with a 'hopf_speed')") from None
    recs = {d: _records_from_csv(out / f"{what}_db{d}.csv") for d in (1, 2)}
    files = []
    for d in (1, 2):
        files += draw[what](recs[d], d, cases[d], quick, out)
    return files


def _bifurcation_reproduction(what: str, figures: Callable[..., list[Path]], out: str | os.PathLike, quick: bool,
                              executor: Executor | None) -> dict[str, Any]:
    """Figs 10 and 12: the bifurcation study's runs (shared by both), ``figures(recs, d, nums, quick,
    out)`` for d/b = 1 and 2, a CSV of each and ``{what}_summary.json``."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study = _bifurcation_study(out, quick, executor)
    files, cases = [], {}
    for d, recs in study.items():
        nums = _bifurcation_numbers(recs, d, _settings(quick)[0])
        files += figures(recs, d, nums, quick, out)
        files.append(_write_csv(out / f"{what}_db{d}.csv", _records_rows(recs)))
        cases[f"d/b={d}"] = nums
    summary = _header(what, quick, t0, files, [r for rr in study.values() for r in rr], cases=cases)
    _write_summary(out, what, summary)
    return summary


def reproduce_fig10(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Fig. 10: pitch LCO amplitude against U∞ for d/b = 1 and 2, with the Hopf speed (zero of the growth
    rate; the A² fit is in the summary) and the paper's flutter speeds. Writes ``fig10_db{1,2}.png/.csv`` and ``fig10_summary.json``."""
    return _bifurcation_reproduction("fig10", _fig10_figures, out, quick, executor)


def reproduce_fig12(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Fig. 12: voltage LCO amplitude and mean power per harvester against U∞ for d/b = 1 and 2, with
    the speed of maximum power and the paper's maximum marked. Writes ``fig12_db{1,2}_{voltage,power}.png``,
    ``fig12_db{1,2}.csv`` and ``fig12_summary.json``."""
    return _bifurcation_reproduction("fig12", _fig12_figures, out, quick, executor)


# --------------------------------------------------------------------------------------------------
# Figs 11 and 13: d/b = 1, 9.4 m/s, the paper's Fig. 13 start


def _fig13_spec(quick: bool) -> RunSpec:
    panels, steps = _settings(quick)
    snaps = PAPER["fig13_steps"]
    if quick:  # the same fractions of the run
        snaps = tuple(max(1, round(s * steps / FULL_STEPS)) for s in snaps)
    return RunSpec("fig13", 2, 1.0, 9.4, steps, panels, 1.0, FIG13_Q0, tuple(snaps), _chords(quick))


def _load(rec: dict[str, Any]):
    from .results import Result

    return Result.load(rec["path"]).ds


#: A run that stopped (plates touching) is analysed up to this long before the stop (s; at most a tenth
#: of the run): its approach to contact is no limit cycle, and it would smear the spectrum and the ellipse.
STOP_MARGIN_S = 1.0


def _fig11_figure(ds, window, detected, quick):
    """(a) transient, (b) steady, (c) FFT, (d) phase portrait, (e) fitted ellipse — pitch, harvester 0.
    Samples after the window (a stopped run's approach to contact) are drawn grey in (b) and (d)."""
    n = an._completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    th = np.degrees(np.asarray(ds["theta"].values[:n, 0], dtype=float))
    thd = np.degrees(np.asarray(ds["thetadot"].values[:n, 0], dtype=float))
    m = an._window_mask(t, window)
    tr = t < window[0]
    late = t > window[1]
    # after the window (a stopped run's approach to contact), from its last sample so the lines join
    g = slice(max(int(np.argmax(late)) - 1, 0), n) if late.any() else None
    fig = _new_figure(figsize=(15.0, 8.5), layout="constrained")
    axs = fig.subplots(2, 3)
    what = "steady window" if detected else "last half (NOT steady)"
    if g is not None and not detected:
        what = f"last half to {t[-1] - window[1]:.2g} s before the stop (NOT steady)"
    axs[0, 0].plot(t[tr], th[tr], lw=0.6, color="tab:blue")
    axs[0, 0].set_title("(a) transient", fontsize="medium")
    axs[0, 1].plot(t[m], th[m], lw=0.6, color="k")
    if g is not None:
        axs[0, 1].plot(t[g], th[g], lw=0.6, color="0.65", label="approach to contact (left out)")
        axs[0, 1].legend(fontsize="x-small", loc="upper left")
    axs[0, 1].set_title(f"(b) {what}, {an._window_text(window)}", fontsize="medium")
    for ax in axs[0, :2]:
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("pitch θ (deg)")
        ax.grid(True, lw=0.3)
    s = an.spectrum(th, t, window)
    ax = axs[0, 2]
    ax.plot(s.frequency, s.amplitude, lw=0.9, color="k")
    pk = s.peaks(0.03)
    f0 = pk[0].frequency if pk else float("nan")
    if pk:
        ax.plot([f0], [pk[0].amplitude], "o", color="tab:red")
        ax.annotate(f"f₀ = {f0:.3f} Hz", (f0, pk[0].amplitude), xytext=(6, 0), textcoords="offset points",
                    fontsize="small")
        for r, _, p in s.sidebands(0.03):
            ax.plot([p.frequency], [p.amplitude], "s", color="tab:blue", ms=4)
            ax.annotate(f"{r:.3g} f₀", (p.frequency, p.amplitude), xytext=(4, 3), textcoords="offset points",
                        fontsize="small")
        for r in PAPER["sideband_ratios"]:
            ax.axvline(r * f0, ls=":", color="tab:red", lw=0.9)
        ax.plot([], [], ls=":", color="tab:red", label="paper's sidebands: 3/2 f₀ and 2 f₀")
        ax.legend(fontsize="x-small")
        ax.set_xlim(0.0, 4.0 * f0)
    else:
        ax.set_xlim(0.0, 25.0)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude of θ (deg)")
    ax.set_title("(c) FFT of pitch (Hann window) over (b)", fontsize="medium")
    ax.grid(True, lw=0.3)
    ax = axs[1, 0]
    ax.plot(th[tr], thd[tr], lw=0.4, color="tab:blue", label="transient")
    ax.plot(th[m], thd[m], lw=0.6, color="k", label=what)
    if g is not None:
        ax.plot(th[g], thd[g], lw=0.4, color="0.65", label="approach to contact (left out)")
    ax.set_title("(d) phase portrait", fontsize="medium")
    ax = axs[1, 1]
    ax.plot(th[m], thd[m], lw=0.6, color="k", label=what)
    e = an.fit_ellipse(th[m], thd[m])
    p = e.points()
    ax.plot(p[:, 0], p[:, 1], "--", color="tab:red", lw=1.4,
            label=f"fitted ellipse: amplitude {e.half_width:.3g} deg")
    ax.set_title("(e) fitted ellipse (direct least squares)", fontsize="medium")
    for ax in axs[1, :2]:
        ax.set_xlabel("pitch θ (deg)")
        ax.set_ylabel("pitch rate θ̇ (deg/s)")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize="x-small", loc="upper right")
    axs[1, 2].set_visible(False)
    from . import plotting as pl

    fig.suptitle(f"Fig. 11: pitch of harvester 0 (paper's 1) — {pl.case_title(ds)},\nstart q1 = 0, "
                 f"q2 = (−1 mm, 0, 0)" + (" [QUICK placeholder]" if quick else ""))
    return fig, s, e


def reproduce_fig11(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Fig. 11: pitch time series, FFT with sidebands, phase portrait and fitted ellipse at 9.4 m/s,
    d/b = 1. The ±20 mm anti-phase start collides at this speed (MODEL.md), so this uses the paper's
    Fig. 13 start (q1 = 0, q2 = (−1 mm, 0, 0)) and shares its run."""
    from . import plotting as pl

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (rec,) = _run_specs([_fig13_spec(quick)], out, executor)
    ds = _load(rec)
    n = an._completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    # not steady: analyse the last half (more cycles for the FFT than the default last quarter); a run
    # that stopped, up to STOP_MARGIN_S before the stop
    end = float(t[-1]) - min(STOP_MARGIN_S, 0.1 * t[-1]) if rec["status"] != "completed" else None
    upto = ds if end is None else ds.isel(time=slice(0, int(np.searchsorted(t, end, side="right"))))
    window, detected = an.steady_window(upto, "theta", fraction=0.5)
    fig, s, e = _fig11_figure(ds, window, detected, quick)
    files = [pl.save(fig, out / "fig11.png")]
    th = np.asarray(ds["theta"].values[:n], dtype=float)
    files.append(_write_csv(out / "fig11_pitch.csv", [{"t_s": ti, "theta_deg": np.degrees(r).tolist()}
                                                       for ti, r in zip(t, th)]))
    files.append(_write_csv(out / "fig11_spectrum.csv", [{"frequency_Hz": f, "amplitude_deg": a}
                                                          for f, a in zip(s.frequency, s.amplitude)]))
    pk = s.peaks(0.03)
    f0 = pk[0].frequency if pk else float("nan")
    sb = s.sidebands(0.03)
    found = {str(r): any(abs(q / r - 1.0) < 0.03 for q, _, _ in sb) for r in PAPER["sideband_ratios"]}
    summary = _header(
        "fig11", quick, t0, files, [rec],
        case=_case_text(1.0, quick, "paper's Fig. 13 start q1 = 0, q2 = (−1 mm, 0, 0)").replace("\n", " ") + ", U∞ = 9.4 m/s",
        run=_small(rec),
        window=list(window), steady=bool(detected),
        analysis_end_s=end,  # a stopped run: the analysis ends before the stop (STOP_MARGIN_S; else None)
        fundamental_Hz=f0,
        sidebands=[{"ratio": q, "relative_amplitude": a, "frequency_Hz": p.frequency} for q, a, p in sb],
        paper_sideband_ratios=list(PAPER["sideband_ratios"]),
        paper_sidebands_found=found,
        pitch_amplitude_deg=e.half_width,
        ellipse_rms_residual=e.rms_residual,
        note_start="the ±20 mm anti-phase start collides at 9.4 m/s (MODEL.md); the Fig. 13 start is used",
    )
    _write_summary(out, "fig11", summary)
    return summary


def _small(rec: dict[str, Any]) -> dict[str, Any]:
    keys = ("name", "status", "message", "classification", "steps_completed", "time_s", "wall_s", "cached", "steady",
            "window", "pitch_amplitude_deg", "voltage_amplitude_V", "frequency_Hz", "mean_power_W", "max_abs_pitch_deg")
    return {k: rec.get(k) for k in keys}


def _trend_numbers(tm: np.ndarray, defect: np.ndarray) -> dict[str, Any]:
    ok = np.isfinite(defect)
    d = defect[ok]
    rho = float(scipy.stats.spearmanr(tm[ok], d).statistic) if d.size >= 3 and np.ptp(d) > 0 else float("nan")
    return {"first": float(d[0]) if d.size else None, "last": float(d[-1]) if d.size else None,
            "spearman_rho": rho,
            "tends_to_symmetry": bool(d.size >= 3 and d[-1] < 0.5 * d[0] and rho < 0)}


def reproduce_fig13(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Fig. 13: wake snapshots of d/b = 1 at 9.4 m/s from q1 = 0, q2 = (−1 mm, 0, 0) at the paper's steps,
    coloured by the sign of Γ, and the trend of the mirror-symmetry defect of the motion and the wake.
    Writes ``fig13_wake.png``, ``fig13_symmetry.png/.csv``, ``fig13_wake_symmetry.csv`` and the summary."""
    from . import plotting as pl

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec = _fig13_spec(quick)
    (rec,) = _run_specs([spec], out, executor)
    ds = _load(rec)
    files = []
    ns = ds.sizes.get("snapshot", 0)
    wake_rows = []
    if ns:
        fig = _new_figure(figsize=(11.0, 1.9 * ns + 0.8), layout="constrained")
        axs = fig.subplots(ns, 1, squeeze=False)[:, 0]
        for i, ax in enumerate(axs):
            pl.wake_snapshot(ds, i, ax=ax, size=3.0, extent_chords=8.0)
            ax.set_title(f"({'abcdefg'[i] if i < 7 else i}) step {int(ds['snapshot_step'].values[i])}, "
                         f"t = {float(ds['snapshot_time'].values[i]):.3f} s", fontsize="medium")
            ws = an.wake_symmetry(ds, i, extent=20 * 0.25)
            wake_rows.append({"step": int(ds["snapshot_step"].values[i]), "t_s": float(ds["snapshot_time"].values[i]),
                              "distance_chords": ws[(0, 1)]["distance"], "circulation_defect": ws[(0, 1)]["circulation"]})
        # one y range (with equal aspect, the panels then line up) and one legend (the fullest), not
        # seven alike (a review)
        lo, hi = min(ax.get_ylim()[0] for ax in axs), max(ax.get_ylim()[1] for ax in axs)
        x0, x1 = min(ax.get_xlim()[0] for ax in axs), max(ax.get_xlim()[1] for ax in axs)
        legends = [ax.get_legend() for ax in axs]
        keep = max(range(ns), key=lambda i: len(legends[i].get_texts()) if legends[i] else -1)
        for i, ax in enumerate(axs):
            ax.set_ylim(lo, hi)
            ax.set_xlim(x0, x1)
            if legends[i] is not None and i != keep:
                legends[i].remove()
        fig.suptitle(f"Fig. 13: wake evolution, {pl.case_title(ds)},\nstart q1 = 0, q2 = (−1 mm, 0, 0); red Γ > 0 "
                     "(clockwise), blue Γ < 0" + (" [QUICK placeholder]" if quick else ""))
        files.append(pl.save(fig, out / "fig13_wake.png", dpi=110))
        files.append(_write_csv(out / "fig13_wake_symmetry.csv", wake_rows))
    windows = 5 if quick else 13
    trends, rows = {}, None
    fig = _new_figure(figsize=(8.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for var, lab in (("h", "plunge"), ("theta", "pitch"), ("V", "voltage")):
        tm, dd = an.symmetry_trend(ds, var, windows)
        defect = dd[(0, 1)]
        trends[var] = _trend_numbers(tm, defect)
        ax.semilogy(tm, np.maximum(defect, 1e-16), "o-", ms=4, label=f"{lab} {var}")
        if rows is None:
            rows = [{"t_mid_s": x} for x in tm]
        for r, v in zip(rows, defect):
            r[f"defect_{var}"] = v
    ax.set_xlabel("time t (s), window centre")
    ax.set_ylabel("mirror-symmetry defect rms(x₀+x₁)/(rms x₀+rms x₁) (–)")
    ax.set_title(f"Fig. 13 check: symmetry of the motion (0 = mirror image)\n{pl.case_title(ds)}"
                 + (" [QUICK]" if quick else ""), fontsize="medium")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize="small")
    files.append(pl.save(fig, out / "fig13_symmetry.png"))
    files.append(_write_csv(out / "fig13_symmetry.csv", rows or []))
    summary = _header("fig13", quick, t0, files, [rec], run=_small(rec), snapshot_steps=list(spec.snapshots),
                      paper_snapshot_steps=list(PAPER["fig13_steps"]), motion_symmetry=trends,
                      wake_symmetry=wake_rows, paper="the flow is symmetrised as time increases",
                      tends_to_symmetry=bool(trends["h"]["tends_to_symmetry"] and trends["theta"]["tends_to_symmetry"]))
    _write_summary(out, "fig13", summary)
    return summary


# --------------------------------------------------------------------------------------------------
# Fig. 14: three harvesters, the middle one at rest


def _fig14_spec(quick: bool) -> RunSpec:
    panels, steps = _settings(quick)
    snaps = tuple(sorted({max(1, steps // 4), steps // 2, steps}))
    q0 = ((0.0, FIG14_THETA0, 0.0), (0.0, 0.0, 0.0), (0.0, -FIG14_THETA0, 0.0))
    return RunSpec("fig14", 3, 1.0, 9.4, steps, panels, 1.0, q0, snaps, _chords(quick))


#: thresholds (absolute, SI) at which the middle plate counts as having left rest
H_THRESHOLDS = (1e-9, 1e-6, 1e-3)  # m
THETA_THRESHOLDS = (1e-9, 1e-6, math.radians(0.1))  # rad


def reproduce_fig14(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Fig. 14: three vertical harvesters (d/b = 1, 9.4 m/s) from q1 = (0, θ0, 0), q2 = 0,
    q3 = (0, −θ0, 0) with θ0 = 2° (our choice; the paper gives none): does the middle plate stay at
    rest, and for how long (first time |h| or |θ| exceeds each threshold)?"""
    from . import plotting as pl

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (rec,) = _run_specs([_fig14_spec(quick)], out, executor)
    ds = _load(rec)
    n = an._completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    h1 = np.asarray(ds["h"].values[:n, 1], dtype=float)
    th1 = np.asarray(ds["theta"].values[:n, 1], dtype=float)
    dep_h = {f"{x:g} m": an.departure_time(h1, t, x) for x in H_THRESHOLDS}
    dep_t = {f"{x:g} rad": an.departure_time(th1, t, x) for x in THETA_THRESHOLDS}
    defect = an.symmetry_defect(ds, "theta")
    # round-off in the middle plate grows (or not) through the unstable symmetric solution: its rate,
    # and when it would reach 0.1° at that rate
    sigma_mid, t_visible = None, None
    if np.ptp(th1) > 0:
        try:
            sigma_mid = an.growth_rate(th1, t, window=(t[0] + 0.5 * (t[-1] - t[0]), t[-1])).sigma
        except ValueError:
            sigma_mid = None
    if sigma_mid is not None and sigma_mid > 0:
        _, amp = an.cycle_amplitudes(th1, t, (t[0] + 0.5 * (t[-1] - t[0]), t[-1]))
        if amp.size and amp[-1] > 0:
            t_visible = float(t[-1] + max(0.0, math.log(math.radians(0.1) / amp[-1])) / sigma_mid)
    rest = all(v is None for v in list(dep_h.values())[-1:] + list(dep_t.values())[-1:])
    hist = pl.time_histories(ds, ("h", "theta", "V"))
    hist.suptitle(f"Fig. 14: start q1 = (0, θ0, 0), q2 = 0, q3 = (0, −θ0, 0), θ0 = {math.degrees(FIG14_THETA0):g}°\n"
                  f"{pl.case_title(ds)}" + (" [QUICK]" if quick else ""))
    files = [pl.save(hist, out / "fig14_histories.png")]
    fig = _new_figure(figsize=(8.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.semilogy(t, np.maximum(np.abs(np.degrees(th1)), 1e-20), lw=0.8, label="|θ₁| middle plate (deg)")
    ax.semilogy(t, np.maximum(np.abs(1e3 * h1), 1e-20), lw=0.8, label="|h₁| middle plate (mm)")
    ax.semilogy(t, np.abs(np.degrees(np.asarray(ds["theta"].values[:n, 0]))), lw=0.5, color="0.6",
                label="|θ₀| outer plate (deg)")
    ax.axhline(0.1, ls=":", color="tab:red", lw=0.8, label="0.1° threshold")
    ax.set_ylim(1e-20, None)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("|θ| (deg), |h| (mm)")
    ax.set_title(f"Fig. 14: does the middle plate stay at rest? θ0 = {math.degrees(FIG14_THETA0):g}°\n"
                 f"{pl.case_title(ds)}" + (" [QUICK]" if quick else ""), fontsize="medium")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize="x-small")
    files.append(pl.save(fig, out / "fig14_middle.png"))
    if ds.sizes.get("snapshot", 0):
        wake = pl.wake_snapshot(ds, -1, extent_chords=8.0)  # as Fig. 13: the near field fills the figure
        wake.suptitle(f"Fig. 14: the wake at the last snapshot, θ0 = {math.degrees(FIG14_THETA0):g}°"
                      + (" [QUICK]" if quick else ""))  # as the other Fig. 14 figures (a review)
        files.append(pl.save(wake, out / "fig14_wake.png"))
    files.append(_write_csv(out / "fig14_middle.csv", [{"t_s": a, "h1_m": b, "theta1_rad": c}
                                                       for a, b, c in zip(t, h1, th1)]))
    summary = _header(
        "fig14", quick, t0, files, [rec], run=_small(rec), theta0_deg=math.degrees(FIG14_THETA0),
        departure_time_h_s=dep_h, departure_time_theta_s=dep_t,
        middle_max_abs_h_m=float(np.max(np.abs(h1))), middle_max_abs_theta_deg=float(np.degrees(np.max(np.abs(th1)))),
        symmetry_defect_theta={f"{i},{j}": v for (i, j), v in defect.items()},
        middle_at_rest_whole_run=bool(rest),
        middle_growth_rate_per_s=sigma_mid,
        middle_predicted_time_to_0p1deg_s=t_visible,
        paper="an unstable solution where the middle harvester does not move; round-off will break it",
    )
    _write_summary(out, "fig14", summary)
    return summary


# --------------------------------------------------------------------------------------------------
# sensitivity to δ and N


def choose_delta(rows: Sequence[dict[str, Any]], tol: float = 0.02) -> dict[str, Any]:
    """The default Krasny δ/Δx from a δ study: rows with ``delta_over_dx``, ``mean_power_W`` and
    ``pitch_amplitude_deg`` (per-harvester lists or scalars) and ``classification``.

    Only steady LCO rows count. A δ is on a plateau when its mean power and pitch amplitude both lie
    within ``tol`` (relative) of those of a neighbouring δ of the study. The choice is the plateau
    member closest to δ = Δx (in log δ; the smaller on a tie); with no plateau δ = Δx is kept and
    ``converged`` is False.
    """
    if not 0 < tol < 1:
        raise ValueError(f"tol must lie in (0, 1), got {tol}")
    ok = sorted((r for r in rows if r.get("classification") == "lco"), key=lambda r: r["delta_over_dx"])
    d = np.array([float(r["delta_over_dx"]) for r in ok])
    p = np.array([float(np.nanmean(r["mean_power_W"])) for r in ok])
    a = np.array([float(np.nanmean(r["pitch_amplitude_deg"])) for r in ok])
    plateau = []
    for i in range(d.size):
        for j in (i - 1, i + 1):
            if 0 <= j < d.size and abs(p[i] / p[j] - 1) <= tol and abs(a[i] / a[j] - 1) <= tol:
                plateau.append(float(d[i]))
                break
    if plateau:
        choice = min(plateau, key=lambda x: (abs(math.log(x)), x))
        why = (f"δ/Δx = {choice:g}: on the plateau {plateau} where mean power and pitch amplitude change by "
               f"≤ {100 * tol:g} % between neighbouring δ; closest to one element length")
        return {"delta_over_dx": choice, "converged": True, "plateau": plateau, "tol": tol, "reason": why}
    why = (f"no two neighbouring steady δ values agree within {100 * tol:g} % "
           f"({d.size} steady runs): δ = Δx kept (MODEL.md's default), results depend on δ")
    return {"delta_over_dx": 1.0, "converged": False, "plateau": [], "tol": tol, "reason": why}


def _sensitivity_specs(quick: bool) -> tuple[list[RunSpec], list[RunSpec]]:
    panels, steps = _settings(quick)
    ns = QUICK_PANELS_STUDY if quick else PANELS_STUDY
    ds = [RunSpec("bif", 2, 1.0, SENSITIVITY_SPEED, steps, panels, float(dl), wake_chords=_chords(quick))
          for dl in DELTAS]
    # equal simulated time at every N (Δt = Δx/U ∝ 1/N): steps ∝ N, as in the paper's Table 4
    nsp = [RunSpec("bif", 2, 1.0, SENSITIVITY_SPEED, round(steps * nn / panels), nn, 1.0, wake_chords=_chords(quick))
           for nn in ns]
    return ds, nsp


def sensitivity(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Mean power and pitch LCO amplitude at d/b = 1, 8.7 m/s against the Krasny core δ (0.5, 1, 2,
    5 Δx at N = 30) and against N (20, 30, 40 at δ = Δx, equal simulated time), from the ±20 mm start;
    the default δ chosen from it (:func:`choose_delta`). Writes ``sensitivity.csv``,
    ``sensitivity_delta.png``, ``sensitivity_panels.png`` and ``sensitivity_summary.json``."""
    from . import plotting as pl

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sd, sn = _sensitivity_specs(quick)
    recs = _run_specs(sd + sn, out, executor)
    rd, rn = recs[: len(sd)], recs[len(sd):]
    rows = []
    for study, rr, ss in (("delta", rd, sd), ("panels", rn, sn)):
        for r, s in zip(rr, ss):
            rows.append({"study": study, "delta_over_dx": s.delta_over_dx, "panels": s.panels, "steps": s.steps,
                         "status": r["status"], "classification": r["classification"], "steady": r["steady"],
                         "pitch_amplitude_deg": r["pitch_amplitude_deg"], "pitch_max_abs_deg": r["pitch_max_abs_deg"],
                         "voltage_amplitude_V": r["voltage_amplitude_V"],
                         "mean_power_mW": [1e3 * p for p in r["mean_power_W"]], "mean_power_W": r["mean_power_W"],
                         "frequency_Hz": r["frequency_Hz"], "window": r["window"] or [np.nan, np.nan],
                         "wall_s": r["wall_s"], "file": Path(r["path"]).name})
    files = [_write_csv(out / "sensitivity.csv", [{k: v for k, v in r.items() if k != "mean_power_W"} for r in rows])]
    q = " [QUICK placeholder]" if quick else ""
    p0 = round(1e3 * PAPER["max_power"][1][1], 6)
    for study, key, xlabel, logx in (("delta", "delta_over_dx", "Krasny core δ / Δx (–)", True),
                                     ("panels", "panels", "elements per plate N (–)", False)):
        sel = [r for r in rows if r["study"] == study]
        x = np.array([r[key] for r in sel], dtype=float)
        steady = np.array([r["classification"] == "lco" for r in sel])
        fig = _new_figure(figsize=(11.0, 4.2), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2)
        for ax, col, ylabel in ((ax1, "mean_power_mW", "mean power per harvester (mW)"),
                                (ax2, "pitch_max_abs_deg", "peak pitch |θ| over the window (deg)")):
            y = np.array([_nanmean(r[col]) for r in sel], dtype=float)
            ax.plot(x, y, "-", color="k", lw=0.8)
            # a legend entry only for what is drawn (an empty "steady LCO" had one in quick mode)
            ax.plot(x[steady], y[steady], "o", color="k", label=pl._data_label("steady LCO", y[steady]))
            ax.plot(x[~steady], y[~steady], "o", mfc="none", color="0.4",
                    label=pl._data_label("not steady / stopped (last quarter of run)", y[~steady]))
            stopped = np.array([r["status"] != "completed" for r in sel]) & ~np.isfinite(y)
            if col == "mean_power_mW":
                ax.axhline(p0, ls="--", color="tab:red", lw=0.9, label=f"paper, {p0:.5g} mW")
            else:
                ax.axhline(PAPER["model_md_8p7"]["pitch_max_abs_deg"], ls="--", color="tab:green", lw=0.9,
                           label="MODEL.md reference, 17° (peak |θ|)")
            from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

            if logx:
                ax.set_xscale("log")
                # explicit limits: with no analysable run (quick mode) there is no data to autoscale on
                ax.set_xlim(x.min() / 1.25, x.max() * 1.25)
                # log minor labels ran together: "3×10⁰4×10⁰"
                ax.xaxis.set_minor_locator(NullLocator())
                ax.xaxis.set_minor_formatter(NullFormatter())
            # a tick at each δ or N run, written plainly (N is an integer: none between)
            ax.xaxis.set_major_locator(FixedLocator(sorted(set(x.tolist()))))
            ax.xaxis.set_major_formatter(lambda v, _: f"{v:g}")
            if stopped.any():  # no value to draw: in a grey band below the values, at their x
                _mark_without_value(ax, x[stopped], "stopped (plates touched / fault): no value")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize="x-small")
        fixed = f"N = {sd[0].panels}" if study == "delta" else "δ = Δx"
        fig.suptitle(f"Sensitivity to {'δ' if study == 'delta' else 'N'}: 2 vertical harvesters, d/b = 1, "
                     f"U∞ = {SENSITIVITY_SPEED} m/s, {fixed}, ±20 mm start{q}")
        files.append(pl.save(fig, out / f"sensitivity_{study}.png"))
    choice = choose_delta([r for r in rows if r["study"] == "delta"])
    summary = _header("sensitivity", quick, t0, files, recs, speed=SENSITIVITY_SPEED, d_over_b=1.0,
                      rows=[{k: v for k, v in r.items()} for r in rows], chosen_delta=choice,
                      paper_mean_power_mW=p0, model_md_reference=PAPER["model_md_8p7"])
    _write_summary(out, "sensitivity", summary)
    return summary


# --------------------------------------------------------------------------------------------------
# everything


def _nanmean(x: Any) -> float:
    a = np.asarray(x, dtype=float)
    return float(np.nanmean(a)) if np.any(np.isfinite(a)) else float("nan")


def _fmt(x: Any, f: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return format(x, f)


def reproduction_table(s: dict[str, Any]) -> str:
    """Markdown table, paper beside ours, from :func:`reproduce_all`'s summary (for REPRODUCTION.md)."""
    lines = ["| quantity | paper | ours | note |", "|---|---|---|---|"]
    quick = any(v.get("quick") for v in s.values() if isinstance(v, dict) and "quick" in v)
    tag = " (QUICK placeholder)" if quick else ""
    for fig in ("fig10", "fig12"):
        if fig not in s:
            continue
        for case, c in s[fig]["cases"].items():
            if fig == "fig10":
                lines.append(f"| Hopf speed, {case} (m/s) | {c['paper_flutter_speed']} (linear flutter) | "
                             f"{_fmt(c.get('hopf_speed'))} ({c.get('hopf_method')}; linear flutter "
                             f"{_fmt(c.get('linear_flutter_speed'))}; A² fit of steady LCOs "
                             f"{_fmt(c.get('hopf_speed_a2'))}, of predicted amplitudes "
                             f"{_fmt(c.get('landau_amplitude_hopf_speed'))}) | "
                             f"vs linear {_fmt(c.get('hopf_rel_diff_linear'), '+.2%')}, vs paper {_fmt(c.get('hopf_rel_diff'), '+.2%')}, {c['lco_runs']}/{c['runs']} steady, "
                             f"collided at {c['collided_speeds']}{tag} |")
            else:
                lines.append(f"| max mean power, {case} | {c['paper_max_power_mW']:.6g} mW at "
                             f"{c['paper_max_power_speed']} m/s | {_fmt(c.get('max_power_mW'))} mW at "
                             f"{_fmt(c.get('max_power_speed'))} m/s | rel. diff {_fmt(c.get('max_power_rel_diff'), '+.1%')}"
                             f"{'' if c.get('max_power_from_steady_runs', True) else ', from unsettled runs'}{tag} |")
    if "fig11" in s:
        f = s["fig11"]
        sb = ", ".join(f"{d['ratio']:.3g}" for d in f["sidebands"]) or "none"
        lines.append(f"| frequency content at 9.4 m/s, d/b = 1 | sidebands at 2 and 3/2 f₀ | f₀ = "
                     f"{_fmt(f['fundamental_Hz'])} Hz, peaks at {sb} f₀ | steady: {f['steady']}{tag} |")
    if "fig13" in s:
        m = s["fig13"]["motion_symmetry"]
        lines.append(f"| symmetry, d/b = 1, 9.4 m/s, Fig. 13 start | symmetrises | defect θ "
                     f"{_fmt(m['theta']['first'], '.2g')} → {_fmt(m['theta']['last'], '.2g')}, h "
                     f"{_fmt(m['h']['first'], '.2g')} → {_fmt(m['h']['last'], '.2g')} | tends to symmetry: "
                     f"{s['fig13']['tends_to_symmetry']}{tag} |")
    if "fig14" in s:
        f = s["fig14"]
        dep = f["departure_time_theta_s"]

        def when(key: str) -> str:
            v = dep.get(key)
            return "never" if v is None else f"at {v:.4g} s"

        lines.append(f"| middle plate of 3, θ0 = {f['theta0_deg']:g}° | stays at rest (unstable) | pitch beyond "
                     f"1e-6 rad {when('1e-06 rad')}, beyond 0.1° {when(f'{math.radians(0.1):g} rad')}, in a "
                     f"{_fmt(f['run']['time_s'])} s run; max pitch {_fmt(f['middle_max_abs_theta_deg'], '.2g')}° | "
                     f"{f['run']['classification']}{tag} |")
    if "sensitivity" in s:
        c = s["sensitivity"]["chosen_delta"]
        lines.append(f"| default δ | — | {c['delta_over_dx']:g} Δx | {c['reason']}{tag} |")
    return "\n".join(lines) + "\n"


def reproduce_all(out: str | os.PathLike, quick: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Every figure and the sensitivity study; writes ``summary.json`` (all numbers, run times and
    the total) and ``reproduction_table.md`` into ``out``."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s: dict[str, Any] = {}
    # one pool for every figure (spawning workers costs seconds)
    with _own_pool(2) if executor is None else contextlib.nullcontext(executor) as pool:
        for name, f in (("fig10", reproduce_fig10), ("fig12", reproduce_fig12), ("fig11", reproduce_fig11),
                        ("fig13", reproduce_fig13), ("fig14", reproduce_fig14), ("sensitivity", sensitivity)):
            s[name] = f(out, quick=quick, executor=pool)
    s["total_wall_s"] = time.perf_counter() - t0
    # the cold cost: each distinct run's own compute time once (Figs 10 and 12, 11 and 13 share runs)
    runs = {k: v for f in s.values() if isinstance(f, dict) for k, v in f.get("run_compute_s", {}).items()}
    s["distinct_runs"] = len(runs)
    s["distinct_runs_compute_s"] = float(np.nansum(list(runs.values()))) if runs else 0.0
    # what this summary times: the post-flutter part of `reproduce all` (Table 3 and Fig. 8 write their own CSVs)
    s["command"] = "aeroharvest reproduce all" + (" --quick" if quick else "") + ": figs 10-14 and sensitivity"
    (out / "summary.json").write_text(json.dumps(jsonable(s), indent=2) + "\n")
    (out / "reproduction_table.md").write_text(reproduction_table(s))
    return s
