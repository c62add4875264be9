"""The strongly coupled simulation: UVLM aerodynamics + piezoelastic harvesters + Hamming's method.

Each step (MODEL.md, "Time integration and coupling", paper §4):

1. convect every wake vortex with its velocity at t_n (explicit Euler), then freeze the wake;
2. iterate structure → plate poses → circulations and loads → structure (Hamming's corrector) until the
   state changes by less than ``tol``, relative;
3. evaluate the loads once more at the accepted state, and shed its vortices.

The first three steps are RK4 (the impulsive start from rest, with the starting vortex shed as usual).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import threading
import time as _time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import checks
from ._errors import PicklableError
from ._version import __version__
from .aero import Aerodynamics, poses
from .circuit import phi
from .circuit import voltage as exact_voltage
from .hamming import ConvergenceError, Hamming
from .layout import MAX_PANELS, Layout
from .results import VARIABLES, Result, build_dataset
from .structure import ArrayStructure

RHO_AIR = 1.225  # kg/m³ (MODEL.md)


def wake_passing_hint(layout: Layout, panels: int, delta_plate: float = 0.0) -> str:
    """A hint for runs whose coupling fails when a wake passes another plate (a tandem row) and that
    have no plate core (``delta_plate``, m) yet, else ""."""
    from . import (
        flutter_linear as fl,  # its rest geometry and flat wakes (only when a run has failed)
    )

    if layout.n < 2 or delta_plate:
        return ""
    dx = min(h.chord for h in layout.harvesters) / panels
    extent = float(np.ptp(layout.positions[:, 0])) + 2 * max(h.chord for h in layout.harvesters)
    slots = max(2, math.ceil(extent / dx))
    if slots > 100_000:  # a row too long to lay out a flat wake for a message (it would take gigabytes)
        return ""
    geo = fl.geometry(layout, panels, slots, dx, check=False)
    cut = fl.wake_cuts(layout, geo)
    if cut is None:
        return ""
    return (f". The wake of harvester {cut[0]} passes harvester {cut[1]}: its vortices go by the control points, "
            f"where the plate kernel is singular, and the coupling can diverge; a small plate core "
            f"(delta_plate, e.g. {0.05 * dx:.3g} m = 0.05 Δx; it moves the flutter speed a little) lets such runs "
            f"through (more coupling iterations, max_iterations, did not: a tandem row at a gap of 2 semichords, "
            f"N = 10, failed at 60 as at 30)")


class SimulationError(PicklableError, RuntimeError):
    """A run that stopped early: divergence, a bound exceeded, plates touching, or no convergence.

    ``result`` holds the run up to the fault and can be saved: up to the last good step after a NaN,
    a failed convergence or a failure of the core; including the offending step when a bound was
    exceeded or the plates touched (its state is finite, and shows the violation).
    """

    def __init__(self, message: str, result: Result, physical: bool = True) -> None:
        super().__init__(message)
        self.result = result
        #: True when the flow itself stopped the run (divergence, a bound, touching plates, no
        #: convergence): an outcome of the case. False for a failure of the machinery (out of memory,
        #: an error in the core), which a sweep treats as a failed point to retry.
        self.physical = physical


@dataclass(frozen=True)
class Timing:
    """Wall time (s) spent in the Rust core and in total, for the overhead figures."""

    total: float
    core: float
    steps: int


def default_dt(layout: Layout, speed: float, panels: int) -> float:
    """Δt = Δx/U∞ with Δx the (smallest) element length c/N (s)."""
    dx = min(h.chord for h in layout.harvesters) / panels
    return dx / speed


def default_delta(layout: Layout, panels: int) -> float:
    """Krasny core δ = Δx, one element length (m)."""
    return min(h.chord for h in layout.harvesters) / panels


def _cores(layout: Layout, panels: int, delta, delta_plate) -> tuple[float, float]:
    """The wake's and the plates' Krasny cores (m), checked: δ defaults to Δx, and neither may be
    wider than the smallest chord (it would smear a plate's whole bound circulation)."""
    chord = min(h.chord for h in layout.harvesters)
    unit = "m (at most the chord)"
    delta = default_delta(layout, panels) if delta is None else checks.real("delta", delta, 0.0, chord, unit=unit)
    return delta, checks.real("delta_plate", delta_plate, 0.0, chord, unit=unit)


def _positive(name: str, x, unit: str) -> float:
    return checks.real(name, x, 0.0, None, unit=unit, lo_open=True)


_count = checks.integer


def _states(name: str, x, k: int, cols: Sequence[int], default: float = 0.0) -> np.ndarray:
    if x is None:
        return np.full((k, cols[0]), default)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, one row per harvester, got {x!r}") from None
    if a.ndim == 1 and k == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[0] != k or a.shape[1] not in cols:
        allowed = " or ".join(f"({k}, {c})" for c in cols)
        raise ValueError(f"{name} must have shape {allowed} (one row per harvester), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _check_initial_state(layout: Layout, q: np.ndarray, max_plunge: float, max_pitch: float, min_gap: float):
    """The bounds and the contact test of every step hold at step 0 too: say so before it runs."""
    for i, (h, th) in enumerate(q[:, :2]):
        if abs(h) > max_plunge:
            raise ValueError(f"q0[{i}]: plunge |h| = {abs(h):.4g} m exceeds max_plunge = {max_plunge:.4g} m")
        if abs(th) > max_pitch:
            raise ValueError(f"q0[{i}]: pitch |theta| = {abs(th):.4g} rad exceeds max_pitch = {max_pitch:.4g} rad")
    if layout.n > 1:
        d, i, j = layout.closest_pair(q)
        if d < min_gap:
            raise ValueError(f"q0 puts harvesters {i} and {j} {d:.4g} m apart, closer than min_gap = "
                             f"{min_gap:.4g} m (they would count as touching)")


class _StateScale:
    """Relative change of the corrector iterate, per state variable, against the largest magnitude
    that variable has reached so far in the run (its amplitude), not its instantaneous value: a
    plunge or pitch passing through zero must not make the 1e-10 tolerance unreachable."""

    def __init__(self, y0: np.ndarray) -> None:
        self.scale = np.max(np.abs(y0), axis=0)

    def update(self, y: np.ndarray) -> None:
        np.maximum(self.scale, np.abs(y).max(axis=0), out=self.scale)

    def __call__(self, delta: np.ndarray, y: np.ndarray) -> float:
        # Called at every corrector iteration: array methods and one masked divide (the same values
        # as np.where, in a third of the time).
        scale = np.maximum(self.scale, np.abs(y).max(axis=0))
        err = np.abs(delta).max(axis=0)
        rel = np.divide(err, scale, out=err.copy(), where=scale > 0.0)
        return float(rel.max())


def simulate(
    layout: Layout,
    speed: float,
    steps: int,
    *,
    panels: int = 30,
    dt: float | None = None,
    delta: float | None = None,
    delta_plate: float = 0.0,
    rho: float = RHO_AIR,
    q0: ArrayLike | None = None,
    qdot0: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iterations: int = 20,
    snapshots: Sequence[int] = (),
    max_plunge: float | None = None,
    max_pitch: float = math.radians(60.0),
    min_gap: float | None = None,
    progress: bool = False,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
    circuit: str = "auto",
    wake_solver: str = "auto",
    wake_tol: float = 1e-10,
    wake_chords: float | None = None,
    attrs: Mapping[str, str | int | float] | None = None,
) -> Result:
    """Simulate an array of harvesters in a uniform stream.

    Parameters
    ----------
    layout : harvesters and their rest positions (see :func:`aeroharvest.vertical`).
    speed : free-stream speed U∞ (m/s), 0.001 to 10⁴; beyond Mach 0.3 (102 m/s) the run warns: the model is
        incompressible.
    steps : number of time steps, 1 to 10,000,000.
    panels : elements N per plate, 2 to 1000 (one element, a lumped vortex, does not converge at the default tol).
    dt : time step (s), 1e-9 to 1000; default Δx/U∞. The run warns (and its stop messages say so) when Δt exceeds
        2Δx/U∞, or gives fewer than 20 steps per period of the fastest structural mode, as the default
        does at low speeds (below about 3 m/s at N = 10 for the paper's harvester).
    delta : Krasny core (m) at wake vortices; default Δx.
    delta_plate : core (m) at points on the plates; default 0 (singular kernel).
    rho : air density (kg/m³), in (0, 10⁵].
    q0 : initial (h, θ, V) per harvester, shape (K, 3), in (m, rad, V); default 0.
    qdot0 : initial (ḣ, θ̇) per harvester, shape (K, 2) or (K, 3) (a V̇ column is ignored: the circuit
        is first order), in (m/s, rad/s); default 0.
    tol : relative tolerance of the coupling iteration, in (0, 1e-3].
    max_iterations : coupling iterations allowed per step, 1 to 1000.
    snapshots : steps (each in [0, ``steps``]) at which to store the wake; a run that stops (a bound, touching plates, no
        convergence, a NaN) before the last of them also keeps the wake of the step where it stopped.
    max_plunge : |h| bound (m) that stops the run; default one chord.
    max_pitch : |θ| bound (rad) that stops the run, in (0, π/2]; default 60°.
    min_gap : plate-to-plate distance (m, > 0) that counts as touching; default Δx/4.
    progress : show a progress bar (steps/s and wake size).
    checkpoint : file to which the full state is saved (atomically) every ``checkpoint_every`` steps
        and/or every ``checkpoint_seconds`` of wall time, and at Ctrl-C (SIGINT, in the main thread,
        while Python's default handler is installed: the step in progress is finished and saved, then
        KeyboardInterrupt is raised; a second Ctrl-C stops at once; one during the last step lets the
        run complete, and a fault in that step stops it as usual); likewise at SIGTERM or SIGHUP
        (while their handlers are the default), which then raise :class:`RunTerminated`, a
        SystemExit of status 143 or 129; :func:`resume` continues from it. A completed run writes its
        last step there too, so that ``resume(checkpoint, steps=more)`` can extend it.
        Its directory must exist and be writable, and a file already there must be a checkpoint (which
        the run replaces): a result or any other file is a ValueError (checked before step 1).
    checkpoint_every : write the checkpoint every this many steps (1 to 10,000,000).
    checkpoint_seconds : write the checkpoint every this many seconds of wall time (> 0). With
        neither given, a checkpoint is written every 1000 steps; both need ``checkpoint``.
    circuit : how the piezoelectric circuit C_eq V̇ + V/R + λḣ = 0 is integrated. "hamming" keeps it in
        Hamming's method (the paper's scheme), which is stable only for Δt < 1.29 R C_eq; "exact" solves
        it exactly over each step (exponential integrator, ḣ cubic in the step: fourth order); "auto" (default) uses
        "exact" for the harvesters with Δt > 0.5 R C_eq and "hamming" for the others.
    wake_solver : "auto" (default), "direct" or "fmm": how wake-induced velocities are summed. "auto"
        takes the fast multipole method where it is cheaper (measured): once the wake holds
        ``_core.FMM_AUTO_CROSSOVER_CORE`` (3,000) vortices, both for the plate points (singular
        kernel) and for the wake's convection (Krasny core, carried into the far field by the FMM's
        core correction). One tree per step serves both.
    wake_tol : relative tolerance of the FMM (1e-13 to 1e-6): the wake's FMM velocities are within
        ``wake_tol`` × max |velocity| of the direct sum (the exact guarantee: ``aeroharvest.kernels``). 1e-10 is far below any modelling error;
        1e-6 makes whole-wake two-harvester runs 1.2–1.5× faster (BENCHMARKS.md, "Simulator").
    wake_chords : optional far-wake cutoff, in chords (≥ 1) downstream of each plate; vortices beyond it are
        merged into one far vortex per plate (Kelvin's theorem is kept). An approximation outside
        MODEL.md, off by default; see REPRODUCTION.md for its measured effect.
    attrs : your own global attributes for the result file (str, int or float values; e.g. a run
        label), kept through checkpoints and :func:`resume`.

    Returns
    -------
    Result, with time histories in SI units.

    Raises
    ------
    ValueError
        an argument out of its range (the message names it and the range), checked before step 1;
        TypeError for a ``layout`` that is not a :class:`~aeroharvest.Layout`.
    SimulationError
        on divergence, a bound, touching plates or no convergence; its ``result`` holds the run up
        to there.
    KeyboardInterrupt
        at Ctrl-C, after the checkpoint (if any) is written.
    RunTerminated
        at SIGTERM or SIGHUP in a run with a checkpoint, after writing it.

    Warns
    -----
    AtRestWarning
        a start at rest (``q0`` and ``qdot0`` zero) in a uniform stream: nothing will move.
    UserWarning
        a coarse Δt (see ``dt``), or a speed beyond Mach 0.3.
    """
    case = _checked_case(layout, speed, steps, panels, dt, delta, delta_plate, rho, q0, qdot0, tol, max_iterations,
                         snapshots, max_plunge, max_pitch, min_gap, circuit, wake_solver, wake_tol, wake_chords, attrs)
    checks.flag("progress", progress)
    run = _Run(layout, case)
    _warn_at_start(run, case)
    return run.execute(progress, _Checkpointer.make(checkpoint, checkpoint_every, checkpoint_seconds))


#: Fewer steps than this per period of the fastest structural mode and the time integration, not
#: the flow, decides the motion (at U∞ = 1 m/s, N = 10, the default Δt = Δx/U∞ gives 8 steps per
#: period and a plunge decay rate 1.8× too large; measured against Δt = 0.005 s).
MIN_STEPS_PER_PERIOD = 20


def shortest_period(layout: Layout) -> float:
    """Period (s) of the fastest in-vacuo plunge–pitch mode of any harvester: with the short-circuit
    stiffness, and also with the open circuit's, k_h + λ²/(l C_eq), where the circuit holds its charge
    over that period (R C_eq ω ≥ 1): a strong coupling stiffens the plunge (λ = 1 N/V gives 3.1 ms
    for the Erturk harvester, whose own coupling adds 0.9 % to k_h)."""
    def fastest(m: np.ndarray, k: np.ndarray) -> float:
        return math.sqrt(float(np.max(np.linalg.eigvals(np.linalg.solve(m, k)).real)))

    w = 0.0
    for h in layout.harvesters:
        m, k = h.M[:2, :2], h.K[:2, :2].copy()
        w = max(w, fastest(m, k))
        k[0, 0] += h.lam**2 / (h.span * h.C_eq)
        w_open = fastest(m, k)
        if h.rc_time * w_open >= 1.0:
            w = max(w, w_open)
    return 2.0 * math.pi / w


def _coarse_dt(layout: Layout, case: dict) -> str | None:
    """Why Δt is too coarse for a trustworthy run, or None: Δt well above Δx/U∞ (allowed, but far from
    the scheme of MODEL.md), or too few steps per structural period (at low speeds, where Δx/U∞ is long)."""
    dx = min(h.chord for h in layout.harvesters) / case["panels"]
    ratio = case["dt"] * case["speed"] / dx
    if ratio > 2.0:
        return (f"dt = {case['dt']:.4g} s is {ratio:.3g} x the element transit time dx/U = "
                f"{dx / case['speed']:.4g} s: the wake is shed that many elements apart and the results are "
                "not converged in time (MODEL.md takes dt = dx/U, the default)")
    period = shortest_period(layout)
    per = period / case["dt"]
    if per < MIN_STEPS_PER_PERIOD:
        return (f"dt = {case['dt']:.4g} s gives only {per:.3g} steps per period of the fastest structural mode "
                f"({period:.4g} s; at least {MIN_STEPS_PER_PERIOD} are needed): the time integration, not the flow, "
                f"decides the motion; pass dt <= {period / MIN_STEPS_PER_PERIOD:.3g} s (the default dx/U is long "
                "at low speeds)")
    return None


#: Added (apparent) inertia of the fluid over the plate's own from which stop messages name it, and
#: from which the run warns at its start. Measured with the Erturk harvester at 5 m/s, N = 10, with
#: max_iterations = 1000 (air: 0.05, 6 coupling passes per step): smooth up to 0.855 (16 passes, 1,500
#: steps); at 0.896 (22 passes) a step-to-step oscillation of θ larger than its amplitude by step
#: 1,200; NaN at step 311 at 0.936, at step 181 at 0.977, at step 117 at 1.04, though every step's
#: iteration converged. With the default 20 passes ρ = 24 (0.977) stops at its corrector. A close
#: array goes sooner: the paper's pair at d/b = 1 is smooth at 0.733 and NaN at step 404 at 0.774.
HEAVY_FLUID_RATIO = 0.5
HEAVY_FLUID_WARN = 0.7


def _heavy_fluid(layout: Layout, rho: float) -> tuple[float, str] | None:
    """(ratio, why) where the fluid's added inertia — ρπb² in plunge, ρπb⁴(1/8 + a²) in pitch about the
    reference point (thin-aerofoil theory's apparent mass) — is at least HEAVY_FLUID_RATIO of a
    harvester's own (m + m_f, I_p); else None."""
    worst = None
    for i, h in enumerate(layout.harvesters):
        mass, inertia = rho * math.pi * h.b**2, rho * math.pi * h.b**4 * (0.125 + h.a**2)
        r, what = max((mass / (h.m + h.m_f), (f"in plunge rho*pi*b^2 = {mass:.4g} kg/m against m + m_f = "
                                              f"{h.m + h.m_f:.4g} kg/m")),
                      (inertia / h.I_p, (f"in pitch rho*pi*b^4*(1/8 + a^2) = {inertia:.4g} kg m against I_p = "
                                         f"{h.I_p:.4g} kg m")))
        if r >= HEAVY_FLUID_RATIO and (worst is None or r > worst[0]):
            worst = (r, (f"the fluid's added inertia is {r:.3g} x harvester {i}'s own ({what}, rho = {rho:g} kg/m^3): "
                        "MODEL.md's coupling of structure and flow, made for air (0.05), needs more passes of its "
                        "iteration per step as this grows (raise max_iterations), and from about 0.9 for one "
                        "harvester (0.77 for a close pair) its time stepping is unstable however many passes "
                        "(measured: a step-to-step oscillation, then NaN; a fluid far denser than air, or a very light "
                        "plate); the linear flutter analysis has no such limit"))
    return worst


def _check_memory(steps: int, k: int) -> None:
    """Refuse a run whose time histories (allocated before step 1) would not fit in memory."""
    need = 8 * len(RECORDS) * (steps + 1) * k
    try:
        have = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not every platform says
        return
    if need > 0.4 * have:
        raise ValueError(
            f"steps = {steps} with {k} harvester(s) needs {need / 2**30:.3g} GiB for the time histories alone, "
            f"more than 40 % of this machine's {have / 2**30:.3g} GiB: run fewer steps (a long run can go on "
            f"from its checkpoint in a new run with the final state as q0), or on a larger machine")


#: The flow model is incompressible (MODEL.md): beyond Mach 0.3 in air at 15 °C (340 m/s) it is not.
MAX_INCOMPRESSIBLE_SPEED = 0.3 * 340.0


class AtRestWarning(UserWarning):
    """A run starts at rest, so nothing will move (sweeps say it once, not per point)."""


_quiet = threading.local()


@contextlib.contextmanager
def at_rest_said() -> Iterator[None]:
    """Within it, this thread's runs do not give :class:`AtRestWarning` (a sweep has said it once for all
    its points). A switch of the thread, where a warning filter would be the process's: the points of
    a threaded Dask worker run side by side."""
    before = getattr(_quiet, "at_rest", False)
    _quiet.at_rest = True
    try:
        yield
    finally:
        _quiet.at_rest = before


def starts_at_rest(q0: ArrayLike, qdot0: ArrayLike) -> bool:
    """True when every initial (h, θ, V) and (ḣ, θ̇) is zero: flat plates at rest in a uniform stream
    feel no load, so nothing moves."""
    return not np.any(q0) and not np.any(qdot0)


def _warn_at_start(run: _Run, case: dict) -> None:
    """Say when the run starts that Δt is too coarse (:func:`_coarse_dt`), that the fluid is too heavy
    for the coupling (:func:`_heavy_fluid`), that the speed is beyond the incompressible model (often
    a unit slip: km/h, mm/s), or that nothing will move (a start at rest: the mean power of any speed
    is then 0 W)."""
    if run.coarse_dt:
        warnings.warn(run.coarse_dt, stacklevel=3)
    if run.heavy is not None and run.heavy[0] >= HEAVY_FLUID_WARN:
        warnings.warn(run.heavy[1], stacklevel=3)
    if starts_at_rest(case["q0"], case["qdot0"]) and not getattr(_quiet, "at_rest", False):
        warnings.warn("q0 and qdot0 are zero: flat plates at rest in a uniform stream feel no load, so nothing will "
                      "move at any speed (0 W); give an initial perturbation, e.g. q0=[[0.01, 0, 0]] * n (1 cm of "
                      "plunge; in a case file, initial.h)", AtRestWarning, stacklevel=3)
    if case["speed"] > MAX_INCOMPRESSIBLE_SPEED:
        warnings.warn(f"speed = {case['speed']:g} m/s is beyond Mach 0.3 ({MAX_INCOMPRESSIBLE_SPEED:g} m/s in air), "
                      "where the incompressible flow model does not hold (is the speed in m/s?)", stacklevel=3)


def check_arguments(layout: Layout, speed: float, steps: int, **kwargs) -> None:
    """The checks :func:`simulate` makes of its physical and numerical arguments before its first step,
    without running anything (not those of ``checkpoint*`` and ``progress``, which a case does not
    set): raises ValueError (TypeError for a wrong layout or an unknown keyword) naming the argument,
    as ``simulate(layout, speed, steps, **kwargs)`` would. Warns of nothing."""
    import inspect

    a = inspect.signature(simulate).bind(layout, speed, steps, **kwargs)
    a.apply_defaults()
    _checked_case(*(a.arguments[name] for name in inspect.signature(_checked_case).parameters))


def _checked_case(layout, speed, steps, panels, dt, delta, delta_plate, rho, q0, qdot0, tol, max_iterations,
                  snapshots, max_plunge, max_pitch, min_gap, circuit, wake_solver, wake_tol, wake_chords,
                  attrs) -> dict:
    """Every argument of :func:`simulate` that describes the run, checked: the run's case dictionary."""
    if not isinstance(layout, Layout):
        raise TypeError(f"layout must be an aeroharvest.Layout, got {type(layout).__name__}")
    case = _validated_case(layout, speed, steps, panels, dt, delta, delta_plate, rho, q0, qdot0, tol,
                           max_iterations, snapshots, max_plunge, max_pitch, min_gap, circuit)
    _check_memory(case["steps"], layout.n)  # here too, so that a case or sweep point that loads can run
    case.update(_wake_options(wake_solver, wake_tol, wake_chords))
    if attrs is not None:
        user = _user_attrs(attrs)
        if user:  # no key at all without them: the case (and a sweep point's hash) stays as it was
            case["attrs"] = user
    return case


def resume(
    checkpoint: str | os.PathLike,
    *,
    steps: int | None = None,
    progress: bool = False,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
) -> Result:
    """Continue a run from a checkpoint written by :func:`simulate`; the result is bit-identical to
    an uninterrupted run (of the same aeroharvest version).

    Parameters
    ----------
    checkpoint : the checkpoint file; it keeps being updated as the run goes on (and at Ctrl-C), as
        in :func:`simulate`, and holds the last step once the run is complete.
    steps : run to this step instead of the case's (an integer from the checkpoint's step to
        10,000,000): a finished run's checkpoint is extended, e.g. to let a limit cycle settle, and
        the time histories are bit-identical to those of a run of ``steps`` steps from the start.
        Wake snapshots: the case's up to ``steps``, and, when the case kept the wake at its last
        step, the new last step's too (the command line's case always does). Default: the case's.
    progress : show a progress bar, from the checkpoint's step.
    checkpoint_every, checkpoint_seconds : when to update it, in steps (1 to 10,000,000) and seconds of
        wall time (> 0), as in :func:`simulate`; with neither, every 1000 steps (the intervals of
        the first run are not kept).

    Returns
    -------
    Result of the whole run, from step 0.

    Raises
    ------
    CheckpointError (a ValueError)
        a missing, damaged, incomplete or foreign file (the message says which).
    SimulationError, KeyboardInterrupt, RunTerminated
        as :func:`simulate`.

    Warns
    -----
    UserWarning
        a checkpoint written by another aeroharvest version (the result may then differ in its
        last bits from an uninterrupted run of either).
    """
    from .checkpoint import load_checkpoint

    checks.flag("progress", progress)
    state = load_checkpoint(checkpoint)
    layout = _check_restored(state, checkpoint)
    if steps is not None:
        steps = _count(f"steps (the checkpoint is at step {state.step})", steps, state.step, 10_000_000)
        state.case = _case_with_steps(state.case, steps)
    if state.version != __version__:
        import warnings

        warnings.warn(f"{checkpoint} was written by aeroharvest {state.version or '< 0.2.1'}, and is resumed by "
                      f"{__version__}: the result need not be bit-identical to an uninterrupted run of either",
                      UserWarning, stacklevel=2)
    _check_memory(state.case["steps"], layout.n)
    run = _Run(layout, state.case)
    run.restore(state)
    return run.execute(progress, _Checkpointer.make(checkpoint, checkpoint_every, checkpoint_seconds))


def _check_restored(st, path) -> Layout:
    """The checkpoint's case passes :func:`simulate`'s checks and its state fits that case, else
    CheckpointError: a checkpoint rewritten by other means (its checksum then holds) must not reach
    the core with a negative count or a history of the wrong length. Returns the case's layout."""
    from .checkpoint import CheckpointError

    c = st.case
    try:
        layout = layout_from_dict(c["layout"])
        _checked_case(layout, c["speed"], c["steps"], c["panels"], c["dt"], c["delta"], c["delta_plate"], c["rho"],
                      c["q0"], c["qdot0"], c["tol"], c["max_iterations"], c["snapshots"], c["max_plunge"],
                      c["max_pitch"], c["min_gap"], "auto", c.get("wake_solver", "auto"), c.get("wake_tol", 1e-10),
                      c.get("wake_chords"), c.get("attrs"))
        exact = c.get("circuit_exact", [False] * layout.n)
        if not (isinstance(exact, list) and len(exact) == layout.n and all(isinstance(e, bool) for e in exact)):
            raise ValueError(f"circuit_exact must be {layout.n} booleans, got {exact!r}")
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: its case does not pass simulate's checks ({type(e).__name__}: {e})") from None
    k, n = layout.n, st.step
    expect = {"hamming_y": (min(n + 1, 4), k, 5), "hamming_f": (min(n + 1, 3), k, 5), "poses": (k, 4),
              "far": (k,), "gamma": (k * c["panels"],), "scale": (5,)}
    got = {"hamming_y": st.hamming_y, "hamming_f": st.hamming_f, "poses": st.poses, "far": st.far,
           "gamma": st.gamma, "scale": st.scale}
    wrong = [f"{name} {np.shape(got[name])} (not {shape})" for name, shape in expect.items()
             if np.shape(got[name]) != shape]
    if not 0 <= n <= c["steps"]:
        wrong.insert(0, f"step {n} (not in [0, {c['steps']}])")
    if len({len(a) for a in st.wake}) > 1:
        wrong.append(f"wake arrays of lengths {[len(a) for a in st.wake]}")
    if wrong:
        raise CheckpointError(f"{path}: its state does not fit its case: {', '.join(wrong)}")
    return layout


def _case_with_steps(case: dict, steps: int) -> dict:
    """``case`` run to ``steps`` instead: its snapshots past ``steps`` dropped, and one at ``steps`` when it
    had one at its last step (as the command line keeps the final wake for its figure)."""
    snaps = [s for s in case["snapshots"] if s <= steps]
    if case["steps"] in case["snapshots"] and steps not in snaps:
        snaps.append(steps)
    return dict(case, steps=steps, snapshots=sorted(snaps))


#: Global attribute names that HDF5, netCDF or xarray give a meaning of their own.
_FORMAT_ATTRS = ("coordinates", "CLASS", "DIMENSION_LIST", "NAME", "REFERENCE_LIST")


def _netcdf4_round_trip(ds):
    """``ds`` written as NetCDF-4 (h5netcdf) and read back: in memory, or through a temporary file
    with an xarray that writes h5netcdf to files only (before 2025.8, below the pinned minimum;
    kept for environments that pin an older one regardless)."""
    import io
    import tempfile

    import xarray as xr

    try:
        body = bytes(ds.to_netcdf(engine="h5netcdf"))
    except ValueError:
        with tempfile.TemporaryDirectory() as d:
            ds.to_netcdf(Path(d) / "attrs.nc", engine="h5netcdf")
            return xr.load_dataset(Path(d) / "attrs.nc", engine="h5netcdf")
    return xr.load_dataset(io.BytesIO(body), engine="h5netcdf")


def _user_attrs(attrs) -> dict:
    """``attrs`` checked before any step runs: each one must come back from a NetCDF-4 file as given."""
    import xarray as xr

    from .results import RESERVED_ATTRS

    if not isinstance(attrs, Mapping):
        raise ValueError(f"attrs must be a mapping of names to str, int or float, got {type(attrs).__name__}")  # noqa: TRY004 (the boundary's rule: a ValueError naming the argument)
    out = {}
    for k, v in attrs.items():
        if not isinstance(k, str) or not k.isidentifier() or k.startswith("_"):
            raise ValueError(f"attrs: names must be identifiers (letters, digits, _) not starting with _, got {k!r}")
        if k in RESERVED_ATTRS or k in _FORMAT_ATTRS:
            raise ValueError(f"attrs: {k!r} is reserved (by aeroharvest or by the file format): "
                             f"{', '.join(RESERVED_ATTRS + _FORMAT_ATTRS)}")
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (str, int, float, np.integer, np.floating)):
            raise ValueError(f"attrs[{k!r}] must be a str, int or float (NetCDF attribute), got {v!r}")  # noqa: TRY004 (the boundary's rule: a ValueError naming the argument)
        if isinstance(v, (float, np.floating)) and not math.isfinite(v):
            raise ValueError(f"attrs[{k!r}] must be finite, got {v!r}")
        if isinstance(v, (int, np.integer)) and not -(2**63) <= int(v) < 2**63:
            raise ValueError(f"attrs[{k!r}] must fit a 64-bit integer, got {v!r}")
        if isinstance(v, str):
            try:
                v.encode("utf-8")
            except UnicodeEncodeError:
                raise ValueError(f"attrs[{k!r}] is not a valid (UTF-8 encodable) string: {v!r}") from None
        out[k] = v if isinstance(v, str) else (int(v) if isinstance(v, (int, np.integer)) else float(v))
    if out:  # the file must take them: try now, not after the run
        try:
            back = _netcdf4_round_trip(xr.Dataset(attrs=out)).attrs
        except Exception as e:  # noqa: BLE001 - whatever the writer refuses
            raise ValueError(f"attrs cannot be written to a NetCDF-4 file: {type(e).__name__}: {e}") from None
        bad = [k for k in out if back.get(k) != out[k]]
        if bad:
            raise ValueError(f"attrs: {', '.join(map(repr, bad))} would not read back as given")
    return out


def layout_from_dict(d: dict) -> Layout:
    """The layout stored in a case dictionary (``Result.case["layout"]``)."""
    from .harvester import Harvester

    return Layout([Harvester(**h) for h in d["harvesters"]], d["positions"])


def _wake_options(solver: str, tol: float, chords: float | None) -> dict:
    if solver not in ("auto", "direct", "fmm"):
        raise ValueError(f"wake_solver must be 'auto', 'direct' or 'fmm', got {solver!r}")
    tol = checks.real("wake_tol", tol, 1e-13, 1e-6)
    if chords is not None:
        chords = checks.real("wake_chords", chords, checks.WAKE_CHORDS_MIN, None, unit="chords")
    return {"wake_solver": solver, "wake_tol": tol, "wake_chords": chords}


#: Hamming's method with the corrector converged is stable on y' = −y/τ for Δt/τ < 1.29394 (the root
#: locus of its four-step recurrence, checked against the integrator in tests/test_circuit.py; rounded
#: down); "auto" hands the circuit to the exact integrator well before that.
HAMMING_STABLE_DT_OVER_TAU = 1.2939
EXACT_CIRCUIT_ABOVE = 0.5


def _circuit_mode(layout: Layout, dt: float, circuit: str) -> list[bool]:
    """Per harvester: True where the circuit is integrated exactly."""
    z = [dt / h.rc_time for h in layout.harvesters]
    if circuit == "auto":
        return [zi > EXACT_CIRCUIT_ABOVE for zi in z]
    if circuit == "exact":
        return [True] * layout.n
    if circuit == "hamming":
        for i, (zi, h) in enumerate(zip(z, layout.harvesters)):
            if zi >= HAMMING_STABLE_DT_OVER_TAU:
                raise ValueError(
                    f"dt = {dt:.4g} s makes the circuit of harvester {i} stiff for Hamming's method "
                    f"(dt/(R C_eq) = {zi:.3g} >= {HAMMING_STABLE_DT_OVER_TAU}); the largest stable dt is "
                    f"{HAMMING_STABLE_DT_OVER_TAU * h.rc_time:.4g} s. Use circuit='auto' or 'exact' to "
                    f"integrate the circuit exactly instead."
                )
        return [False] * layout.n
    raise ValueError(f"circuit must be 'auto', 'exact' or 'hamming', got {circuit!r}")


def _validated_case(layout, speed, steps, panels, dt, delta, delta_plate, rho, q0, qdot0, tol,
                    max_iterations, snapshots, max_plunge, max_pitch, min_gap, circuit="auto") -> dict:
    """Check every input before any step runs; returns the case as plain JSON-able data."""
    speed = checks.speed(speed)
    steps = _count("steps", steps, 1, 10_000_000)
    # one element (a lumped vortex) does not converge at the default tol; the flutter search needs 2 too
    panels = _count("panels", panels, 2, MAX_PANELS)
    dt = default_dt(layout, speed, panels) if dt is None else checks.time_step(dt)
    chord = min(h.chord for h in layout.harvesters)
    dx = chord / panels
    delta, delta_plate = _cores(layout, panels, delta, delta_plate)
    rho = checks.density(rho)
    tol = checks.real("tol", tol, 0.0, 1e-3, lo_open=True)
    max_iterations = _count("max_iterations", max_iterations, 1, 1000)
    max_plunge = chord if max_plunge is None else _positive("max_plunge", max_plunge, "m")
    max_pitch = checks.real("max_pitch", max_pitch, 0.0, math.pi / 2, unit="rad", lo_open=True)
    # > 0: the plates are checked once per step, and two that pass through each other within a step
    # are never at distance 0 at its end (the corrector fails instead)
    min_gap = 0.25 * dx if min_gap is None else checks.real("min_gap", min_gap, 0.0, None, unit="m", lo_open=True)
    if isinstance(snapshots, (str, bytes)) or not hasattr(snapshots, "__iter__"):
        raise ValueError(f"snapshots must be a sequence of steps in [0, {steps}], got {snapshots!r}")
    snaps = sorted({_count(f"snapshots[{i}]", s, 0, steps) for i, s in enumerate(snapshots)})
    k = layout.n
    q = _states("q0", q0, k, (3,))
    qd = _states("qdot0", qdot0, k, (2, 3))[:, :2]
    _check_initial_state(layout, q, max_plunge, max_pitch, min_gap)
    return {
        "layout": layout.to_dict(),
        "speed": speed,
        "steps": steps,
        "panels": panels,
        "dt": dt,
        "delta": delta,
        "delta_plate": delta_plate,
        "rho": rho,
        "q0": q.tolist(),
        "qdot0": qd.tolist(),
        "tol": tol,
        "max_iterations": max_iterations,
        "snapshots": snaps,
        "max_plunge": max_plunge,
        "max_pitch": max_pitch,
        "min_gap": min_gap,
        "circuit_exact": _circuit_mode(layout, dt, circuit),
    }


class _NonFinite(PicklableError, ArithmeticError):
    """A trial state that is NaN or inf (raised before it reaches the core)."""

    def __init__(self, harvester: int) -> None:
        self.harvester = harvester


def _first_bad_row(*arrays: np.ndarray) -> int | None:
    # The usual case first: a sum is finite only if every term is (an overflow to inf falls through
    # to the full test, which then finds no bad row).
    if math.isfinite(sum(float(a.sum()) for a in arrays)):
        return None
    ok = np.all(np.isfinite(np.column_stack(arrays)), axis=1)
    return None if ok.all() else int(np.argmin(ok))


class RunTerminated(PicklableError, SystemExit):
    """A checkpointed run stopped by SIGTERM (a batch scheduler's time limit, ``kill``, ``docker
    stop``) or SIGHUP (a closed terminal) after writing its checkpoint: a SystemExit with status
    128 + the signal's number (143, 129), the status a shell reports for a process the signal killed
    (an exit, not a death by the signal), so that an uncaught one ends the program with the
    checkpoint written. ``signal`` is the signal's number, ``checkpoint`` the file."""

    def __init__(self, signum: int, checkpoint: str) -> None:
        super().__init__(128 + signum)
        self.signal = signum
        self.checkpoint = checkpoint


def _termination_signals() -> tuple:
    import signal

    return tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


class _DeferredInterrupt:
    """While a checkpointed run steps (in the main thread): the first SIGINT (Ctrl-C), SIGTERM or
    SIGHUP is held until the step in progress is done, so that the run can checkpoint that step
    before it stops; a second one stops it at once (at the last checkpoint). Only signals whose
    handler is Python's default are taken over (a program's own handlers are left alone)."""

    def __init__(self, checkpointer: _Checkpointer) -> None:
        import signal
        import threading

        self.checkpointer = checkpointer
        self.checkpoint = str(checkpointer.path)
        self.asked: int | None = None  # the signal received
        self._old: dict = {}
        if threading.current_thread() is not threading.main_thread():
            return
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old[signal.SIGINT] = signal.signal(signal.SIGINT, self._handle)
        for sig in _termination_signals():
            if signal.getsignal(sig) is signal.SIG_DFL:
                self._old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.asked is not None:
            self.stop(signum)  # at once: the last checkpoint stands
        self.asked = signum

    def stop(self, signum: int, step: int | None = None):
        import signal

        if signum == signal.SIGINT:
            if step is None and not self.checkpointer.holds_run:
                what = ("still holds an earlier run, not this one" if Path(self.checkpoint).exists()
                        else "was not written, so there is nothing to resume")
                raise KeyboardInterrupt(f"the run stopped before its first checkpoint: {self.checkpoint} {what}")
            at = f"up to step {step}" if step is not None else "up to its last checkpoint"
            raise KeyboardInterrupt(f"{self.checkpoint} holds the run {at}; aeroharvest.resume() continues it")
        raise RunTerminated(signum, self.checkpoint)

    def restore(self) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}


