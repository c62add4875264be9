"""Figures of a run and of a study: time histories, phase portraits with the fitted ellipse, wake
snapshots and animations, spectra, flutter curves and bifurcation diagrams.

Every function returns a :class:`matplotlib.figure.Figure` built on the Agg canvas directly (no pyplot,
so nothing depends on the user's backend or a display) and saves a PNG when given ``path``. Axes carry
units; titles name the case (layout, d/b, U∞, N) read from the Dataset's ``attrs['case']``.

Display units: plunge h in mm, pitch θ in degrees, voltage in V, power in mW, time in s, lengths of the
wake in m. The schema's circulation is positive clockwise (MODEL.md); wake vortices are red for Γ > 0
(clockwise) and blue for Γ < 0.
"""

from __future__ import annotations

import itertools
import json
import re
import shutil
import textwrap
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib import animation
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullFormatter, ScalarFormatter

from . import analysis as an
from . import checks
from .checks import flag, integer
from .results import ResultLike

__all__ = [
    "animate_wake",
    "bifurcation",
    "case_title",
    "flutter_curve",
    "phase_portrait",
    "plate_segments",
    "plot_result",
    "save",
    "spectrum_plot",
    "summary",
    "time_histories",
    "wake_snapshot",
]

#: (scale from SI, display unit, label) of each state variable.
DISPLAY = {
    "h": (1e3, "mm", "plunge h"),
    "theta": (180.0 / np.pi, "deg", "pitch θ"),
    "V": (1.0, "V", "voltage V"),
    "power": (1e3, "mW", "power P = V²/R"),
    "hdot": (1e3, "mm/s", "plunge rate ḣ"),
    "thetadot": (180.0 / np.pi, "deg/s", "pitch rate θ̇"),
    "lift": (1.0, "N/m", "lift"),
    "moment": (1.0, "N m/m", "moment"),
}
_RATE = {"h": "hdot", "theta": "thetadot", "V": None}
_POS_COLOUR, _NEG_COLOUR = "tab:red", "tab:blue"


