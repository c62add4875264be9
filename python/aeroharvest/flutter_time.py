"""Time-domain flutter search: growth rates of the nonlinear simulator's response, bracketed and refined.

From a small perturbation (default h = 1 mm on harvester 0), the plunge envelope of a run grows or
decays at the rate σ of the least stable mode once the start transient has died out. σ(U) is measured
with :func:`aeroharvest.analysis.growth_rate` (log of the cycle amplitudes, least squares) over a window
of several seconds, bracketed around a first guess (by default the linear method's speed) and refined
by regula falsi (Illinois). Each run costs seconds to minutes, so the search is short: a handful of runs.
"""

from __future__ import annotations

import math

import numpy as np

from . import checks
from .layout import Layout


def growth_rate_at(
    layout: Layout, speed: float, panels: int, duration: float, skip: float, q0, dt: float | None,
    rho: float, **sim_kwargs
) -> dict:
    """σ (1/s) of the plunge envelope at ``speed`` (m/s), over t in (skip, duration) s."""
    from . import analysis
    from .simulate import SimulationError, default_dt, simulate

    step = dt if dt is not None else default_dt(layout, speed, panels)
    steps = int(math.ceil(duration / step))
    try:
        res = simulate(layout, speed, steps, panels=panels, dt=dt, rho=rho, q0=q0, **sim_kwargs)
        status = "completed"
    except SimulationError as e:  # e.g. the response left its bounds: use what there is
        res, status = e.result, str(e)
    ds = res.ds
    t = ds["time"].values
    h = ds["h"].values
    k = int(np.argmax(np.abs(h[-1])))  # the harvester that moves most at the end
    win = (skip, t[-1])
    g = analysis.growth_rate(h[:, k], t, window=win)
    freq = analysis.dominant_frequency(h[:, k], t, window=win)
    # amplitude ratios over the last cycles (the flutter mode dominates there)
    ratios = []
    for i in range(layout.n):
        amp = {v: analysis.cycle_amplitudes(ds[v].values[:, i], t, window=win)[1][-5:].mean()
               for v in ("h", "theta", "V")}
        ratios.append((math.degrees(amp["theta"]) / (amp["h"] * 1e3), amp["V"] / (amp["h"] * 1e3)))
    return {"speed": float(speed), "sigma": g.sigma, "stderr": g.stderr, "cycles": g.n // 2, "steps": steps,
            "harvester": k, "frequency": freq, "ratios": ratios, "status": status}