class _Checkpointer:
    """Decides when to write a checkpoint: every K steps and/or every T seconds of wall time."""

    def __init__(self, path, every, seconds) -> None:
        self.path = Path(path)
        self.every = None if every is None else _count("checkpoint_every", every, 1, 10_000_000)
        self.seconds = None if seconds is None else _positive("checkpoint_seconds", seconds, "s")
        if self.every is None and self.seconds is None:
            self.every = 1000
        self.last = _time.monotonic()
        self.holds_run = False  # the file holds this run: written by it (or the one it resumed from)

    @classmethod
    def make(cls, path, every, seconds) -> _Checkpointer | None:
        """The checkpointer for ``path``, every argument checked before step 1 (even without a path)."""
        ck = cls(path if path is not None else "unused.nc", every, seconds)
        if path is None:
            if every is not None or seconds is not None:
                raise ValueError("checkpoint_every and checkpoint_seconds need checkpoint=, the file to write")
            return None
        # A checkpoint that cannot be written must fail now, not at its first write hours in.
        p = ck.path
        if not p.name or p.is_dir():
            raise ValueError(f"checkpoint must name a file, got {str(path)!r}")
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise ValueError(f"checkpoint: directory {str(parent)!r} does not exist")
        # make a file there (os.access says yes to root, and to /proc, which refuses new files)
        try:
            with tempfile.NamedTemporaryFile(dir=parent, prefix=f".{p.name}.", suffix=".probe"):
                pass
        except OSError as e:
            import errno

            if e.errno == errno.ENAMETOOLONG:  # the probe's name, as the checkpoint's own temporary file's, is longer
                raise ValueError(f"checkpoint: the file name {p.name!r} ({len(p.name)} characters) is too long for "
                                 f"its file system, with the temporary file's prefix and suffix; name a shorter "
                                 f"file") from None
            raise ValueError(f"checkpoint: directory {str(parent)!r} is not writable ({e.strerror or e})") from None
        if p.exists():
            from .checkpoint import SUFFIX, is_checkpoint

            # An old checkpoint is replaced (a rerun); anything else there, a result above all, is not
            if not is_checkpoint(p):
                raise ValueError(f"checkpoint: {str(path)!r} exists and is not an aeroharvest checkpoint (a result, "
                                 f"or another file), which the run would overwrite; name another file (beside a "
                                 f"result r.nc, its checkpoint is r{SUFFIX})")
        return ck

    def due(self, step: int) -> bool:
        if self.every is not None and step % self.every == 0:
            return True
        return self.seconds is not None and _time.monotonic() - self.last >= self.seconds

    def write(self, run: _Run, step: int) -> None:
        from .checkpoint import save_checkpoint

        save_checkpoint(self.path, run.state(step))
        self.last = _time.monotonic()
        self.holds_run = True