def _figure(**kw: Any) -> Figure:
    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` (PNG unless the suffix says otherwise) and return the path. The write
    is atomic (a temporary beside it, then renamed): a failed or interrupted one leaves the old file."""
    from .integrity import write_atomically

    dpi = integer("dpi", dpi, 10, 2400)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=path.suffix[1:].lower() or "png"))


def _maybe_save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        save(fig, path)
    return fig


# --------------------------------------------------------------------------------------------------
# reading the case


def plate_segments(ds: ResultLike, step: int) -> np.ndarray:
    """Leading- and trailing-edge positions (K, 2, 2) in m of every plate at time index ``step``.

    A chordwise offset s from the reference point sits at (x_ref, y_ref − h) + s (cos θ, −sin θ); the
    leading edge is at s = −b(1 + a) and the trailing edge a chord 2b behind it (MODEL.md).
    """
    ds = an._dataset(ds)  # a Result or its Dataset
    n = _valid(ds)
    step = integer("step", step, -n, n - 1)
    pos, b, a = an._geometry(ds)
    h = np.asarray(ds["h"].values[step], dtype=float)
    th = np.asarray(ds["theta"].values[step], dtype=float)
    s = np.column_stack([-b * (1.0 + a), -b * (1.0 + a) + 2.0 * b])  # (K, 2)
    x = pos[:, 0, None] + s * np.cos(th)[:, None]
    y = pos[:, 1, None] - h[:, None] - s * np.sin(th)[:, None]
    return np.stack([np.stack([x[:, 0], y[:, 0]], -1), np.stack([x[:, 1], y[:, 1]], -1)], axis=1)


def case_title(ds: ResultLike) -> str:
    """A short title naming the case: number of harvesters, layout with its spacing (vertical d/b;
    tandem gap/b, trailing edge to the next leading edge; staggered d/b and stagger/b), U∞ and N, and
    where a run that did not complete stopped."""
    ds = an._dataset(ds)  # a Result or its Dataset
    case = an._case(ds)
    k = ds.sizes["harvester"]
    parts = [f"{k} harvester" + ("s" if k != 1 else "")]
    try:
        pos, b, a = an._geometry(ds)
    except ValueError:
        pos = None
    if pos is not None and k >= 2:
        parts.append(_layout_text(pos, b, a))
    if case.get("speed") is not None:
        parts.append(f"U∞ = {float(case['speed']):.4g} m/s")
    if case.get("panels") is not None:
        parts.append(f"N = {int(case['panels'])}")
    status = ds.attrs.get("status")
    if status not in (None, "completed"):
        why = _short_reason(str(status))
        parts.append(f"stopped at step {ds.attrs.get('steps_completed', '?')}" + (f" ({why})" if why else ""))
    return ", ".join(parts)


def _fit_title(text: str, fig: Any, size: str | float = "large") -> str:
    """``text`` with each line broken after a comma where it would be wider than the (sub)figure
    ``fig`` at font ``size``: a title naming a stopped run and why ran off a two-panel figure."""
    from matplotlib.font_manager import FontProperties

    width = float(fig.bbox.width / fig.dpi)  # inches, a subfigure's own
    chars = max(20, int(0.95 * width * 72.0 / (0.6 * FontProperties(size=size).get_size_in_points())))
    lines = []
    for line in text.split("\n"):
        cur = ""
        for part in line.split(", "):
            joined = f"{cur}, {part}" if cur else part
            if cur and len(joined) > chars:
                lines.append(cur + ",")
                cur = part
            else:
                cur = joined
        lines.append(cur)
    return "\n".join(lines)


def _short_reason(status: str) -> str:
    """A stop's reason, short enough for a title or a legend: "harvesters 0 and 1 touch at step 114
    (t = 0.31 s): gap 0.0054 m < 0.0063 m" -> "harvesters 0 and 1 touch", "corrector did not converge
    at step 52: residual ..." -> "corrector did not converge"."""
    why = status.split(":")[0]
    why = re.sub(r"\s*\(t = [^)]*\)", "", why)  # "step 12 (t = 0.03 s) failed" -> "step 12 failed"
    why = why.split(" at step")[0].strip()
    return textwrap.shorten(why, 60, placeholder=" …")


def _layout_text(pos: np.ndarray, b: np.ndarray, a: np.ndarray) -> str:
    """The layout of two or more plates and its spacing in semichords b of harvester 0, as the case
    file gives it: "vertical, d/b = 1", "tandem, gap/b = 2", "staggered, d/b = 2, stagger/b = 3"."""
    def uniform(v: np.ndarray) -> bool:
        return bool(np.allclose(v, v[0], rtol=1e-6, atol=1e-9 * b[0]))

    b0 = float(b[0])
    if np.allclose(pos[:, 0], pos[0, 0]):
        d = np.diff(np.sort(pos[:, 1]))  # in height order: a layout may list its plates in any order
        return f"vertical, d/b = {d.mean() / b0:.3g}" if uniform(d) else "vertical"
    if np.allclose(pos[:, 1], pos[0, 1]):
        order = np.argsort(pos[:, 0], kind="stable")
        le = pos[order, 0] - b[order] * (1.0 + a[order])  # leading edges at rest
        gap = le[1:] - (le[:-1] + 2.0 * b[order][:-1])  # trailing edge to the next leading edge
        return f"tandem, gap/b = {gap.mean() / b0:.3g}" if uniform(gap) else "tandem"
    dx, dy = np.diff(pos[:, 0]), np.diff(pos[:, 1])
    if uniform(dx) and uniform(np.abs(dy)):
        return f"staggered, d/b = {abs(dy[0]) / b0:.3g}, stagger/b = {dx[0] / b0:.3g}"
    return "staggered"


def _valid(ds: xr.Dataset) -> int:
    return an._completed(ds)


def _label(var: str) -> str:
    _, unit, name = DISPLAY[var]
    return f"{name} ({unit})"


# --------------------------------------------------------------------------------------------------
# time histories and phase portraits


def _shaded(t: np.ndarray, window: Any) -> tuple[float, float] | None:
    """A window (s) to shade over the samples ``t``: a pair t0 < t1 that meets the run, clipped to
    it (a window past the run's end would stretch the time axis)."""
    if window is None:
        return None
    t0, t1 = an._window_bounds(t, window, of="the run")
    return (max(t0, float(t[0])), min(t1, float(t[-1]))) if len(t) else (t0, t1)


def time_histories(
    ds: ResultLike,
    variables: Sequence[str] = ("h", "theta", "V", "power"),
    window: tuple[float, float] | None = None,
    path: str | Path | None = None,
    fig: Figure | None = None,
    ncols: int = 1,
    window_label: str = "window",
) -> Figure:
    """Plunge (mm), pitch (deg), voltage (V) and power (mW) of every harvester against time (s).

    ``window`` (s) shades a time window (e.g. the steady window used for the mean power), named
    ``window_label`` in the legend. The panels fill ``ncols`` columns; ``fig`` may be a (sub)figure
    to draw into.
    """
    ds = an._dataset(ds)  # a Result or its Dataset
    variables = (variables,) if isinstance(variables, str) else tuple(variables)
    if not variables:
        raise ValueError(f"variables must name at least one of {sorted(DISPLAY)}, got none")
    ncols = integer("ncols", ncols, 1, max(1, len(variables)))
    n = _valid(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    window = _shaded(t, window)
    nrows = -(-len(variables) // ncols)
    if fig is None:
        fig = _figure(figsize=(8.0 * ncols, 2.0 * nrows + 0.6), layout="constrained")
    grid = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    axes = [grid[r, c] for r in range(nrows) for c in range(ncols)]
    for ax in axes[len(variables):]:
        ax.set_visible(False)
    axes = axes[: len(variables)]
    k = ds.sizes["harvester"]
    for ax, var in zip(axes, variables):
        y = _variable(ds, var, n)
        scale = DISPLAY[var][0]
        for i in range(k):
            # mirror-image plates have equal curves, and the one drawn first must stay visible
            ax.plot(t, scale * y[:, i], lw=0.8, ls=_line_style(i), label=_data_label(f"harvester {i}", y[:, i]))
        ax.set_ylabel(_label(var))
        ax.grid(True, lw=0.3)
        if window is not None:
            ax.axvspan(*window, color="0.85", zorder=0, label=window_label if ax is axes[0] else None)
    for c in range(ncols):
        col = [ax for j, ax in enumerate(axes) if j % ncols == c]
        if col:
            col[-1].set_xlabel("time t (s)")
            col[-1].xaxis.set_tick_params(labelbottom=True)
    if k > 1 or window is not None:
        # above the axes, not on the curves
        handles, labels = axes[0].get_legend_handles_labels()
        if ncols == 1 or window is None or len(axes) < 2:
            axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize="small", ncol=min(k + 1, 6),
                           frameon=False)
        else:
            # the harvesters above the first column, the window (a long name, which would widen the
            # first column's legend and squeeze that column) above the second
            axes[0].legend(handles[:-1], labels[:-1], loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize="small",
                           ncol=min(k, 6), frameon=False)
            axes[1].legend(handles[-1:], labels[-1:], loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize="small",
                           frameon=False)
    if ncols == 1 and not (k > 1 or window is not None):
        axes[0].set_title(_fit_title(case_title(ds), fig))
    else:  # above the legend that sits on the first axes (an axes title ran into it)
        fig.suptitle(_fit_title(case_title(ds), fig))
    return _maybe_save(fig, path)


_STYLES = ("-", "--", ":", "-.")


def _line_style(i: int) -> str | tuple:
    """Line style of harvester i: four patterns in turn, so that a curve drawn over an equal one
    (mirror-image plates) leaves it visible, and with the ten colours no two of the first 20
    harvesters look alike; beyond, dash patterns of their own."""
    return _STYLES[i % 4] if i < 20 else (0, (1 + i % 7, 1 + (i // 7) % 5))


def _variable(ds: xr.Dataset, var: str, n: int) -> np.ndarray:
    if var == "power" and "power" not in ds:
        return an._power(ds, n)
    if var not in DISPLAY:
        raise ValueError(f"variable must be one of {sorted(DISPLAY)}, got {var!r}")
    if var not in ds:
        raise ValueError(f"variable {var!r} is not in the Dataset")
    return np.asarray(ds[var].values[:n], dtype=float)


def _run_window(ds: xr.Dataset) -> tuple[tuple[float, float], bool] | None:
    """``(window, detected)``: the one window every figure of a run uses, the window of
    :func:`aeroharvest.analysis.mean_power` (the steady window of θ, else the last quarter), as its
    first and last samples; None when the run is too short for one."""
    n = _valid(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    try:
        w, detected = an.steady_window(ds, "theta")
        m = an._window_mask(t, w)
    except ValueError:
        return None
    return (float(t[m][0]), float(t[m][-1])), bool(detected)


def _no_window_reason(ds: xr.Dataset, n: int, what: str) -> str:
    """Why the run has no window for ``what`` ("a spectrum"): NaN samples of θ or V (the variables
    the window is found from; a run does not stop on them, so a fault inside it, or a damaged file)
    rather than the run's length, where there are any."""
    t = np.asarray(ds["time"].values[:n], dtype=float)
    for var in ("theta", "V"):
        if var not in ds:
            continue
        bad = ~np.isfinite(np.asarray(ds[var].values[:n], dtype=float))
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            return (f"the run's {DISPLAY[var][2]} has {int(bad.sum())} NaN samples (from t = {t[rows[0]]:.4g} s, "
                    f"harvester {int(np.flatnonzero(bad[rows[0]])[0])}): no window for {what} can be found in it")
    return f"the run ({n} samples) is too short for {what}'s window"


def _window_name(detected: bool | None) -> str:
    """What a window is: the run's steady window of θ, its fallback, or one given."""
    return {None: "window", True: "steady window of θ", False: "last quarter (not steady)"}[detected]


def _one_cycle(x: np.ndarray, t: np.ndarray) -> bool:
    """The samples hold at least one whole oscillation (three alternating extrema)."""
    if x.size < 6 or np.ptp(x) == 0:
        return False
    _, a = an.cycle_amplitudes(x, t)
    return a.size >= 2


#: Phase portraits per row: an array of eight had made one row 5,000 pixels wide.
PHASE_COLUMNS = 4


def phase_portrait(
    ds: ResultLike,
    var: str = "theta",
    window: tuple[float, float] | None = None,
    harvesters: Sequence[int] | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Phase portrait (var, var rate) of each harvester: the transient in light colour, the window in
    dark, and the ellipse fitted to the window (dashed) where it holds at least one whole cycle.

    The window (s) defaults to the run's: the steady window of θ, else the last quarter, the one the
    mean power and a sweep's LCO amplitudes use (for h too, so that every number of a run comes from
    one window); each panel names it."""
    ds = an._dataset(ds)  # a Result or its Dataset
    if var not in _RATE:
        raise ValueError(f"var must be one of {sorted(_RATE)}, got {var!r}")
    n = _valid(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    detected = None
    if window is None:
        rw = _run_window(ds)
        if rw is None:
            raise ValueError(_no_window_reason(ds, n, "a phase portrait"))
        window, detected = rw
    what = _window_name(detected)
    m = an._window_mask(t, window)
    x = _variable(ds, var, n)
    xd = an._rate(ds, var, n, t)
    scale, unit, name = DISPLAY[var]
    k = ds.sizes["harvester"]
    idx = list(range(k)) if harvesters is None else [integer(f"harvesters[{j}]", i, 0, k - 1) for j, i in enumerate(harvesters)]
    cols = min(len(idx), PHASE_COLUMNS)
    rows = -(-len(idx) // cols)
    fig = _figure(figsize=(4.2 * cols, 4.2 * rows), layout="constrained")
    grid = fig.subplots(rows, cols, squeeze=False)
    for ax in grid.flat[len(idx):]:
        ax.set_visible(False)
    still = an.resting(x[m])
    for ax, i in zip(grid.flat, idx):
        ax.plot(scale * x[:, i], scale * xd[:, i], lw=0.4, color="tab:blue", alpha=0.4, label="transient")
        ax.plot(scale * x[m, i], scale * xd[m, i], lw=0.6, color="k", label=what)
        if still[i] and not still.all():
            # round-off's orbit (the middle plate of a mirror-symmetric start): no ellipse, no amplitude
            ax.plot([], [], ls="", label=f"at rest to round-off (swing ≤ {an.REST_SWING:g} of the largest)")
        elif not _one_cycle(x[m, i], t[m]):
            # an "amplitude" of part of a cycle (a run that stopped early) would be a guess
            if np.ptp(x[m, i]) > 0:
                ax.plot([], [], ls="", label="no ellipse: less than one cycle in the window")
        elif np.ptp(xd[m, i]) > 0:
            try:
                e = an.fit_ellipse(x[m, i], xd[m, i])
                p = e.points()
                ax.plot(scale * p[:, 0], scale * p[:, 1], "--", color="tab:red", lw=1.2,
                        label=f"fitted ellipse, amplitude {scale * e.half_width:.3g} {unit}")
            except ValueError:
                pass
        ax.set_xlabel(f"{name} ({unit})")
        ax.set_ylabel(f"{name} rate ({unit}/s)")
        ax.set_title(f"harvester {i}, {what}\n{an._window_text(window)}", fontsize="medium")
        # below the panel: the orbits fill it, and "best" had put the legend on them
        ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
        ax.grid(True, lw=0.3)
    moving = [ax for ax, i in zip(grid.flat, idx) if not still[i]]
    if moving:  # a plate at rest on the moving ones' scale, as in the time histories: a dot, not 1e-11 deg
        ref = moving[int(np.argmax([np.ptp(ax.get_xlim()) for ax in moving]))]
        for ax, i in zip(grid.flat, idx):
            if still[i]:
                ax.set_xlim(ref.get_xlim())
                ax.set_ylim(ref.get_ylim())
    fig.suptitle(_fit_title(case_title(ds), fig))
    return _maybe_save(fig, path)


# --------------------------------------------------------------------------------------------------
# wake


def _time_index(ds: xr.Dataset, snapshot: int, step: int) -> int:
    """Time index of a snapshot: the sample at its snapshot_time, else its step; never past the last
    completed sample (a stopped run's plates are drawn where it stopped)."""
    n = _valid(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    if "snapshot_time" in ds:
        ts = float(ds["snapshot_time"].values[snapshot])
        return int(np.argmin(np.abs(t - ts)))
    if step < 0:
        return n - 1
    return min(step, n - 1)


def _stopped(ds: xr.Dataset) -> tuple[int, float] | None:
    """(last completed step, its time in s) of a run that did not complete, else None."""
    if ds.attrs.get("status") in (None, "completed"):
        return None
    n = _valid(ds)
    return n - 1, float(ds["time"].values[n - 1])


def _snapshot_line(ds: xr.Dataset, snapshot: int) -> str:
    """The wake panel's second title line: the snapshot's step and time, and for a run that did not
    complete, that this is its last snapshot and where the run stopped."""
    s = snapshot % ds.sizes["snapshot"]
    step, *_ = an._snapshot(ds, s)
    ts = (float(ds["snapshot_time"].values[s]) if "snapshot_time" in ds
          else float(ds["time"].values[_time_index(ds, s, step)]))
    line = f"wake at step {step}, t = {ts:.3f} s"
    stop = _stopped(ds)
    if stop is not None:
        last = s == ds.sizes["snapshot"] - 1
        line += f" ({'the last snapshot; ' if last else ''}the run stopped at step {stop[0]}, t = {stop[1]:.3f} s)"
    return line


#: The wake of a plate whose strongest vortex is weaker than this fraction of the snapshot's strongest
#: is drawn grey, as Γ ≈ 0: the sign of round-off (a plate at rest beside moving ones sheds |Γ| ~ 1e-10
#: of theirs) is not a wake. (Single weak vortices of a real wake, where its Γ changes sign, keep
#: their colour.)
WEAK_CIRCULATION = 1e-6
_WEAK_COLOUR = "0.7"


def _weak(g: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """Mask of the vortices drawn grey: those of plates whose whole wake is weak (see
    WEAK_CIRCULATION), and every vortex with Γ = 0 exactly, which has no sign to colour it by (a
    plate at rest sheds only those: its wake had been left undrawn)."""
    weak = g == 0.0
    if not g.size:
        return weak
    top = np.abs(g).max()
    for p in np.unique(plate):
        mine = plate == p
        if np.abs(g[mine]).max() < WEAK_CIRCULATION * top:
            weak |= mine
    return weak


def _draw_wake(ax: Axes, ds: xr.Dataset, snapshot: int, size: float = 4.0) -> list:
    step, x, y, g, plate = an._snapshot(ds, snapshot)
    ti = _time_index(ds, snapshot % ds.sizes["snapshot"], step)
    artists = []
    weak = _weak(g, plate)
    if weak.any():
        artists.append(ax.scatter(x[weak], y[weak], s=size, c=_WEAK_COLOUR, linewidths=0, zorder=1))
    for sign, colour in ((1.0, _POS_COLOUR), (-1.0, _NEG_COLOUR)):
        sel = (np.sign(g) == sign) & ~weak
        artists.append(ax.scatter(x[sel], y[sel], s=size, c=colour, linewidths=0, zorder=2))
    segs = plate_segments(ds, ti)
    for seg in segs:
        (line,) = ax.plot(seg[:, 0], seg[:, 1], "-", color="k", lw=2.5, solid_capstyle="round", zorder=3)
        artists.append(line)
    artists += _plate_labels(ax, ds, segs, zorder=3)
    return artists


def _plate_labels(ax: Axes, ds: xr.Dataset, segs: np.ndarray, **kw: Any) -> list:
    """Each harvester's index (as in the time histories' legend) left of its leading edge, offset by
    the edges' height order: the lowest one's below its edge, the highest one's above, any between
    beside it (the labels of plates that touch had sat on each other). Plates in one row at rest
    (a tandem, one behind the other) keep every label beside its edge."""
    lead = segs[np.arange(len(segs)), np.argmin(segs[..., 0], axis=1)]  # (K, 2) leading edges
    pos = an._geometry(ds)[0]
    one_row = bool(np.allclose(pos[:, 1], pos[0, 1]))
    rank = np.argsort(np.argsort(lead[:, 1], kind="stable"), kind="stable")  # ties: by index
    out = []
    for i, xy in enumerate(lead):
        place = "center"
        if len(segs) > 1 and not one_row:
            place = "top" if rank[i] == 0 else "bottom" if rank[i] == len(segs) - 1 else "center"
        dy = {"top": -1, "bottom": 1, "center": 0}[place]
        out.append(ax.annotate(str(i), xy, xytext=(-4, dy), textcoords="offset points", ha="right", va=place,
                               fontsize="x-small", **kw))
    return out


def _wake_legend(ax: Axes, g: np.ndarray, plate: np.ndarray) -> None:
    """The legend of a snapshot with circulations ``g`` shed by ``plate``: only the kinds of vortex
    it has (a wake at rest has neither red nor blue)."""
    grey = _weak(g, plate)
    handles = [Line2D([], [], ls="", marker="o", color=c, label=lab) for s, c, lab in
               ((1.0, _POS_COLOUR, "Γ > 0 (clockwise)"), (-1.0, _NEG_COLOUR, "Γ < 0 (counter-clockwise)"))
               if ((np.sign(g) == s) & ~grey).any()]
    faint = f"a plate's wake below {WEAK_CIRCULATION:g} of the largest |Γ| (≈ 0)"
    zero, weak = bool((g[grey] == 0.0).any()), bool((g[grey] != 0.0).any())
    if grey.any():
        label = f"Γ = 0, or {faint}" if zero and weak else "Γ = 0" if zero else faint
        handles.append(Line2D([], [], ls="", marker="o", color=_WEAK_COLOUR, label=label))
    handles.append(Line2D([], [], color="k", lw=2.5, label="plates"))
    # right of the axes: a wake fills its axes, and a legend inside hides plates or vortices (below,
    # it ran into the x label)
    ax.legend(handles=handles, fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def wake_snapshot(
    ds: ResultLike,
    snapshot: int = -1,
    ax: Axes | None = None,
    path: str | Path | None = None,
    size: float = 4.0,
    extent_chords: float | None = 20.0,
    name_case: bool = True,
) -> Figure:
    """The wake vortices of one snapshot, coloured by the sign of Γ, and the plates at their pose at
    that step (x and y in m, equal aspect). Draws into ``ax`` when given; ``name_case=False`` leaves
    the case out of the title (for a figure whose own title names it).

    ``extent_chords`` limits the view to the near field: from one chord ahead of the foremost leading
    edge to that many chords behind it (a wake of 13,700 steps is some 100 m long); None shows all.
    """
    ds = an._dataset(ds)  # a Result or its Dataset
    if ax is None:
        fig = _figure(figsize=(10.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.get_figure()
    step, *_ = an._snapshot(ds, snapshot)
    ti = _time_index(ds, snapshot % ds.sizes["snapshot"], step)
    _draw_wake(ax, ds, snapshot, size)
    note = ""
    if extent_chords is not None:
        if not extent_chords > 0:
            raise ValueError(f"extent_chords must be > 0 or None, got {extent_chords}")
        _, wx, wy, _, _ = an._snapshot(ds, snapshot)
        (x0, x1), ylim = _near_field_view(plate_segments(ds, ti), [(wx, wy)], extent_chords)
        ax.set_xlim(x0, x1)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal", adjustable="box")
        out = (wx < x0) | (wx > x1)
        if out.any():
            # a zoom on the plates: say so, and how far the wake goes
            note = (f"\nnear field shown (x ≤ {x1:.3g} m, {extent_chords:g} chords);\nthe wake extends to "
                    f"x = {wx.max():.3g} m ({int(out.sum())} of {wx.size} vortices beyond the view)")
            if wx.min() < x0:
                note += f", and back to x = {wx.min():.3g} m"
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m), downstream")
    ax.set_ylabel("y (m)")
    head = f"{case_title(ds)}\n" if name_case else ""
    ax.set_title(_fit_title(f"{head}{_snapshot_line(ds, snapshot)}{note}", fig, "medium"), fontsize="medium")
    ax.grid(True, lw=0.3)
    _wake_legend(ax, *an._snapshot(ds, snapshot)[3:])
    return _maybe_save(fig, path)


def _near_field_view(seg: np.ndarray, wakes: list, extent_chords: float) -> tuple[tuple, tuple]:
    """x and y limits (m) of a view on the near field of plates ``seg`` (…, 2, 2) and wakes [(x, y), …]:
    from one chord ahead of the foremost leading edge to ``extent_chords`` chords behind it, and in y
    the plates and the wake inside that span, half a chord either side."""
    c = float(np.max(np.hypot(*(seg[:, 1] - seg[:, 0]).T)))
    x0 = float(seg[..., 0].min()) - c
    x1 = x0 + (extent_chords + 1.0) * c
    ys = np.concatenate([seg[..., 1].ravel()] + [y[(x >= x0) & (x <= x1)] for x, y in wakes])
    return (x0, x1), (float(ys.min()) - 0.5 * c, float(ys.max()) + 0.5 * c)


def summary(ds: ResultLike, path: str | Path | None = None, window: Any = "auto") -> Figure:
    """Time histories (h, θ, V, power) above the last wake snapshot, in one figure (for ``run``).

    ``window`` (s, a pair) is shaded in the time histories; "auto" (default) shades the window of
    :func:`aeroharvest.analysis.mean_power`, the one whose mean power ``aeroharvest run`` prints (the
    steady window of θ, else the last quarter; the legend says which, and its bounds); None shades
    nothing. The wake panel shows the last snapshot stored, whatever its step, and for a run that
    stopped says where; it zooms on the plates and says how far the wake extends beyond the view.
    """
    ds = an._dataset(ds)  # a Result or its Dataset
    label = "window"
    if isinstance(window, str) and window == "auto":
        rw = _run_window(ds)
        window = None if rw is None else rw[0]  # too short a run for a mean power: nothing to shade
        if rw is not None:
            how = "steady limit cycle" if rw[1] else "last quarter (not steady)"
            if ds.attrs.get("status", "completed") != "completed":  # what `aeroharvest run` says of it too
                how = "before the run stopped: a transient"
            label = f"mean-power window {an._window_text(window)}, {how}"
    elif window is not None:
        window = _shaded(np.asarray(ds["time"].values[:_valid(ds)], dtype=float), window)
        label = f"window {an._window_text(window)}"
    fig = _figure(figsize=(14.0, 10.0), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.5, 1.0])
    time_histories(ds, fig=top, ncols=2, window=window, window_label=label)
    ax = bottom.add_subplot()
    if "wake_x" in ds and ds.sizes.get("snapshot", 0) > 0:
        wake_snapshot(ds, -1, ax=ax, name_case=False)  # the figure's title names the case
    else:
        _no_wake(ax, ds)
    return _maybe_save(fig, path)


def _no_wake(ax: Axes, ds: xr.Dataset) -> None:
    """The wake panel of a result without a snapshot: the plates at their last pose, and why."""
    n = _valid(ds)
    stop = _stopped(ds)
    asked = an._case(ds).get("snapshots")
    why = "no wake snapshot in this result"
    if stop is not None and asked:
        why += (f": the run stopped at step {stop[0]} (t = {stop[1]:.3f} s), before its first requested snapshot "
                f"(step {min(asked)})")
    elif asked == []:
        why += " (none was requested: simulate(snapshots=...) or the case's output.snapshots)"
    try:
        seg = plate_segments(ds, n - 1)
    except ValueError:  # no geometry in the case
        seg = None
    if seg is not None:
        for sg in seg:
            ax.plot(sg[:, 0], sg[:, 1], "-", color="k", lw=2.5, solid_capstyle="round")
        _plate_labels(ax, ds, seg)
        c = float(np.max(np.hypot(*(seg[:, 1] - seg[:, 0]).T)))
        # room around the plates (the aspect adjusts the limits, so no fixed ones)
        ax.update_datalim([(float(seg[..., 0].min()) - c, float(seg[..., 1].min()) - c),
                           (float(seg[..., 0].max()) + 4.0 * c, float(seg[..., 1].max()) + c)])
        ax.autoscale_view()
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    ax.text(0.5, 0.9, textwrap.fill(why, 110), ha="center", va="top", transform=ax.transAxes,
            bbox={"fc": "white", "ec": "0.7", "alpha": 0.9})
    ax.set_xlabel("x (m), downstream")
    ax.set_ylabel("y (m)")
    t = float(ds["time"].values[n - 1])
    title = f"{case_title(ds)}\nplates at step {n - 1}, t = {t:.3f} s (no wake snapshot)"
    ax.set_title(_fit_title(title, ax.get_figure(), "medium"), fontsize="medium")


def animate_wake(
    ds: ResultLike, path: str | Path, fps: int = 10, every: int = 1, dpi: int = 100, size: float = 3.0,
    extent_chords: float | None = 20.0,
) -> Path:
    """An animation of the wake snapshots (every ``every``-th) with the plates, written to ``path``.

    ``.gif`` is written with Pillow; ``.mp4`` with ffmpeg if it is on PATH, otherwise a GIF is written
    beside it (same name, suffix .gif) with a warning. Returns the path written.

    ``extent_chords`` fixes the view on the near field, as :func:`wake_snapshot`'s: from one chord
    ahead of the foremost leading edge to that many chords behind it, over every frame (a long run's
    whole wake would leave the plates a few pixels wide); None shows all of every frame's wake.
    """
    if extent_chords is not None:
        extent_chords = checks.real("extent_chords", extent_chords, 0.0, None, unit="chords (or None)", lo_open=True)
    ds = an._dataset(ds)  # a Result or its Dataset
    path = Path(path)
    if int(every) != every or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every}")
    if int(fps) != fps or fps < 1:
        raise ValueError(f"fps must be an integer >= 1, got {fps}")
    if "wake_x" not in ds or ds.sizes.get("snapshot", 0) == 0:
        raise ValueError("the Dataset holds no wake snapshot to animate")
    frames = list(range(0, ds.sizes["snapshot"], int(every)))
    if len(frames) < 10:  # e.g. the default case keeps 3 snapshots, for its figures
        n_snap = ds.sizes["snapshot"]
        warnings.warn(f"the animation has only {len(frames)} frame(s): the run kept {n_snap} wake snapshot(s)"
                      + (f" and every {int(every)}th is drawn" if every > 1 else "")
                      + "; ask the run for more (simulate(snapshots=...) or the case's output.snapshots)", stacklevel=2)
    if path.suffix.lower() == ".mp4":
        if shutil.which("ffmpeg") and animation.writers.is_available("ffmpeg"):
            writer: animation.AbstractMovieWriter = animation.FFMpegWriter(fps=fps)
        else:
            path = path.with_suffix(".gif")
            warnings.warn(f"ffmpeg is not available: writing a GIF to {path} instead", stacklevel=2)
            writer = animation.PillowWriter(fps=fps)
    elif path.suffix.lower() == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        raise ValueError(f"path must end in .gif or .mp4, got {path.name!r}")
    # fixed limits over all frames, so the view does not jump
    wakes, plates = [], []
    for s in frames:
        _, x, y, _, _ = an._snapshot(ds, s)
        ti = _time_index(ds, s, int(ds["snapshot_step"].values[s]) if "snapshot_step" in ds else -1)
        wakes.append((x, y))
        plates.append(plate_segments(ds, ti))
    seg = np.concatenate(plates)
    if extent_chords is None:
        xa = np.concatenate([w[0] for w in wakes] + [seg[..., 0].ravel()])
        ya = np.concatenate([w[1] for w in wakes] + [seg[..., 1].ravel()])
        pad = 0.05 * max(np.ptp(xa), np.ptp(ya), 1e-3)
        xlim, ylim = (xa.min() - pad, xa.max() + pad), (ya.min() - pad, ya.max() + pad)
        note = ""
    else:
        xlim, ylim = _near_field_view(seg, wakes, extent_chords)
        note = f"; near field ({extent_chords:g} chords)"
    fig = _figure(figsize=(10.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    path.parent.mkdir(parents=True, exist_ok=True)
    title = _fit_title(case_title(ds), fig, "medium")
    with writer.saving(fig, str(path), dpi):
        for s in frames:
            ax.clear()
            _draw_wake(ax, ds, s, size)
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("x (m), downstream")
            ax.set_ylabel("y (m)")
            step = int(ds["snapshot_step"].values[s]) if "snapshot_step" in ds else s
            t = float(ds["snapshot_time"].values[s]) if "snapshot_time" in ds else float("nan")
            ax.set_title(f"{title}\nwake at step {step}, t = {t:.3f} s{note}", fontsize="medium")
            _wake_legend(ax, *an._snapshot(ds, s)[3:])
            writer.grab_frame()
    return path


# --------------------------------------------------------------------------------------------------
# spectra and study-level figures


def spectrum_plot(
    data: Any,
    t: Any = None,
    var: str = "theta",
    harvester: int = 0,
    window: tuple[float, float] | None = None,
    fmax: float | None = None,
    min_rel: float = 0.03,
    title: str | None = None,
    units: str | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Amplitude spectrum of ``var`` of one harvester (from a Dataset, over ``window`` or the run's
    window: the steady window of θ, else the last quarter, as for the mean power; the title names
    it) or of an array ``data`` sampled at ``t`` (s), with the fundamental and the sidebands
    labelled by their ratio to it (the paper's Fig. 11(c) shows 2 and 3/2); see
    :meth:`~aeroharvest.analysis.Spectrum.distinct_peaks` for which peaks are labelled.

    Frequencies below 2/T (T the window's duration: fewer than two cycles in it) are shaded as
    unresolved, and no peak there is labelled. When the spectrum's largest amplitude lies in that
    band (a window shorter than about two cycles of the motion, e.g. a run that stopped early), no
    f₀ is labelled at all and the panel says why: the peaks above 2/T are then leakage and noise.
    A window of fewer than ``MIN_SPECTRUM_SAMPLES`` samples is a ValueError (no figure)."""
    if t is None:
        ds = an._dataset(data)
        n = _valid(ds)
        tt = np.asarray(ds["time"].values[:n], dtype=float)
        y = _variable(ds, var, n)
        harvester = integer("harvester", harvester, 0, y.shape[1] - 1)
        detected = None
        if window is None:
            rw = _run_window(ds)
            if rw is None:
                raise ValueError(_no_window_reason(ds, n, "a spectrum"))
            window, detected = rw
        scale, unit, name = DISPLAY[var]
        x = scale * y[:, harvester]
        title = title or (f"{case_title(ds)}\nspectrum of {name}, harvester {harvester}, "
                          f"{_window_name(detected)} {an._window_text(window)}")
    else:
        x, tt = np.asarray(data, dtype=float), np.asarray(t, dtype=float)
        unit, name = units or "–", "signal"
        title = title or "amplitude spectrum"
    if x.ndim == 1 and tt.shape == x.shape and window is not None:
        # only the window's samples: NaN after a fault outside it must not refuse the spectrum
        m = an._window_mask(tt, window)
        x, tt = x[m], tt[m]
    if x.ndim == 1 and x.size < MIN_SPECTRUM_SAMPLES:
        raise ValueError(f"the window holds {x.size} samples, too few for a spectrum (at least "
                         f"{MIN_SPECTRUM_SAMPLES}: no peak could be told from the edges of its few bins)")
    if x.ndim == 1 and not np.isfinite(x).all():
        raise ValueError(f"the window holds {int((~np.isfinite(x)).sum())} NaN samples of {name}: no spectrum "
                         "(a fault in the run; choose a window before it)")
    s = an.spectrum(x, tt)
    fig = _figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(s.frequency, s.amplitude, lw=0.9, color="k")
    floor = 2.0 * s.resolution  # below it the window holds fewer than two cycles: no peak of its own
    duration = 1.0 / s.resolution
    ax.axvspan(0.0, floor, color="0.88", lw=0, zorder=0,
               label=f"f < 2/T = {floor:.3g} Hz: unresolved (T = {duration:.3g} s)")
    pk = s.distinct_peaks(min_rel, fmax)
    band = s.frequency < floor
    low = float(s.amplitude[band].max()) if band.any() else 0.0
    if pk and low > pk[0].amplitude:
        # the strongest content is below 2/T: a "peak" above it (63 Hz on a stopped run's 0.08 s)
        # would be leakage or noise labelled as the fundamental
        pk = []
        edge = f"2/T\u00a0=\u00a0{floor:.3g}\u00a0Hz"  # kept on one line
        ax.text(0.98, 0.6, textwrap.fill(
            f"no f₀: the largest amplitude lies below {edge}, fewer than two cycles of the motion in the "
            f"{duration:.3g} s window; a longer (or steady) window resolves it", 44),
            ha="right", va="center", transform=ax.transAxes, fontsize="small",
            bbox={"fc": "white", "ec": "0.7", "alpha": 0.9})
    elif not pk:
        ax.text(0.98, 0.6, f"no resolved peak above 2/T = {floor:.3g} Hz", ha="right",
                va="center", transform=ax.transAxes, fontsize="small", bbox={"fc": "white", "ec": "0.7", "alpha": 0.9})
    if pk:
        f0, a0 = pk[0]
        ax.plot([f0], [a0], "o", color="tab:red", ms=5)
        ax.annotate(f"f₀ = {f0:.3f} Hz", (f0, a0), textcoords="offset points", xytext=(6, 0), fontsize="small")
        for p in sorted(pk[1:], key=lambda p: p.frequency):
            ax.plot([p.frequency], [p.amplitude], "s", color="tab:blue", ms=4)
            ax.annotate(f"{p.frequency / f0:.3g} f₀", (p.frequency, p.amplitude), textcoords="offset points",
                        xytext=(5, 3), fontsize="small")
    top = 5.0 * pk[0][0] if pk else max(50.0, 4.0 * floor)
    ax.set_xlim(0.0, fmax if fmax is not None else min(s.frequency[-1], top))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"amplitude of {name} ({unit})")
    ax.set_title(_fit_title(title, fig, "medium"), fontsize="medium")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize="x-small", loc="upper right")
    return _maybe_save(fig, path)


#: Fewest samples a spectrum is drawn from: fewer leave at most 6 resolution bins between 2/T and the
#: Nyquist frequency, where no peak (the Hann main lobe is 4 bins wide) can be told from the edges.
MIN_SPECTRUM_SAMPLES = 16


def _pair(p: Any) -> tuple[np.ndarray, np.ndarray]:
    x, y = p
    return np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(y, dtype=float))


def flutter_curve(
    d_over_b: Any,
    speed: Any,
    reference: float | None = None,
    paper: Any = None,
    title: str = "Flutter speed of two vertical harvesters against their spacing",
    label: str = "aeroharvest",
    path: str | Path | None = None,
) -> Figure:
    """Flutter speed U_F (m/s) against spacing d/b, with the single-harvester ``reference`` speed
    (m/s) as a horizontal line and the paper's points ``paper`` = (d/b values, speeds) or a mapping
    {d/b: speed} marked. A spacing whose speed is NaN (no flutter found in the searched range) is
    marked in a grey band along the top, "no flutter in range"; the x-axis spans every spacing."""
    x, y = _pair((d_over_b, speed))
    if x.shape != y.shape:
        raise ValueError(f"d_over_b and speed must have the same length, got {x.size} and {y.size}")
    fig = _figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    order = np.argsort(x)
    ax.plot(x[order], y[order], "o-", ms=4, color="k", label=_data_label(label, y))
    if reference is not None:
        ax.axhline(float(reference), ls="--", color="tab:green", lw=1.0,
                   label=f"single harvester, {float(reference):.4g} m/s")
    xs = [x]
    if paper is not None:
        px, py = _pair((list(paper.keys()), list(paper.values()))) if isinstance(paper, Mapping) else _pair(paper)
        ax.plot(px, py, "s", mfc="none", color="tab:red", ms=7, label=_data_label("paper (Roccia et al. 2020)", py))
        xs.append(px)
    none = np.isfinite(x) & ~np.isfinite(y)
    if none.any():
        # a point without a speed draws nothing: marked above the values, on no speed of the scale
        _band_above(ax)
        ax.plot(x[none], np.full(int(none.sum()), 0.95), ls="", marker="v", color="0.4", ms=7,
                transform=ax.get_xaxis_transform(), clip_on=False, label="no flutter in range")
    _span_x(ax, np.concatenate(xs))
    ax.set_xlabel("spacing d/b (–)")
    ax.set_ylabel("flutter speed $U_F$ (m/s)")
    ax.set_title(title, fontsize="medium")
    ax.grid(True, lw=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return _maybe_save(fig, path)


def _data_label(label: str | None, *values: Any) -> str | None:
    """``label`` for a series with at least one finite value, else None (no legend entry for a
    line that draws nothing)."""
    return label if all(np.isfinite(np.asarray(v, dtype=float)).any() for v in values) else None


def _span_x(ax: Axes, x: np.ndarray) -> None:
    """x-limits covering every value of ``x`` (also those drawn without a y), with a margin: one
    value alone had left matplotlib's default −0.05…0.05 around 0."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return
    lo, hi = float(x.min()), float(x.max())
    pad = 0.05 * (hi - lo) if hi > lo else max(0.1 * abs(lo), 0.5)
    ax.set_xlim(lo - pad, hi + pad)


def _band_above(ax: Axes, band: float = 0.1) -> None:
    """Raise the y-limits so that the top ``band`` (axes fraction) holds no value, and shade it: marks
    of points without a value sit there, off the values' scale."""
    _shaded_band(ax, band, below=False)


def _shaded_band(ax: Axes, band: float, below: bool) -> None:
    """Widen the y-limits by a grey band of ``band`` (axes fraction) below or above every drawn value,
    with no tick in it (no scale for the marks it holds)."""
    lo, hi = ax.get_ylim()
    if not hi > lo:
        return
    ticks = [t for t in ax.get_yticks() if lo <= t <= hi]
    extra = band / (1.0 - band) * (hi - lo)
    span = (lo - extra, lo) if below else (hi, hi + extra)
    ax.set_ylim(min(span[0], lo), max(span[1], hi))
    ax.set_yticks(ticks)
    ax.axhspan(*span, color="0.93", lw=0, zorder=0)


def bifurcation(
    speeds: Any,
    amplitudes: Any,
    hopf: float | None = None,
    max_power: float | tuple[float, float] | None = None,
    paper: Any = None,
    *,
    ylabel: str,
    title: str = "Bifurcation diagram",
    labels: Sequence[str] | None = None,
    path: str | Path | None = None,
) -> Figure:
    """A bifurcation diagram: ``amplitudes`` (in the units ``ylabel`` names, shape (n,) or (n, K) for
    K harvesters) against free-stream speed (m/s). ``ylabel`` is required because the amplitudes the
    analysis returns are in SI units (rad, m, W): convert them (e.g. ``np.degrees``) and say so.

    ``hopf``: the Hopf speed (m/s), drawn as a vertical line and a point at zero amplitude.
    ``max_power``: the speed (m/s) of maximum mean power, or (speed, value), drawn as a dotted line.
    ``paper``: the paper's values: a pair (speeds, values) of points, or a mapping with any of
    ``"hopf"`` (m/s), ``"max"`` ((speed, value) or speed), ``"points"`` ((speeds, values)) and
    ``"unit"`` (of the values, e.g. " mW", for the legend).
    """
    u = np.atleast_1d(np.asarray(speeds, dtype=float))
    amp = np.asarray(amplitudes, dtype=float)
    if amp.ndim == 1:
        amp = amp[:, None]
    if amp.shape[0] != u.size:
        raise ValueError(f"amplitudes must have one row per speed ({u.size}), got shape {amp.shape}")
    fig = _figure(figsize=(9.0, 4.5), layout="constrained")  # room for the legend beside the axes
    ax = fig.add_subplot()
    order = np.argsort(u)
    for i in range(amp.shape[1]):
        lab = labels[i] if labels is not None else (f"harvester {i}" if amp.shape[1] > 1 else "aeroharvest")
        # mirror-image plates have equal curves: line patterns and shrinking markers keep each visible
        ax.plot(u[order], amp[order, i], marker="o", ls=_line_style(i), ms=max(3.0, 6.0 - 1.5 * i), lw=1.0,
                label=_data_label(lab, amp[:, i]))
    if hopf is not None:
        ax.axvline(float(hopf), ls="--", color="tab:green", lw=1.0, label=f"Hopf, {float(hopf):.4g} m/s")
        ax.plot([float(hopf)], [0.0], "D", color="tab:green", ms=6)
    if max_power is not None:
        mp = np.atleast_1d(np.asarray(max_power, dtype=float))
        unit = dict(paper).get("unit", "") if isinstance(paper, Mapping) else ""
        value = f"{mp[1]:.4g}{unit} at " if mp.size > 1 else ""
        ax.axvline(mp[0], ls=":", color="tab:purple", lw=1.2, label=f"maximum mean power, {value}{mp[0]:.4g} m/s")
        if mp.size > 1:
            ax.plot([mp[0]], [mp[1]], "*", color="tab:purple", ms=10)
    if paper is not None:
        pd = dict(paper) if isinstance(paper, Mapping) else {"points": paper}
        if "points" in pd:
            px, py = _pair(pd["points"])
            ax.plot(px, py, "s", mfc="none", color="tab:red", ms=7, label=_data_label("paper", py))
        if "hopf" in pd:
            ax.axvline(float(pd["hopf"]), ls="--", color="tab:red", lw=0.8,
                       label=f"paper Hopf, {float(pd['hopf']):.4g} m/s")
        if "max" in pd:
            m = np.atleast_1d(np.asarray(pd["max"], dtype=float))
            if m.size > 1:
                ax.plot([m[0]], [m[1]], "*", mfc="none", color="tab:red", ms=12,
                        label=f"paper maximum, {m[1]:.5g}{pd.get('unit', '')} at {m[0]:.3g} m/s")
            else:
                ax.axvline(m[0], ls=":", color="tab:red", lw=0.8, label=f"paper maximum power at {m[0]:.3g} m/s")
    ax.set_xlabel("free-stream speed U∞ (m/s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    ax.grid(True, lw=0.3)
    _legend_outside(ax, "small")
    return _maybe_save(fig, path)


def _legend_outside(ax: Axes, fontsize: str) -> None:
    """The legend to the right of the axes, never over the data (constrained layout makes room)."""
    if not ax.get_legend_handles_labels()[0]:  # nothing drawn has a label: no empty legend box
        return
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False)


def plot_result(
    result: Any,
    out: str | Path | None = None,
    animate: bool = False,
    var: str = "theta",
    harvester: int | None = None,
    written: list[Path] | None = None,
) -> list[Path]:
    """Every figure of one run, for ``aeroharvest plot RESULT.nc [--animate]``.

    ``result`` is a Dataset, a Result (``.ds``) or a path to a saved result. Writes, into ``out``
    (default: beside the file, or the working directory): ``<stem>_summary.png`` (time histories and
    last wake), ``<stem>_phase.png`` (phase portraits of ``var`` with the fitted ellipses),
    ``<stem>_spectrum.png`` (spectrum of ``var`` of ``harvester``, by default the one that swings
    most, over the steady window) and, with ``animate``, ``<stem>_wake.gif`` (or .mp4 when ffmpeg
    exists). Returns the paths written. Every figure uses one window, the run's (the steady window
    of θ, else the last quarter: the one of the mean power), and names it. A figure the run cannot
    give (a constant or NaN ``var``, a window of fewer than ``MIN_SPECTRUM_SAMPLES`` samples for the
    spectrum, no wake snapshot to animate) is left out with a warning saying why. The paths are
    also appended to ``written`` as each is written, when given (a failure to write one, an
    OSError, then leaves the caller the list of those before it).
    """
    animate = flag("animate", animate)
    if var not in _RATE:
        raise ValueError(f"var must be one of {sorted(_RATE)}, got {var!r}")
    stem, base = "result", Path.cwd()
    if isinstance(result, (str, Path)):
        from .results import Result

        path = Path(result)
        ds = Result.load(path).ds
        stem, base = path.stem, path.parent
    else:
        ds = getattr(result, "ds", result)
    out = Path(out) if out is not None else base
    out.mkdir(parents=True, exist_ok=True)
    n = _valid(ds)
    x = np.asarray(ds[var].values[:n], dtype=float)
    if harvester is not None:
        harvester = integer("harvester", harvester, 0, ds.sizes["harvester"] - 1)
    written = [] if written is None else written
    written.append(save(summary(ds), out / f"{stem}_summary.png"))
    name = DISPLAY[var][2]
    if n < 8:
        why = f"the run has {n} samples (8 or more make a phase portrait or a spectrum)"
    elif not np.isfinite(x).all():
        why = _no_window_reason(ds, n, "these figures") if _run_window(ds) is None else \
            f"the {name} has {int((~np.isfinite(x)).sum())} NaN samples"
    elif not np.ptp(x) > 0:
        why = f"the {name} is constant ({DISPLAY[var][0] * x.flat[0]:.6g} {DISPLAY[var][1]}): no motion to draw"
    else:
        why = None
        if harvester is None:  # a plate at rest (round-off only) has no spectrum of its own
            harvester = int(np.argmax(np.ptp(x, axis=0)))
        for what, make in (("phase", lambda: phase_portrait(ds, var)),
                           ("spectrum", lambda: spectrum_plot(ds, var=var, harvester=harvester))):
            try:
                written.append(save(make(), out / f"{stem}_{what}.png"))
            except ValueError as e:  # a window too short for a portrait, or to hold a peak
                warnings.warn(f"no {what} figure: {e}", stacklevel=2)
    if why is not None:
        warnings.warn(f"no phase or spectrum figure: {why}", stacklevel=2)
    if animate:
        if "wake_x" not in ds or ds.sizes.get("snapshot", 0) == 0:
            warnings.warn("no wake animation: the result holds no wake snapshot (simulate(..., snapshots=...), "
                          "or output.snapshots in a case file, stores them)", stacklevel=2)
        else:
            suffix = ".mp4" if shutil.which("ffmpeg") else ".gif"
            written.append(animate_wake(ds, out / f"{stem}_wake{suffix}"))
    return written


# --------------------------------------------------------------------------------------------------
# sweeps

#: Display scale and unit for the SI units a sweep's outputs carry.
_SWEEP_UNITS = {"W": (1e3, "mW"), "rad": (180.0 / np.pi, "deg"), "m": (1e3, "mm")}
#: How a file's UDUNITS unit strings read on a figure.
_UNIT_TEXT = {"ohm": "Ω", "kg/m^3": "kg/m³", "N/m^2": "N/m²", "N s/m^2": "N s/m²", "mW/mm^2": "mW/mm²"}


def _display_unit(units: str, scaled: bool = True) -> tuple[float, str]:
    """(scale, unit as written) for a sweep variable's ``units``: an output's SI unit shown scaled
    (W as mW, rad as deg, m as mm) unless ``scaled`` is false, and UDUNITS strings as people write
    them (ohm as Ω, kg/m^3 as kg/m³)."""
    scale, unit = _SWEEP_UNITS.get(units, (1.0, units)) if scaled else (1.0, units)
    return scale, _UNIT_TEXT.get(unit, unit)
#: Index variables that describe a point rather than answer a question.
_SWEEP_BOOKKEEPING = ("window_start", "window_end", "steady_detected", "growth_rate", "mean_power_cycles")


def sweep_figure(index: Any, path: str | Path | None = None, case: Any = None) -> Figure:
    """Every numeric output of a sweep against its first numeric swept parameter, one panel each,
    a line per value of the other swept parameters and per harvester (W shown in mW, rad in deg, m in
    mm). A swept parameter that is positive and spans more than a decade (a load resistance) has a
    log axis, its values written in one format. Points whose run found no steady limit cycle
    (``steady_detected`` = 0 with the automatic window) are drawn hollow: a transient's numbers; a
    mean power over less than one whole voltage cycle (``mean_power_cycles`` = 0) is crossed; a
    flutter sweep's static divergence (``flutter_status`` = "divergence", 0 Hz) is ringed by a diamond.
    Points without a value (stopped, failed, pending, or a completed point whose answer is no
    number, e.g. no flutter) are gaps in the lines, marked in a grey band along the bottom of each
    panel, and so is a harvester without a value where another has one; with several lines, each
    mark names its line. The title names the case (and U∞, for a sweep that does not vary it or
    search for it; a flutter sweep's method; N and a simulation's steps, where not swept) and counts
    the points. When no point has a value the figure says why instead of drawing empty panels.
    Tick labels read as the values (no offset), a nearly flat panel spans at least 1e-3 of its
    values' magnitude, an output equal at two or more points (and every harvester) is said in the
    title instead of drawn, and the legend writes the other parameters' values in one format, with
    units.

    ``index`` is the sweep's index Dataset (``run_sweep(...).index`` or ``index.nc``); ``case`` the
    sweep (:class:`~aeroharvest.sweep.Sweep`), its base case (a :class:`~aeroharvest.case.Case`) or
    the case's dict, for the title (else the base case the index stores in ``base_case``, and its
    ``sweep_kind``; else its attributes ``case_name``, ``speed`` and ``kind``, where present).
    """
    from .sweep import as_grid

    keys = json.loads(index.attrs["swept"])
    numeric = [k for k in keys if np.asarray(index[k].values).dtype.kind in "iuf"]
    if not numeric:
        raise ValueError(f"sweep_figure needs a numeric swept parameter; this sweep varies {keys}")
    grid = as_grid(index)
    x_key = numeric[0]
    others = [k for k in keys if k != x_key]
    names = [n for n, v in index.data_vars.items()
             if v.dtype.kind == "f" and n not in _SWEEP_BOOKKEEPING and "point" in v.dims]
    if not names:
        raise ValueError("the sweep has no numeric outputs to draw")
    x = np.asarray(grid[x_key].values, dtype=float)
    combos = list(itertools.product(*[grid[k].values.tolist() for k in others])) if others else [()]
    drawn = [n for n in names if np.isfinite(np.asarray(index[n].values, dtype=float)).any()]
    # an output equal at every point (the larger plate's relative amplitude, 1) draws a flat line on a
    # magnified axis: said in the title instead
    constant = [n for n in drawn if _constant_value(index[n]) is not None]
    if len(constant) < len(drawn):
        drawn = [n for n in drawn if n not in constant]
    else:
        constant = []
    title = _sweep_title(index, case, keys, band=bool(drawn))
    if constant:
        said = []
        for n in constant:
            scale, unit = _display_unit(index[n].attrs.get("units", ""))
            unit = "" if unit in ("", "1") else f" {unit}"
            said.append(f"{index[n].attrs.get('long_name', n)} = {scale * _constant_value(index[n]):.6g}{unit}")
        title += "\n" + textwrap.fill("the same at every point: " + ", ".join(said), 90)
    value_text = {k: _value_text(grid[k]) for k in others}
    xl = grid[x_key].attrs.get("long_name", x_key)
    xu = _display_unit(grid[x_key].attrs.get("units", ""), scaled=False)[1]  # the swept values as they are
    if not drawn:
        fig = _figure(figsize=(7.0, 3.4), layout="constrained")
        ax = fig.add_subplot()
        _mark_missing(ax, grid, x, x_key, others, combos, None)
        ax.set_yticks([])
        ax.text(0.5, 0.62, _no_output_text(index, names), ha="center", va="center", transform=ax.transAxes,
                fontsize="small")
        axes = [ax]
    else:
        fig = _figure(figsize=(7.0, 2.6 * len(drawn) + 0.9), layout="constrained")
        axes = list(fig.subplots(len(drawn), 1, sharex=True, squeeze=False)[:, 0])
        for ax, name in zip(axes, drawn):
            var = grid[name]
            hollow = [False]  # the panel's legend has said what a hollow marker means
            crossed = [False]  # ... and what a cross does
            diamond = [False]  # ... and a diamond
            # a fixed averaging window never counts as detected: only an "auto" one tells a transient
            searched = index.attrs.get("window", "auto") == "auto"
            scale, unit = _display_unit(var.attrs.get("units", ""))
            harvesters = var["harvester"].values.tolist() if "harvester" in var.dims else [None]
            shown = []  # the panel's values as drawn, for its y-span
            for ci, combo in enumerate(combos):
                sel = dict(zip(others, combo))
                for hi, h in enumerate(harvesters):
                    y = np.asarray(var.sel(sel if h is None else {**sel, "harvester": h}).transpose(x_key).values,
                                   dtype=float)
                    if not np.isfinite(y).any():
                        continue  # e.g. a harvester only the larger arrays have, at a point that failed
                    label = ", ".join([f"{_symbol(grid[k], k)} = {value_text[k](v)}" for k, v in sel.items()]
                                      + ([f"harvester {h}"] if h is not None and len(harvesters) > 1 else []))
                    colour, ls, marker = _sweep_style(ci, hi, len(combos))
                    # mirror-image plates have equal values: shrinking markers keep the first visible
                    ms = max(3.0, 6.5 - 1.2 * hi)
                    ax.plot(x, scale * y, marker=marker, ms=ms, lw=1.0, color=colour, ls=ls, label=label or None)
                    shown.append(scale * y)
                    transient = _not_steady(grid, sel, x_key) & np.isfinite(y) & searched
                    if transient.any():  # a transient's "amplitude" or power is not the limit cycle's
                        ax.plot(x[transient], scale * y[transient], ls="none", marker=marker, ms=ms, mfc="white",
                                mec=colour, label=None if hollow[0] else "hollow: no steady state (a transient)")
                        hollow[0] = True
                    partial = _partial_cycle(grid, name, sel, h, x_key) & np.isfinite(y) & (y != 0.0)
                    if partial.any():  # a plain mean over less than one voltage cycle is biased
                        ax.plot(x[partial], scale * y[partial], ls="none", marker="x", ms=ms + 3, color=colour,
                                label=None if crossed[0] else "×: less than one voltage cycle in the window "
                                                              "(a biased plain mean)")
                        crossed[0] = True
                    div = np.array([st == "divergence" for st in _grid_strings(grid, "flutter_status", sel, x_key)])
                    div &= np.isfinite(y)
                    if div.any():  # a static divergence's speed (0 Hz) is not a flutter speed
                        ax.plot(x[div], scale * y[div], ls="none", marker="D", ms=ms + 2, mfc="none", mec=colour,
                                label=None if diamond[0] else "◇: static divergence (0 Hz), not flutter")
                        diamond[0] = True
            rows = _mark_missing(ax, grid, x, x_key, others, combos, name)
            long = var.attrs.get("long_name", name)
            if len(long) > 40 and " (" in long:  # a long_name's explanation belongs in the file, not the axis
                long = long.split(" (")[0]
            ax.set_ylabel(textwrap.fill(f"{long} ({unit})" if unit else long, 28), fontsize="small")
            ax.grid(True, lw=0.3)
            _least_y_span(ax, np.concatenate(shown) if shown else np.empty(0))
            _band_below(ax, rows)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:  # the lines (when more than one) and the marked gaps
            ax.legend(fontsize="x-small", loc="best")
    _sweep_x_axis(axes, x)
    for ax in axes:
        _no_tick_offset(ax)
    axes[-1].set_xlabel(f"{xl} ({xu})" if xu and xu != "1" else xl)
    fig.suptitle(title, fontsize="medium")
    return _maybe_save(fig, path)


#: Markers of harvesters 0, 1, ... in a sweep figure; with the four line patterns, no two of the
#: first 20 harvesters look alike even when a colour stands for another swept parameter.
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")
#: How a point without a value is marked, in a grey band along the bottom of a sweep's panels.
_MISSING = {"stopped": ("X", "tab:red", "stopped"), "failed": ("x", "k", "failed"),
            "pending": ("o", "0.5", "pending")}


def _symbol(coord: Any, key: str) -> str:
    """A swept parameter's short name for a legend: its coordinate's ``symbol`` ("R", "d/b"), else
    its case key."""
    return str(coord.attrs.get("symbol", key))


def _value_text(coord: Any) -> Callable[[Any], str]:
    """A function writing one value of swept parameter ``coord`` for a legend, in one format for all
    its values (%.4g, more digits where that would write two of them alike, scientific for all when
    %g would write any of them so: never "100000" beside "1e+06") and with its units unless
    dimensionless ("1")."""
    values = np.asarray(coord.values)
    units = str(coord.attrs.get("units", ""))
    suffix = f" {_display_unit(units, scaled=False)[1]}" if units and units != "1" else ""
    if values.dtype.kind in "iu":
        return lambda v: f"{v}{suffix}"
    if values.dtype.kind != "f":  # strings, booleans: as they are
        return lambda v: f"{v}"
    text = _distinct_format(values, 4)
    return lambda v: f"{text(v)}{suffix}"


def _distinct_format(values: np.ndarray, digits: int) -> Callable[[float], str]:
    """:func:`_number_format` of ``values`` with the fewest digits from ``digits`` on (up to 12) that
    write no two of them alike."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    for d in range(digits, 13):
        text = _number_format(finite, d)
        if len({text(v) for v in finite}) == len(set(finite.tolist())):
            break
    return text


def _number_format(values: np.ndarray, digits: int) -> Callable[[float], str]:
    """%.{digits}g for ``values``, or scientific for all of them where %g would turn any one so."""
    nonzero = np.abs(values[values != 0.0])
    sci = bool(nonzero.size and ((nonzero < 1e-4) | (nonzero >= 10.0**digits - 0.5)).any())

    def text(v: float) -> str:
        if not sci or v == 0.0 or not np.isfinite(v):
            return f"{v:.{digits}g}"
        mantissa, exponent = f"{v:.{digits - 1}e}".split("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{exponent}"

    return text


def _least_y_span(ax: Axes, y: np.ndarray, rel: float = 1e-3) -> None:
    """Widen a nearly flat panel's y range (display units) to ``rel`` × the values' magnitude, centred
    on them: round-off differences (88.8868 against 88.8869 mW) must not fill the axis."""
    y = y[np.isfinite(y)]
    if y.size == 0 or ax.get_yscale() != "linear":
        return
    lo, hi = float(y.min()), float(y.max())
    span = rel * max(abs(lo), abs(hi))
    if span > 0.0 and hi - lo < span:
        span = max(span, 1.1 * (hi - lo))  # a margin, so that no marker sits on the frame
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _no_tick_offset(ax: Axes) -> None:
    """Tick labels that read as the values: no "+8.886e1" offset over "0.0068 … 0.0080". Only a
    ScalarFormatter has an offset (log axes and fixed swept-value labels are left as they are)."""
    for axis in (ax.xaxis, ax.yaxis):
        if isinstance(axis.get_major_formatter(), ScalarFormatter):
            axis.get_major_formatter().set_useOffset(False)


def _sweep_style(ci: int, hi: int, ncombos: int) -> tuple[str, str | tuple, str]:
    """(colour, line style, marker) of the line of combination ``ci`` of the other swept parameters
    and harvester ``hi``: with one combination each harvester has a colour of its own; with several,
    the colour is the combination's, and the harvester's line pattern and marker tell them apart."""
    colour = f"C{(hi if ncombos == 1 else ci) % 10}"
    return colour, _line_style(hi), _MARKERS[hi % len(_MARKERS)]


def _not_steady(grid: Any, sel: dict, x_key: str) -> np.ndarray:
    """Along the swept x for one combination of the others: True where a completed simulation point
    found no steady limit cycle (``steady_detected`` = 0); all False for an index without the flag."""
    if "steady_detected" not in grid:
        return np.zeros(grid.sizes[x_key], dtype=bool)
    v = grid["steady_detected"].sel(sel) if sel else grid["steady_detected"]
    return np.asarray(v.transpose(x_key).values) == 0


def _partial_cycle(grid: Any, name: str, sel: dict, h: Any, x_key: str) -> np.ndarray:
    """Along the swept x, for the mean power of one combination and harvester: True where the mean is
    a plain mean of the window's samples (``mean_power_cycles`` = 0); all False for other outputs or an
    index without the count."""
    if name != "mean_power" or "mean_power_cycles" not in grid:
        return np.zeros(grid.sizes[x_key], dtype=bool)
    c, sub = grid["mean_power_cycles"], dict(sel)
    if h is not None and "harvester" in c.dims:
        sub["harvester"] = h
    if sub:
        c = c.sel(sub)
    return np.asarray(c.transpose(x_key).values, dtype=float) == 0


def _grid_strings(grid: Any, name: str, sel: dict, x_key: str) -> list[str]:
    """The strings of index variable ``name`` along the swept x for one combination of the others
    ("" where that combination was not swept); an index without it counts its points completed."""
    if name not in grid:
        return ["completed" if name == "status" else ""] * grid.sizes[x_key]
    v = grid[name].sel(sel) if sel else grid[name]
    return ["" if not isinstance(s, str) else s for s in np.asarray(v.transpose(x_key).values, dtype=object).tolist()]


def _mark_missing(ax: Axes, grid: Any, x: np.ndarray, x_key: str, others: list, combos: list,
                  name: str | None) -> int:
    """Mark along the bottom of ``ax`` every point of the grid without a value of output ``name``
    (None: of any), by why: stopped, failed, pending, or a completed point's own answer (its
    run_status before any colon, e.g. "no flutter"); one row per combination of the other swept
    parameters that has such a point. With several combinations, a mark's edge has its
    combination's line colour and its legend entry names the combination. A harvester without a
    value at a point where another has one is marked too, hollow, in its own marker and colour:
    its line only skipped the point (or was not drawn at all). Returns the rows used (0: none)."""
    marks = []  # (combination, x index, marker, colour, edge colour, filled, label)
    value_text = {k: _value_text(grid[k]) for k in others}
    several = len(combos) > 1
    for ci, combo in enumerate(combos):
        sel = dict(zip(others, combo))
        status = _grid_strings(grid, "status", sel, x_key)
        run_status = _grid_strings(grid, "run_status", sel, x_key)
        where = ", ".join(f"{_symbol(grid[k], k)} = {value_text[k](v)}" for k, v in sel.items())
        line_colour = _sweep_style(ci, 0, len(combos))[0]
        harvesters: list = []
        if name is not None:
            v = (grid[name].sel(sel) if sel else grid[name]).transpose(x_key, ...)
            finite = np.isfinite(np.asarray(v.values, dtype=float).reshape(x.size, -1))
            has = finite.any(axis=1)
            if "harvester" in v.dims and finite.shape[1] > 1:
                harvesters = v["harvester"].values.tolist()
        else:
            finite = np.zeros((x.size, 1), dtype=bool)
            has = finite[:, 0]
        for j in np.flatnonzero(~has):
            st = status[j]
            if not st:  # a combination that was not swept
                continue
            # the reason, short: "harvesters 0 and 1 touch at step 20 (t = ...): gap ..." -> "harvesters 0 and 1 touch"
            why = _short_reason(run_status[j]) if j < len(run_status) else ""
            why = "" if why == "completed" else why
            if st in _MISSING:
                marker, colour, label = _MISSING[st]
                if st == "stopped" and why:
                    label = f"stopped: {why}"
            else:
                marker, colour, label = "v", "tab:purple", why or "no value"
            if several:  # which line the gap is in
                label = f"{label} ({where})"
            marks.append((ci, j, marker, colour, line_colour if several else colour, marker not in "ov", label))
        for j in np.flatnonzero(has):
            for hi in np.flatnonzero(~finite[j]) if harvesters else []:
                colour, _, marker = _sweep_style(ci, int(hi), len(combos))
                label = (f"harvester {harvesters[hi]}: no value where another has one"
                         + (f" ({where})" if several else ""))
                marks.append((ci, j, marker, colour, colour, False, label))
    rows = sorted({m[0] for m in marks})
    row_of = {ci: r for r, ci in enumerate(rows)}
    step = _mark_row_height(len(rows))
    handles: dict[str, Line2D] = {}
    for ci, j, marker, colour, edge, filled, label in marks:
        yv = 0.05 + step * row_of[ci]
        (ln,) = ax.plot([x[j]], [yv], ls="", marker=marker, color=colour, mec=edge, mfc=colour if filled else "none",
                        ms=7 if step >= 0.06 else 5, mew=1.5, transform=ax.get_xaxis_transform(), clip_on=False,
                        zorder=4)
        handles.setdefault(label, ln)
    for label, ln in handles.items():
        ln.set_label(label)  # once per reason, in the legend
    return len(rows)


def _mark_row_height(rows: int) -> float:
    """The height (axes fraction) of one row of marks: 0.06, less for many rows, so that the band
    stays under a third of the panel."""
    return min(0.06, 0.2 / max(rows, 1))


def _band_below(ax: Axes, rows: int) -> None:
    """Lower the y-limits so that ``rows`` rows of marks of points without a value sit in a grey band
    of their own, below every drawn value: on the values' own scale they read as values."""
    if rows == 0 or ax.get_yscale() != "linear":
        return
    # the marks sit at 0.05 + step i: at most 0.3
    _shaded_band(ax, 0.1 + _mark_row_height(rows) * (rows - 1), below=True)


def _sweep_x_axis(axes: list, x: np.ndarray) -> None:
    """Limits covering every swept value (also those without a value), a log scale for a positive
    parameter spanning more than a decade, and a tick at each value when there are few."""
    ax = axes[-1]
    xs = np.unique(x[np.isfinite(x)])
    if xs.size == 0:
        return
    log = bool(xs[0] > 0 and xs[-1] / xs[0] > 10.0)
    if log:
        for a in axes:
            a.set_xscale("log")
    lo, hi = float(xs[0]), float(xs[-1])
    if log:
        pad = (hi / lo) ** 0.05
        ax.set_xlim(lo / pad, hi * pad)
    else:
        pad = 0.05 * (hi - lo) if hi > lo else max(0.1 * abs(lo), 0.5)
        ax.set_xlim(lo - pad, hi + pad)
    if xs.size <= 10:
        ax.set_xticks(xs)
        # %g's digits, but one format for all: never "100000" beside "1e+06"
        text = _distinct_format(xs, 6)
        ax.set_xticklabels([text(v) for v in xs])
        ax.xaxis.set_minor_formatter(NullFormatter())


def _no_output_text(index: Any, names: list) -> str:
    """Why a sweep has nothing to draw: its outputs and the points' reasons."""
    why: dict[str, int] = {}

    def column(name: str, default: str) -> list:
        return index[name].values.tolist() if name in index else [default] * index.sizes["point"]

    for st, rs, err in zip(column("status", "completed"), column("run_status", ""), column("error", "")):
        text = str(err) if st == "failed" and err else (str(rs) if rs and rs != "completed" else str(st))
        why[text] = why.get(text, 0) + 1
    lines = [f"no point has a value of {', '.join(names)}"]
    for text, count in list(why.items())[:4]:
        lines.append(textwrap.fill(textwrap.shorten(f"{count} point{'s' if count != 1 else ''}: {text}", 240,
                                                    placeholder=" …"), 90))
    if len(why) > 4:
        lines.append(f"… and {len(why) - 4} other reasons (the index's run_status and error)")
    return "\n".join(lines)


def _stored_base_case(index: Any) -> dict | None:
    """The base case dict in the index's ``base_case`` attribute (JSON), or None without a readable one."""
    return _stored_json(index, "base_case")


def _stored_json(index: Any, name: str) -> dict | None:
    """The mapping in the index's JSON attribute ``name`` (``base_case``, ``options``), or None
    without a readable one."""
    try:
        data = json.loads(index.attrs[name])
    except (KeyError, TypeError, ValueError):
        return None
    return data if isinstance(data, Mapping) else None


def _constant_value(v: Any) -> float | None:
    """The one value of a sweep output that is the same (to 1e-12 of its size) at every point and
    harvester that has one, at two points or more; else None. (Two harvesters of one point are not
    two points: a one-point sweep's equal powers had been taken out of its figure.)"""
    x = np.asarray(v.transpose("point", ...).values, dtype=float).reshape(v.sizes["point"], -1)
    if int(np.isfinite(x).any(axis=1).sum()) < 2:
        return None
    x = x[np.isfinite(x)]
    ref = float(np.max(np.abs(x)))
    return float(x[0]) if float(np.ptp(x)) <= 1e-12 * max(ref, 1e-300) else None


def _sweep_title(index: Any, case: Any, keys: list, band: bool = True) -> str:
    """Two lines: the case (name; kind, and a flutter sweep's method; layout and U∞ where not swept;
    N, and a simulation's steps, where not swept) and the points' counts."""
    data: dict = {}
    kind = index.attrs.get("kind", index.attrs.get("sweep_kind"))  # aeroharvest.sweep writes sweep_kind
    options = _stored_json(index, "options")
    if case is None:  # the base case the sweep stored, as the CLI's title (which passes the Sweep) has it
        case = _stored_base_case(index)
    if hasattr(case, "base") and hasattr(case, "kind"):  # a Sweep
        kind, options = case.kind, getattr(case, "options", None) or options
        case = case.base
    if hasattr(case, "data") and isinstance(case.data, Mapping):  # a Case
        data = dict(case.data)
    elif isinstance(case, Mapping):
        data = dict(case)
    elif case is not None:
        raise TypeError(f"case must be a Sweep, a Case or a case dict, got {type(case).__name__}")
    if kind is None:
        kind = "flutter" if "flutter_speed" in index else None
    name = data.get("name") or index.attrs.get("case_name")
    flow = data.get("flow") if isinstance(data.get("flow"), Mapping) else {}
    speed = flow.get("speed", data.get("speed", index.attrs.get("speed")))
    layout = data.get("layout") if isinstance(data.get("layout"), Mapping) else {}
    parts = []
    if layout.get("kind"):
        lay = str(layout["kind"])
        if layout.get("n") is not None and "layout.n" not in keys:
            lay = f"{int(layout['n'])} harvester{'s' if int(layout['n']) != 1 else ''}, {lay}"
        for key, what in (("spacing_b", "d/b"), ("gap_b", "gap/b"), ("stagger_b", "stagger/b")):
            if layout.get(key) is not None and f"layout.{key}" not in keys:
                lay += f", {what} = {float(layout[key]):g}"
        parts.append(lay)
    if speed is not None and kind != "flutter" and "flow.speed" not in keys:
        parts.append(f"U∞ = {float(speed):.4g} m/s")
    # which numbers these are: the method and resolution (a time-method answer at N = 6 is not the
    # linear one at N = 30), and for a simulation its length
    fl = options.get("flutter") if isinstance(options, Mapping) else None
    method = str((fl if isinstance(fl, Mapping) else {}).get("method", "linear")) if kind == "flutter" else None
    numerics = data.get("numerics") if isinstance(data.get("numerics"), Mapping) else {}
    # a [sweep.flutter] panels wins over the case's numerics.panels, as in the sweep's points
    panels = (fl.get("panels") if isinstance(fl, Mapping) and kind == "flutter" else None) or numerics.get("panels")
    if panels is not None and "numerics.panels" not in keys and method != "theodorsen":
        parts.append(f"N = {int(panels)}")
    if kind == "simulate" and numerics.get("steps") is not None and "numerics.steps" not in keys:
        parts.append(f"{int(numerics['steps'])} steps")
    what = ", ".join(w for w in (kind, method and f"{method} method") if w)
    head = ((f"{name}" if name else "sweep") + (f" ({what})" if what else "")
            + (": " + ", ".join(parts) if parts else ""))
    counts = {s: int(index.attrs.get(s, 0)) for s in ("completed", "stopped", "failed", "pending")}
    gaps = ", ".join(f"{n} {s}" for s, n in counts.items() if s != "completed" and n)
    n_points = index.sizes.get("point", len(index.point))
    tail = (f"{n_points} point{'s' if n_points != 1 else ''}: {counts['completed']} completed"
            + (f", {gaps} ({'gaps, marked in the grey band' if band else 'marked'})" if gaps else ""))
    return f"{head}\n{tail}"
