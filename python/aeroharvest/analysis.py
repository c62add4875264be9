"""Post-flutter analysis of a run: envelopes and growth rates, steady state, spectra, ellipse fits of
phase portraits (LCO amplitude), mean harvested power, mirror symmetry, and the numbers of a
bifurcation diagram (Hopf speed, speed of maximum power).

The signal functions work on plain arrays (a signal ``x`` sampled at times ``t`` in seconds). The
Dataset functions (:func:`steady_window`, :func:`mean_power`, :func:`lco_summary`,
:func:`symmetry_defect`, :func:`symmetry_trend`, :func:`wake_symmetry`) read the simulator's Result
Dataset: variables ``h``, ``theta``, ``V``, ``hdot``, ``thetadot``, ``power`` on (time, harvester), the
wake snapshots, and the inputs in ``attrs['case']`` (``layout.positions``, ``layout.harvesters``).

Growth rates use cycle amplitudes: half the peak-to-peak swing between consecutive extrema. For an
envelope A e^{σt} this sequence is exactly geometric (each extremum is −e^{σT/2} times the previous
one), so a log-linear fit returns σ without bias, and a static offset of the signal does not enter.
Steady state and whole-cycle averages split the signal at hysteretic mean up-crossings instead, which
harmonics and noise do not confuse.
"""

from __future__ import annotations

import itertools
import json
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import scipy.fft
import scipy.optimize
import scipy.signal
import scipy.stats
import xarray as xr
from numpy.typing import ArrayLike

from . import checks
from .checks import integer, real
from .results import ResultLike

# numpy < 2 has it as trapz (the pinned minimum is 1.26)
_trapezoid = getattr(np, "trapezoid", None) or np.trapz

__all__ = [
    "Ellipse",
    "GrowthRate",
    "HopfEstimate",
    "LCOSummary",
    "MeanPower",
    "Peak",
    "Spectrum",
    "bifurcation_data",
    "cycle_amplitudes",
    "departure_time",
    "dominant_frequency",
    "envelope",
    "extrema",
    "fit_ellipse",
    "growth_rate",
    "hopf_from_growth_rates",
    "hopf_speed",
    "lco_amplitude",
    "lco_summary",
    "max_power_speed",
    "mean_power",
    "mirror_symmetric_start",
    "plunge_growth_rates",
    "resting",
    "sidebands",
    "spectrum",
    "steady_state",
    "steady_window",
    "symmetry_defect",
    "symmetry_trend",
    "up_crossings",
    "wake_symmetry",
]


# --------------------------------------------------------------------------------------------------
# input checks