class _Run:
    """One simulation in progress: the integrator, the aerodynamics and the records."""

    def __init__(self, layout: Layout, case: dict) -> None:
        self.layout, self.case = layout, case
        self.steps, self.dt = case["steps"], case["dt"]
        k = layout.n
        self.coarse_dt = _coarse_dt(layout, case)  # said in every stop message: the stop may be numerical
        self.heavy = _heavy_fluid(layout, case["rho"])  # likewise
        y0 = np.column_stack([np.array(case["q0"], dtype=float), np.array(case["qdot0"], dtype=float)])
        self.structure = ArrayStructure(layout.harvesters)
        chords = case.get("wake_chords")
        cutoff = None if chords is None else chords * max(h.chord for h in layout.harvesters)
        self.aero = Aerodynamics(layout, case["speed"], case["panels"], case["rho"], case["delta"],
                                 case["delta_plate"], y0, case.get("wake_solver", "auto"),
                                 case.get("wake_tol", 1e-10), cutoff)
        self.loads = (np.zeros(k), np.zeros(k))
        self.t_level = 0.0
        self.core_time = 0.0
        f0 = self.structure.rhs(y0, *self.loads)
        self.state_scale = _StateScale(y0)
        self.integrator = Hamming(self._rhs, 0.0, y0, self.dt, f0=f0, tol=case["tol"],
                                  max_iterations=case["max_iterations"], norm=self.state_scale)
        self.rec = {name: np.full((self.steps + 1, k), np.nan) for name in RECORDS}
        self.iterations = np.zeros(self.steps + 1, dtype=np.int32)
        self.r_load = np.array([h.R for h in layout.harvesters])
        self.exact = np.array(case.get("circuit_exact", [False] * k), dtype=bool)
        self.any_exact = bool(self.exact.any())
        if self.any_exact:
            hs = [h for h, e in zip(layout.harvesters, self.exact) if e]
            self._tau = np.array([h.rc_time for h in hs])
            self._lam_c = np.array([h.lam / h.C_eq for h in hs])
            self._phi_s, self._phi = None, None  # φ_k(s/τ) of the last s (aeroharvest.circuit)
        self._record(0, y0, *self.loads, np.zeros(k), np.zeros(k), 0)
        self.snapshots: list = []
        self.start = 0
        self._trials: list[np.ndarray] = []  # the trial states of the current step (for diagnosis)

    # -- state for checkpoints ------------------------------------------------------------------
    def state(self, step: int):
        from .checkpoint import RunState

        it = self.integrator
        wx, wy, wg, wp, ws = self.aero.core.wake()
        return RunState(
            case=self.case,
            step=step,
            records={k: v[: step + 1].copy() for k, v in self.rec.items()},
            iterations=self.iterations[: step + 1].copy(),
            hamming_y=np.array(list(it.y)),
            hamming_f=np.array(list(it.fs)),
            hamming_pc=None if it.pc is None else np.array(it.pc),
            wake=(wx, wy, wg, wp, ws),
            gamma=self.aero.core.bound_gamma(),
            poses=self.aero.core.poses(),
            far=self.aero.core.far_circulation(),
            scale=self.state_scale.scale.copy(),
            snapshots=list(self.snapshots),
        )

    def restore(self, st) -> None:
        """Continue from a checkpoint: the same case, and every piece of state put back exactly."""
        n = st.step
        for name, arr in st.records.items():
            self.rec[name][: n + 1] = arr
        self.iterations[: n + 1] = st.iterations
        it = self.integrator
        it.n = n
        it.y.clear()
        it.y.extend(np.array(v) for v in st.hamming_y)
        it.fs.clear()
        it.fs.extend(np.array(v) for v in st.hamming_f)
        it.pc = None if st.hamming_pc is None else (np.array(st.hamming_pc[0]), np.array(st.hamming_pc[1]))
        self.aero.core.restore(*st.wake, st.gamma, st.poses, n)
        self.aero.core.set_far_circulation(st.far)
        self.state_scale.scale = np.array(st.scale, dtype=float)
        self.snapshots = list(st.snapshots)
        self.start = n

    # -- the step loop ----------------------------------------------------------------------------
    def _v_exact(self, s: float, hdot_end: np.ndarray) -> np.ndarray:
        """Exact V(t_n + s) of the stiff circuits, with ḣ the cubic through ḣ_{n−1}, ḣ_n, ḧ_n and
        ``hdot_end`` at t_n + s (:mod:`aeroharvest.circuit`)."""
        if s != self._phi_s:  # the corrector's iterations and the accepted state share one s
            self._phi_s, self._phi = s, phi(s / self._tau)
        return exact_voltage(s, self._tau, self._lam_c, self._v_n, self._hd_n, self._hdd_n, self._hd_prev,
                             self.dt, hdot_end, self._phi)

    def _diagnose(self, step: int, message: str) -> str:
        """Why the corrector failed: plates that touched (or crossed) within the step, or the
        iteration itself."""
        t = step * self.dt
        if self.layout.n > 1:
            finite = [y for y in self._trials if np.isfinite(y).all()]
            if finite:
                d, i, j = min(self.aero.min_distance(y) for y in finite)
                if d < self.case["min_gap"]:
                    return (f"harvesters {i} and {j} touch at step {step} (t = {t:.6g} s): gap {d:.4g} m < "
                            f"{self.case['min_gap']:.4g} m in the coupling iteration, which then failed: {message}")
        hint = wake_passing_hint(self.layout, self.case["panels"], self.case["delta_plate"])
        return f"{message} (t = {t:.6g} s){hint}{self._stiff_circuit_hint()}"

    def _stiff_circuit_hint(self) -> str:
        """Where Hamming's method integrates a circuit with dt/(R C_eq) > EXACT_CIRCUIT_ABOVE: each pass
        of the corrector shrinks the voltage's change only by 3 dt/(8 R C_eq), so the iteration needs
        more passes than max_iterations may allow."""
        for i, h in enumerate(self.layout.harvesters):
            z = self.dt / h.rc_time
            if not self.exact[i] and z > EXACT_CIRCUIT_ABOVE:
                need = math.ceil(math.log(self.case["tol"]) / math.log(3.0 * z / 8.0)) + 2
                if need <= self.case["max_iterations"]:
                    continue  # the passes are there: the circuit is not why the corrector failed
                return (f"; the circuit of harvester {i} is stiff for the corrector (dt/(R C_eq) = {z:.3g}: each "
                        f"pass shrinks its change only by {3.0 * z / 8.0:.3g}): use circuit='auto' or 'exact', or "
                        f"max_iterations >= {need}")
        return ""

    def _rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        self._trials.append(y)
        if not np.isfinite(y).all():
            raise _NonFinite(_first_bad_row(y))
        s = t - self.t_level
        if self.any_exact:
            y = y.copy()
            y[self.exact, 2] = self._v_exact(s, y[self.exact, 3])
        c0 = _time.perf_counter()
        self.loads = self.aero.loads(y, s)
        self.core_time += _time.perf_counter() - c0
        out = self.structure.rhs(y, *self.loads)
        if self.any_exact:
            out[self.exact, 2] = 0.0  # V is not integrated by Hamming's method for these harvesters
        return out

    def _record(self, n, y, lift, moment, bound, wake, iters) -> None:
        r = self.rec
        r["h"][n], r["theta"][n], r["V"][n], r["hdot"][n], r["thetadot"][n] = y.T
        r["lift"][n], r["moment"][n] = lift, moment
        r["power"][n] = y[:, 2] ** 2 / self.r_load
        r["bound_circulation"][n], r["wake_circulation"][n] = bound, wake
        self.iterations[n] = iters

    def _result(self, last: int, status: str) -> Result:
        time = np.arange(last + 1) * self.dt
        recs = {k: v[: last + 1] for k, v in self.rec.items()}
        ds = build_dataset(time, recs, self.iterations[: last + 1], self.snapshots, self.case, status, __version__)
        return Result(ds)

    def _fault(self, last: int, message: str, physical: bool = True):
        if self.coarse_dt:
            message += f" [the time step is coarse, so the stop may be numerical: {self.coarse_dt}]"
        if self.heavy is not None:
            message += f" [the fluid is heavy for the coupling iteration, so the stop may be numerical: {self.heavy[1]}]"
        return SimulationError(message, self._result(last, message), physical)

    def _stop_snapshot(self, step: int) -> None:
        """A run stopped at ``step`` before a snapshot it was asked for: keep the wake as it stopped,
        the one a figure of the run would want. After a bound or touching plates ``step`` is committed;
        when the corrector fails within it, the free vortices have already moved to t_step (the
        wake is convected first), only the vortex that step would shed is missing."""
        if any(s >= step for s in self.case["snapshots"]) and not (self.snapshots and self.snapshots[-1][0] == step):
            self.snapshots.append((step, step * self.dt, self.aero.wake()))

    def _check(self, step: int, y: np.ndarray, lift, moment) -> None:
        """Stop at the first non-finite state, bound exceeded, or touching plates."""
        c, t = self.case, step * self.dt
        bad = _first_bad_row(y, lift, moment)
        if bad is not None:
            raise self._fault(step - 1, f"state became NaN or inf at step {step} (t = {t:.6g} s) in harvester {bad}")
        over_h = np.flatnonzero(np.abs(y[:, 0]) > c["max_plunge"])
        over_t = np.flatnonzero(np.abs(y[:, 1]) > c["max_pitch"])
        if over_h.size or over_t.size:
            i = int(over_h[0]) if over_h.size else int(over_t[0])
            what = (f"plunge |h| = {abs(y[i, 0]):.4g} m exceeds {c['max_plunge']:.4g} m" if over_h.size
                    else f"pitch |theta| = {math.degrees(abs(y[i, 1])):.4g} deg exceeds "
                         f"{math.degrees(c['max_pitch']):.4g} deg")
            self._stop_snapshot(step)
            raise self._fault(step, f"harvester {i} out of bounds at step {step} (t = {t:.6g} s): {what}")
        if self.layout.n > 1:
            d, i, j = self.aero.min_distance(y)
            if d < c["min_gap"]:
                self._stop_snapshot(step)
                raise self._fault(step, f"harvesters {i} and {j} touch at step {step} (t = {t:.6g} s): "
                                        f"gap {d:.4g} m < {c['min_gap']:.4g} m")

    def execute(self, progress: bool, checkpointer: _Checkpointer | None = None) -> Result:
        from tqdm.auto import tqdm

        snapset = set(self.case["snapshots"])
        if self.start in snapset and not any(snap[0] == self.start for snap in self.snapshots):
            # step 0, or a resume told to stop at its checkpoint's step (resume(steps=...)): the
            # restored wake is that step's, bit for bit
            self.snapshots.append((self.start, self.start * self.dt, self.aero.wake()))
        wall0 = _time.perf_counter()
        bar = tqdm(total=self.steps, initial=self.start, disable=not progress, unit="step", desc="simulate",
                   mininterval=0.5)
        interrupt = None
        if checkpointer is not None:
            # a resumed run's checkpoint holds it from the start (the file it resumed from)
            checkpointer.holds_run = self.start > 0 and checkpointer.path.exists()
            interrupt = _DeferredInterrupt(checkpointer)
        try:
            # A failing step's trial states may overflow (plates that overlap): every trial state is
            # checked for NaN and inf and every failure diagnosed, so numpy's warnings would only repeat it.
            with np.errstate(over="ignore", invalid="ignore"):
                for n in range(self.start, self.steps):
                    step = n + 1
                    self.t_level = self.integrator.t
                    self._trials.clear()
                    if self.any_exact:
                        it = self.integrator
                        self._v_n, self._hd_n = it.y_n[self.exact, 2].copy(), it.y_n[self.exact, 3].copy()
                        self._hdd_n = it.f_n[self.exact, 3].copy()
                        self._hd_prev = it.y[-2][self.exact, 3].copy() if len(it.y) > 1 else None
                    try:
                        c0 = _time.perf_counter()
                        self.aero.convect(self.dt)
                        self.core_time += _time.perf_counter() - c0
                        info = self.integrator.step()
                        # The integrator's last evaluation was at the accepted state: shed its vortices.
                        self.aero.commit()
                    except ConvergenceError as e:
                        self._stop_snapshot(step)
                        raise self._fault(n, self._diagnose(step, str(e))) from None
                    except _NonFinite as e:
                        self._stop_snapshot(step)
                        raise self._fault(n, f"state became NaN or inf at step {step} (t = {step * self.dt:.6g} s) "
                                             f"in harvester {e.harvester}") from None
                    except Exception as e:  # anything else (the core, a singular system): keep the run so far
                        raise self._fault(n, f"step {step} (t = {step * self.dt:.6g} s) failed: "
                                             f"{type(e).__name__}: {e}", physical=False) from e
                    y = self.integrator.y_n
                    if self.any_exact:
                        # The accepted state carries the exact voltage (f_{n+1} was evaluated with it).
                        y[self.exact, 2] = self._v_exact(self.dt, y[self.exact, 3])
                    lift, moment = self.loads
                    self.state_scale.update(y)
                    bound, wake = self.aero.circulation()
                    self._record(step, y, lift, moment, bound, wake, info.iterations)
                    self._check(step, y, lift, moment)
                    if step in snapset:
                        self.snapshots.append((step, step * self.dt, self.aero.wake()))
                    if checkpointer is not None and step < self.steps and checkpointer.due(step):
                        try:
                            checkpointer.write(self, step)
                        except OSError as e:  # a full or vanished disk must not end the run itself
                            warnings.warn(f"checkpoint not written at step {step}: {e}; the run goes on",
                                          RuntimeWarning, stacklevel=2)
                    bar.update(1)
                    if step % 100 == 0:
                        bar.set_postfix(wake=self.aero.wake_size, refresh=False)
                    if interrupt is not None and interrupt.asked is not None and step < self.steps:
                        # Ctrl-C (or SIGTERM, SIGHUP) during the step: it was finished first, so the
                        # checkpoint loses nothing
                        saved: int | None = step
                        try:
                            checkpointer.write(self, step)
                        except OSError as e:  # the interrupt still stops the run; the last checkpoint stands
                            warnings.warn(f"checkpoint not written at step {step}: {e}", RuntimeWarning, stacklevel=2)
                            saved = None
                        interrupt.stop(interrupt.asked, saved)
                if checkpointer is not None:
                    # The last step too, so that resume(checkpoint, steps=more) can extend the finished
                    # run; a first signal during it is held and the run completes (as in the last step).
                    try:
                        checkpointer.write(self, self.steps)
                    except OSError as e:  # the run is complete: its result matters more than its state
                        warnings.warn(f"checkpoint not written at the last step {self.steps}: {e}",
                                      RuntimeWarning, stacklevel=2)
        finally:
            bar.close()
            if interrupt is not None:
                interrupt.restore()
        self.timing = Timing(total=_time.perf_counter() - wall0, core=self.core_time, steps=self.steps - self.start)
        res = self._result(self.steps, "completed")
        res.timing = self.timing
        return res


