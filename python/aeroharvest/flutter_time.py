"""Time-domain flutter search: growth rates of the nonlinear simulator's response, bracketed and refined.

From a small perturbation (default a plunge of 0.1 mm, in the linear method's critical mode where that
method applies, else on harvester 0), each run's response is a sum of the array's modes. σ(U), the
growth rate of the least stable mode, is read off by a modal fit (:func:`modal_fit`, a matrix pencil:
the shift invariance of the block-Hankel matrix of every plate's h, θ and V over the window (skip, end
of the run)). The mode is an oscillatory one (flutter) or a non-oscillatory one, of at least a tenth
of the largest mode's size and mostly in h and θ (static divergence, reported at 0 Hz). Unlike an
envelope fit of one plate it separates modes that beat, and
it is not fooled by energy handed on from plate to plate: started on its first plate, a tandem row's
downstream plates grow for seconds while every mode decays (three plates 2b apart at N = 10 and
5.5 m/s: the plunge envelope of the plate that moves most grows at +0.43 1/s over 1–4 s, while the
least stable mode decays at 0.22 1/s).

σ(U) is bracketed around a first guess (the user's; else the linear method's speed; for a layout the
linear method cannot do, such as a tandem row, the lowest single-harvester linear speed, with a wider
first bracket), widened by doubling steps until σ changes sign, and refined by regula falsi
(Illinois). Each run costs seconds to minutes, so the search is short: a handful of runs.

The result's ± (``diagnostics["uncertainty"]``) is the uncertainty of this measurement of the
*simulator's* flutter speed: the last root-finding correction (at most the bracket's width) plus the
growth-rate fit's systematic error, from σ measured again over the second half of each run's window,
propagated through the interpolation (``diagnostics["uncertainty_parts"]``). It does not cover the
difference between the simulator and the linear method: the linear step map advances the structure by
the trapezoidal rule, the simulator by Hamming's fourth-order predictor–corrector, so their growth rates
differ by O(Δt²) (one harvester, N = 10, 9.04 m/s: 2.8e-4 1/s at Δt = Δx/U, 7.6e-5 1/s at half that
step), which moves the flutter speed by about 2e-3 m/s at N = 10 (9.0544 against 9.0564 m/s), ten
times this measurement's uncertainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import checks
from ._errors import PicklableError
from .layout import Layout

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .flutter import FlutterResult

#: Options of the time-domain search itself.
TIME_OPTIONS = ("guess", "bracket", "duration", "skip", "q0", "max_runs", "rtol", "progress")
#: Options of :func:`aeroharvest.simulate` that the search passes on to every run (the others it sets
#: itself: speed, steps, panels, dt, rho, q0).
TIME_SIM_OPTIONS = ("delta", "delta_plate", "qdot0", "tol", "max_iterations", "max_plunge", "max_pitch", "min_gap",
                    "circuit", "wake_solver", "wake_tol")
#: Default start: a plunge of this size (m). Small, so that σ is the linear one: at 1 mm the
#: amplitude's own effect on σ is −1.9e-5 1/s (one harvester, N = 10), at 0.1 mm a hundredth of that.
DEFAULT_START = 1e-4
#: A mode takes part in the choice of the least stable one when its amplitude at the window's end is
#: at least this fraction of the largest mode's (smaller ones are spurious poles of the fit or modes the
#: start hardly excites).
MIN_MODE_AMPLITUDE = 0.1
#: A non-oscillatory pole counts as a mode (static divergence) when at least this fraction of its size
#: lies in the plates' h and θ (not the voltage alone, whose circuit has a real pole −1/RC).
MIN_STATIC_SHARE = 0.5
#: A run that stopped early still gives σ when at least this fraction of its window is left.
MIN_WINDOW_FRACTION = 0.5


class TimeRunError(PicklableError, RuntimeError):
    """A run of the time-domain search stopped before its growth rate could be measured: ``speed`` (m/s),
    ``reason`` (the simulator's own stop message) and ``t_end`` (s, the last time it reached)."""

    def __init__(self, message: str, speed: float, reason: str, t_end: float) -> None:
        super().__init__(message)
        self.speed, self.reason, self.t_end = speed, reason, t_end


@dataclass(frozen=True)
class ModalFit:
    """Poles of a multichannel signal over a window.

    ``exponents`` s = σ + iω (1/s), one per pole of the fit (conjugate pairs for oscillatory modes);
    ``shapes`` (poles × channels) are the complex amplitudes of each pole at the window's end, in the
    units of the channels; ``sample`` the (decimated) sampling interval of the fit (s).
    """

    exponents: np.ndarray
    shapes: np.ndarray
    window: tuple[float, float]
    sample: float

    @property
    def amplitudes(self) -> np.ndarray:
        """Size of each pole at the window's end (norm over the channels)."""
        return np.linalg.norm(self.shapes, axis=1)

    def modes(self, min_cycles: float = 2.0, min_amplitude: float = MIN_MODE_AMPLITUDE,
              static: np.ndarray | None = None) -> np.ndarray:
        """Indices of the oscillatory modes (ω > 0) with at least ``min_cycles`` cycles in the window and
        below half the Nyquist frequency, and with ``static`` (indices of channels) also of the
        non-oscillatory ones (a real positive pole, or less than half a cycle in the window: a static
        divergence's) that live mostly in those channels, whose amplitude at the window's end is at
        least ``min_amplitude`` of the largest such mode's; sorted by decreasing σ (least stable first)."""
        s = self.exponents
        f = s.imag / (2.0 * math.pi)
        length = self.window[1] - self.window[0]
        ok = (f >= min_cycles / length) & (f <= 0.25 / self.sample) & np.isfinite(s)
        if static is not None:
            # a divergence bends the plates; a pole of the voltage alone (the circuit's −1/RC, which a
            # large load resistance makes slower than a mode near flutter) is no instability
            share = np.linalg.norm(self.shapes[:, static], axis=1) / np.maximum(self.amplitudes, 1e-300)
            ok |= self.is_static(np.arange(s.size)) & (share >= MIN_STATIC_SHARE)
        if not np.any(ok):
            return np.array([], dtype=int)
        a = np.where(ok, self.amplitudes, 0.0)
        ok &= a >= min_amplitude * a.max()
        idx = np.flatnonzero(ok)
        return idx[np.argsort(-s.real[idx])]

    def is_static(self, idx: np.ndarray) -> np.ndarray:
        """Whether the poles ``idx`` are non-oscillatory: less than half a cycle in the window (one of
        a conjugate pair; a real negative pole is the Nyquist frequency's, not static)."""
        s = self.exponents[idx]
        f = s.imag / (2.0 * math.pi)
        return np.isfinite(s) & (f >= 0.0) & (f < 0.5 / (self.window[1] - self.window[0]))


def modal_fit(
    t: ArrayLike, y: ArrayLike, window: tuple[float, float], max_samples: int = 1000, rtol: float = 1e-7,
    max_order: int = 40,
) -> ModalFit:
    """Matrix-pencil fit of ``y`` (samples × channels, uniformly sampled at times ``t`` in s) over
    ``window`` = (t0, t1) s: y_k ≈ Σ_i c_i λ_i^k, s_i = ln λ_i / Δ.

    The samples are decimated to at most ``max_samples``; the order is the number of singular values of
    the block-Hankel matrix above ``rtol`` of the largest (at most ``max_order``).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    t0, t1 = window
    m = (t >= t0) & (t <= t1)
    ts, Y = t[m], y[m]
    dec = max(1, math.ceil(ts.size / max_samples))
    ts, Y = ts[::dec], Y[::dec]
    n, C = Y.shape
    if n < 30:
        raise ValueError(f"window ({t0:g}, {t1:g}) s holds {n} samples; the modal fit needs at least 30")
    d = float(ts[1] - ts[0])
    rows = max(4, min(n // 3, 1500 // C))
    K = n - rows
    H0 = np.empty((rows * C, K))
    H1 = np.empty((rows * C, K))
    for i in range(rows):
        H0[i * C:(i + 1) * C] = Y[i:i + K].T
        H1[i * C:(i + 1) * C] = Y[i + 1:i + K + 1].T
    U, S, Vt = np.linalg.svd(H0, full_matrices=False)
    if S[0] == 0.0:
        raise ValueError(f"the signal is zero over the window ({t0:g}, {t1:g}) s")
    r = int(min(max_order, max(2, np.sum(S > rtol * S[0]))))
    A = (U[:, :r].T @ H1 @ Vt[:r].T) / S[None, :r]
    lam = np.linalg.eigvals(A).astype(complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        logl = np.log(lam)
    # amplitudes: least squares on λ^k, columns scaled to unit norm; poles that over- or underflow
    # over the window cannot be fitted (and are no modes of a bounded run)
    k = np.arange(n)[:, None]
    fit = np.isfinite(logl) & (np.abs(logl.real) * (n - 1) < 600.0)
    shapes = np.zeros((r, C), dtype=complex)
    if np.any(fit):
        Vm = np.exp(k * logl[fit][None, :])
        norm = np.linalg.norm(Vm, axis=0)
        coef, *_ = np.linalg.lstsq(Vm / norm, Y.astype(complex), rcond=None)
        shapes[fit] = coef / norm[:, None] * np.exp((n - 1) * logl[fit])[:, None]
    s = np.where(fit, logl / d, np.nan)
    return ModalFit(s, shapes, (float(ts[0]), float(ts[-1])), d)


def _wake_hint(layout: Layout, panels: int, stop: str, sim_kwargs: dict | None = None) -> str:
    """The simulator's hint for a wake passing a plate (none with a plate core,
    ``sim_kwargs["delta_plate"]``), unless its stop message has it already."""
    from .simulate import wake_passing_hint

    hint = wake_passing_hint(layout, panels, (sim_kwargs or {}).get("delta_plate", 0.0))
    return "" if hint in stop else hint


def growth_rate_at(
    layout: Layout, speed: float, panels: int, duration: float, skip: float, q0: ArrayLike, dt: float | None,
    rho: float, **sim_kwargs
) -> dict:
    """σ (1/s) of the least stable mode of a run at ``speed`` (m/s), by a modal fit over t in (skip,
    duration) s: an oscillatory one (flutter), or a static one (divergence; its frequency is 0, and
    ``static`` is True); also σ over the window's second half, the mode's frequency and its ratios.

    A run that stops early is fitted over what it has when at least half its window is left, and counted
    as growing when it grew out of bounds (100 times its start); otherwise TimeRunError with the
    simulator's stop reason.
    """
    from .flutter import mode_ratios
    from .simulate import SimulationError, default_dt, simulate

    step = dt if dt is not None else default_dt(layout, speed, panels)
    steps = math.ceil(duration / step)
    stop = None
    try:
        res = simulate(layout, speed, steps, panels=panels, dt=dt, rho=rho, q0=q0, **sim_kwargs)
    except SimulationError as e:  # e.g. the response left its bounds: use what there is
        res, stop = e.result, str(e)
    ds = res.ds
    t = ds["time"].values
    h, th, volt = (np.asarray(ds[v].values, dtype=float) for v in ("h", "theta", "V"))
    t_end = float(t[-1])
    rec = {"speed": float(speed), "steps": steps, "t_end": t_end, "status": "completed" if stop is None else stop}
    n = layout.n
    if stop is not None and t_end - skip < MIN_WINDOW_FRACTION * (duration - skip):
        a0 = float(np.max(np.abs(np.asarray(q0, dtype=float).reshape(n, -1)[:, 0])))
        a1 = float(np.max(np.abs(h[-1])))
        if a0 > 0.0 and a1 >= 100.0 * a0 and t_end > 0.0:
            # it grew out of bounds: unstable, at least at the mean rate of its growth
            g = math.log(a1 / a0) / t_end
            rec.update({"sigma": g, "sigma_half": g, "sigma_window": g, "frequency": math.nan, "static": None,
                        "modes": [],
                        "ratios": [(math.nan, math.nan)] * n, "note": "grew out of bounds; σ is its mean growth"})
            return rec
        raise TimeRunError(
            f"the time-domain run at {speed:.5g} m/s stopped at t = {t_end:.4g} s (step "
            f"{int(round(t_end / step))} of {steps}), before half of its growth-rate window ({skip:g} to "  # noqa: RUF046 (numpy < 2 rounds a float64 to a float64)
            f"{duration:g} s) was covered, so its growth rate cannot be measured: {stop}"
            + _wake_hint(layout, panels, stop, sim_kwargs), speed, stop, t_end,
        )
    scales = [max(float(np.max(np.abs(x[t >= skip]))), 1e-300) for x in (h, th, volt)]
    Y = np.concatenate([h / scales[0], th / scales[1], volt / scales[2]], axis=1)

    def critical(window):
        fit = modal_fit(t, Y, window)
        idx = fit.modes(static=np.arange(2 * n))  # the h and θ channels
        return fit, idx

    try:
        fit, idx = critical((skip, t_end))
    except ValueError as e:
        idx, why = np.array([], dtype=int), str(e)
    else:
        why = "no static mode and no oscillatory mode with two cycles in the window"
    if idx.size == 0:
        msg = (f"the time-domain run at {speed:.5g} m/s: {why} ({skip:g} to {t_end:.4g} s), so its growth rate cannot "
               f"be measured")
        if stop is not None:
            raise TimeRunError(f"{msg}; the run stopped early: {stop}" + _wake_hint(layout, panels, stop, sim_kwargs), speed, stop,
                               t_end)
        raise ValueError(f"{msg}: lengthen duration (now {duration:g} s) or shorten skip (now {skip:g} s)")
    c = int(idx[0])
    sc = fit.exponents[c]
    static = bool(fit.is_static(np.array([c]))[0])
    try:
        fit2, idx2 = critical((0.5 * (skip + t_end), t_end))
        sigma_half = float(fit2.exponents[idx2[0]].real) if idx2.size else math.nan
    except ValueError:
        sigma_half = math.nan
    amps = fit.amplitudes
    shape = fit.shapes[c]
    ratios = []
    for i, hv in enumerate(layout.harvesters):
        r = mode_ratios(hv, shape[i] * scales[0], shape[n + i] * scales[1], shape[2 * n + i] * scales[2])
        ratios.append((r[0], r[1]))
    rec.update({
        "sigma": float(sc.real),
        "sigma_half": sigma_half,
        # the fit's systematic error: σ over the second half of the window against the whole
        # (unknown, hence all of |σ|, when the half window shows no mode)
        "sigma_window": abs(float(sc.real) - sigma_half) if math.isfinite(sigma_half) else abs(float(sc.real)),
        "frequency": 0.0 if static else float(sc.imag / (2.0 * math.pi)),
        "static": static,
        "harvester": int(np.argmax(np.abs(shape[:n]))),  # the plate that moves most in the mode
        "modes": [[float(fit.exponents[j].real), float(fit.exponents[j].imag / (2 * math.pi)),
                   float(amps[j] / amps[idx].max())] for j in idx[:4]],
        "ratios": ratios,
    })
    return rec


def _single_harvester_guess(layout: Layout, panels: int, speed_range, rho: float, dt) -> tuple[float | None, str]:
    """The lowest linear flutter speed of the layout's harvesters, each alone, in ``speed_range``."""
    from .flutter import flutter_speed
    from .layout import single

    distinct = []
    for h in layout.harvesters:
        if h not in distinct:
            distinct.append(h)
    speeds = []
    for h in distinct:
        try:
            r = flutter_speed(single(h), panels=panels, speed_range=speed_range, rho=rho, dt=dt,
                              convergence_check=False)
        except (ValueError, RuntimeError):
            continue
        if r.found:
            speeds.append(r.speed)
    if speeds:
        return min(speeds), "lowest single-harvester linear flutter speed (the linear method cannot do the layout)"
    return None, "no single harvester flutters in speed_range (linear method): started mid-range"


