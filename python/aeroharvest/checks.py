"""Argument checks of the public API: every bad value, a wrong kind of number or array included, is a
ValueError that names the argument, the allowed range and its unit; a flag that is not a bool and an
object of the wrong class (a layout that is not a Layout) are TypeErrors. Values are quoted
shortened (reprlib): an int of 400 digits does not fill the message."""

from __future__ import annotations

import math
import reprlib
from typing import Any

import numpy as np

#: Ranges of the flow and step arguments of simulate, simulate_motion and a case (far wider than any
#: harvester's, narrow enough that no product of them overflows in the core, which takes |x| ≤ 1e100).
SPEED_RANGE = (1e-3, 1e4)  # m/s
RHO_MAX = 1e5  # kg/m³
DT_RANGE = (1e-9, 1e3)  # s
#: a far-wake cutoff nearer than one chord would merge the vortices the plates have just shed
WAKE_CHORDS_MIN = 1.0


def speed(x: Any, name: str = "speed") -> float:
    """A free-stream speed (m/s) within SPEED_RANGE."""
    return real(name, x, *SPEED_RANGE, unit="m/s")


def density(x: Any, name: str = "rho") -> float:
    """An air (fluid) density (kg/m³) in (0, RHO_MAX]."""
    return real(name, x, 0.0, RHO_MAX, unit="kg/m^3", lo_open=True)


def time_step(x: Any, name: str = "dt") -> float:
    """A time step Δt (s) within DT_RANGE."""
    return real(name, x, *DT_RANGE, unit="s")


def _range(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool, unit: str) -> str:
    left = "-inf" if lo is None else f"{lo:g}"
    right = "inf" if hi is None else f"{hi:g}"
    text = f"{'(' if lo_open or lo is None else '['}{left}, {right}{')' if hi_open or hi is None else ']'}"
    return f"{text} {unit}".rstrip()


def real(
    name: str,
    x: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    unit: str = "",
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """``x`` as a float, finite and within the range (open ends where asked); else ValueError."""
    what = f"{name} must be a finite number in {_range(lo, hi, lo_open, hi_open, unit)}, got {reprlib.repr(x)}"
    if isinstance(x, (bool, np.bool_, str, bytes)):
        raise ValueError(what)  # noqa: TRY004 (the boundary's rule: a ValueError naming the argument)
    try:
        v = float(x)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond the double range
        raise ValueError(what) from None
    if not math.isfinite(v):
        raise ValueError(what)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(what)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(what)
    return v


def integer(name: str, x: Any, lo: int, hi: int) -> int:
    """``x`` as an int in [lo, hi] (an integral number, not a bool); else ValueError."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or not lo <= x <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {reprlib.repr(x)}")
    return int(x)


def flag(name: str, value: Any, allow_none: bool = False) -> bool | None:
    """``value`` as a bool: True or False (numpy's too), or None where allowed; else TypeError naming
    the argument (a string such as "no" is truthy and would silently mean True)."""
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    allowed = "True, False or None" if allow_none else "True or False"
    raise TypeError(f"{name} must be {allowed}, got {value!r} ({type(value).__name__})")