RECORDS = tuple(VARIABLES)  # the recorded time histories, as results.py describes them


#: A prescribed motion's bounds: |h| (m), |θ| (rad; beyond ±90° the leading edge would trail), |ḣ| (m/s),
#: |θ̇| (rad/s); far beyond any harvester's, they keep the loads finite in double precision.
MOTION_BOUNDS = (("h", 1e3, "m"), ("theta", math.pi / 2, "rad"), ("hdot", 1e4, "m/s"), ("thetadot", 1e5, "rad/s"))


def _motion_array(x, name: str) -> np.ndarray:
    """``x`` as a float array, or a ValueError naming ``name`` (complex values are refused, not cut to
    their real parts)."""
    try:
        a = np.asarray(x)
        if np.iscomplexobj(a):
            raise ValueError
        return a.astype(float, copy=False)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be real numbers (h, theta, hdot, thetadot) in (m, rad, m/s, rad/s), got "
                         f"{x!r:.60}") from None


def _check_pose(arr: np.ndarray, first: int, dt: float, name: str) -> None:
    """Poses (steps, K, 4) from step ``first``: finite and within MOTION_BOUNDS, else a ValueError
    with the step, the harvester and the bound."""
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=(1, 2)))
    if bad.size:
        n = first + bad[0]
        raise ValueError(f"{name} is not finite at step {n} (t = {n * dt:.6g} s)")
    for c, (what, bound, unit) in enumerate(MOTION_BOUNDS):
        over = np.argwhere(np.abs(arr[:, :, c]) > bound)
        if over.size:
            s, i = over[0]
            raise ValueError(f"{name} at step {first + s} (t = {(first + s) * dt:.6g} s), harvester {i}: |{what}| = "
                             f"{abs(arr[s, i, c]):.4g} {unit} exceeds {bound:.4g} {unit}")