def time_flutter(
    layout: Layout,
    panels: int = 10,
    speed_range: tuple[float, float] = (2.0, 20.0),
    rho: float = 1.225,
    dt: float | None = None,
    guess: float | None = None,
    bracket: float | None = None,
    duration: float = 6.0,
    skip: float = 1.0,
    q0: ArrayLike | None = None,
    max_runs: int | None = None,
    rtol: float = 2e-4,
    progress: bool = False,
    **sim_kwargs,
) -> FlutterResult:
    """Flutter speed from the nonlinear simulator's growth rates.

    Parameters
    ----------
    guess : first estimate of U_F (m/s); default the linear method's speed, or, for a layout the linear
        method cannot do (a wake through another plate: a tandem row), the lowest single-harvester linear
        speed (no linear analysis of the array is needed then).
    bracket : relative half-width of the first bracket around ``guess`` (widened by doubling steps until
        σ changes sign); default 0.02, or 0.1 from a single-harvester estimate (0.25 without any).
    duration, skip : length of each run and of its start transient (s); σ is fitted over (skip, duration).
    q0 : initial (h, θ, V) per harvester (m, rad, V), shape (n, 3); default h = 0.1 mm in the critical
        mode's plunge pattern from the linear method, or on harvester 0 where there is none.
    max_runs : simulator runs allowed; default 6, or 10 when the guess is not the linear method's.
    rtol : stop when the bracket's relative width or the last correction is below this.
    progress : a progress bar over the runs (each a coupled simulation of ``duration`` s), with the
        last run's speed and growth rate (True or False).
    sim_kwargs : options of :func:`aeroharvest.simulate` for every run (``TIME_SIM_OPTIONS``), e.g.
        ``delta_plate`` or ``max_iterations`` for runs in which a wake passes another plate.

    The result's ``diagnostics["runs"]`` lists every run measured (speed, σ of the least stable mode,
    σ over the second half of the window, the modes found, stop status), ``diagnostics["uncertainty"]``
    the speed's measurement uncertainty (m/s): the last regula-falsi correction (at most the bracket's
    width) plus the growth-rate fit's window dependence (|σ − σ over the window's second half| of the two
    runs about the root) through the interpolation, with the parts in
    ``diagnostics["uncertainty_parts"]``. It is the uncertainty of the simulator's flutter speed; the
    linear method differs from it by the linear map's trapezoidal time stepping (O(Δt²), ~2e-3 m/s at
    N = 10), which it does not cover.

    A run that stops early (e.g. the coupling diverges as a wake reaches a downstream plate) before half
    its window is covered raises :class:`TimeRunError` (a RuntimeError) with the simulator's stop reason
    and the speed.
    """
    from .flutter import _no_result, flutter_speed
    from .flutter_linear import UnsupportedLayoutError

    unknown = sorted(set(sim_kwargs) - set(TIME_SIM_OPTIONS))
    if unknown:
        raise TypeError(f"time_flutter() got an unexpected keyword argument {unknown[0]!r}; it takes "
                        f"{', '.join(TIME_OPTIONS)} and the simulator's options {', '.join(TIME_SIM_OPTIONS)}")
    progress = checks.flag("progress", progress)
    lo, hi = speed_range
    if guess is not None:
        guess = checks.real("guess", guess, lo, hi, unit="m/s (within speed_range)")
    if max_runs is not None:
        max_runs = checks.integer("max_runs", max_runs, 2, 1000)
    rtol = checks.real("rtol", rtol, 0.0, 0.5, lo_open=True)
    if bracket is not None:
        bracket = checks.real("bracket", bracket, 0.0, 0.5, unit="(relative half-width)", lo_open=True, hi_open=True)
    skip = checks.real("skip", skip, 0.0, 1e4, unit="s")
    duration = checks.real("duration", duration, skip, 1e4, unit="s (longer than skip)", lo_open=True)
    if q0 is not None:
        try:
            q0 = np.asarray(q0, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"q0 must be an array of numbers, one row (h, θ, V) per harvester, got {q0!r}") from None
        if q0.ndim == 1 and layout.n == 1:
            q0 = q0.reshape(1, -1)
        if q0.shape != (layout.n, 3):
            raise ValueError(f"q0 must be of shape ({layout.n}, 3) (h, θ, V per harvester), got shape {q0.shape}")
        if not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be finite (h in m, θ in rad, V in V), got {q0.tolist()}")
    diag: dict = {"panels": panels, "duration_s": duration, "skip_s": skip, "runs": []}
    lin = None
    if guess is None or (q0 is None and layout.n > 1):
        try:
            lin = flutter_speed(layout, panels=panels, speed_range=speed_range, rho=rho, dt=dt, convergence_check=False)
        except UnsupportedLayoutError as e:  # a wake passes another plate, or the plates are decoupled
            diag["linear"] = f"not applicable (no linear pre-scan): {e}"
        except (RuntimeError, ValueError) as e:  # e.g. no eigenvalue converged anywhere in speed_range
            diag["linear"] = f"failed: {e}"
        else:
            diag["linear_speed"] = lin.speed
            if guess is None and not lin.found:
                msg = f"{lin.message} (linear pre-scan; no runs made)"
                if lin.status == "no_neutral_speed":  # unstable in the range, no neutral crossing: runs can tell
                    diag["jump_speed"], diag["jump_radius"] = lin.diagnostics["jump_speed"], lin.diagnostics["jump_radius"]
                    msg = (lin.message.replace("; narrow speed_range around it or raise grid", "")
                           + f" (linear pre-scan; no runs made): give guess = {diag['jump_speed']:.4g} m/s to search "
                             f"there with runs")
                return _no_result(layout, "time", msg, diag, lin.status)
    from_linear = False
    if guess is not None:
        diag["guess_from"] = "given"
    elif lin is not None:
        guess, from_linear = lin.speed, True
        diag["guess_from"] = "linear method"
    else:
        guess, how = _single_harvester_guess(layout, panels, speed_range, rho, dt)
        diag["guess_from"] = how
        if guess is None:
            guess = math.sqrt(lo * hi)
            bracket = 0.25 if bracket is None else bracket
        bracket = 0.1 if bracket is None else bracket
    bracket = 0.02 if bracket is None else bracket
    if max_runs is None:
        max_runs = 6 if (from_linear or diag["guess_from"] == "given") else 10
    diag["guess"] = guess
    if q0 is None:
        q0 = np.zeros((layout.n, 3))
        if lin is not None and lin.found:
            # Start in the critical mode's plunge pattern (the linear method's eigenvector): the other
            # mode families stay small, so the least stable mode dominates the window sooner.
            amp = np.asarray(lin.diagnostics["plunge_amplitude"], dtype=float)
            phase = np.radians(np.asarray(lin.diagnostics["plunge_phase_deg"], dtype=float))
            ref = int(np.argmax(amp))
            q0[:, 0] = DEFAULT_START * amp * np.cos(phase - phase[ref])
            diag["start"] = "linear mode"
        else:
            q0[0, 0] = DEFAULT_START
            diag["start"] = f"h = {DEFAULT_START * 1e3:g} mm on harvester 0"
    runs: list[dict] = diag["runs"]
    from tqdm.auto import tqdm

    bar = tqdm(total=max_runs, disable=not progress, unit="run", desc="flutter (time)")

    def sigma(U: float) -> float:
        if len(runs) >= max_runs:
            raise _OutOfRuns
        bar.set_postfix_str(f"running U = {U:.5g} m/s")
        runs.append(growth_rate_at(layout, U, panels, duration, skip, q0, dt, rho, **sim_kwargs))
        bar.update(1)
        bar.set_postfix_str(f"U = {U:.5g} m/s: σ = {runs[-1]['sigma']:+.3g} 1/s")
        return runs[-1]["sigma"]

    try:
        return _search(layout, lo, hi, guess, bracket, sigma, runs, max_runs, rtol, diag)
    finally:
        bar.total = bar.n  # max_runs is a budget: a search that needed fewer runs is complete
        bar.refresh()
        bar.close()