def _signal(x: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    t = np.asarray(t, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be one-dimensional, got shape {x.shape}")
    if t.shape != x.shape:
        raise ValueError(f"t must have the shape of x {x.shape}, got {t.shape}")
    if x.size < 3:
        raise ValueError(f"x needs at least 3 samples, got {x.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t))):
        raise ValueError("x and t must be finite (drop the samples after a fault first)")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be strictly increasing (s)")
    return x, t


def _window_bounds(t: np.ndarray, window: Any, name: str = "window", of: str = "the signal") -> tuple[float, float]:
    """``window`` as (t0, t1) in s: a pair of finite numbers, t0 < t1, that meets the samples ``t``
    (when there are any); else a ValueError naming ``name`` (and ``of``, whose time range it missed)."""
    try:
        t0, t1 = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (t0, t1) in s, got {window!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise ValueError(f"{name} must have finite t0 < t1 (s), got ({t0}, {t1})")
    if len(t) and (t1 < t[0] or t0 > t[-1]):
        raise ValueError(f"{name} ({t0}, {t1}) s lies outside {of}'s time range ({t[0]}, {t[-1]}) s")
    return t0, t1


def _window_mask(t: np.ndarray, window: tuple[float, float] | None, name: str = "window") -> np.ndarray:
    """The samples of ``t`` in ``window`` = (t0, t1) s (all for None). A window that overlaps the
    samples only in part is clipped to them (what the analysis functions say of their windows:
    ``MeanPower.window`` gives the samples' bounds); one outside them, reversed, not finite or with
    fewer than 3 samples is a ValueError naming ``name``."""
    if window is None:
        return np.ones(t.shape, dtype=bool)
    t0, t1 = _window_bounds(t, window, name)
    mask = (t >= t0) & (t <= t1)
    if mask.sum() < 3:
        raise ValueError(f"{name} ({t0}, {t1}) s holds fewer than 3 samples")
    return mask


# --------------------------------------------------------------------------------------------------
# extrema, cycle amplitudes, envelope and growth rate


def extrema(x: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Alternating local maxima and minima of a sampled signal, refined by parabolic interpolation.

    Returns ``(t_ext, x_ext)``: times (s) and values of the extrema, in time order, alternating
    between maxima and minima. A plateau or a run of equal samples counts once.
    """
    x, t = _signal(x, t)
    dx = np.diff(x)
    # indices i where the slope changes sign (ignore exact zeros by carrying the previous sign)
    s = np.sign(dx)
    nz = np.flatnonzero(s)
    if nz.size < 2:
        return np.empty(0), np.empty(0)
    s_f = s[nz]
    change = np.flatnonzero(s_f[1:] != s_f[:-1])
    idx = nz[change + 1]  # first sample after the turning point (index into x is idx)
    out_t, out_x = [], []
    for i in idx:
        # the extremum sits at sample i (between slope dx[i-1] and dx[i]); refine on (i-1, i, i+1)
        if i <= 0 or i >= x.size - 1:
            continue
        y0, y1, y2 = x[i - 1], x[i], x[i + 1]
        den = y0 - 2.0 * y1 + y2
        h0, h1 = t[i] - t[i - 1], t[i + 1] - t[i]
        if den != 0.0 and abs(h0 - h1) <= 1e-9 * max(h0, h1):
            p = 0.5 * (y0 - y2) / den
            p = float(np.clip(p, -0.5, 0.5))
            out_t.append(t[i] + p * h1)
            out_x.append(y1 - 0.25 * (y0 - y2) * p)
        else:
            out_t.append(t[i])
            out_x.append(y1)
    te, xe = np.asarray(out_t), np.asarray(out_x)
    # sign changes of the slope alternate by construction; guard against a refined value that does not
    if te.size > 1:
        keep_t, keep_x = [te[0]], [xe[0]]
        for ti, xi in zip(te[1:], xe[1:]):
            if len(keep_x) >= 2 and (xi - keep_x[-1]) * (keep_x[-1] - keep_x[-2]) > 0:
                keep_t[-1], keep_x[-1] = ti, xi  # same direction: the previous was not an extremum
            elif xi == keep_x[-1]:
                continue
            else:
                keep_t.append(ti)
                keep_x.append(xi)
        te, xe = np.asarray(keep_t), np.asarray(keep_x)
    return te, xe


def cycle_amplitudes(
    x: ArrayLike, t: ArrayLike, window: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Half peak-to-peak amplitudes between consecutive extrema.

    Returns ``(t_mid, amplitude)``: the midpoint times (s) of each pair of consecutive extrema and half
    their difference (units of ``x``). Two values per oscillation cycle.
    """
    x, t = _signal(x, t)
    m = _window_mask(t, window)
    te, xe = extrema(x[m], t[m])
    if te.size < 2:
        return np.empty(0), np.empty(0)
    return 0.5 * (te[1:] + te[:-1]), 0.5 * np.abs(np.diff(xe))


def envelope(x: ArrayLike, t: ArrayLike, method: str = "hilbert") -> np.ndarray:
    """The response envelope of ``x`` at every sample time ``t`` (units of ``x``).

    ``method="hilbert"``: modulus of the analytic signal of ``x − mean(x)`` (scipy.signal.hilbert);
    accurate away from the ends (end effects over about one period).
    ``method="peaks"``: cycle amplitudes (half peak-to-peak) interpolated log-linearly in time, held
    constant beyond the first and last extremum; robust for long signals and static offsets.
    """
    x, t = _signal(x, t)
    if method == "hilbert":
        return np.abs(scipy.signal.hilbert(x - x.mean()))
    if method == "peaks":
        tm, a = cycle_amplitudes(x, t)
        if tm.size == 0:
            raise ValueError("x has no oscillation (fewer than two extrema): no peak envelope")
        a = np.maximum(a, np.finfo(float).tiny)
        return np.exp(np.interp(t, tm, np.log(a)))
    raise ValueError(f"method must be 'hilbert' or 'peaks', got {method!r}")


class GrowthRate(NamedTuple):
    """Growth rate σ (1/s) of an envelope A e^{σt}, from a linear fit of log-amplitude against time."""

    sigma: float
    """growth rate (1/s); negative when the response decays"""
    stderr: float
    """standard error of σ (1/s) from the fit's residuals"""
    n: int
    """number of amplitude samples in the fit"""
    window: tuple[float, float]
    """time window (s) actually fitted"""
    method: str
    """"peaks" or "hilbert", as asked"""


def growth_rate(
    x: ArrayLike, t: ArrayLike, window: tuple[float, float] | None = None, method: str = "peaks"
) -> GrowthRate:
    """Growth rate σ (1/s) of the envelope of ``x`` within ``window`` = (t0, t1) in s.

    ``method="peaks"`` (default) fits log of the half peak-to-peak cycle amplitudes against their
    times, which is unbiased for an exponential envelope and insensitive to offsets; it assumes a nearly
    sinusoidal, smooth signal (one maximum and one minimum per cycle, as near flutter onset, and as
    the simulator's histories are). Noise beyond about (π/samples per cycle)² of the amplitude makes
    spurious extrema near each peak, whose tiny amplitudes bias σ badly (measured: σ = 0.05 1/s read
    as 0.19 under 0.1 % noise at 195 samples per cycle): smooth measured data first. Its standard
    error comes from the residuals (consecutive amplitudes share an extremum, so it is somewhat
    optimistic). ``method="hilbert"`` fits log of the Hilbert envelope at every sample of the window
    (the envelope is computed on the whole signal by FFT, which wraps it around: keep the window one
    period away from the signal's ends; the wrapped end biases σ towards 0 as the envelope's range over
    the signal grows: measured 2 % low for a factor e⁵, and σ = 5 1/s over 2 s, a factor e¹⁰, read as
    1.9); its samples are correlated, so its standard error is optimistic. For growth over a wide
    range, use "peaks".

    Skip the start transient by choosing ``t0``. Resolving σ of a few 0.01/s needs a window of several
    seconds (tens of cycles).
    """
    x, t = _signal(x, t)
    m = _window_mask(t, window)
    if method == "peaks":
        tm, a = cycle_amplitudes(x[m], t[m])
        ok = a > 0.0
        tm, a = tm[ok], a[ok]
        if tm.size < 3:
            raise ValueError(
                f"window holds {tm.size} cycle amplitudes; growth_rate needs at least 3 (two cycles): "
                "widen the window"
            )
        y = np.log(a)
    elif method == "hilbert":
        env = envelope(x, t, "hilbert")[m]
        tm = t[m]
        ok = env > 0.0
        tm, y = tm[ok], np.log(env[ok])
        if tm.size < 3:
            raise ValueError("window holds fewer than 3 samples with a non-zero envelope")
    else:
        raise ValueError(f"method must be 'peaks' or 'hilbert', got {method!r}")
    fit = scipy.stats.linregress(tm, y)
    return GrowthRate(float(fit.slope), float(fit.stderr), int(tm.size), (float(tm[0]), float(tm[-1])), method)


# --------------------------------------------------------------------------------------------------
# steady state


def up_crossings(x: ArrayLike, t: ArrayLike, level: float | None = None, hysteresis: float = 0.05) -> np.ndarray:
    """Sample indices where ``x`` crosses ``level`` upwards, after having been below
    ``level − hysteresis × (half the swing of x about level)``; small wiggles near the level (noise,
    harmonics) therefore do not count. ``level`` defaults to the mean of the second half of ``x``.
    """
    x, t = _signal(x, t)
    level = float(x[x.size // 2 :].mean()) if level is None else real("level", level)
    hysteresis = real("hysteresis", hysteresis, 0.0, 1.0, hi_open=True)
    y = x - level
    eps = hysteresis * 0.5 * (y.max() - y.min())
    out = []
    armed = False
    for i in np.flatnonzero((y < -eps) | (y >= 0.0)):
        if y[i] < -eps:
            armed = True
        elif armed:
            out.append(i)
            armed = False
    return np.asarray(out, dtype=int)


def steady_state(
    x: ArrayLike,
    t: ArrayLike,
    rtol: float = 0.01,
    cycles: int = 10,
    block: int | None = None,
) -> tuple[float, float] | None:
    """The window (t0, t1) in s over which the limit cycle has settled, or None.

    The signal is split into oscillation cycles at its upward crossings of its late mean (see
    :func:`up_crossings`), taken ``block`` cycles at a time (``block=2`` for period-doubled orbits,
    whose cycle amplitudes alternate; by default 1, then 2, 3 and 4 are tried in turn), and each
    block's amplitude is half its peak-to-peak swing. The steady window is the longest tail
    of the signal over which every block amplitude lies within ``rtol`` (relative) of the tail's mean
    amplitude; it must span at least ``cycles`` cycles, and it always ends at the last sample.
    A still-growing or decaying signal has no such tail and gives None; nor does a tail whose
    log-amplitude trend (a straight-line fit) changes it by more than ``rtol`` across the tail, so a
    slow growth that stays within rtol of its mean over a short tail is not taken for steady.
    """
    x, t = _signal(x, t)
    rtol = real("rtol", rtol, 0.0, 1.0, lo_open=True, hi_open=True)
    if int(cycles) != cycles or cycles < 2:
        raise ValueError(f"cycles must be an integer >= 2, got {cycles}")
    if block is None:
        for b in (1, 2, 3, 4):
            w = steady_state(x, t, rtol, cycles, b)
            if w is not None:
                return w
        return None
    if int(block) != block or block < 1:
        raise ValueError(f"block must be an integer >= 1 or None, got {block}")
    if np.ptp(x) == 0.0:
        return None
    up = up_crossings(x, t)[:: int(block)]
    need = int(np.ceil(cycles / block))
    if up.size - 1 < need:
        return None
    amp = np.array([0.5 * np.ptp(x[i:j + 1]) for i, j in itertools.pairwise(up)])
    best = None
    # grow the tail backwards while it stays within rtol of its mean
    for k in range(amp.size - 1, -1, -1):
        mean = amp[k:].mean()
        if mean <= 0.0 or np.max(np.abs(amp[k:] - mean)) > rtol * mean:
            break
        if amp.size - k >= need:
            best = k
    if best is None:
        return None
    # A slow growth or decay (σ of a few 0.01/s near flutter onset) can keep every block within rtol
    # of the mean over a short tail; a limit cycle also has no trend: the log-amplitude's fitted
    # change across the tail must stay within rtol.
    # The longest such tail that passes (a limit cycle still settling passes once it has settled).
    mid = 0.5 * (t[up[:-1]] + t[up[1:]])
    for k in range(best, amp.size - need + 1):
        slope = np.polyfit(mid[k:], np.log(amp[k:]), 1)[0]
        if abs(slope) * (t[up[-1]] - t[up[k]]) <= rtol:
            return float(t[up[k]]), float(t[-1])
    return None


# --------------------------------------------------------------------------------------------------
# spectrum


class Peak(NamedTuple):
    """A spectral peak: its frequency (Hz) and one-sided amplitude (units of the signal)."""

    frequency: float
    """Hz"""
    amplitude: float
    """one-sided amplitude (units of x): a sinusoid A sin(2πft) has amplitude A"""


@dataclass
class Spectrum:
    """One-sided amplitude spectrum of a real signal (Hann window by default).

    ``amplitude`` is scaled so that a sinusoid A sin(2π f t) shows a peak of height ≈ A at f.
    """

    frequency: np.ndarray
    """Hz"""
    amplitude: np.ndarray
    """units of the signal"""
    df: float
    """bin width of the (zero-padded) FFT, Hz"""
    resolution: float
    """1/duration of the analysed window, Hz (the unpadded bin width)"""
    window: str
    _xw: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    _tt: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    _wsum: float = field(repr=False, default=1.0)

    def amplitude_at(self, f: float) -> float:
        """Amplitude at any frequency f (Hz), from the windowed DTFT (no scalloping loss)."""
        return self._dtft_amplitude(real("f", f, 0.0, None, unit="Hz"))

    def _dtft_amplitude(self, f: float) -> float:
        z = np.sum(self._xw * np.exp(-2j * np.pi * f * self._tt))
        scale = 1.0 if f == 0.0 else 2.0
        return float(scale * abs(z) / self._wsum)

    def _refine(self, i: int, polish: bool = True) -> Peak:
        a = self.amplitude
        if 0 < i < a.size - 1 and min(a[i - 1], a[i], a[i + 1]) > 0.0:
            # parabolic interpolation on log-amplitude (near-Gaussian main lobe of the Hann window)
            y0, y1, y2 = np.log(a[i - 1 : i + 2])
            den = y0 - 2.0 * y1 + y2
            p = 0.5 * (y0 - y2) / den if den != 0.0 else 0.0
            p = float(np.clip(p, -0.5, 0.5))
        else:
            p = 0.0
        f = self.frequency[i] + p * self.df
        if polish and self._xw.size and f > 0.0:
            # polish: maximise the DTFT modulus within half a padded bin of the parabolic estimate
            res = scipy.optimize.minimize_scalar(
                lambda ff: -self._dtft_amplitude(ff),
                bounds=(max(f - 0.5 * self.df, 0.0), f + 0.5 * self.df),
                method="bounded",
                options={"xatol": 1e-5 * self.df},
            )
            f = float(res.x)
            return Peak(f, self._dtft_amplitude(f))
        # the parabola's vertex on log-amplitude
        if 0 < i < a.size - 1 and p != 0.0:
            y0, y1, y2 = np.log(a[i - 1 : i + 2])
            return Peak(float(f), float(np.exp(y1 - 0.25 * (y0 - y2) * p)))
        return Peak(float(f), float(a[i]))

    def peaks(
        self, min_rel: float = 0.03, fmin: float = 0.0, fmax: float | None = None, polish: bool = True
    ) -> list[Peak]:
        """Spectral peaks above ``min_rel`` × the largest, sorted by decreasing amplitude.

        Each peak is located by parabolic interpolation of the log-amplitude over its three highest
        bins; with ``polish`` (default) the frequency is then refined by maximising the windowed DTFT
        within half a bin, and the amplitude is the DTFT's at that frequency (no scalloping loss).
        Frequencies below two resolution bins (2/duration) are never peaks."""
        if not 0.0 <= min_rel < 1.0:
            raise ValueError(f"min_rel must lie in [0, 1), got {min_rel}")
        polish = checks.flag("polish", polish)
        _band(fmin, fmax)
        a = self.amplitude.copy()
        # below two resolution bins a "peak" is the zero-frequency lobe (a trend in the window)
        sel = self.frequency >= max(fmin, 2.0 * self.resolution)
        if fmax is not None:
            sel &= self.frequency <= fmax
        a[~sel] = 0.0
        if not np.any(a > 0.0):
            return []
        # the Hann main lobe is 4 unpadded bins wide: peaks closer than 2 bins are one lobe
        dist = max(1, int(round(2.0 * self.resolution / self.df)))  # noqa: RUF046 (numpy < 2 rounds a float64 to a float64)
        idx, _ = scipy.signal.find_peaks(a, height=min_rel * a.max(), distance=dist)
        out = [self._refine(int(i), polish) for i in idx]
        out = [p for p in out if p.frequency >= max(fmin, 2.0 * self.resolution)]
        return sorted(out, key=lambda p: -p.amplitude)

    def dominant_frequency(self, fmin: float = 0.0, fmax: float | None = None) -> float:
        """Frequency (Hz) of the largest peak above 2/duration, to a small fraction of a bin."""
        _band(fmin, fmax)
        a = self.amplitude.copy()
        floor = max(fmin, 2.0 * self.resolution)
        sel = self.frequency >= floor
        if fmax is not None:
            sel &= self.frequency <= fmax
        a[~sel] = 0.0
        if not np.any(a > 0.0):
            raise ValueError("the spectrum has no peak above 2/duration (constant signal or window too short?)")
        f = self._refine(int(np.argmax(a))).frequency
        if f < floor:
            # the refinement moved the largest bin's peak below the floor: the window holds fewer
            # than two cycles of it, where the negative-frequency image pulls the estimate
            raise ValueError(f"the dominant peak ({f:.4g} Hz) lies below max(fmin, 2/duration) = {floor:.4g} Hz: "
                             "the window holds fewer than two of its cycles; use a longer window")
        return f

    def distinct_peaks(self, min_rel: float = 0.03, fmax: float | None = None) -> list[Peak]:
        """:meth:`peaks`, strongest first, less each one that no valley (a dip of the spectrum below
        ``PEAK_VALLEY`` of it) separates from a stronger one kept, and each that may be a stronger
        one's sidelobe (within ``SIDELOBE_BINS`` resolution bins and below ``SIDELOBE_LEVEL`` of it).
        (A fixed least distance of 3 bins had hidden a resolved subharmonic 2.6 bins from f₀ while
        keeping a 6 % shoulder 3.1 bins out; a review of the figures.)"""
        kept: list[Peak] = []
        for p in self.peaks(min_rel, 0.0, fmax):  # by decreasing amplitude
            if all(self._apart(p, q) for q in kept):
                kept.append(p)
        return kept

    def _apart(self, p: Peak, q: Peak) -> bool:
        """Peak ``p`` is a tone of its own beside the stronger ``q``: a valley between them, and not
        within reach of q's sidelobes at a sidelobe's height."""
        if (abs(p.frequency - q.frequency) < SIDELOBE_BINS * self.resolution
                and p.amplitude < SIDELOBE_LEVEL * q.amplitude):
            return False
        lo, hi = sorted((p.frequency, q.frequency))
        between = self.amplitude[(self.frequency >= lo) & (self.frequency <= hi)]
        return (float(between.min()) if between.size else 0.0) < PEAK_VALLEY * p.amplitude

    def sidebands(self, min_rel: float = 0.03, fmax: float | None = None) -> list[tuple[float, float, Peak]]:
        """Peaks other than the fundamental as ``(f/f0, A/A0, peak)``, sorted by frequency
        (:meth:`distinct_peaks`: each a tone of its own, not a lobe of a stronger one).

        The fundamental is the largest peak. The paper's Fig. 11 shows sidebands at f/f0 = 2 and 3/2.
        """
        pk = self.distinct_peaks(min_rel, fmax)
        if not pk:
            return []
        f0, a0 = pk[0]
        return sorted(((p.frequency / f0, p.amplitude / a0, p) for p in pk[1:]), key=lambda r: r[0])


#: A peak is a tone of its own, not part of a stronger one's lobe, when the spectrum between them dips
#: below this fraction of the smaller peak: about half (the zero-padded FFT samples the dip a quarter
#: bin apart, never below its true depth: a subharmonic at 40 % of f₀ dipped to 0.51 of its height).
PEAK_VALLEY = 0.6
#: Within this many resolution bins (1/duration of the window) of a stronger peak, a peak below
#: ``SIDELOBE_LEVEL`` of it may be its sidelobe (the Hann window's first, −31.5 dB or 2.7 % of the
#: tone, peaks 2.3–2.6 bins out, past a null that is a valley of its own): not a tone, valley or not.
SIDELOBE_BINS, SIDELOBE_LEVEL = 3.0, 0.06


def _band(fmin: Any, fmax: Any) -> None:
    """A frequency band (Hz): 0 ≤ fmin, and fmin < fmax when fmax is given."""
    lo = real("fmin", fmin, 0.0, None, unit="Hz")
    if fmax is not None:
        real("fmax", fmax, lo, None, unit="Hz (above fmin)", lo_open=True)


def spectrum(
    x: ArrayLike,
    t: ArrayLike,
    window: tuple[float, float] | None = None,
    taper: str | tuple = "hann",
    pad: int = 4,
    detrend: bool = True,
) -> Spectrum:
    """One-sided FFT amplitude spectrum of ``x`` (sampled uniformly at ``t``, s) within ``window``.

    ``taper`` is any scipy.signal window name ("hann" by default, "boxcar" for none), or a tuple
    such as ``("kaiser", 8.0)`` for a window with parameters (a bad one is a ValueError naming
    ``taper``; ``window`` is the time window); ``pad`` is the zero-padding factor (FFT length = pad ×
    samples, rounded up to a fast length); ``detrend`` (True or False) removes the mean first so the
    zero bin does not leak into low frequencies.

    With the Hann window and the default polishing, a lone sinusoid's frequency comes out within
    1 % of a bin and its amplitude within 0.1 % once the window holds about 8 cycles or more; with
    fewer, the negative-frequency image leaks into the peak.
    """
    x, t = _signal(x, t)
    m = _window_mask(t, window)
    x, t = x[m], t[m]
    dt = np.diff(t)
    if np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("spectrum needs uniformly sampled t (constant time step)")
    pad = integer("pad", pad, 1, 64)
    detrend = checks.flag("detrend", detrend)
    dt = float(dt.mean())
    n = x.size
    w = _taper(taper, n)
    xd = x - x.mean() if detrend else x
    xw = xd * w
    nfft = scipy.fft.next_fast_len(pad * n, real=True)
    spec = scipy.fft.rfft(xw, nfft)
    freq = scipy.fft.rfftfreq(nfft, dt)
    amp = 2.0 * np.abs(spec) / w.sum()
    amp[0] *= 0.5
    if nfft % 2 == 0:
        amp[-1] *= 0.5
    return Spectrum(freq, amp, float(freq[1]), 1.0 / (n * dt), taper, xw, t - t[0], float(w.sum()))


def _taper(taper: Any, n: int) -> np.ndarray:
    """The taper (scipy.signal window) of ``n`` samples; a bad name is a ValueError naming ``taper``,
    not scipy's message, which calls it ``window`` (spectrum's time window)."""
    # a plain number is scipy's Kaiser window of that beta
    number = isinstance(taper, (int, float, np.floating, np.integer)) and not isinstance(taper, (bool, np.bool_))
    if not (number or isinstance(taper, str) or (isinstance(taper, tuple) and taper and isinstance(taper[0], str))):
        raise ValueError(f"taper must be a scipy.signal window name such as 'hann' or 'boxcar', a tuple "
                         f"(name, parameter, ...) or a number (a Kaiser beta), got {taper!r}")
    try:
        w = scipy.signal.get_window(taper, n, fftbins=False)
    except (ValueError, TypeError):  # scipy: "Invalid window name ... in parameter window=..."
        raise ValueError(f"taper must be a scipy.signal window name such as 'hann' or 'boxcar', a tuple "
                         f"(name, parameter, ...) or a number (a Kaiser beta), got {taper!r}") from None
    w = np.asarray(w, dtype=float)
    if not (np.all(np.isfinite(w)) and w.sum() > 0.0):
        raise ValueError(f"taper {taper!r} gives no usable window of {n} samples (its sum is not > 0)")
    return w


def dominant_frequency(x: ArrayLike, t: ArrayLike, window: tuple[float, float] | None = None, **kw: Any) -> float:
    """Dominant frequency (Hz) of ``x`` within ``window``; see :func:`spectrum`."""
    return spectrum(x, t, window, **kw).dominant_frequency()


def sidebands(
    x: ArrayLike, t: ArrayLike, window: tuple[float, float] | None = None, min_rel: float = 0.03, **kw: Any
) -> list[tuple[float, float, Peak]]:
    """Sidebands ``(f/f0, A/A0, peak)`` of ``x`` within ``window``; see :meth:`Spectrum.sidebands`."""
    return spectrum(x, t, window, **kw).sidebands(min_rel)


# --------------------------------------------------------------------------------------------------
# ellipse fit


@dataclass(frozen=True)
class Ellipse:
    """An ellipse: centre, semi-axes (major ≥ minor) and orientation of the major axis.

    The points are ``centre + shape @ (cos s, sin s)``; ``shape`` is the 2×2 matrix whose columns are
    the semi-axis vectors.
    """

    centre: tuple[float, float]
    semi_axes: tuple[float, float]
    angle: float
    """orientation of the major axis from the x axis, rad in (−π/2, π/2]"""
    shape: np.ndarray = field(repr=False)
    conic: np.ndarray = field(repr=False)
    """coefficients (A, B, C, D, E, F) of A x² + B xy + C y² + D x + E y + F = 0, unit norm"""
    rms_residual: float = float("nan")
    """rms of ((p − c)ᵀQ(p − c) − 1)/2 over the fitted points p, with Q the ellipse's matrix: about the
    rms relative radial deviation of the points from the ellipse (0 on it)"""

    @property
    def half_width(self) -> float:
        """Half the extent of the ellipse along x (units of x)."""
        return float(np.hypot(*self.shape[0]))

    @property
    def half_height(self) -> float:
        """Half the extent of the ellipse along y (units of y)."""
        return float(np.hypot(*self.shape[1]))

    def points(self, n: int = 200) -> np.ndarray:
        """``n`` points on the ellipse, shape (n, 2)."""
        s = np.linspace(0.0, 2.0 * np.pi, n)
        return np.asarray(self.centre) + (self.shape @ np.vstack([np.cos(s), np.sin(s)])).T


def fit_ellipse(x: ArrayLike, y: ArrayLike) -> Ellipse:
    """Direct least-squares ellipse fit (Fitzgibbon et al. 1999, numerically stable form of
    Halíř & Flusser 1998). Returns an ellipse (never a hyperbola) for ≥ 6 points that do not lie on
    a line; raises ValueError otherwise, or for points that fit no ellipse.

    The data are centred and scaled per axis before the fit so that, e.g., θ (rad) against θ̇ (rad/s)
    is as well conditioned as two coordinates of equal size; the result is mapped back.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length, got {x.size} and {y.size}")
    if x.size < 6:
        raise ValueError(f"fit_ellipse needs at least 6 points, got {x.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("x and y must be finite")
    mx, my = x.mean(), y.mean()
    sx, sy = x.std(), y.std()
    if sx == 0.0 or sy == 0.0:
        raise ValueError("x and y must both vary: the points lie on a line")
    u, v = (x - mx) / sx, (y - my) / sy
    D1 = np.column_stack([u * u, u * v, v * v])
    D2 = np.column_stack([u, v, np.ones_like(u)])
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        raise ValueError("no ellipse fits these points: they lie on a line") from None
    Mr = S1 + S2 @ T
    # premultiply by the inverse of the constraint matrix C1 = [[0,0,2],[0,-1,0],[2,0,0]]
    Mr = np.vstack([Mr[2] / 2.0, -Mr[1], Mr[0] / 2.0])
    _, vecs = np.linalg.eig(Mr)
    vecs = np.real(vecs)
    cond = 4.0 * vecs[0] * vecs[2] - vecs[1] ** 2
    ok = np.flatnonzero(cond > 0.0)
    if ok.size == 0:
        raise ValueError("no ellipse fits these points (degenerate or collinear data)")
    a1 = vecs[:, ok[np.argmax(cond[ok])]]
    coef = np.concatenate([a1, T @ a1])  # conic in (u, v)
    A, B, C, D, E, F = coef
    Q = np.array([[A, B / 2.0], [B / 2.0, C]])
    cu = np.linalg.solve(2.0 * Q, [-D, -E])
    Fc = F + 0.5 * (D * cu[0] + E * cu[1])  # value of the conic at its centre
    lam, vec = np.linalg.eigh(Q / -Fc)
    if np.any(lam <= 0.0):
        raise ValueError("the fitted conic is not a real ellipse")
    shape_uv = vec @ np.diag(1.0 / np.sqrt(lam))  # columns: semi-axis vectors in (u, v)
    S = np.diag([sx, sy])
    shape = S @ shape_uv
    centre = (float(mx + sx * cu[0]), float(my + sy * cu[1]))
    # semi-axes and orientation in (x, y) from the SVD of the shape matrix
    U, sig, _ = np.linalg.svd(shape)
    major = U[:, 0]
    angle = float(np.arctan2(major[1], major[0]))
    if angle <= -np.pi / 2:
        angle += np.pi
    elif angle > np.pi / 2:
        angle -= np.pi
    shape_xy = U @ np.diag(sig)
    # conic in (x, y): substitute u = (x - mx)/sx, v = (y - my)/sy
    Ax, Bx, Cx = A / sx**2, B / (sx * sy), C / sy**2
    Dx = D / sx - 2 * A * mx / sx**2 - B * my / (sx * sy)
    Ex = E / sy - 2 * C * my / sy**2 - B * mx / (sx * sy)
    Fx = F + A * mx**2 / sx**2 + B * mx * my / (sx * sy) + C * my**2 / sy**2 - D * mx / sx - E * my / sy
    conic = np.array([Ax, Bx, Cx, Dx, Ex, Fx])
    conic /= np.linalg.norm(conic)
    r = (D1 @ coef[:3] + D2 @ coef[3:]) / -Fc  # = (p−c)ᵀQ'(p−c) − 1 per point
    return Ellipse(centre, (float(sig[0]), float(sig[1])), angle, shape_xy, conic, float(np.sqrt(np.mean(r**2)) / 2))


def lco_amplitude(x: ArrayLike, xdot: ArrayLike) -> float:
    """LCO amplitude of ``x``: the half-width along x of the ellipse fitted to the phase portrait
    (x, ẋ) (units of x). Pass the steady window only."""
    return fit_ellipse(x, xdot).half_width


# --------------------------------------------------------------------------------------------------
# the Result Dataset


_DOT = {"h": "hdot", "theta": "thetadot"}


def _unwrap(ds: ResultLike) -> xr.Dataset:
    """An xarray Dataset as it is, or a :class:`~aeroharvest.Result`'s ``.ds``."""
    inner = getattr(ds, "ds", None)
    return inner if inner is not None and hasattr(inner, "data_vars") else ds


def _dataset(ds: ResultLike) -> xr.Dataset:
    """A result's Dataset (:func:`_unwrap`), checked to be a simulation result's."""
    ds = _unwrap(ds)
    if not (hasattr(ds, "data_vars") and hasattr(ds, "sizes")):
        raise TypeError(f"ds must be an xarray Dataset or an aeroharvest Result, got {type(ds).__name__}")
    if "time" not in ds.sizes or "harvester" not in ds.sizes:
        raise ValueError("ds must have the dimensions (time, harvester) of a simulation result")
    return ds


def _history_var(ds: xr.Dataset, var: str) -> None:
    """``var`` must be a time history per harvester (dimensions (time, harvester))."""
    names = [k for k, v in ds.data_vars.items() if v.dims == ("time", "harvester")]
    if var not in names:
        raise ValueError(f"var must be a time history per harvester, one of {names}, got {var!r}")


def _case(ds: xr.Dataset) -> dict:
    c = ds.attrs.get("case")
    if c is None:
        return {}
    if isinstance(c, (bytes, str)):
        try:
            return json.loads(c)
        except json.JSONDecodeError as e:
            raise ValueError(f"attrs['case'] is not valid JSON: {e}") from None
    return dict(c)


def harvester_params(ds: ResultLike) -> list[dict]:
    """Per-harvester parameters from ``attrs['case']`` (``layout.harvesters``, ``harvesters`` or a
    single ``harvester`` dict), or from variables ``harvester_<name>`` on dimension harvester."""
    ds = _unwrap(ds)
    k = ds.sizes["harvester"]
    case = _case(ds)
    hs = None
    for src in (case.get("layout", {}) if isinstance(case.get("layout"), dict) else {}, case):
        if isinstance(src.get("harvesters"), list):
            hs = [dict(h) for h in src["harvesters"]]
            break
        if isinstance(src.get("harvester"), dict):
            hs = [dict(src["harvester"]) for _ in range(k)]
            break
    if hs is None:
        hs = [{} for _ in range(k)]
    if len(hs) != k:
        raise ValueError(f"attrs['case'] lists {len(hs)} harvesters but the Dataset has {k}")
    for name in ds.data_vars:
        if name.startswith("harvester_") and ds[name].dims == ("harvester",):
            key = name[len("harvester_") :]
            for i in range(k):
                hs[i].setdefault(key, float(ds[name].values[i]))
    return hs


#: A harvester whose swing (peak to peak) of a variable is at most this fraction of the largest
#: harvester's stays at rest to round-off (the middle plate of a mirror-symmetric three-plate start:
#: 1e-12 of its neighbours'): it has no limit cycle, amplitude or frequency of its own.
REST_SWING = 1e-6


def resting(x: ArrayLike) -> np.ndarray:
    """Which columns (harvesters) of ``x`` (samples × harvesters) stay at rest: a swing of at most
    ``REST_SWING`` of the largest column's (every column, when none moves). NaN samples are ignored."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    swing = np.max(np.where(ok, x, -np.inf), axis=0, initial=-np.inf) - np.min(np.where(ok, x, np.inf), axis=0,
                                                                              initial=np.inf)
    swing = np.where(np.isfinite(swing), swing, 0.0)  # a column of NaN only: no swing seen
    return swing <= REST_SWING * swing.max(initial=0.0)


def _steady_time(ds: xr.Dataset, t: np.ndarray, n: int, var: str, rtol: float) -> tuple[float, float] | None:
    """Steady window common to every oscillating harvester (the latest start), from ``var``.

    A harvester that stays (nearly) at rest, e.g. the middle plate of a symmetric three-plate array,
    does not take part (:func:`resting`)."""
    if n < 3:
        raise ValueError(f"the run has {n} time samples ({n - 1} step{'' if n == 2 else 's'}): a steady window needs at least 3")
    x = np.asarray(ds[var].values[:n], dtype=float)
    bad = ~np.isfinite(x)
    if bad.any():  # NaN had given "max() arg is an empty sequence" (a review)
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{var} has {int(bad.sum())} non-finite samples within the run's completed steps (from "
                         f"t = {t[i]:.4g} s, harvester {j}): no steady window; pass mean_power(window=(t0, t1)) "
                         "a window that avoids them")
    if not np.any(np.ptp(x, axis=0) > 0):
        return None
    starts = []
    for i in np.flatnonzero(~resting(x)):
        w = steady_state(x[:, i], t, rtol=rtol)
        if w is None:
            return None
        starts.append(w[0])
    return max(starts), float(t[-1])


def _window_text(window: tuple[float, float], sep: str = "–") -> str:
    """A window's bounds (s) with the decimals that tell them apart: "5.53–8.62 s", "0.0067–0.0086 s"."""
    t0, t1 = (float(v) for v in window)
    span = abs(t1 - t0)
    digits = 2 if not np.isfinite(span) or span >= 0.1 or span == 0.0 else min(12, int(np.ceil(-np.log10(span))) + 1)
    return f"{t0:.{digits}f}{sep}{t1:.{digits}f} s"


def _completed(ds: xr.Dataset) -> int:
    """Number of valid time samples (the run may have stopped on a fault)."""
    n = ds.sizes["time"]
    sc = ds.attrs.get("steps_completed")
    if sc is not None:
        n = min(n, int(sc) + 1)
    return n


def steady_window(
    ds: ResultLike, var: str = "theta", rtol: float = 0.01, fraction: float = 0.25
) -> tuple[tuple[float, float], bool]:
    """``(window, detected)``: the steady window of ``var`` for all harvesters if one is detected
    (see :func:`steady_state`), otherwise the last ``fraction`` of the run and ``detected = False``.

    Where the run has a voltage that swings, V must be steady too (the window starts where both are):
    the power is V²/R, and a pitch can settle while the voltage still drifts by a few per cent (two
    harvesters at 8 m/s, N = 10: "steady" at 1,200 steps gave a power 3 % low). ``rtol`` bounds the
    drift of the amplitudes (relative), not of the power, which goes as V² and so may still drift by
    up to about 2·rtol within the window."""
    fraction = real("fraction", fraction, 0.0, 1.0, lo_open=True)
    ds = _dataset(ds)
    _history_var(ds, var)
    n = _completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    w = _steady_time(ds, t, n, var, rtol)
    if w is not None and var != "V" and "V" in ds and np.any(np.ptp(np.asarray(ds["V"].values[:n]), axis=0) > 0):
        wv = _steady_time(ds, t, n, "V", rtol)
        w = None if wv is None else (max(w[0], wv[0]), w[1])
    if w is not None:
        return w, True
    return (float(t[-1] - fraction * (t[-1] - t[0])), float(t[-1])), False


def _whole_cycles(p: np.ndarray, t: np.ndarray) -> tuple[slice, int]:
    """Slice of the samples of a power signal between its first and last (hysteretic) upward
    crossings of its mean, and the number of whole cycles of P it holds; used only for a power given
    without its voltage (whole cycles of P are those of V only for a half-wave-symmetric V). Fewer than
    two crossings (less than one whole cycle) give all samples and 0 cycles; so does a constant power
    (whose plain mean is exact)."""
    if np.ptp(p) == 0.0:
        return slice(0, p.size), 0
    up = up_crossings(p, t, level=float(p.mean()))
    if up.size < 2:
        return slice(0, p.size), 0
    return slice(int(up[0]), int(up[-1]) + 1), int(up.size - 1)


def _mean_over(p: np.ndarray, t: np.ndarray, s: slice) -> float:
    tw, pw = t[s], p[s]
    return _trapezoid(pw, tw) / (tw[-1] - tw[0]) if tw.size > 1 else float(pw.mean())


def _whole_voltage_cycles_mean(p: np.ndarray, v: np.ndarray, t: np.ndarray) -> tuple[float, int]:
    """Mean of the power ``p`` over whole cycles of its voltage ``v``, and their number (0, with the
    plain mean, when the window holds less than one, or v is constant).

    Whole cycles of V are whole cycles of P = V²/R for any periodic V; P's own mean-crossings are that
    only for a half-wave-symmetric V, and left a part cycle for an even harmonic or a period-2 orbit
    (a review measured 1.2-3.8 % over 10 cycles). The cycles run between the first and last
    (hysteretic) upward crossings of V's mean, or between its downward ones, whichever span more
    cycles (the mean of both when they span as many), so a mirror image (−V) gets the same value to
    the bit. A period-2 orbit crosses its mean once per short cycle, so it keeps a bias of order
    1/cycles (not always smaller than that of P's crossings: 1.3 % against 1.8 % at worst over 20 short
    cycles, and 1.3 % where P's happened to be exact)."""
    if np.ptp(v) == 0.0:
        return _mean_over(p, t, slice(0, p.size)), 0
    means, counts = [], []
    for x in (v, -v):  # the up-crossings of −V are the down-crossings of V
        c = up_crossings(x, t, level=float(x.mean()))
        if c.size >= 2:
            means.append(_mean_over(p, t, slice(int(c[0]), int(c[-1]) + 1)))
            counts.append(int(c.size - 1))
    if not means:
        return _mean_over(p, t, slice(0, p.size)), 0
    if len(means) == 2 and counts[0] == counts[1]:
        return 0.5 * (means[0] + means[1]), counts[0]
    k = int(np.argmax(counts))  # the direction with more whole cycles (of a mirror image: the same span)
    return means[k], counts[k]


@dataclass(frozen=True)
class MeanPower:
    """Mean harvested power over a window: per harvester and in total (W), the window (s) and whether
    it is a detected steady state."""

    per_harvester: np.ndarray
    """W, one per harvester"""
    total: float
    """W, the array's sum"""
    window: tuple[float, float]
    """s: the window given or detected (its first and last samples); with ``whole_cycles`` each
    harvester's average runs over the whole voltage cycles inside it"""
    detected: bool
    """True if the window is a detected steady state (not a fallback or a given window)"""
    cycles: np.ndarray | None = None
    """per harvester, the number of whole cycles of V (or, without V, of P) its average runs over; 0 where it is the plain
    mean of the window's samples (asked for with ``whole_cycles=False``, a constant power, or a window
    holding less than one whole cycle)"""
    partial: np.ndarray | None = None
    """per harvester, True where whole cycles were wanted but the window holds less than one whole
    cycle of an oscillating power, so the value is the plain mean of its samples, biased by the
    partial cycle"""


def _power(ds: xr.Dataset, n: int) -> np.ndarray:
    """V²/R (W) on (time, harvester); R from the case, else the ``power`` variable."""
    if "V" in ds:
        hs = harvester_params(ds)
        R = [h.get("R") for h in hs]
        if all(r is not None for r in R):
            R = np.asarray(R, dtype=float)
            if np.any(R <= 0):
                raise ValueError(f"harvester R must be > 0 ohm, got {R}")
            V = np.asarray(ds["V"].values[:n], dtype=float)
            return V**2 / R[None, :]
    if "power" in ds:
        return np.asarray(ds["power"].values[:n], dtype=float)
    raise ValueError("the Dataset needs V with R in attrs['case'] (or harvester_R), or a power variable")


def mean_power(
    ds: ResultLike,
    window: tuple[float, float] | None = None,
    fraction: float = 0.25,
    var: str = "theta",
    rtol: float = 0.01,
    whole_cycles: bool | None = None,
) -> MeanPower:
    """Mean of V²/R (W) per harvester and for the array over ``window`` = (t0, t1) in s (clipped
    to the run's samples where it overlaps them in part; :meth:`Result.mean_power` refuses such a
    window and also takes a length in s, the last seconds of the run).

    Without a window: the detected steady window of ``var`` (see :func:`steady_window`), or else the
    last ``fraction`` of the run. The average is taken over whole cycles of the voltage V inside the
    window (between the first and last upward crossings of V's mean, or its downward ones, whichever
    span more cycles, and the mean of the two averages when they span as many, so that mirror-image
    harvesters get the same value to the bit), which removes the bias
    of a partial cycle for any periodic V; ``MeanPower.cycles`` says over how many. (A Dataset with
    a ``power`` variable but no V: whole cycles of P.)

    ``whole_cycles``: None (default) takes whole cycles where the window holds at least one, and
    elsewhere the plain mean of the window's samples, with a warning naming the harvesters (their
    ``cycles`` are 0); True insists on whole cycles: a window that holds less than one whole voltage
    cycle of an oscillating harvester is a ValueError; False gives the plain mean of the samples.
    """
    mp, said = _mean_power(ds, window, fraction, var, rtol, whole_cycles)
    if said:
        warnings.warn(said, UserWarning, stacklevel=2)
    return mp


def _mean_power(ds: ResultLike, window: tuple[float, float] | None = None, fraction: float = 0.25, var: str = "theta",
                rtol: float = 0.01, whole_cycles: bool | None = None) -> tuple[MeanPower, str | None]:
    """:func:`mean_power`, and the warning it would give (None if none), for callers that say it at
    their own caller's line: a warning filter is the process's, not the thread's, so catching a
    warning to say it again is not safe in threads."""
    whole_cycles = checks.flag("whole_cycles", whole_cycles, allow_none=True)
    ds = _dataset(ds)
    _history_var(ds, var)
    n = _completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    detected = False
    if window is None:
        window, detected = steady_window(ds, var, rtol, fraction)
    m = _window_mask(t, window)
    P = _power(ds, n)
    out = np.empty(P.shape[1])
    cycles = np.zeros(P.shape[1], dtype=int)
    short = []  # oscillating harvesters whose window holds less than one whole voltage cycle
    V = np.asarray(ds["V"].values[:n], dtype=float) if "V" in ds else None
    for i in range(P.shape[1]):
        tw, pw = t[m], P[m, i]
        if whole_cycles is False:
            out[i] = _mean_over(pw, tw, slice(0, pw.size))
            continue
        if V is not None:
            out[i], cycles[i] = _whole_voltage_cycles_mean(pw, V[m, i], tw)
        else:  # a power without its voltage: whole cycles of P
            s_, cycles[i] = _whole_cycles(pw, tw)
            out[i] = _mean_over(pw, tw, s_)
        if cycles[i] == 0 and np.ptp(pw) > 0.0:
            short.append(i)
    w = (float(t[m][0]), float(t[m][-1]))
    if short:
        what = (f"the window {w[0]:.4g}..{w[1]:.4g} s holds less than one whole voltage cycle of harvester"
                f"{'s' if len(short) > 1 else ''} {', '.join(map(str, short))}")
        if whole_cycles:
            raise ValueError(f"{what}: no whole-cycle mean power; widen the window, or pass whole_cycles=False "
                             "(or None) for the plain mean of its samples")
        said = (f"{what}: {'their values are' if len(short) > 1 else 'its value is'} the plain mean of the "
                "window's samples, biased by the partial cycle (widen the window for a whole-cycle mean)")
    else:
        said = None
    partial = np.zeros(P.shape[1], dtype=bool)
    partial[short] = True
    return MeanPower(out, float(out.sum()), w, detected, cycles, partial), said


@dataclass(frozen=True)
class LCOSummary:
    """The numbers a bifurcation diagram needs from one run (arrays are per harvester).

    Attributes (units)
    ------------------
    var : the time history summarised, "theta" (rad) or "h" (m)
    amplitude, amplitude_peak : units of ``var`` (rad or m): the ellipse fit's, and the mean half
        peak-to-peak over the window
    voltage_amplitude : V
    frequency : Hz
    mean_power : W, per harvester (its whole span); total_power : W, their sum
    window : (t0, t1), s
    steady : whether the window is a detected steady state
    speed : m/s (from the result's case), or None
    ellipse_residual : 1 (rms relative radial misfit of the ellipse)

    :meth:`to_dict` keeps these units under the field names (``amplitude_0`` in rad for theta).
    """

    var: str
    """the time history summarised, e.g. "theta" (rad) or "h" (m)"""
    amplitude: np.ndarray
    """LCO amplitude of ``var`` from the ellipse fit (units of var: m for h, rad for theta)"""
    amplitude_peak: np.ndarray
    """mean half peak-to-peak amplitude of ``var`` over the window (same units), a cross-check"""
    voltage_amplitude: np.ndarray
    """V, ellipse fit of (V, dV/dt)"""
    frequency: np.ndarray
    """dominant frequency of ``var``, Hz"""
    mean_power: np.ndarray
    """W"""
    total_power: float
    """W"""
    window: tuple[float, float]
    """s"""
    steady: bool
    """True if the window is a detected steady state"""
    speed: float | None = None
    """m/s, from attrs['case'] when present"""
    ellipse_residual: np.ndarray | None = None
    """per harvester, the rms relative radial misfit of the ellipse behind ``amplitude`` (0 on it;
    a period-doubled orbit gives ~0.1–0.2, where ``amplitude_peak`` is the better measure)"""

    def to_dict(self) -> dict[str, Any]:
        """Flat dict (one value per key and harvester), e.g. for a CSV row, in the fields' units (the
        class docstring): speed m/s, t0 and t1 s, amplitude_i and amplitude_peak_i those of ``var``
        (rad or m), voltage_amplitude_i V, frequency_i Hz, mean_power_i and total_power W."""
        d: dict[str, Any] = {"var": self.var, "speed": self.speed, "t0": self.window[0], "t1": self.window[1],
                             "steady": self.steady, "total_power": self.total_power}
        for name in ("amplitude", "amplitude_peak", "voltage_amplitude", "frequency", "mean_power", "ellipse_residual"):
            for i, v in enumerate(getattr(self, name) if getattr(self, name) is not None else ()):
                d[f"{name}_{i}"] = float(v)
        return d


def _rate(ds: xr.Dataset, name: str, n: int, t: np.ndarray) -> np.ndarray:
    dot = _DOT.get(name)
    if dot is not None and dot in ds:
        return np.asarray(ds[dot].values[:n], dtype=float)
    return np.gradient(np.asarray(ds[name].values[:n], dtype=float), t, axis=0)


def lco_summary(
    ds: ResultLike,
    var: str = "theta",
    window: tuple[float, float] | None = None,
    rtol: float = 0.01,
    fraction: float = 0.25,
) -> LCOSummary:
    """LCO amplitude (ellipse fit of (var, var_dot) on the steady window), voltage amplitude,
    dominant frequency and mean power of every harvester of one run, and the window used.
    A harvester that moves only by round-off (:func:`resting` tells it) gets the figures of its
    round-off: amplitudes of ~1e-12 of the others' (its rest, to round-off), and the frequency of the
    disturbance growing on it, not of a limit cycle of its own.

    The rate of ``var`` is ``hdot``/``thetadot`` when present, else a finite difference.

    Parameters
    ----------
    ds : a result (Result or its Dataset; a file: ``Result.load(path)``)
    var : "theta" (rad) or "h" (m), the history whose cycle is fitted
    window : (t0, t1) in s; None: the detected steady window (:func:`steady_window`)
    rtol, fraction : as :func:`steady_window`: the bound on the amplitudes' relative drift (1), and
        the fraction of the run (1) taken when no steady window is detected

    Returns
    -------
    LCOSummary : amplitudes in the units of ``var``, voltage amplitude V, frequency Hz, mean power W,
    window s (its docstring lists every field)
    """
    ds = _dataset(ds)
    _history_var(ds, var)
    n = _completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    steady = False
    if window is None:
        window, steady = steady_window(ds, var, rtol, fraction)
    m = _window_mask(t, window)
    x = np.asarray(ds[var].values[:n], dtype=float)
    xd = _rate(ds, var, n, t)
    V = np.asarray(ds["V"].values[:n], dtype=float)
    Vd = np.gradient(V, t, axis=0)
    k = x.shape[1]
    amp, amp_pk, vamp, freq, resid = (np.full(k, np.nan) for _ in range(5))
    for i in range(k):
        if np.ptp(x[m, i]) > 0:
            _, a = cycle_amplitudes(x[m, i], t[m])
            if a.size < 4:  # two per cycle
                raise ValueError(f"window ({window[0]:.4g}, {window[1]:.4g}) s holds fewer than two cycles of "
                                 f"{var} for harvester {i}: too short for an LCO amplitude and frequency")
            e = fit_ellipse(x[m, i], xd[m, i])
            amp[i], resid[i] = e.half_width, e.rms_residual
            amp_pk[i] = float(a.mean())
            freq[i] = spectrum(x[m, i], t[m]).dominant_frequency()
        if np.ptp(V[m, i]) > 0:
            vamp[i] = lco_amplitude(V[m, i], Vd[m, i])
    mp = mean_power(ds, window=window)
    speed = _case(ds).get("speed")
    return LCOSummary(var, amp, amp_pk, vamp, freq, mp.per_harvester, mp.total, mp.window, steady,
                      None if speed is None else float(speed), resid)


# --------------------------------------------------------------------------------------------------
# plate geometry and wake snapshots from the Dataset


def _positions(ds: xr.Dataset) -> np.ndarray:
    """Rest positions (K, 2) of the reference points (m), from attrs['case'] (``layout.positions`` or
    ``positions``) or variables ``harvester_x``/``harvester_y``."""
    case = _case(ds)
    k = ds.sizes["harvester"]
    for src in (case.get("layout") if isinstance(case.get("layout"), dict) else {}, case):
        if "positions" in src:
            pos = np.asarray(src["positions"], dtype=float).reshape(-1, 2)
            if pos.shape[0] != k:
                raise ValueError(f"attrs['case'] has {pos.shape[0]} positions for {k} harvesters")
            return pos
    if "harvester_x" in ds and "harvester_y" in ds:
        return np.column_stack([ds["harvester_x"].values, ds["harvester_y"].values]).astype(float)
    raise ValueError("the Dataset's attrs['case'] has no layout positions (case['layout']['positions'])")


def _geometry(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest positions (K, 2) in m, semichords b (K,) in m and reference-point parameters a (K,)."""
    pos = _positions(ds)
    hs = harvester_params(ds)
    try:
        b = np.array([float(h["b"]) for h in hs])
        a = np.array([float(h.get("a", -0.5)) for h in hs])
    except KeyError:
        raise ValueError("the Dataset's attrs['case'] gives no semichord b for every harvester") from None
    return pos, b, a


def _snapshot(ds: xr.Dataset, snapshot: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(step, x, y, Γ, shedding plate) of the wake vortices of one snapshot, padding removed."""
    if "wake_x" not in ds or ds.sizes.get("snapshot", 0) == 0:
        raise ValueError("the Dataset holds no wake snapshot (request snapshots when running)")
    ns = ds.sizes["snapshot"]
    snapshot = integer("snapshot", snapshot, -ns, ns - 1) % ns
    step = int(ds["snapshot_step"].values[snapshot]) if "snapshot_step" in ds else -1
    x = np.asarray(ds["wake_x"].values[snapshot], dtype=float)
    y = np.asarray(ds["wake_y"].values[snapshot], dtype=float)
    g = np.asarray(ds["wake_gamma"].values[snapshot], dtype=float)
    plate = np.asarray(ds["wake_plate"].values[snapshot]) if "wake_plate" in ds else np.zeros(x.size, int)
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(g) & (plate >= 0)
    return step, x[ok], y[ok], g[ok], plate[ok]


# --------------------------------------------------------------------------------------------------
# mirror symmetry of a vertical array (the paper's Fig. 13 and 14)


def _mirror_pairs(ds: xr.Dataset) -> tuple[list[tuple[int, int]], float]:
    """Pairs (i, j) of harvesters that mirror each other about the array's horizontal midline, and the
    midline's height y_m (m). Harvester i at y_i mirrors j with y_j = 2 y_m − y_i at the same x."""
    pos = _positions(ds)
    k = pos.shape[0]
    if k < 2:
        raise ValueError(f"mirror symmetry needs an array of at least 2 harvesters; this run has {k}")
    ym = float(0.5 * (pos[:, 1].max() + pos[:, 1].min()))
    pairs = []
    tol = 1e-9 * max(1.0, float(np.ptp(pos)))
    for i in range(k):
        d = np.hypot(pos[:, 0] - pos[i, 0], pos[:, 1] - (2 * ym - pos[i, 1]))
        j = int(np.argmin(d))
        if d[j] > tol:
            raise ValueError(f"harvester {i} has no mirror image about y = {ym} m: the layout is not mirror-symmetric")
        if i <= j:
            pairs.append((i, j))
    if all(i == j for i, j in pairs):
        # e.g. a tandem row: every plate lies on the "midline" and mirrors only itself
        raise ValueError(f"no two harvesters mirror each other about y = {ym} m: the layout is not a "
                         "mirror-symmetric array (all reference points at one height?)")
    return pairs, ym


def plunge_growth_rates(ds: ResultLike, window: tuple[float, float]) -> list[GrowthRate | None]:
    """Each harvester's :func:`growth_rate` of its plunge h over ``window`` (s): about 0 on a limit
    cycle, < 0 a transient dying out, > 0 one still growing; None where the window holds too few
    cycles to tell."""
    ds = _dataset(ds)
    n = _completed(ds)  # a stopped run's records past its last step are NaN (it had given None everywhere)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    _window_mask(t, window)  # a window outside the run is the caller's error, not "too few cycles"
    out: list[GrowthRate | None] = []
    for k in range(ds.sizes["harvester"]):
        try:
            out.append(growth_rate(ds["h"].values[:n, k], t, window))
        except ValueError:  # fewer than two cycles in the window
            out.append(None)
    return out


def mirror_symmetric_start(ds: ResultLike) -> bool:
    """Whether a run started exactly mirror-symmetric: a layout of identical mirror pairs (about the
    array's horizontal midline) whose initial (h, θ, V, ḣ, θ̇) are each other's negatives (and zero
    for a plate on the midline), as the paper's anti-phase start h = ±20 mm. Such a start excites
    only the anti-phase (mirror-symmetric) family of modes: an in-phase flutter mode then grows from
    round-off only, and a run above its speed can still decay. False for one harvester."""
    ds = _dataset(ds)
    if ds.sizes["harvester"] < 2:
        return False
    try:
        pairs, _ = _mirror_pairs(ds)
    except ValueError:
        return False
    harvesters = (_case(ds).get("layout") or {}).get("harvesters")
    start = np.array([ds[v].values[0] for v in ("h", "theta", "V", "hdot", "thetadot") if v in ds])  # (≤ 5, K)
    for i, j in pairs:
        if harvesters is not None and harvesters[i] != harvesters[j]:
            return False
        if not np.array_equal(start[:, j], -start[:, i]):  # i == j: a plate on the midline, at rest
            return False
    return True


def symmetry_defect(
    ds: ResultLike, var: str = "h", window: tuple[float, float] | None = None
) -> dict[tuple[int, int], float]:
    """How far the motion is from mirror symmetry about the array's midline, per mirror pair (i, j).

    Mirror symmetry means x_j(t) = −x_i(t) for h, θ and V. The defect of a pair is
    rms(x_i + x_j) / (rms x_i + rms x_j) over ``window`` (s; default the whole run): 0 for a mirror
    image, 1 for identical (in-phase) motion. For the middle plate of an odd array (i = j) it is
    rms(x_i) / mean rms of the other plates: 0 while it stays at rest (the paper's Fig. 14).
    """
    ds = _dataset(ds)
    _history_var(ds, var)
    n = _completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    m = _window_mask(t, window)
    x = np.asarray(ds[var].values[:n], dtype=float)[m]
    rms = np.sqrt(np.mean(x**2, axis=0))
    pairs, _ = _mirror_pairs(ds)
    out = {}
    for i, j in pairs:
        if i != j:
            den = rms[i] + rms[j]
            out[(i, j)] = float(np.sqrt(np.mean((x[:, i] + x[:, j]) ** 2)) / den) if den > 0 else 0.0
        else:
            others = np.delete(rms, i)
            ref = others.mean() if others.size else 0.0
            out[(i, j)] = float(rms[i] / ref) if ref > 0 else (0.0 if rms[i] == 0 else np.inf)
    return out


def symmetry_trend(
    ds: ResultLike, var: str = "h", windows: int = 10
) -> tuple[np.ndarray, dict[tuple[int, int], np.ndarray]]:
    """:func:`symmetry_defect` in ``windows`` consecutive equal time windows: ``(t_mid, defects)``
    with t_mid (s) the window centres and one array of defects per mirror pair. A flow that tends to
    symmetry shows defects falling towards 0."""
    if int(windows) != windows or windows < 1:
        raise ValueError(f"windows must be an integer >= 1, got {windows}")
    ds = _dataset(ds)
    n = _completed(ds)
    t = np.asarray(ds["time"].values[:n], dtype=float)
    edges = np.linspace(t[0], t[-1], int(windows) + 1)
    res = [symmetry_defect(ds, var, (a, b)) for a, b in itertools.pairwise(edges)]
    return 0.5 * (edges[:-1] + edges[1:]), {p: np.array([r[p] for r in res]) for p in res[0]}


def wake_symmetry(ds: ResultLike, snapshot: int = -1, extent: float | None = None) -> dict[tuple[int, int], dict[str, float]]:
    """Mirror symmetry of the wake of one snapshot, per mirror pair (i, j) with i ≠ j.

    Each vortex of plate i is mirrored about the midline (y → 2 y_m − y, Γ → −Γ) and matched with the
    nearest vortex of plate j. Returns ``distance``: the mean distance of the matches in chords, and
    ``circulation``: Σ|Γ_j + Γ_i,mirrored| / Σ(|Γ_i| + |Γ_j|) over the matches (0 when symmetric).
    ``extent`` (m) keeps only the vortices within that distance downstream of the foremost reference
    point.
    """
    from scipy.spatial import cKDTree

    ds = _dataset(ds)
    if extent is not None:
        extent = real("extent", extent, 0.0, lo_open=True, unit="m")
    _, x, y, g, plate = _snapshot(ds, snapshot)
    pos, b, _ = _geometry(ds)
    if extent is not None:
        keep = x <= pos[:, 0].min() + extent
        x, y, g, plate = x[keep], y[keep], g[keep], plate[keep]
    pairs, ym = _mirror_pairs(ds)
    out = {}
    for i, j in pairs:
        if i == j:
            continue
        si, sj = plate == i, plate == j
        if not (si.any() and sj.any()):
            raise ValueError(f"snapshot {snapshot} has no wake vortices of plate {i} or {j}")
        tree = cKDTree(np.column_stack([x[sj], y[sj]]))
        dist, idx = tree.query(np.column_stack([x[si], 2 * ym - y[si]]))
        gi, gj = g[si], g[sj][idx]
        den = np.sum(np.abs(gi) + np.abs(gj))
        out[(i, j)] = {
            "distance": float(dist.mean() / (2.0 * b[i])),
            "circulation": float(np.sum(np.abs(gj + gi)) / den) if den > 0 else 0.0,
        }
    return out


def departure_time(x: ArrayLike, t: ArrayLike, threshold: float) -> float | None:
    """First time (s) at which |x − x(0)| exceeds ``threshold`` (units of x), or None if it never does:
    how long a plate started at rest stays at rest."""
    x, t = _signal(x, t)
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0, got {threshold}")
    i = np.flatnonzero(np.abs(x - x[0]) > threshold)
    return float(t[i[0]]) if i.size else None


# --------------------------------------------------------------------------------------------------
# bifurcation diagrams


class HopfEstimate(NamedTuple):
    """Hopf speed (m/s) where a straight line fitted against U crosses zero (A² for
    :func:`hopf_speed`, the growth rate σ for :func:`hopf_from_growth_rates`), its standard error
    (m/s) and the line's slope. The root may lie outside the speeds fitted (an extrapolation)."""

    speed: float
    """m/s, where the fitted line reaches zero"""
    stderr: float
    """m/s, standard error from the fit (nan with only two points)"""
    slope: float
    """the line's slope: d(A²)/dU (amplitude units² per m/s) or dσ/dU (1/s per m/s)"""


def hopf_speed(speeds: ArrayLike, amplitudes: ArrayLike, points: int = 4) -> HopfEstimate:
    """Hopf speed from LCO amplitudes just above it: near a supercritical Hopf bifurcation
    A² ∝ (U − U_H), so a straight-line fit of A² against U over the ``points`` lowest speeds with a
    non-zero amplitude gives U_H where it crosses zero. Speeds in m/s; amplitudes in any unit."""
    uu, aa = _lowest_speeds(speeds, amplitudes, points, "amplitudes", lambda a: a > 0,
                            "hopf_speed needs at least two distinct speeds with a non-zero amplitude")
    return _rising_line_root(uu, aa**2, "the amplitude does not grow with speed: no supercritical Hopf branch here")


def _lowest_speeds(speeds: ArrayLike, values: ArrayLike, points: Any, name: str, usable, few: str):
    """(speeds, values) of the ``points`` lowest speeds whose value is finite and ``usable``, sorted
    (ties in input order); ValueError naming ``name`` for unequal lengths, ``few`` for fewer than two
    distinct speeds."""
    u = np.asarray(speeds, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    if u.shape != v.shape:
        raise ValueError(f"speeds and {name} must have the same length, got {u.size} and {v.size}")
    if int(points) != points or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points}")
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(u) & np.isfinite(v) & usable(v)
    order = np.argsort(u[ok], kind="stable")
    uu, vv = u[ok][order][: int(points)], v[ok][order][: int(points)]
    if uu.size < 2 or np.ptp(uu) == 0:
        raise ValueError(few)
    return uu, vv


def _rising_line_root(uu: np.ndarray, yy: np.ndarray, falling: str) -> HopfEstimate:
    """Where the least-squares line through (uu, yy) crosses zero, its standard error (propagated from
    the fit's, with the slope–intercept covariance; nan for two points) and the slope; ValueError
    ``falling`` when the line does not rise."""
    if uu.size == 2:
        slope = (yy[1] - yy[0]) / (uu[1] - uu[0])
        if slope <= 0:
            raise ValueError(falling)
        return HopfEstimate(float(uu[0] - yy[0] / slope), float("nan"), float(slope))
    fit = scipy.stats.linregress(uu, yy)
    if fit.slope <= 0:
        raise ValueError(falling)
    uh = -fit.intercept / fit.slope
    # error propagation for the root of intercept + slope·U (covariance of slope and intercept)
    cov = -np.mean(uu) * fit.stderr**2
    var = (fit.intercept_stderr**2 + uh**2 * fit.stderr**2 + 2 * uh * cov) / fit.slope**2
    return HopfEstimate(float(uh), float(np.sqrt(max(var, 0.0))), float(fit.slope))


def hopf_from_growth_rates(speeds: ArrayLike, rates: ArrayLike, points: int = 6) -> HopfEstimate:
    """Hopf speed as the zero of the linear growth rate σ(U) (1/s) of small motions, from a
    straight-line fit over the ``points`` lowest speeds (m/s): the onset itself, free of the
    A² ∝ (U − U_H) branch shape that :func:`hopf_speed` assumes. ``rates`` are e.g. the σ of
    :func:`aeroharvest.postflutter.landau_fit` or of :func:`growth_rate` on each run's transient.
    Returns the speed (m/s), its standard error (m/s; nan with two points) and dσ/dU (1/s per m/s)."""
    uu, rr = _lowest_speeds(speeds, rates, points, "rates", lambda r: np.ones(r.shape, bool),
                            "hopf_from_growth_rates needs at least two distinct speeds with a finite rate")
    return _rising_line_root(uu, rr, "the growth rate does not rise with speed: no Hopf onset in these runs")


def max_power_speed(speeds: ArrayLike, power: ArrayLike) -> tuple[float, float]:
    """Speed (m/s) and value of the maximum of a mean-power curve sampled at ``speeds``, refined by
    a parabola through the largest sample and its neighbours (the sample itself at an end, or where
    the parabola's vertex falls outside them). Several samples at one speed count by their largest."""
    u = np.asarray(speeds, dtype=float).ravel()
    p = np.asarray(power, dtype=float).ravel()
    if u.shape != p.shape or u.size == 0:
        raise ValueError(f"speeds and power must have the same non-zero length, got {u.size} and {p.size}")
    ok = np.isfinite(u) & np.isfinite(p)
    order = np.argsort(u[ok])
    u, p = u[ok][order], p[ok][order]
    if u.size == 0:
        raise ValueError("no finite (speed, power) pair")
    if u[0] <= 0:
        raise ValueError(f"speeds must be > 0 (m/s), got {np.asarray(speeds).tolist()}")
    # Several runs at one speed (branches of a hysteresis loop): the curve's upper envelope.
    u, first = np.unique(u, return_index=True)
    p = np.maximum.reduceat(p, first)
    i = int(np.argmax(p))
    if 0 < i < u.size - 1:
        c = np.polyfit(u[i - 1 : i + 2], p[i - 1 : i + 2], 2)
        us = -c[1] / (2 * c[0]) if c[0] < 0 else None
        # The vertex of the parabola through three samples lies between their outer two.
        if us is not None and u[i - 1] <= us <= u[i + 1]:
            return float(us), float(np.polyval(c, us))
    return float(u[i]), float(p[i])


def bifurcation_data(summaries: Any, hopf_points: int = 4) -> dict[str, Any]:
    """Collect :class:`LCOSummary` objects of runs at several speeds into the arrays of a
    bifurcation diagram, sorted by speed, with the Hopf speed and the speed of maximum mean power.

    Returns a dict: ``speed`` (n,) m/s; ``amplitude``, ``voltage_amplitude``, ``frequency``,
    ``mean_power`` (n, K) in the summaries' units (rad or m, V, Hz, W); ``total_power`` (n,) W;
    ``steady`` (n,) bool; ``hopf`` (:class:`HopfEstimate` of the mean amplitude over the harvesters,
    or None when it cannot be estimated); ``max_power`` ((speed, W per harvester) of the mean power
    averaged over the harvesters, or None without a steady run).

    Only the runs whose window is a detected limit cycle (``steady``) enter ``hopf`` and
    ``max_power``: a run that still decays (below flutter) or grows has an "amplitude" and a power
    of its transient, which would drag the Hopf fit away from the branch.
    """
    summaries = list(summaries)
    if not summaries:
        raise ValueError("summaries must hold at least one LCOSummary")
    if any(s.speed is None for s in summaries):
        raise ValueError("every summary needs its speed (attrs['case']['speed'] of its run)")
    summaries.sort(key=lambda s: s.speed)
    out: dict[str, Any] = {"speed": np.array([s.speed for s in summaries], dtype=float)}
    for name in ("amplitude", "voltage_amplitude", "frequency", "mean_power"):
        out[name] = np.vstack([np.asarray(getattr(s, name), dtype=float) for s in summaries])
    out["total_power"] = np.array([s.total_power for s in summaries])
    out["steady"] = np.array([s.steady for s in summaries])
    st = out["steady"]
    try:
        out["hopf"] = hopf_speed(out["speed"][st], np.nanmean(out["amplitude"][st], axis=1), hopf_points)
    except ValueError:
        out["hopf"] = None
    out["max_power"] = (
        max_power_speed(out["speed"][st], np.nanmean(out["mean_power"][st], axis=1)) if st.any() else None
    )
    return out