def simulate_motion(
    layout: Layout,
    speed: float,
    steps: int,
    motion: Callable[[float], np.ndarray] | np.ndarray,
    *,
    panels: int = 30,
    dt: float | None = None,
    delta: float | None = None,
    delta_plate: float = 0.0,
    rho: float = RHO_AIR,
    snapshots: Sequence[int] = (),
) -> Result:
    """Aerodynamics only: the plates follow a prescribed motion and the loads are recorded.

    ``motion`` is a function t (s) -> (K, 4) array of (h, θ, ḣ, θ̇) in (m, rad, m/s, rad/s), or an
    array of shape (steps + 1, K, 4) sampled at t = n Δt. The circuit is not simulated (V = 0).
    The other parameters are :func:`simulate`'s (speed in m/s, dt in s, delta and delta_plate in m,
    rho in kg/m³), except that ``panels`` may be 1 to 1000 (a prescribed motion has no coupling
    iteration to converge). Returns a Result with the loads (lift in N/m, moment in N·m/m); raises
    ValueError naming a bad argument, or a motion of the wrong shape, not finite, beyond
    ``MOTION_BOUNDS`` (|h| ≤ 1000 m, |θ| ≤ π/2, |ḣ| ≤ 10⁴ m/s, |θ̇| ≤ 10⁵ rad/s) or that makes two
    plates touch (nearer than Δx/4), with the step.
    """
    if not isinstance(layout, Layout):
        raise TypeError(f"layout must be an aeroharvest.Layout, got {type(layout).__name__}")
    speed = checks.speed(speed)
    steps = _count("steps", steps, 1, 10_000_000)
    panels = _count("panels", panels, 1, MAX_PANELS)  # a prescribed motion has no corrector to converge
    dt = default_dt(layout, speed, panels) if dt is None else checks.time_step(dt)
    delta, delta_plate = _cores(layout, panels, delta, delta_plate)
    rho = checks.density(rho)
    if isinstance(snapshots, (str, bytes)) or not hasattr(snapshots, "__iter__"):
        raise ValueError(f"snapshots must be a sequence of steps in [0, {steps}], got {snapshots!r}")
    snapshots = [_count(f"snapshots[{i}]", s_, 0, steps) for i, s_ in enumerate(snapshots)]
    k = layout.n
    if callable(motion):
        def pose_at(n):
            p = _motion_array(motion(n * dt), "motion(t)")
            # (4,) for one harvester; a (4, K) array is refused, not reshaped into a scrambled motion
            if p.shape != (k, 4) and not (k == 1 and p.shape == (4,)):
                raise ValueError(f"motion(t) must return shape ({k}, 4): one row of (h, theta, hdot, thetadot) "
                                 f"per harvester (m, rad, m/s, rad/s), got shape {p.shape}")
            p = p.reshape(k, 4)
            _check_pose(p[None], n, dt, "motion(t)")
            return p
    else:
        arr = _motion_array(motion, "motion")
        if arr.shape != (steps + 1, k, 4):
            raise ValueError(f"motion array must have shape ({steps + 1}, {k}, 4), got {arr.shape}")
        _check_pose(arr, 0, dt, "motion")
        def pose_at(n):
            return arr[n]
    p0 = pose_at(0)
    y_of = lambda p: np.column_stack([p[:, 0], p[:, 1], np.zeros(k), p[:, 2], p[:, 3]])
    aero = Aerodynamics(layout, speed, panels, rho, delta, delta_plate, y_of(p0))
    min_gap = 0.25 * min(h.chord for h in layout.harvesters) / panels  # simulate's default: touching

    def check_gap(p, n):
        if k > 1:
            d, i, j = aero.min_distance(y_of(p))
            if d < min_gap:
                raise ValueError(f"motion puts harvesters {i} and {j} {d:.4g} m apart at step {n} (t = {n * dt:.6g} "
                                 f"s), closer than {min_gap:.4g} m (Δx/4): the plates touch")

    check_gap(p0, 0)
    rec = {nm: np.zeros((steps + 1, k)) for nm in RECORDS}
    rec["h"][0], rec["theta"][0], rec["hdot"][0], rec["thetadot"][0] = p0.T
    snapset, snaps = set(snapshots), []
    if 0 in snapset:
        snaps.append((0, 0.0, aero.wake()))
    for n in range(steps):
        aero.convect(dt)
        p = pose_at(n + 1)
        check_gap(p, n + 1)
        try:
            lift, moment = aero.loads(y_of(p), dt)
        except RuntimeError as e:  # the core's singular influence matrix, say
            raise ValueError(f"motion at step {n + 1} (t = {(n + 1) * dt:.6g} s): {e}") from None
        if not (np.all(np.isfinite(lift)) and np.all(np.isfinite(moment))):
            raise ValueError(f"motion at step {n + 1} (t = {(n + 1) * dt:.6g} s) gives loads that are not finite "
                             f"(the plates' speeds are too large for double precision)")
        aero.commit()
        b, w = aero.circulation()
        rec["h"][n + 1], rec["theta"][n + 1], rec["hdot"][n + 1], rec["thetadot"][n + 1] = p.T
        rec["lift"][n + 1], rec["moment"][n + 1] = lift, moment
        rec["bound_circulation"][n + 1], rec["wake_circulation"][n + 1] = b, w
        if n + 1 in snapset:
            snaps.append((n + 1, (n + 1) * dt, aero.wake()))
    case = {"layout": layout.to_dict(), "speed": speed, "steps": steps, "panels": panels, "dt": dt,
            "delta": delta, "delta_plate": delta_plate, "rho": rho, "mode": "prescribed motion"}
    ds = build_dataset(np.arange(steps + 1) * dt, rec, np.zeros(steps + 1, dtype=np.int32), snaps, case,
                       "completed", __version__)
    return Result(ds)


__all__ = ["AtRestWarning", "RunTerminated", "SimulationError", "default_delta", "default_dt", "layout_from_dict", "poses", "resume", "simulate", "simulate_motion"]