def time_flutter(
    layout: Layout,
    panels: int = 10,
    speed_range: tuple[float, float] = (2.0, 20.0),
    rho: float = 1.225,
    dt: float | None = None,
    guess: float | None = None,
    bracket: float = 0.02,
    duration: float = 6.0,
    skip: float = 1.0,
    q0=None,
    max_runs: int = 6,
    rtol: float = 2e-4,
    progress: bool = False,
    **sim_kwargs,
):
    """Flutter speed from the nonlinear simulator's growth rates.

    Parameters
    ----------
    guess : first estimate of U_F (m/s); default the linear method's speed.
    bracket : relative half-width of the first bracket around ``guess`` (widened until σ changes sign).
    duration, skip : length of each run and of its start transient (s); σ is fitted over (skip, duration).
    q0 : initial (h, θ, V) per harvester (m, rad, V); default h = 1 mm in the critical mode's
        plunge pattern from the linear method (one harvester: h = 1 mm).
    max_runs : simulator runs allowed.
    rtol : stop when the bracket's relative width or the last correction is below this.
    progress : a progress bar over the runs (each a coupled simulation of ``duration`` s), with the
        last run's speed and growth rate.

    The result's ``diagnostics["runs"]`` lists every (speed, σ, stderr) measured, and
    ``diagnostics["uncertainty"]`` the speed uncertainty (m/s): the σ standard error propagated
    through the slope dσ/dU plus the last regula-falsi correction.
    """
    from .flutter import _no_result, flutter_speed

    lo, hi = speed_range
    if guess is not None:
        guess = checks.real("guess", guess, lo, hi, unit="m/s (within speed_range)")
    max_runs = checks.integer("max_runs", max_runs, 2, 1000)
    rtol = checks.real("rtol", rtol, 0.0, 0.5, lo_open=True)
    bracket = checks.real("bracket", bracket, 0.0, 0.5, unit="(relative half-width)", lo_open=True, hi_open=True)
    skip = checks.real("skip", skip, 0.0, 1e4, unit="s")
    duration = checks.real("duration", duration, skip, 1e4, unit="s (longer than skip)", lo_open=True)
    diag: dict = {"panels": panels, "duration_s": duration, "skip_s": skip, "runs": []}
    lin = None
    if guess is None or (q0 is None and layout.n > 1):
        lin = flutter_speed(layout, panels=panels, speed_range=speed_range, rho=rho, dt=dt, convergence_check=False)
        diag["linear_speed"] = lin.speed
        if guess is None and not lin.found:
            return _no_result(layout, "time", f"{lin.message} (linear pre-scan; no runs made)", diag)
    if guess is None:
        guess = lin.speed
    if q0 is None:
        q0 = np.zeros((layout.n, 3))
        if lin is not None and lin.found:
            # Start in the critical mode's plunge pattern (the linear method's eigenvector): a start
            # on one plate also excites the array's other mode families, whose beating at a nearby
            # frequency corrupts the growth-rate fit (d/b = 1: 7.63 instead of 7.42 m/s).
            amp = np.asarray(lin.diagnostics["plunge_amplitude"], dtype=float)
            phase = np.radians(np.asarray(lin.diagnostics["plunge_phase_deg"], dtype=float))
            ref = int(np.argmax(amp))
            q0[:, 0] = 1e-3 * amp * np.cos(phase - phase[ref])
            diag["start"] = "linear mode"
        else:
            q0[0, 0] = 1e-3
            diag["start"] = "h = 1 mm on harvester 0"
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
    two runs nearest the root."""
    from .flutter import FlutterResult, _no_result

    try:
        a, b = max(lo, guess * (1 - bracket)), min(hi, guess * (1 + bracket))
        fa, fb = sigma(a), sigma(b)
        while fa > 0 and a > lo:  # widen downwards
            a, b, fb = max(lo, a - (b - a)), a, fa
            fa = sigma(a)
        while fb <= 0 and b < hi:  # widen upwards
            a, fa, b = b, fb, min(hi, b + (b - a))
            fb = sigma(b)
        if fa > 0:
            return _no_result(layout, "time", f"growing already at {a:g} m/s: flutter below {a:g} m/s", diag)
        if fb <= 0:
            return _no_result(layout, "time", f"no flutter below {b:g} m/s", diag)
        side = 0
        x = None
        correction = b - a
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
    # the final estimate: σ linear in U through the two measured runs nearest the root
    meas = sorted(runs, key=lambda r: r["speed"])
    pos = [r for r in meas if r["sigma"] > 0]
    neg = [r for r in meas if r["sigma"] <= 0]
    if not pos or not neg:
        side = "growing" if not neg else "decaying"
        return _no_result(layout, "time", f"no bracket within max_runs = {max_runs} runs: every run was {side} "
                          f"({', '.join(format(r['speed'], '.4g') for r in meas)} m/s)", diag)
    r0, r1 = neg[-1], pos[0]
    slope = (r1["sigma"] - r0["sigma"]) / (r1["speed"] - r0["speed"])
    U_f = r0["speed"] - r0["sigma"] / slope
    near = min(runs, key=lambda r: abs(r["speed"] - U_f))
    # σ's standard error through dσ/dU, plus the last correction (at most the bracket's width)
    unc = near["stderr"] / abs(slope) + min(correction, r1["speed"] - r0["speed"])
    diag.update({"uncertainty": unc, "slope_dsigma_dU": slope, "growth_rates": [r["sigma"] for r in runs],
                 "speeds": [r["speed"] for r in runs]})
    pitch = tuple(r[0] for r in near["ratios"])
    volt = tuple(r[1] for r in near["ratios"])
    power = tuple(v**2 / h.R * 1e3 for v, h in zip(volt, layout.harvesters))
    return FlutterResult(
        float(U_f), float(near["frequency"]), pitch, volt, power, "time", f"flutter at {U_f:.5g} ± {unc:.2g} m/s ({len(runs)} runs)", diag
    )


class _OutOfRuns(Exception):
    pass