def _search(layout, lo, hi, guess, bracket, sigma, runs, max_runs, rtol, diag):
    """Bracket σ(U) = 0 from ``guess``, refine it by regula falsi (Illinois), and read U_F off the
    two runs about the lowest sign change."""
    from .flutter import FlutterResult, _no_result

    correction = None  # the last regula-falsi correction (m/s), once a refinement was made
    try:
        a, b = max(lo, guess * (1 - bracket)), min(hi, guess * (1 + bracket))
        fa, fb = sigma(a), sigma(b)
        step = b - a
        while fa > 0 and a > lo:  # widen downwards, doubling the step
            step *= 2.0
            b, fb = a, fa
            a = max(lo, a - step)
            fa = sigma(a)
        while fb <= 0 and b < hi:  # widen upwards
            step *= 2.0
            a, fa = b, fb
            b = min(hi, b + step)
            fb = sigma(b)
        if fa <= 0 < fb:
            side = 0
            x = None
            while True:
                x_new = a - fa * (b - a) / (fb - fa)
                # until a refinement run has been made, the estimate is only as good as the bracket
                correction = b - a if x is None else abs(x_new - x)
                x = x_new
                if (b - a) / x < rtol or correction / x < rtol or len(runs) >= max_runs:
                    break
                fx = sigma(x)
                if fx > 0:
                    b, fb = x, fx
                    if side == 1:
                        fa *= 0.5  # Illinois: stop a stale end from slowing convergence
                    side = 1
                else:
                    a, fa = x, fx
                    if side == -1:
                        fb *= 0.5
                    side = -1
    except _OutOfRuns:
        pass
    meas = sorted(runs, key=lambda r: r["speed"])
    diag.update({"growth_rates": [r["sigma"] for r in runs], "speeds": [r["speed"] for r in runs]})
    stopped = [r["speed"] for r in runs if r["status"] != "completed"]
    if stopped:
        diag["stopped_runs"] = stopped  # runs that stopped early, fitted over what they had
    listed = ", ".join(format(r["speed"], ".4g") for r in meas)
    pos = [r for r in meas if r["sigma"] > 0]
    if not pos:
        top = meas[-1]["speed"]
        diag["speed_lower_bound"] = top
        if top >= hi:
            return _no_result(layout, "time", f"no flutter below {hi:g} m/s: every run decayed, up to the top of "
                              f"speed_range ({listed} m/s)", diag)
        return _no_result(layout, "time", f"no flutter up to {top:.4g} m/s: every run decayed (no bracket within "
                          f"max_runs = {max_runs} runs: {listed} m/s); a flutter speed, if any, lies above "
                          f"{top:.4g} m/s: raise guess or max_runs", diag, "search_stopped")
    r1 = pos[0]  # the slowest growing run
    below = [r for r in meas if r["speed"] < r1["speed"]]  # all decaying, by the choice of r1
    if not below:
        diag["speed_upper_bound"] = r1["speed"]
        if r1["speed"] <= lo:
            return _no_result(layout, "time", f"flutter speed below {lo:g} m/s, the lowest speed searched: the run "
                              f"there grew ({listed} m/s)", diag, "unstable_at_low_end")
        every = "every run grew" if len(pos) == len(meas) else "the slowest run grew"
        return _no_result(layout, "time", f"flutter speed below {r1['speed']:.4g} m/s: {every} (no bracket within "
                          f"max_runs = {max_runs} runs: {listed} m/s); lower guess or raise max_runs", diag, "search_stopped")
    r0 = below[-1]
    slope = (r1["sigma"] - r0["sigma"]) / (r1["speed"] - r0["speed"])
    U_f = r0["speed"] - r0["sigma"] / slope
    width = r1["speed"] - r0["speed"]
    # σ errors of the two runs through the interpolation U_f = U_0 − σ_0 / slope
    fit_err = (r0["sigma_window"] * (r1["speed"] - U_f) + r1["sigma_window"] * (U_f - r0["speed"])) / (
        r1["sigma"] - r0["sigma"])
    root_err = width if correction is None else min(correction, width)
    unc = root_err + fit_err
    near = min((r0, r1), key=lambda r: abs(r["speed"] - U_f))
    if not math.isfinite(near["frequency"]):
        near = r0
    if r1.get("static") or near.get("static"):  # the kind of instability is the growing run's
        near = r1
    diag.update({"uncertainty": unc, "uncertainty_parts": {"root_finding": root_err, "growth_rate_fit": fit_err},
                 "slope_dsigma_dU": slope, "bracket_speeds": [r0["speed"], r1["speed"]]})
    above = [r["speed"] for r in meas if r["speed"] > r1["speed"] and r["sigma"] <= 0]
    note = ""
    if above:
        diag["decaying_above"] = above
        note = (f"; σ changes sign again (decaying at {', '.join(format(u, '.4g') for u in above)} m/s): this is the "
                f"lowest crossing the runs found")
    pitch = tuple(r[0] for r in near["ratios"])
    volt = tuple(r[1] for r in near["ratios"])
    power = tuple(v**2 / h.R * 1e3 for v, h in zip(volt, layout.harvesters))
    freq = float(near["frequency"])
    what = "static divergence" if near.get("static") else "flutter"
    return FlutterResult(
        float(U_f), freq, pitch, volt, power, "time",
        f"{what} at {U_f:.5g} ± {unc:.2g} m/s, {freq:.4g} Hz ({len(runs)} runs){note}", diag,
    )


class _OutOfRuns(Exception):
    pass
