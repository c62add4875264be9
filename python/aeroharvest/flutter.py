"""Flutter onset of a harvester array: the cut-in wind speed, three ways.

- ``method="linear"`` (default): the exact linearisation of the UVLM lattice and wake about rest, as a
  step map with the structure advanced by the trapezoidal rule (:mod:`aeroharvest.flutter_linear`);
  flutter is where the spectral radius of the step map, leaving out the neutral circulation modes,
  crosses 1. Static divergence comes from the lattice's steady states without seeds (a linear pencil
  in U∞; thin-aerofoil theory's speed exactly for one plate), and the search for flutter stops at the
  first one. The simulator steps the structure with Hamming's method instead, which moves the flutter
  speed by O(Δt²) (−2.3e-4 relative at N = 10, measured by the time method).
- ``method="theodorsen"``: classical frequency-domain flutter of one harvester with the piezoelectric
  circuit and the exact C(k) (:mod:`aeroharvest.theodorsen`).
- ``method="time"``: growth rates of the nonlinear simulator's response (a modal fit of every plate's
  motion), bracketed and refined (:mod:`aeroharvest.flutter_time`); it also does layouts the linear
  method cannot, such as tandem rows. Without a ``guess`` it starts from the linear method's answer
  where that method applies (and then says "linear pre-scan; no runs made" when the linear method
  finds no flutter in the range); with a guess (and for several harvesters a ``q0``), or on a layout
  the linear method refuses, it needs no linear analysis.

>>> import aeroharvest as ah
>>> res = ah.flutter_speed(ah.single(), panels=10)
>>> round(res.speed, 2)
9.06
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import threading
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from scipy.optimize import brentq
from threadpoolctl import ThreadpoolController

from . import checks
from . import flutter_linear as fl
from ._json import jsonable
from .flutter_linear import UnsupportedLayoutError
from .harvester import Harvester
from .layout import MAX_PANELS, Layout

__all__ = ["FlutterResult", "LinearFlutter", "UnsupportedLayoutError", "flutter_speed", "mode_ratios"]

METHODS = ("linear", "time", "theodorsen")
MODE_PHASES = (None, "in-phase", "anti-phase")
DEFAULT_RHO = 1.225  # kg/m³, MODEL.md
DEFAULT_WAKE_CHORDS = 160.0
DEFAULT_PANELS = 30
DEFAULT_SPEED_RANGE = (2.0, 20.0)
DEFAULT_XTOL = 1e-6  # m/s, the linear method's root tolerance
MAX_WAKE_SLOTS = 50_000  # per plate: the step map's size, and memory, grow with it
MIN_WAKE_SLOTS = 2  # per plate, at the range's top speed: fewer is no wake to converge

#: Distance from μ = 1 below which an eigenvalue is the neutral mode of conserved circulation.
_NEUTRAL_TOL = 1e-7
#: Lengths (chords) of the short wakes whose dense spectrum seeds the Newton refinement, tried in turn.
_SEED_WAKE_CHORDS = (4.0, 8.0)
#: A bracket of the flutter speed wider than this, relative to its lower end, is narrowed by tracked
#: speeds inside it before the root is sought: across a wide one Δt = Δx/U∞ changes so much that the
#: tracked critical mode jumps and the spectral radius is not continuous (speed_range = (0.5, 500) had
#: given flutter at 10.01 m/s for 9.056, (0.1, 2000) a static divergence that is none; a stress test).
#: The default grid's brackets (2–20 m/s in 25 speeds: 0.75 m/s) are narrower from 3 m/s up.
_BRACKET_REL = 0.25
#: The step map's divergence (its finite wake's) within this of steady flow's, relative, is the same
#: mode's (a 20-chord wake moves it by 1 %); a first crossing farther below is the short wake's artefact.
_MAP_DIVERGENCE_REL = 0.2
#: |μ| − 1 at the root found, above which (and above what the bracket's slope allows within a few
#: xtol) it is not taken for a neutral mode.
_ROOT_RADIUS_TOL = 1e-6


@dataclass
class FlutterResult:
    """Flutter onset of a layout.

    Attributes
    ----------
    speed : flutter speed U_F (m/s), or None when no flutter was found (see ``message``).
    frequency : flutter frequency (Hz), or None.
    pitch_plunge : per harvester, |θ|/|h| of the flutter mode (°/mm).
    voltage_plunge : per harvester, |V|/|h| (V/mm).
    power_plunge : per harvester, P/h² = (V/h)²/R (mW/mm²).
    method : "linear", "time" or "theodorsen".
    message : what was found, in words.
    diagnostics : method-specific details (eigenvalues, growth rates, wake length, convergence).
    status : what the search found, as one word for scripts (also in ``to_dict``):

        - "flutter": an oscillating mode becomes unstable at ``speed`` (``frequency`` > 0);
        - "divergence": a steady mode does (``frequency`` 0: static divergence);
        - "none_in_range": the layout is stable over the whole speed range;
        - "unstable_at_low_end": it is already unstable at the lowest speed searched (lower the range);
        - "search_stopped": the search ended before it bracketed the onset: stable up to a speed below
          the range's top, above which the linear method's short wake cannot search, or the time
          method's runs used up (all decaying, or all growing) before a bracket: the message says why;
        - "no_neutral_speed": a mode becomes unstable inside the range, but the tracked spectral radius
          jumps there instead of crossing 1 (``diagnostics["jump_speed"]``; the CLI's exit status 3).
    """

    speed: float | None
    frequency: float | None
    pitch_plunge: tuple[float, ...]
    voltage_plunge: tuple[float, ...]
    power_plunge: tuple[float, ...]
    method: str
    message: str
    diagnostics: dict = field(default_factory=dict)
    status: str = ""  # "" is derived from speed and frequency (a result found)

    STATUSES: ClassVar[tuple[str, ...]] = ("flutter", "divergence", "none_in_range", "unstable_at_low_end", "search_stopped", "no_neutral_speed")

    def __post_init__(self) -> None:
        # plain Python floats whichever method computed them (the time method's had been np.float64);
        # a ratio that is None (JSON's null for NaN, as to_dict writes it) is NaN again
        def real(name: str, x: Any) -> float:
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise ValueError(f"FlutterResult.{name} must hold real numbers, got {x!r}")  # noqa: TRY004 - the rule: ValueError names the field
            return float(x)

        for name in ("speed", "frequency"):
            if getattr(self, name) is not None:
                setattr(self, name, real(name, getattr(self, name)))
        for name in ("pitch_plunge", "voltage_plunge", "power_plunge"):
            vals = getattr(self, name)
            if isinstance(vals, (str, bytes)) or not hasattr(vals, "__iter__"):
                raise ValueError(f"FlutterResult.{name} must be a sequence of numbers (one per harvester), "
                                 f"got {vals!r}")
            setattr(self, name, tuple(math.nan if x is None else real(name, x) for x in vals))
        if not self.status:
            if self.speed is None:
                self.status = "none_in_range"
            else:
                self.status = "divergence" if self.frequency == 0.0 else "flutter"
        if self.status not in self.STATUSES:
            raise ValueError(f"status must be one of {self.STATUSES}, got {self.status!r}")
        if (self.status in ("flutter", "divergence")) != (self.speed is not None):
            raise ValueError(f"status {self.status!r} does not fit speed = {self.speed!r}: 'flutter' and "
                             f"'divergence' have a speed, the others none")

    @property
    def found(self) -> bool:
        """True when a flutter speed was found in the searched range."""
        return self.speed is not None


    #: Units of the result's fields and of the diagnostics of every method, for readers of ``to_dict``
    #: (keys of the time method's per-run records as "diagnostics.runs[].key").
    UNITS: ClassVar[dict[str, str]] = {
        "speed": "m/s", "frequency": "Hz", "pitch_plunge": "degree/mm", "voltage_plunge": "V/mm",
        "power_plunge": "mW/mm^2",
        # common
        "diagnostics.rho": "kg/m^3", "diagnostics.panels": "1 (elements per plate)", "diagnostics.dt": "s",
        # linear
        "diagnostics.wake_chords": "chords", "diagnostics.wake_slots": "1 (vortices per plate)",
        "diagnostics.grid_speeds": "m/s", "diagnostics.grid_growth_rates": "1/s",
        "diagnostics.unsolved_speeds": "m/s",
        "diagnostics.bracket_speeds": "m/s", "diagnostics.bracket_growth_rates": "1/s",
        "diagnostics.jump_speed": "m/s", "diagnostics.flutter_searched_to": "m/s", "diagnostics.jump_radius": "1 (|mu| - 1 of the step map)",
        "diagnostics.eigenvalues": "1 (eigenvalues of the step map, per step; complex as [re, im])",
        "diagnostics.growth_rates": "1/s", "diagnostics.frequencies": "Hz",
        "diagnostics.plunge_amplitude": "1 (relative to the largest plunge)", "diagnostics.plunge_phase_deg": "degree",
        "diagnostics.speed_wake_doubled": "m/s", "diagnostics.wake_doubling_change": "1 (relative change of the speed; NaN, with a note, if the doubled wake's root left ±1 %)",
        # time
        "diagnostics.speeds": "m/s", "diagnostics.uncertainty": "m/s", "diagnostics.uncertainty_parts": "m/s",
        "diagnostics.linear_speed": "m/s", "diagnostics.guess": "m/s", "diagnostics.duration_s": "s",
        "diagnostics.skip_s": "s", "diagnostics.slope_dsigma_dU": "1/m (growth rate per speed: (1/s)/(m/s))",
        "diagnostics.speed_upper_bound": "m/s", "diagnostics.speed_lower_bound": "m/s",
        "diagnostics.stopped_runs": "m/s (the speeds of runs that stopped early)",
        "diagnostics.decaying_above": "m/s (speeds above the flutter speed whose runs decayed)",
        "diagnostics.runs[].speed": "m/s", "diagnostics.runs[].sigma": "1/s", "diagnostics.runs[].sigma_half": "1/s",
        "diagnostics.runs[].sigma_window": "1/s", "diagnostics.runs[].frequency": "Hz", "diagnostics.runs[].t_end": "s",
        "diagnostics.runs[].modes": "[1/s, Hz, 1] (growth rate, frequency, relative amplitude at the window's end)",
        "diagnostics.runs[].ratios": "[degree/mm, V/mm] per harvester",
        # theodorsen
        "diagnostics.roots": "[m/s, rad/s]", "diagnostics.divergence_speed": "m/s",
        "diagnostics.divergence_speeds": "m/s", "diagnostics.map_divergence_speed": "m/s",
        "diagnostics.reduced_frequency": "1 (omega b / U)",
        "diagnostics.C(k)": "1 (complex as [re, im])",
    }

    def to_dict(self) -> dict:
        """A JSON-serialisable dict (complex numbers as [re, im]), with ``found`` and the ``units`` of its
        fields."""
        d = jsonable(dataclasses.asdict(self))
        d["found"] = self.found  # a property, which asdict leaves out
        d["units"] = dict(self.UNITS)
        return d


def mode_ratios(h: Harvester, plunge: complex, pitch: complex, voltage: complex) -> tuple[float, float, float]:
    """Table 3's normalised amplitudes: (|θ|/|h| in °/mm, |V|/|h| in V/mm, (V/h)²/R in mW/mm²)."""
    ah = abs(plunge) * 1e3  # mm
    if ah == 0.0:
        return (math.inf, math.inf, math.inf)
    v_per_mm = abs(voltage) / ah
    return (math.degrees(abs(pitch)) / ah, v_per_mm, v_per_mm**2 / h.R * 1e3)


def flutter_speed(
    layout: Layout,
    panels: int = DEFAULT_PANELS,
    method: str = "linear",
    speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE,
    wake_chords: float = DEFAULT_WAKE_CHORDS,
    dt: float | None = None,
    rho: float = DEFAULT_RHO,
    grid: int = 25,
    xtol: float = DEFAULT_XTOL,
    convergence_check: bool = True,
    mode_phase: str | None = None,
    **time_options,
) -> FlutterResult:
    """Flutter (cut-in) speed of ``layout``: the lowest free-stream speed at which it is unstable.

    Parameters
    ----------
    layout : the harvesters and their rest positions (m).
    panels : elements per plate, 2 ≤ N ≤ 1000 (linear and time methods; theodorsen has none, and refuses
        panels and dt). With the default 160-chord wake the linear method takes N ≤ 312 (at most
        50,000 wake vortices per plate: panels × wake_chords ≤ 50,000 with the default dt).
    method : "linear" (exact linearised UVLM, default), "time" (nonlinear simulator) or "theodorsen"
        (one harvester, exact C(k)). A layout in which a wake passes through another plate (a tandem
        row) rules out "linear" (UnsupportedLayoutError, a ValueError); "time" handles it. So does a
        harvester more than ``MAX_NEIGHBOUR_SEMICHORDS`` (2,000) semichords from its nearest neighbour,
        where the plates no longer interact and their modes are too nearly equal for the eigen-search.
    speed_range : (lo, hi) free-stream speeds searched (m/s), 0.001 <= lo < hi <= 10,000.
    wake_chords : length of the linearised flat wake, in chords of the longest plate (> 0; linear).
    dt : time step (s), 1e-9 to 1000; default Δx/U∞ at every speed, so shed vortices are one element apart.
        A fixed dt above 2 Δx/U∞ at the speed found, or of fewer than 20 steps per period of the fastest
        structural mode, is warned about (RuntimeWarning): the result is then the time step's, not the flow's.
    rho : air density (kg/m³), in (0, 10⁵].
    grid : number of speeds of the coarse bracketing grid (≥ 2; linear).
    xtol : absolute tolerance (m/s) of the root finder (linear), at most the grid spacing; the default 1e-6
        becomes the grid spacing where the range is narrower than that.
    convergence_check : also solve with the wake twice as long and report the change (linear); True or False.
    mode_phase : two harvesters only (linear): None (default) for the least stable mode of any kind,
        or "in-phase" / "anti-phase" for the flutter speed of that family of modes (plunges within 90°
        of in phase / of anti-phase; anti-phase is the mirror-symmetric motion of a vertical pair).
    time_options : method="time" only: the options of :func:`aeroharvest.flutter_time.time_flutter`
        (guess, bracket, duration, skip, q0, max_runs, rtol, progress) and the simulator's options it
        passes on (``TIME_SIM_OPTIONS``: delta, delta_plate, tol, max_iterations, ...).

    Returns
    -------
    FlutterResult; its ``speed`` is None, with a message saying so, when there is no flutter in the range.
    A static divergence that comes first is the result instead (``frequency`` 0, "static divergence"
    in the message). Linear: the steady state's speed, which no wake length changes (every one of the
    family in ``diagnostics["divergence_speeds"]``); the step map with its ``wake_chords``-long wake,
    whose last slot keeps the starting vortex, crosses a little higher
    (``diagnostics["map_divergence_speed"]``, +0.16 % at 160 chords).

    At low speeds Δt = Δx/U∞ is long and the step map's eigenproblem hard: a grid speed at which no
    eigenvalue converges is left out (``diagnostics["unsolved_speeds"]``); a range in which none does
    is a ValueError naming ``speed_range``.
    """
    if not isinstance(layout, Layout):
        raise TypeError(f"layout must be an aeroharvest.Layout, got {type(layout).__name__}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if time_options and method != "time":
        raise TypeError(f"flutter_speed() got unexpected keyword argument(s) {sorted(time_options)} "
                        f"(options of the time-domain search apply only with method='time')")
    if method == "time":
        from .flutter_time import TIME_OPTIONS, TIME_SIM_OPTIONS

        unknown = sorted(set(time_options) - set(TIME_OPTIONS) - set(TIME_SIM_OPTIONS))
        if unknown:
            raise TypeError(
                f"flutter_speed() got an unexpected keyword argument {unknown[0]!r}"
                + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                + f"; with method='time' it takes {', '.join(TIME_OPTIONS)} and the simulator's options "
                f"{', '.join(TIME_SIM_OPTIONS)}"
            )
    if mode_phase not in MODE_PHASES:
        raise ValueError(f"mode_phase must be one of {MODE_PHASES}, got {mode_phase!r}")
    if mode_phase is not None and method != "linear":
        raise ValueError(f"mode_phase applies to method='linear' only, got method={method!r}")
    # the linear method's own options, set away from their defaults for another method: refused, as a
    # file's [flutter] refuses them (they would be ignored)
    linear_only = {"wake_chords": (wake_chords, DEFAULT_WAKE_CHORDS), "grid": (grid, 25), "xtol": (xtol, DEFAULT_XTOL),
                   "convergence_check": (convergence_check, True)}
    given = [k for k, (v, d) in linear_only.items() if method != "linear" and v != d]
    if given:
        raise ValueError(f"{', '.join(given)} applies to method='linear' only, got method={method!r}")
    convergence_check = checks.flag("convergence_check", convergence_check)
    lo, hi = _speed_range(speed_range)
    rho = checks.density(rho)
    if method == "theodorsen":  # panels, wake_chords, dt, grid and xtol are the lattice's: not used
        from .theodorsen import theodorsen_flutter

        lattice = [k for k, given in (("panels", panels != DEFAULT_PANELS), ("dt", dt is not None)) if given]
        if lattice:
            raise ValueError(f"{', '.join(lattice)} {'is' if len(lattice) == 1 else 'are'} the lattice's (methods "
                             f"linear and time); method='theodorsen' has none")

        return theodorsen_flutter(layout, rho=rho, speed_range=(lo, hi))
    panels = checks.integer("panels", panels, 2, MAX_PANELS)
    if dt is not None:
        dt = checks.time_step(dt)
    if method == "time":
        from .flutter_time import time_flutter

        return time_flutter(layout, panels=panels, speed_range=(lo, hi), rho=rho, dt=dt, **time_options)
    wake_chords = checks.real("wake_chords", wake_chords, 0.0, None, unit="chords", lo_open=True)
    grid = checks.integer("grid", grid, 2, 10_000)
    if xtol == DEFAULT_XTOL:  # the default, for a range narrower than it per grid step: the grid's step
        xtol = min(xtol, (hi - lo) / (grid - 1))
    xtol = checks.real("xtol", xtol, 0.0, (hi - lo) / (grid - 1), unit="m/s (at most the grid spacing)",
                       lo_open=True)
    # The linearised wake holds wake_chords·c / (U Δt) vortices per plate (twice that for the check):
    # most at the range's lowest speed, fewest at its top (the same at every speed with Δt = Δx/U).
    chord = max(h.chord for h in layout.harvesters)
    step_lo = lo * dt if dt is not None else min(h.chord for h in layout.harvesters) / panels
    step_hi = hi * dt if dt is not None else step_lo
    at_lo, at_hi = (f" at {lo:g} m/s", f" at {hi:g} m/s") if dt is not None else ("", "")
    slots = wake_chords * chord / step_lo
    dt_said = "dt = Δx/U (the default)" if dt is None else f"dt = {dt:g} s"
    if slots > MAX_WAKE_SLOTS:
        raise ValueError(f"wake_chords = {wake_chords:g}, panels = {panels} and {dt_said} give {slots:.3g} wake "
                         f"vortices per plate{at_lo}; at most {MAX_WAKE_SLOTS:,} (shorten the wake or "
                         f"lengthen dt)")
    # Fewer than 2 would be rounded up to 2, and the doubled wake of the convergence check with them:
    # it compared the map with itself and "confirmed" a speed 2.4 % low (a review: 0.1 chords, N = 10).
    if wake_chords * chord / step_hi < MIN_WAKE_SLOTS:
        raise ValueError(f"wake_chords = {wake_chords:g} gives {wake_chords * chord / step_hi:.3g} wake vortices per "
                         f"plate{at_hi} with panels = {panels} and {dt_said}; at least {MIN_WAKE_SLOTS}: wake_chords "
                         f">= {MIN_WAKE_SLOTS * step_hi / chord:.4g} chords (default {DEFAULT_WAKE_CHORDS:g})")
    res = LinearFlutter(layout, panels, wake_chords, dt, rho, mode_phase).solve(lo, hi, grid, xtol, convergence_check)
    if dt is not None:  # a fixed Δt: at the speed found (or the range's top) it may be far too coarse
        from .simulate import _coarse_dt

        at = res.speed if res.speed is not None else hi
        why = _coarse_dt(layout, {"dt": dt, "speed": at, "panels": panels})
        if why:  # dt = 0.5 s had aliased 5.1 Hz flutter to "0.92 Hz at 7.90 m/s", unwarned
            warnings.warn(f"at {at:.4g} m/s, {why}", RuntimeWarning, stacklevel=2)
    return res


def _speed_range(speed_range: Sequence[float]) -> tuple[float, float]:
    try:
        if isinstance(speed_range, (str, bytes)):
            raise TypeError
        speed_range = tuple(speed_range)  # once: an iterator is read by the check below
        if any(isinstance(v, (bool, np.bool_, str, bytes)) for v in speed_range):
            raise TypeError  # float(True) is 1.0 and float("9") 9.0: not speeds
        lo, hi = (float(v) for v in speed_range)
    except (TypeError, ValueError):
        raise ValueError(f"speed_range must be a pair (lo, hi) of speeds in m/s, got {speed_range!r}") from None
    a, b = checks.SPEED_RANGE
    if not (math.isfinite(lo) and math.isfinite(hi) and a <= lo < hi <= b):
        raise ValueError(f"speed_range must satisfy {a:g} <= lo < hi <= {b:g} (m/s), got ({lo}, {hi})")
    return lo, hi


def _mode_family(c: np.ndarray, core: int) -> str:
    """The family of a two-harvester mode ``c`` (core states, ``core`` per plate, plunge first):
    "in-phase" when the two plunges are within 90° of in phase, else "anti-phase"."""
    return "in-phase" if (c[core] * np.conj(c[0])).real > 0.0 else "anti-phase"


def _oscillatory(s: np.ndarray) -> int:
    """Number of oscillatory modes among exponents ``s`` (1/s; one of each conjugate pair kept)."""
    return int(np.sum(np.abs(np.imag(s)) > 1e-9 * np.abs(s)))


#: Wake lengths whose rest geometry and influences a LinearFlutter keeps (a seed ladder has ≤ 7).
_REST_CACHE = 8


@functools.lru_cache(maxsize=1)
def _blas() -> ThreadpoolController:
    """The process's BLAS libraries (numpy's and scipy's OpenBLAS), found once: a fresh search of
    them reads /proc/self/maps, 2 ms a time."""
    return ThreadpoolController()


@contextlib.contextmanager
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread inside, when called from the main thread; elsewhere no change. The count is
    the process's: set from two threads in turn, OpenBLAS (0.3.30) kept the first thread's 1 and
    ignored the second's restore while the first lived (measured), so a threaded Dask worker or a
    user's pool could be left at one thread for good; their searches run as before instead."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with _blas().limit(limits=1, user_api="blas"):
        yield


#: Farthest (semichords of the largest plate) a harvester may sit from its nearest neighbour in the
#: linear method: beyond, two plates' modes are equal to ~1e-9 and the deflated eigen-search merges
#: them (a review: two plates 10,000 semichords apart gave a "jump", 100,000 "no flutter", exit 0),
#: while at 2,000 (and 1,000) their flutter speed is the single plate's to 1e-6 (measured, N = 10
#: and 30; fine up to 5,000).
MAX_NEIGHBOUR_SEMICHORDS = 2000.0


def _check_not_decoupled(layout: Layout) -> None:
    """UnsupportedLayoutError when a harvester is farther than MAX_NEIGHBOUR_SEMICHORDS from its
    nearest neighbour (see there)."""
    if layout.n < 2:
        return
    p = np.asarray(layout.positions, dtype=float)
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    b = max(h.b for h in layout.harvesters)
    far = float(d.min(axis=1).max()) / b
    if far > MAX_NEIGHBOUR_SEMICHORDS:
        i = int(np.argmax(d.min(axis=1)))
        raise fl.UnsupportedLayoutError(
            f"harvester {i} is {far:.4g} semichords from its nearest neighbour; the linear method takes at most "
            f"{MAX_NEIGHBOUR_SEMICHORDS:g}, beyond which the plates' modes are too nearly equal for its eigen-search, "
            f"and at which they no longer interact (the flutter speed of two plates {MAX_NEIGHBOUR_SEMICHORDS:g} "
            f"semichords apart is a single plate's to 1e-6): compute the harvesters apart, or use method='time'")


class LinearFlutter:
    """Spectrum of the linearised UVLM step as a function of free-stream speed, and its flutter point."""

    def __init__(
        self, layout: Layout, panels: int, wake_chords: float, dt: float | None, rho: float,
        mode_phase: str | None = None,
    ) -> None:
        if mode_phase not in MODE_PHASES:
            raise ValueError(f"mode_phase must be one of {MODE_PHASES}, got {mode_phase!r}")
        if mode_phase is not None and layout.n != 2:
            raise ValueError(f"mode_phase applies to two harvesters, the layout has {layout.n}")
        _check_not_decoupled(layout)
        self.mode_phase = mode_phase
        self.layout = layout
        self.panels = panels
        self.wake_chords = wake_chords
        self.dt = dt
        self.rho = rho
        #: (wake slots, step length) -> [rest geometry, its influences], oldest first (:meth:`_rest`)
        self._rest_cache: dict[tuple[int, float], list] = {}
        # check once that no flat wake cuts a plate (the wake spans wake_chords at every speed)
        dx = min(h.chord for h in layout.harvesters) / panels
        fl.geometry(layout, panels, fl.wake_slots_for(layout, panels, 2 * wake_chords, dx), dx)

    def time_step(self, speed: float) -> float:
        """Δt (s) at ``speed``: the given dt, or Δx/U∞ with Δx the smallest element length."""
        if self.dt is not None:
            return self.dt
        return min(h.chord for h in self.layout.harvesters) / self.panels / speed

    def _rest(self, speed: float, wake_chords: float) -> list:
        """[rest geometry, its influences or None until a step needs them] at ``speed``, kept per
        (wake slots, step length): with Δt = Δx/U∞ both are the same at every speed, so a seed
        ladder's few wake lengths are built once, not once per speed."""
        # Δt = Δx/U: a shed vortex travels exactly Δx per step (U·Δt may miss it in the last bit)
        step_length = speed * self.dt if self.dt is not None else min(h.chord for h in self.layout.harvesters) / self.panels
        slots = fl.wake_slots_for(self.layout, self.panels, wake_chords, step_length)
        cache = self._rest_cache
        key = (slots, step_length)
        if key not in cache:
            if len(cache) >= _REST_CACHE:
                cache.pop(next(iter(cache)))  # the oldest
            cache[key] = [fl.geometry(self.layout, self.panels, slots, step_length), None]
        return cache[key]

    def _geometry(self, speed: float, wake_chords: float) -> fl.LinearGeometry:
        return self._rest(speed, wake_chords)[0]

    def _build(self, speed: float, wake_chords: float) -> fl.LinearStep:
        rest = self._rest(speed, wake_chords)
        if rest[1] is None:
            rest[1] = fl.influences(rest[0])
        return fl.step(self.layout, rest[0], speed, self.time_step(speed), self.rho, rest[1])

    def divergence(self, lo: float, wake_chords: float | None = None, start_vortex: bool = False,
                   hi: float = math.inf) -> list[tuple[float, np.ndarray]]:
        """Static divergence speeds (m/s, ascending) of the wanted mode family, with their core states
        (:func:`flutter_linear.divergence_speeds`): of steady flow proper, whose starting vortices are
        infinitely far (default; no dependence on the wake), or with ``start_vortex`` where a real
        eigenvalue of the step map itself, with its ``wake_chords``-long wake, crosses μ = 1.

        With Δt = Δx/U∞ (``dt`` None) the map's wake is the same at every speed and one pencil gives
        its speeds exactly. With a fixed ``dt`` its step U∞Δt moves with U∞: each root from ``lo`` to
        1.5 ``hi`` is iterated to the geometry of its own speed (the others are kept as found: far above
        the range a wake of a few slots need not settle).
        """
        wc = self.wake_chords if wake_chords is None else wake_chords
        geo = self._geometry(max(lo, 1.0), wc)
        speeds, vectors = fl.divergence_speeds(self.layout, geo, self.rho, start_vortex)
        roots = []
        for i, u in enumerate(speeds):
            v = vectors[:, i]
            if start_vortex and self.dt is not None and lo <= u <= 1.5 * hi:
                done = False
                for _ in range(30):  # 6-7 iterations wherever tried
                    us, vs = fl.divergence_speeds(self.layout, self._geometry(u, wc), self.rho, True)
                    if not us.size:
                        break
                    j = int(np.argmin(np.abs(us - u)))
                    done = abs(us[j] - u) <= 1e-13 * u
                    u, v = float(us[j]), vs[:, j]
                    if done:
                        break
                if not done:
                    warnings.warn(f"the step map's divergence speed near {u:.6g} m/s did not settle on its own wake "
                                  f"geometry (dt = {self.dt:g} s fixed); map_divergence_speed is approximate",
                                  RuntimeWarning, stacklevel=2)
            if self.mode_phase is None or _mode_family(v, fl.core_size(self.panels)) == self.mode_phase:
                roots.append((float(u), v))
        return sorted(roots, key=lambda r: r[0])

    def eigenvalues(
        self, speed: float, wake_chords: float | None = None, seeds: Sequence[complex] | None = None
    ) -> tuple[np.ndarray, fl.LinearStep]:
        """Leading eigenvalues μ (Im μ ≥ 0, neutral modes left out) of the step map at ``speed``.

        Every returned μ is a root of the reduced eigenproblem of the full-length wake, so an exact
        eigenvalue of that map. Without ``seeds``, the dense spectrum of a short-wake map gives the
        starting points, each continued to the full wake length by doubling it; seeds are tried in
        order of decreasing |μ| until the 2 structural oscillatory modes per harvester are found
        (the others are truncated-wake modes, which do not converge). ``seeds`` are instead the
        continuous-time exponents s (1/s) of modes tracked from a nearby speed, refined from exp(s Δt);
        when none of them converges (a long Δt at low speed moves the modes far between speeds), the
        dense seeds are used instead. RuntimeError when no eigenvalue converges at all.
        """
        wc = self.wake_chords if wake_chords is None else wake_chords
        full = self._build(speed, wc)
        wanted = 2 * self.layout.n
        found = []
        if seeds is not None:
            mu0 = np.exp(np.asarray(seeds, dtype=complex) * full.dt)
            found = self._continue(mu0, [full], min(wanted, len(mu0)))
        if not found:
            # short seed wakes are cheap but may miss a mode: lengthen the seed wake if they do
            found = []
            for seed_chords in _SEED_WAKE_CHORDS:
                stages = [min(wc, seed_chords)]
                while stages[-1] < wc:
                    stages.append(min(wc, 2 * stages[-1]))
                mu0 = self._short_spectrum(speed, stages[0])
                mu0 = mu0[(np.abs(mu0 - 1.0) > _NEUTRAL_TOL) & (mu0.imag >= -1e-12)]
                mu0 = mu0[np.argsort(-np.abs(mu0))]
                # the short wake's real modes too (up to 2 per harvester), so that the spectrum shows a
                # static divergence's real mode, which can sit several 1/s below its full-wake value
                # there, behind the leading seeds
                real = mu0[(np.abs(mu0.imag) <= 1e-9 * np.abs(mu0)) & (mu0.real > 0)][:wanted]
                mu0 = mu0[: 4 * self.layout.n + 4]
                steps = [self._build(speed, w) for w in stages[1:-1]] + [full]
                f = self._continue(mu0, steps, wanted)
                # each continued on its own, without deflation: the leading seeds stop at 2 modes per
                # harvester, and two real modes of a pair lie close (deflating one lost the other)
                for m0 in real:
                    for m in self._continue(np.array([m0]), steps, 1):
                        if all(abs(m - z) > 1e-9 * abs(m) for z in f):
                            f.append(m)
                if len(f) > len(found):
                    found = f
                # a missing damped mode is normal at low speed; only an empty set, or a missing
                # family of modes that was asked for, calls for a longer seed wake
                if (found and self._family_index(found, full) is not None) or stages[0] >= wc:
                    break
        if not found:
            raise RuntimeError(f"no eigenvalue of the linear step map converged at {speed} m/s")
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"), _one_blas_thread():
            found = [full.polish(m, tuple(z for j, z in enumerate(found) if j != i)) for i, m in enumerate(found)]
        return np.array(sorted(found, key=lambda z: -abs(z))), full

    @staticmethod
    def _continue(mu0: np.ndarray, steps: list[fl.LinearStep], wanted: int) -> list[complex]:
        """Refine seeds ``mu0`` through the maps ``steps`` (wakes of growing length), with deflation."""
        found: list[list[complex]] = [[] for _ in steps]
        for m0 in mu0:
            m = complex(m0)
            try:
                path = []
                # a diverging Newton step overflows on its way to being rejected: no warning for it.
                # One BLAS thread: the products and solves are small (r × r, r × Nw), and threads only
                # cost there (the single-harvester point took 0.65 s so, against 0.9–1.4 s with two).
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"), \
                        _one_blas_thread():
                    for st, f in zip(steps, found):
                        m = st.refine(m, tuple(f))
                        path.append(m)
            except RuntimeError:
                continue
            if abs(m - 1.0) > _NEUTRAL_TOL and np.isfinite(m):
                for f, pm in zip(found, path):
                    f.append(complex(pm.real, abs(pm.imag)))
            if len(found[-1]) >= wanted:
                break
        return found[-1]

    def critical(self, mu: np.ndarray, step: fl.LinearStep) -> int:
        """Index in ``mu`` (sorted by decreasing |μ|) of the least stable mode of the wanted family.

        With ``mode_phase`` = "in-phase" / "anti-phase" (two harvesters), only modes whose plunges are
        within 90° of in phase / of anti-phase count.
        """
        i = self._family_index(mu, step)
        if i is None:
            raise RuntimeError(f"no {self.mode_phase} mode among the tracked eigenvalues")
        return i

    def _family_index(self, mu, step: fl.LinearStep) -> int | None:
        if self.mode_phase is None:
            return 0 if len(mu) else None
        for i, m in enumerate(mu):
            if _mode_family(step.mode(complex(m)), step.core) == self.mode_phase:
                return i
        return None

    def radius(self, speed: float, wake_chords: float | None = None, seeds=None) -> float:
        """Spectral radius of the step map (of the wanted mode family) less 1 (> 0: unstable)."""
        mu, step = self.eigenvalues(speed, wake_chords, seeds)
        return float(np.abs(mu[self.critical(mu, step)])) - 1.0

    def exponents(self, speed: float, wake_chords: float | None = None, seeds=None) -> tuple[np.ndarray, int]:
        """Continuous-time exponents s = ln μ / Δt (1/s) of the leading modes at ``speed``, and the
        index of the critical one."""
        mu, step = self.eigenvalues(speed, wake_chords, seeds)
        return np.log(mu) / step.dt, self.critical(mu, step)

    def _grid_exponents(self, U: float, previous: np.ndarray | None) -> tuple[np.ndarray, int]:
        """Exponents at grid speed ``U`` and the index of the critical one, tracked from the previous
        grid speed's modes; when a mode was lost, the modes found from dense seeds are taken too
        (merged with the tracked ones). RuntimeError when no eigenvalue converges. (Static divergence
        is not looked for here: :meth:`divergence` finds it without seeds.)"""
        tracked = None
        if previous is not None:
            try:
                tracked = self.exponents(U, seeds=previous)
            except RuntimeError:
                pass
            # Enough only when it holds the 2 oscillatory structural modes per harvester: real modes
            # (the circuit's, a wake's) had filled the count while the pitch mode that flutters was
            # lost at a low speed and never looked for again (m = 4.5 kg: "no flutter below 20 m/s"
            # for flutter at 11.9 m/s; found by a review).
            if tracked is not None and _oscillatory(tracked[0]) >= 2 * self.layout.n:
                return tracked
        try:
            dense = self.exponents(U)
        except RuntimeError:
            if tracked is None:
                raise
            return tracked
        if tracked is None:
            return dense
        (s, k), (st, kt) = dense, tracked
        crit = s[k] if s[k].real >= st[kt].real else st[kt]  # the less stable critical mode of the two
        # tracked modes the dense set lacks (a seeded step can also land on a wake mode, so the dense
        # set, each mode continued through wake doublings, comes first)
        new = [z for z in st if np.all(np.abs(s - z) > 1e-9 * abs(z))]
        merged = np.array(sorted([*s, *new], key=lambda z: -z.real))  # as μ: by decreasing |μ|
        return merged, int(np.argmin(np.abs(merged - crit)))

    def _short_spectrum(self, speed: float, chords: float) -> np.ndarray:
        """All eigenvalues of the step map with a ``chords``-long wake at ``speed``: the dense search's seeds."""
        return np.linalg.eigvals(self._build(speed, chords).transition())

    def solve(self, lo: float, hi: float, grid: int, xtol: float, convergence_check: bool) -> FlutterResult:
        # Static divergence first, without seeds: of steady flow (the result), and where the step
        # map with its finite wake crosses (a little higher: the last slot's starting vortex lowers
        # the lift). The grid then looks for flutter below the first of them only (a real mode cannot
        # lose stability below the map's first divergence, save through μ = −1).
        roots = self.divergence(lo)
        below = [u for u, _ in roots if u < lo]
        if below:  # each root is a mode that diverged (a stiffness that U∞² overcame): unstable at lo
            return _no_result(self.layout, "linear", f"already unstable at the lowest speed searched, {lo:g} m/s: "
                              f"static divergence at {below[0]:.6g} m/s, below the range",
                              {"panels": self.panels, "wake_chords": self.wake_chords, "rho": self.rho,
                               "divergence_speeds": [u for u, _ in roots if u <= hi]}, "unstable_at_low_end")
        mapped = self.divergence(lo, start_vortex=True, hi=hi)
        ahead = [(u, v) for u, v in roots if lo <= u <= hi]
        U_d, v_d = ahead[0] if ahead else (None, None)
        firsts = [u for u, _ in mapped if lo <= u <= hi][:1] + ([U_d] if U_d is not None else [])
        U_stop = min(firsts) if firsts else None
        speeds = np.linspace(lo, hi, grid)
        if U_stop is not None:
            speeds = np.append(speeds[speeds < U_stop], U_stop)
        rows, unsolved = self._march(speeds, None)
        solved = [u for u, _, _ in rows]
        modes = [s for _, s, _ in rows]
        growth = [g for _, _, g in rows]
        diag = {
            "panels": self.panels,
            "wake_chords": self.wake_chords,
            "rho": self.rho,
            "grid_speeds": solved,
            "grid_growth_rates": growth,  # 1/s, of the least stable mode of the step map
            "divergence_speeds": [u for u, _ in roots if u <= hi],  # m/s, up to the range's top, of the family asked for
        }
        if unsolved:
            diag["unsolved_speeds"] = unsolved  # grid speeds where no eigenvalue of the step map converged
        if not modes and U_stop is None:
            workable = self._lowest_workable_speed(hi)
            raise ValueError(
                f"speed_range = ({lo:g}, {hi:g}) m/s: no eigenvalue of the linear step map converged at any of its "
                f"{grid} grid speeds (at low speeds the time step Δt = Δx/U is long and the eigenproblem hard); "
                + (f"the lowest workable speed found above it is {workable:.4g} m/s: raise speed_range"
                   if workable is not None else "no speed up to 4 × its upper end worked either")
            )
        if modes and growth[0] > 0.0:
            if unsolved and unsolved[0] < solved[0]:
                return _no_result(
                    self.layout, "linear",
                    f"already unstable at {solved[0]:.4g} m/s, the lowest speed searched at which the step map could "
                    f"be solved ({len(unsolved)} grid speeds below it, from {unsolved[0]:g} m/s, left out: no "
                    f"eigenvalue of the step map converged there): flutter below {solved[0]:.4g} m/s", diag,
                    "unstable_at_low_end",
                )
            return _no_result(
                self.layout, "linear",
                f"already unstable at the lowest speed searched, {lo:g} m/s: flutter below {lo:g} m/s", diag,
                "unstable_at_low_end",
            )
        if not modes or growth[-1] <= 0.0:
            if U_stop is None:
                return _no_result(self.layout, "linear", f"no flutter below {hi:g} m/s", diag)
            # no mode but the divergence's lost stability up to U_stop (its own is neutral there)
            # The map's first crossing is the short wake's, not the harvester's, when steady flow does
            # not diverge at all (its root would lie below the map's) or only far above it: the search
            # for flutter stopped there, and above it the map's real mode hides the flutter modes, so
            # nothing is known beyond (wake_chords = 0.1 had been reported as a converged static
            # divergence of one plate, and for the default pair as one at 18.5 m/s while its flutter
            # at 7.8 m/s lay in the gap unsearched; reviews). No answer, and why.
            if U_d is None or abs(U_stop / U_d - 1.0) > _MAP_DIVERGENCE_REL:
                diag["map_divergence_speed"] = U_stop
                steady = (f" though steady flow does not (no static divergence up to {hi:g} m/s)" if U_d is None
                          else f", far below steady flow's static divergence at {U_d:.6g} m/s")
                return _no_result(
                    self.layout, "linear",
                    f"no flutter below {U_stop:.6g} m/s, where the step map with its {self.wake_chords:g}-chord wake "
                    f"diverges{steady}: an artefact of the wake's length, above which this map cannot be searched; "
                    f"lengthen wake_chords (default {DEFAULT_WAKE_CHORDS:g})", diag, "search_stopped",
                )
            res = self._divergence_result(U_d, v_d, diag, modes[-1] if modes else None)
            # the map's own crossing of the same mode: the root within 20 % (a 20-chord wake moves it
            # by 1 %) whose fixed point is most alike (two distant plates have two close roots, whose
            # order the wake's end may swap)
            near = [(u, v) for u, v in mapped if abs(u / U_d - 1.0) <= _MAP_DIVERGENCE_REL]
            res.diagnostics["map_divergence_speed"] = (
                max(near, key=lambda r: abs(r[1] @ v_d) / np.linalg.norm(r[1]))[0] if near else None)
            if U_stop < U_d:  # the map's own crossing ended the search for flutter short of U_d: said
                res.diagnostics["flutter_searched_to"] = U_stop
                res.diagnostics["note"] = (
                    f"flutter searched up to {U_stop:.6g} m/s only ({100 * (1 - U_stop / U_d):.3g} % below the "
                    f"divergence), where the step map with its {self.wake_chords:g}-chord wake diverges; a longer "
                    f"wake_chords searches closer to it")
            if convergence_check:  # a steady state's starting vortex is infinitely far: no wake in it
                res.diagnostics["speed_wake_doubled"] = U_d
                res.diagnostics["wake_doubling_change"] = 0.0
            return res
        k = len(modes) - 1
        a, b, ma, mb = solved[k - 1], solved[k], modes[k - 1], modes[k]
        narrowed: list[tuple[float, np.ndarray, float]] = []
        while b - a > _BRACKET_REL * a:
            inside, _ = self._march(np.linspace(a, b, 6)[1:-1], ma)  # upwards from the stable end
            if not inside:  # no speed inside could be solved
                break
            narrowed += inside
            stable = [r for r in inside if r[2] <= 0.0]
            if stable:
                a, ma = stable[-1][0], stable[-1][1]
            if inside[-1][2] > 0.0:
                b, mb = inside[-1][0], inside[-1][1]
        if narrowed:
            diag["bracket_speeds"] = [u for u, _, _ in narrowed]  # m/s: tracked speeds inside a wide bracket
            diag["bracket_growth_rates"] = [g for _, _, g in narrowed]  # 1/s
        # track every structural mode from both ends of the bracket, so that a switch of the
        # least stable mode inside it is seen; least stable first, since a seed set is continued
        # only until it yields 2 modes per harvester
        seeds = np.concatenate([ma, mb])
        seeds = seeds[np.argsort(-seeds.real, kind="stable")]
        U_f = brentq(lambda U: self.radius(U, seeds=seeds), a, b, xtol=xtol, rtol=1e-12)
        off = self.radius(U_f, seeds=seeds)
        # neutral to 1e-6, or within what the bracket's slope allows 4 xtol away (a coarse xtol);
        # else a jump of the tracked mode, not a neutral one: said rather than reported
        if not abs(off) <= _ROOT_RADIUS_TOL:
            slope = (self.radius(b, seeds=seeds) - self.radius(a, seeds=seeds)) / (b - a)
            if not abs(off) <= 4.0 * abs(slope) * xtol:
                diag["jump_speed"], diag["jump_radius"] = U_f, off
                return _no_result(
                    self.layout, "linear",
                    f"the least stable mode becomes unstable between {a:.6g} and {b:.6g} m/s, but the tracked "
                    f"spectral radius jumps there (|mu| - 1 = {off:.3g} at {U_f:.6g} m/s) instead of crossing 1: "
                    f"no neutral speed found; narrow speed_range around it or raise grid", diag, "no_neutral_speed")
        res = self.result_at(U_f, diag, seeds)
        if convergence_check:
            a, b = U_f * 0.99, U_f * 1.01
            f2 = lambda U: self.radius(U, 2 * self.wake_chords, seeds)
            try:
                U_2 = brentq(f2, a, b, xtol=xtol, rtol=1e-12)
                res.diagnostics["speed_wake_doubled"] = U_2
                res.diagnostics["wake_doubling_change"] = (U_2 - U_f) / U_f
            except ValueError:
                # a number always (None in JSON), the reason beside it
                res.diagnostics["wake_doubling_change"] = math.nan
                res.diagnostics["note"] = ("not converged in the wake's length: with the wake doubled the flutter "
                                           "speed moves by more than 1 % (no root within ±1 %); lengthen "
                                           f"wake_chords (default {DEFAULT_WAKE_CHORDS:g})")
        return res

    def _march(self, speeds, previous: np.ndarray | None) -> tuple[list[tuple[float, np.ndarray, float]], list[float]]:
        """The exponents at ``speeds`` in turn, each tracked from the last solved one (``previous``
        first), up to the first unstable one: [(U, exponents, growth rate of the critical mode)], and
        the speeds at which no eigenvalue converged (at low speed Δt = Δx/U is long and Newton may
        find no root: left out)."""
        rows: list[tuple[float, np.ndarray, float]] = []
        unsolved: list[float] = []
        for U in speeds:
            try:
                s, k = self._grid_exponents(float(U), rows[-1][1] if rows else previous)
            except RuntimeError:
                unsolved.append(float(U))
                continue
            rows.append((float(U), s, float(s[k].real)))
            if rows[-1][2] > 0.0:
                break
        return rows, unsolved

    def _lowest_workable_speed(self, hi: float) -> float | None:
        """The lowest of a few speeds above ``hi`` (up to 4 hi) at which the eigenproblem is solved."""
        for U in hi * np.geomspace(1.25, 4.0, 6):
            try:
                self.exponents(float(U))
                return float(U)
            except RuntimeError:
                continue
        return None

    def result_at(self, speed: float, diag: dict, seeds=None) -> FlutterResult:
        """The flutter result at a speed where the least stable mode is neutral."""
        mu, step = self.eigenvalues(speed, seeds=seeds)
        crit = complex(mu[self.critical(mu, step)])
        freq = math.atan2(crit.imag, crit.real) / (2.0 * math.pi * step.dt)
        return self._result(speed, freq, step.mode(crit), mu, step, diag)

    def _divergence_result(self, speed: float, c: np.ndarray, diag: dict, seeds=None) -> FlutterResult:
        """The result at a static divergence speed, with the steady state ``c`` as the mode (V = 0); the
        diagnostics' eigenvalues are the step map's there (its finite wake keeps the divergence's real
        mode just inside the unit circle until ``map_divergence_speed``)."""
        try:
            mu, step = self.eigenvalues(speed, seeds=seeds)
        except RuntimeError:
            mu, step = np.zeros(0, dtype=complex), self._build(speed, self.wake_chords)
        return self._result(speed, 0.0, c, mu, step, diag)

    def _result(self, speed: float, freq: float, c: np.ndarray, mu: np.ndarray, step: fl.LinearStep,
                diag: dict) -> FlutterResult:
        dt = step.dt
        pitch, volt, power, plunge = [], [], [], []
        for p, h in enumerate(self.layout.harvesters):
            o = p * step.core
            r = mode_ratios(h, c[o], c[o + 1], c[o + 2])
            pitch.append(r[0])
            volt.append(r[1])
            power.append(r[2])
            plunge.append(c[o])
        plunge = np.array(plunge)
        # the first plate whose plunge is the largest to round-off: equal plunges (a mirror-symmetric
        # pair) then give the same reference and phases at every speed of a sweep
        mag = np.abs(plunge)
        i_ref = int(np.flatnonzero(mag >= (1.0 - 1e-9) * mag.max())[0])
        rel = plunge / plunge[i_ref]
        rel_mag = np.abs(rel)
        rel_mag[np.abs(rel_mag - 1.0) <= 1e-9] = 1.0  # equal to round-off: equal
        phase = np.degrees(np.angle(rel))
        phase[i_ref] = 0.0
        phase[np.abs(np.abs(phase) - 180.0) <= 1e-6] = 180.0  # anti-phase, not ±179.99…
        phase[np.abs(phase) <= 1e-6] = 0.0  # in phase, not 1e-9 deg
        if abs(freq) < 1e-9:  # a real eigenvalue (static divergence); its Im is round-off
            freq = 0.0
        family = _mode_family(c, step.core) if self.layout.n == 2 else None
        diag = dict(diag)
        diag.update(
            {
                "dt": dt,
                "wake_slots": step.geo.wake_slots,
                "mode_phase": self.mode_phase,
                "eigenvalues": mu.tolist(),  # leading eigenvalues of the step map at U_F
                "growth_rates": (np.log(np.abs(mu)) / dt).tolist(),  # 1/s
                "frequencies": (np.angle(mu) / (2 * math.pi * dt)).tolist(),  # Hz
                "plunge_amplitude": rel_mag.tolist(),  # |h_p| / max |h|
                "plunge_phase_deg": phase.tolist(),
                "critical_mode_phase": family,  # "in-phase" / "anti-phase" (two harvesters), else None
            }
        )
        return FlutterResult(
            float(speed), float(freq), tuple(map(float, pitch)), tuple(map(float, volt)), tuple(map(float, power)),
            "linear",
            # a real eigenvalue crossing 1 (0 Hz) is static divergence, not flutter
            f"{'static divergence' if freq == 0.0 else 'flutter'} at {speed:.6g} m/s, {freq:.4g} Hz"
            + (f", {family} mode" if family else ""), diag,
        )


def _no_result(layout: Layout, method: str, message: str, diag: dict, status: str = "none_in_range") -> FlutterResult:
    nan = (math.nan,) * layout.n
    return FlutterResult(None, None, nan, nan, nan, method, message, diag, status)
