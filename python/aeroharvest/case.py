"""TOML case files: one simulation described completely, validated before anything runs.

A case is a TOML file (read with :mod:`tomllib`) with these tables; every key is optional except the
layout's spacing (or gap) and takes the default shown (the layout's and harvesters' values are
examples). Any other key, a value of the wrong type or a value out of range raises :class:`CaseError`,
whose message names the file, the dotted key (``layout.spacing``) and what is allowed.

.. code-block:: toml

    name = "case"                 # free text
    [flow]
    speed = 8.7                   # free-stream speed U∞ (m/s), 0.001 ... 10^4
    rho = 1.225                   # air density (kg/m^3), (0, 10^5]
    [numerics]
    panels = 30                   # elements per plate N, 2 ... 1000
    steps = 13700                 # time steps, 1 ... 10^7
    dt = "auto"                   # "auto" (Δt = Δx/U∞) or seconds, 10^-9 ... 1000
    delta = "auto"                # Krasny core δ at wake vortices: "auto" (= Δx) or metres >= 0
    tol = 1e-10                   # relative tolerance of the coupling iteration, (0, 1e-3]
    max_iterations = 20           # coupling iterations per step, 1 ... 1000
    wake_solver = "auto"          # "auto" | "direct" | "fmm"
    wake_tol = 1e-10              # relative tolerance of the fast wake summation, [1e-13, 1e-6]
    wake_chords = "none"          # far-wake cutoff: "none" or chords downstream of each plate, >= 1
    delta_plate = 0.0             # core (m) at points on the plates, >= 0 (MODEL.md: none)
    circuit = "auto"              # "auto" | "hamming" | "exact": integration of the piezo circuit
    [limits]                      # a run stops (its results kept) when a bound is passed
    max_plunge = "auto"           # |h| bound: "auto" (one chord) or metres > 0
    max_pitch = 1.0471975511965976  # |θ| bound (rad), (0, π/2]; default 60°
    min_gap = "auto"              # plates closer than this touch: "auto" (Δx/4) or metres > 0
    [layout]
    kind = "vertical"             # "vertical" | "tandem" | "staggered" | "single" | "positions"
    n = 2                         # number of harvesters, 1 ... 256 (positions: len(positions))
    spacing = 0.125               # vertical distance d between reference points (m), > 0 ...
    spacing_b = 1.0               # ... or the same in semichords, d/b (give one of the two)
    gap = 0.125                   # tandem: trailing edge to next leading edge (m), > 0; or gap_b
    stagger = 0.0                 # staggered: downstream shift per harvester (m); or stagger_b
    positions = [[0.0, 0.0]]      # positions: rest positions (x, y) of the reference points (m)
    [harvester]                   # overrides of Harvester.erturk2010() for every harvester
    R = 100e3                     #   (keys are the Harvester fields: m, m_f, I_p, b, a, ..., R)
    [[harvesters]]                # optional: one table per harvester, overriding [harvester]
    [initial]                     # initial state, a number (all harvesters) or a list of n numbers
    h = 0.0                       #   plunge (m, down), e.g. [0.02, -0.02]; theta (rad), V (V), hdot (m/s), thetadot (rad/s)
    antiphase = false             #   negate the initial state of every odd harvester
    [output]
    path = "result.nc"            # where `aeroharvest run` writes the Result (relative to the case file)
    plot = true                   # also write a PNG of time histories and the final wake
    snapshots = []                # steps at which the wake is kept, 0 ... steps, e.g. [470, 3390]

``spacing_b``, ``gap_b`` and ``stagger_b`` are in semichords of harvester 0. Lengths in semichords and in
metres are alternatives: give one of each pair. :meth:`Case.with_overrides` (used by sweeps) replaces
the other member of a pair when it sets one, and its ``harvester.X`` sets X for every harvester,
per-harvester ``[[harvesters]]`` values included (``harvesters.I.X`` sets harvester I alone).

A file with a ``[flutter]`` table (a flutter case) or a ``[sweep]`` table (a sweep file) is not a case
to simulate: the error says so and names the command that takes it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import PicklableError
from .checks import DT_RANGE, RHO_MAX, SPEED_RANGE, WAKE_CHORDS_MIN
from .harvester import NON_NEGATIVE_FIELDS as HARVESTER_NON_NEGATIVE
from .harvester import POSITIVE_FIELDS as HARVESTER_POSITIVE
from .harvester import R_LIMITS_SAID, Harvester
from .harvester import UNITS as HARVESTER_UNITS
from .layout import MAX_HARVESTERS, Layout, single, staggered, tandem, vertical

__all__ = ["SCHEMA", "Case", "CaseError", "load_case"]


#: simulate's keyword arguments of a run and the case keys that hold them (q0, qdot0 and snapshots
#: apart), for :meth:`Case.from_simulation`; :meth:`Case.simulate_kwargs` maps them back.
_SIMULATE_ARGS = {
    "rho": ("flow", "rho"), "panels": ("numerics", "panels"), "dt": ("numerics", "dt"),
    "delta": ("numerics", "delta"), "delta_plate": ("numerics", "delta_plate"), "tol": ("numerics", "tol"),
    "max_iterations": ("numerics", "max_iterations"), "circuit": ("numerics", "circuit"),
    "wake_solver": ("numerics", "wake_solver"), "wake_tol": ("numerics", "wake_tol"),
    "wake_chords": ("numerics", "wake_chords"), "max_plunge": ("limits", "max_plunge"),
    "max_pitch": ("limits", "max_pitch"), "min_gap": ("limits", "min_gap"),
}

class CaseError(PicklableError, ValueError):
    """A case file or case dictionary that cannot be run; the message names the source and the key."""

    def __init__(self, source: str, key: str | None, message: str) -> None:
        self.source, self.key = source, key
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")


# --- schema ---------------------------------------------------------------------------------------



@dataclass(frozen=True)
class Spec:
    """One scalar key: its type, its allowed range and its default."""

    kind: str  # "float" | "int" | "str" | "bool" | "choice" | "auto_float" | "float_list" | "int_list" | "points"
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    units: str = ""
    note: str = ""  # a further limit that another key sets, said with the range

    def describe(self) -> str:
        """The allowed values, for error messages."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "str":
            return "a string"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "points":
            return "a list of [x, y] pairs of finite numbers (m)"
        rng = self._range()
        base = {
            "float": "a number" if rng else "a finite number",
            "int": "an integer",
            "auto_float": f'"{self.default if self.default in ("auto", "none") else "auto"}" or a number',
            "float_list": "a number or a list of one number per harvester",
            "int_list": "a list of integers",
        }[self.kind]
        return (base + (f" in {rng}" if rng else "") + (f" ({self.units})" if self.units else "")
                + (f", {self.note}" if self.note else ""))

    def _range(self) -> str:
        if self.lo is None and self.hi is None:
            return ""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if self.lo_open or self.lo is None else "["
        right = ")" if self.hi_open or self.hi is None else "]"
        return f"{left}{lo}, {hi}{right}"

    def in_range(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            return False
        return self.hi is None or not (x > self.hi or (self.hi_open and x == self.hi))


def _pos(default, units, **kw) -> Spec:
    return Spec("float", default, lo=0.0, lo_open=True, units=units, **kw)


def _harvester_spec(name: str) -> Spec:
    """A Harvester field's key, with the range Harvester checks (I_p's bound, which depends on the
    others, is Harvester's own message)."""
    if name == "R":  # the reference loads of piezo harvesting are limits the circuit takes as values
        return Spec("float", None, lo=0.0, lo_open=True, units=HARVESTER_UNITS[name],
                    note=R_LIMITS_SAID)
    if name in HARVESTER_POSITIVE:
        return Spec("float", None, lo=0.0, lo_open=True, units=HARVESTER_UNITS[name])
    if name in HARVESTER_NON_NEGATIVE:
        return Spec("float", None, lo=0.0, units=HARVESTER_UNITS[name])
    if name == "a":
        return Spec("float", None, lo=-1.0, hi=1.0, units=HARVESTER_UNITS[name])
    return Spec("float", None, units=HARVESTER_UNITS[name])


_HARVESTER_SPECS = {f.name: _harvester_spec(f.name) for f in dataclasses.fields(Harvester)}

#: Every section and key of a case, with its type, range and default (None: absent unless given).
SCHEMA: dict[str, dict[str, Spec]] = {
    "flow": {"speed": Spec("float", 8.7, lo=SPEED_RANGE[0], hi=SPEED_RANGE[1], units="m/s"),
             "rho": Spec("float", 1.225, lo=0.0, hi=RHO_MAX, lo_open=True, units="kg/m^3")},
    "numerics": {
        "panels": Spec("int", 30, lo=2, hi=1000),  # simulate and flutter_speed need 2
        "steps": Spec("int", 13700, lo=1, hi=10_000_000),
        "dt": Spec("auto_float", "auto", lo=DT_RANGE[0], hi=DT_RANGE[1], units="s"),
        "delta": Spec("auto_float", "auto", lo=0.0, units="m"),
        "tol": Spec("float", 1e-10, lo=0.0, hi=1e-3, lo_open=True),
        "max_iterations": Spec("int", 20, lo=1, hi=1000),
        "wake_solver": Spec("choice", "auto", choices=("auto", "direct", "fmm")),
        "wake_tol": Spec("float", 1e-10, lo=1e-13, hi=1e-6),
        "wake_chords": Spec("auto_float", "none", lo=WAKE_CHORDS_MIN, units="chords"),
        "delta_plate": Spec("float", 0.0, lo=0.0, units="m"),
        "circuit": Spec("choice", "auto", choices=("auto", "hamming", "exact")),
    },
    "limits": {
        "max_plunge": Spec("auto_float", "auto", lo=0.0, lo_open=True, units="m"),
        "max_pitch": Spec("float", math.radians(60.0), lo=0.0, hi=math.pi / 2, lo_open=True, units="rad"),
        "min_gap": Spec("auto_float", "auto", lo=0.0, lo_open=True, units="m"),
    },
    "layout": {
        "kind": Spec("choice", "vertical", choices=("vertical", "tandem", "staggered", "single", "positions")),
        "n": Spec("int", None, lo=1, hi=MAX_HARVESTERS),
        "spacing": _pos(None, "m"),
        "spacing_b": _pos(None, "semichords"),
        "gap": _pos(None, "m"),
        "gap_b": _pos(None, "semichords"),
        "stagger": Spec("float", None, units="m"),
        "stagger_b": Spec("float", None, units="semichords"),
        "positions": Spec("points", None),
    },
    "harvester": _HARVESTER_SPECS,
    "initial": {
        "h": Spec("float_list", 0.0, lo=-1.0, hi=1.0, units="m",
                  note="and within limits.max_plunge (one chord by default)"),
        "theta": Spec("float_list", 0.0, lo=-math.pi / 2, hi=math.pi / 2, units="rad",
                      note="and within limits.max_pitch (60 deg by default)"),
        "V": Spec("float_list", 0.0, lo=-1e6, hi=1e6, units="V"),
        "hdot": Spec("float_list", 0.0, lo=-1e3, hi=1e3, units="m/s"),
        "thetadot": Spec("float_list", 0.0, lo=-1e4, hi=1e4, units="rad/s"),
        "antiphase": Spec("bool", False),
    },
    "output": {
        "path": Spec("str", "result.nc"),
        "plot": Spec("bool", True),
        "snapshots": Spec("int_list", [], lo=0),
    },
}

#: What each numeric case key is, for axis labels and legends: key -> (name, symbol). The name is a
#: quantity's (no units: they come from the schema); the symbol is short enough for a legend.
QUANTITIES: dict[str, tuple[str, str]] = {
    "flow.speed": ("free-stream speed U∞", "U∞"),
    "flow.rho": ("air density ρ", "ρ"),
    "numerics.panels": ("elements per plate N", "N"),
    "numerics.steps": ("number of time steps", "steps"),
    "numerics.dt": ("time step Δt", "Δt"),
    "numerics.delta": ("wake vortex core δ", "δ"),
    "numerics.tol": ("coupling tolerance", "tol"),
    "numerics.max_iterations": ("coupling iterations per step", "iterations"),
    "numerics.wake_tol": ("wake summation tolerance", "wake tol"),
    "numerics.wake_chords": ("far-wake cutoff", "cutoff"),
    "numerics.delta_plate": ("plate vortex core", "plate core"),
    "limits.max_plunge": ("plunge bound", "|h| bound"),
    "limits.max_pitch": ("pitch bound", "|θ| bound"),
    "limits.min_gap": ("contact gap", "contact gap"),
    "layout.n": ("number of harvesters", "n"),
    "layout.spacing": ("spacing d", "d"),
    "layout.spacing_b": ("spacing d/b", "d/b"),
    "layout.gap": ("gap", "gap"),
    "layout.gap_b": ("gap/b", "gap/b"),
    "layout.stagger": ("stagger", "stagger"),
    "layout.stagger_b": ("stagger/b", "stagger/b"),
    "harvester.m": ("plate mass m", "m"),
    "harvester.m_f": ("fixture mass m_f", "m_f"),
    "harvester.I_p": ("pitch inertia I_p", "I_p"),
    "harvester.b": ("semichord b", "b"),
    "harvester.a": ("reference point a", "a"),
    "harvester.x_theta": ("mass-centre offset x_θ", "x_θ"),
    "harvester.span": ("span l", "l"),
    "harvester.k_h": ("plunge stiffness k_h", "k_h"),
    "harvester.k_theta": ("pitch stiffness k_θ", "k_θ"),
    "harvester.d_h": ("plunge damping d_h", "d_h"),
    "harvester.d_theta": ("pitch damping d_θ", "d_θ"),
    "harvester.lam": ("electromechanical coupling λ", "λ"),
    "harvester.C_eq": ("capacitance C_eq", "C_eq"),
    "harvester.R": ("load resistance R", "R"),
    "initial.h": ("initial plunge h", "h₀"),
    "initial.theta": ("initial pitch θ", "θ₀"),
    "initial.V": ("initial voltage V", "V₀"),
    "initial.hdot": ("initial plunge rate ḣ", "ḣ₀"),
    "initial.thetadot": ("initial pitch rate θ̇", "θ̇₀"),
}


def quantity(key: str) -> tuple[str, str] | None:
    """(name, symbol) of a dotted case key (``harvesters.I.X`` names harvester I's X), or None."""
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "harvesters" and parts[1].isdigit():
        q = QUANTITIES.get(f"harvester.{parts[2]}")
        return None if q is None else (f"{q[0]} of harvester {parts[1]}", f"{q[1]} of harvester {parts[1]}")
    return QUANTITIES.get(key)


#: Members of a pair that give the same length in metres or in semichords: at most one may be set.
ALTERNATIVES = {"spacing": "spacing_b", "gap": "gap_b", "stagger": "stagger_b"}
ALTERNATIVES.update({v: k for k, v in ALTERNATIVES.items()})

#: Layout keys each kind uses (the rest are an error, so that a typo cannot be silently ignored).
_LAYOUT_KEYS = {
    "vertical": {"n", "spacing", "spacing_b"},
    "tandem": {"n", "gap", "gap_b"},
    "staggered": {"n", "spacing", "spacing_b", "stagger", "stagger_b"},
    "single": {"n"},
    "positions": {"n", "positions"},
}
_INITIAL_STATE = ("h", "theta", "V", "hdot", "thetadot")
#: Top-level tables of the files of other commands -> (what the file is, the command that takes it).
#: (flutter_case.load_flutter_case and sweep.load_sweep take their table out before they read the case.)
_OTHER_FILE_KINDS = {"flutter": ("a flutter case", "flutter"), "sweep": ("a sweep file", "sweep")}
#: aeroharvest.simulate's argument names -> the case keys that set them (for its error messages).
_SIMULATE_KEYS = {
    "speed": "flow.speed",
    "rho": "flow.rho",
    **{k: f"numerics.{k}" for k in ("steps", "panels", "dt", "delta", "delta_plate", "tol", "max_iterations",
                                    "circuit", "wake_solver", "wake_tol", "wake_chords")},
    **{k: f"limits.{k}" for k in ("max_plunge", "max_pitch", "min_gap")},
    "snapshots": "output.snapshots",
    "q0": "initial",
    "qdot0": "initial",
}


# --- checking --------------------------------------------------------------------------------------


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _plain(x: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (so that values hash and print as TOML)."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def _check_value(src: str, key: str, spec: Spec, x: Any) -> Any:
    """The value ``x`` of ``key``, normalised (int -> float ...), or a CaseError."""

    def bad(what: str = "") -> CaseError:
        got = f"got {x!r}" + (f" ({what})" if what else "")
        return CaseError(src, key, f"must be {spec.describe()}, {got}")

    x = _plain(x)
    k = spec.kind
    if k == "str":
        if not isinstance(x, str):
            raise bad()
        return x
    if k == "bool":
        if not isinstance(x, bool):
            raise bad()
        return x
    if k == "choice":
        if x not in spec.choices:
            raise bad()
        return x
    if k == "int":
        if isinstance(x, float) and x.is_integer():
            x = int(x)
        if not isinstance(x, int) or isinstance(x, bool) or not spec.in_range(x):
            raise bad()
        return int(x)
    if k == "float":
        if not _is_number(x) or not spec.in_range(float(x)):
            raise bad()
        return float(x)
    if k == "auto_float":
        word = "none" if spec.default == "none" else "auto"
        if x == word:
            return x
        if not _is_number(x) or not spec.in_range(float(x)):
            raise bad()
        return float(x)
    if k == "float_list":
        if _is_number(x):
            if not spec.in_range(float(x)):
                raise bad()
            return float(x)
        if not isinstance(x, (list, tuple)) or not x:
            raise bad()
        out = []
        for i, v in enumerate(x):
            if not _is_number(v) or not spec.in_range(float(v)):
                raise bad(f"item {i}")
            out.append(float(v))
        return out
    if k == "int_list":
        if not isinstance(x, (list, tuple)):
            raise bad()
        out = []
        for i, v in enumerate(x):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            if not isinstance(v, int) or isinstance(v, bool) or not spec.in_range(v):
                raise bad(f"item {i}")
            out.append(int(v))
        return out
    if k == "points":
        if not isinstance(x, (list, tuple)) or not x:
            raise bad()
        out = []
        for i, p in enumerate(x):
            if (
                not isinstance(p, (list, tuple))
                or len(p) != 2
                or not all(_is_number(v) and math.isfinite(v) for v in p)
            ):
                raise bad(f"item {i}")
            out.append([float(p[0]), float(p[1])])
        return out
    raise AssertionError(k)


def _check_section(src: str, name: str, table: Any, specs: Mapping[str, Spec], prefix: str | None = None) -> dict:
    prefix = prefix or name
    if not isinstance(table, Mapping):
        raise CaseError(src, prefix, f"must be a table, got {table!r}")
    out = {}
    for key, value in table.items():
        if key not in specs:
            raise CaseError(src, f"{prefix}.{key}", f"unknown key; allowed keys of [{name}]: {', '.join(specs)}")
        out[key] = _check_value(src, f"{prefix}.{key}", specs[key], value)
    return out


def _harvester(src: str, prefix: str, params: Mapping[str, float], base: Harvester) -> Harvester:
    """A Harvester, with harvester.py's own ValueError re-raised as a CaseError naming the key."""
    try:
        return base.replace(**params)
    except (TypeError, ValueError) as e:
        msg = str(e)
        # whole names only ("Harvester.m_f" is not "m"): the key the message is about, else a given
        # key it mentions (the mass-matrix condition names I_p but may be due to x_theta), else any
        names = ([k for k in params if re.search(rf"Harvester\.{re.escape(k)}\b", msg)]
                 or [k for k in params if re.search(rf"\b{re.escape(k)}\b", msg)]
                 or [k for k in HARVESTER_UNITS if re.search(rf"Harvester\.{re.escape(k)}\b", msg)])
        key = f"{prefix}.{names[0]}" if names else prefix
        raise CaseError(src, key, msg) from None


# --- the case -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """A validated case. ``data`` is its normalised dictionary (see :meth:`to_dict`).

    Build one with :func:`load_case` or :meth:`from_dict`; both check everything and raise
    :class:`CaseError`.
    """

    data: dict
    source: str = "<dict>"
    #: The case is for aeroharvest.simulate, whose own checks it must pass when built (False for a
    #: flutter case: the flutter search takes the layout and a few numerics, not the initial state
    #: or the limits).
    for_simulation: bool = True

    # construction --------------------------------------------------------------------------------
    @classmethod
    def from_simulation(cls, layout: Layout, speed: float, steps: int, *, name: str = "case", **kwargs: Any) -> Case:
        """The case of ``aeroharvest.simulate(layout, speed, steps, **kwargs)`` (its arguments of the
        run, in its units, with its defaults), e.g. as a sweep's base from a layout and harvesters
        built in Python: ``Sweep.grid(Case.from_simulation(layout, 8.5, 4000, panels=20, q0=[[0.02, 0,
        0], [-0.02, 0, 0]]), {"harvester.R": [5e4, 1e5, 2e5]})``.
        ``simulate(*case.simulate_args(), **case.simulate_kwargs())`` is then the same run, bit for
        bit. The layout becomes ``kind = "positions"`` (its rest positions, m) with the harvesters'
        parameters, all of them ([harvester] when they are equal, else [[harvesters]]): a sweep may
        vary the harvesters, the flow and the numerics, but not a spacing (build a vertical, tandem
        or staggered case with :meth:`from_dict` for that). The arguments are checked as simulate
        checks them (:func:`aeroharvest.simulate.check_arguments`: ValueError or TypeError naming the
        argument); ``progress``, ``checkpoint*`` and ``attrs`` are no part of a case (TypeError)."""
        import inspect

        from .simulate import _checked_case, check_arguments, simulate

        run_args = set(inspect.signature(_checked_case).parameters) - {"layout", "speed", "steps", "attrs"}
        other = sorted(set(kwargs) - run_args)
        if other:
            raise TypeError(f"Case.from_simulation takes simulate's arguments of the run, not {', '.join(other)}")
        check_arguments(layout, speed, steps, **kwargs)
        bound = inspect.signature(simulate).bind(layout, speed, steps, **kwargs)
        bound.apply_defaults()
        a = bound.arguments
        d: dict[str, Any] = {"name": name, "flow": {"speed": speed}, "numerics": {"steps": steps}, "limits": {},
                             "layout": {"kind": "positions", "positions": layout.positions.tolist()},
                             "output": {"snapshots": [int(x) for x in a["snapshots"]]}}
        for arg, (section, key) in _SIMULATE_ARGS.items():
            # None, simulate's "the default", is the schema's "auto" (or "none" for wake_chords)
            d[section][key] = SCHEMA[section][key].default if a[arg] is None else a[arg]
        fields = [dataclasses.asdict(h) for h in layout.harvesters]
        if all(f == fields[0] for f in fields):
            d["harvester"] = fields[0]
        else:
            d["harvesters"] = fields
        initial: dict[str, Any] = {}
        for arg, cols in (("q0", ("h", "theta", "V")), ("qdot0", ("hdot", "thetadot"))):
            if a[arg] is not None:  # shapes checked above; a V̇ column of qdot0 is ignored, as simulate does
                initial.update(zip(cols, np.asarray(a[arg], dtype=float)[:, : len(cols)].T.tolist()))
        if initial:
            d["initial"] = initial
        return cls.from_dict(d, source="<Case.from_simulation>")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<dict>", for_simulation: bool = True) -> Case:
        """Validate a case dictionary (the TOML structure) and fill in the defaults."""
        src = str(source)
        if not isinstance(d, Mapping):
            raise CaseError(src, None, f"a case must be a table, got {type(d).__name__}")
        allowed = {"name", "harvesters", *SCHEMA}
        for key in d:
            if key in _OTHER_FILE_KINDS:  # a file of another command: say which, not "unknown key"
                what, command = _OTHER_FILE_KINDS[key]
                target = src if os.path.isfile(src) else "FILE"
                raise CaseError(src, key, f"this is {what} (it has a [{key}] table), not a case to simulate: "
                                          f"run it with `aeroharvest {command} {target}`")
            if key not in allowed:
                raise CaseError(src, key, f"unknown key; allowed top-level keys: {', '.join(sorted(allowed))}")
        data: dict[str, Any] = {"name": _check_value(src, "name", Spec("str"), d.get("name", "case"))}
        for section, specs in SCHEMA.items():
            given = _check_section(src, section, d.get(section, {}), specs)
            data[section] = {k: copy.deepcopy(s.default) for k, s in specs.items() if s.default is not None}
            if section in ("layout", "harvester"):
                data[section] = {}
            data[section].update(given)
        lay = data["layout"]
        lay.setdefault("kind", "vertical")
        if lay["kind"] != "positions":
            lay.setdefault("n", 1 if lay["kind"] == "single" else 2)
        hs = d.get("harvesters", [])
        if not isinstance(hs, list) or not all(isinstance(t, Mapping) for t in hs):
            raise CaseError(src, "harvesters", "must be an array of tables ([[harvesters]]), one per harvester")
        data["harvesters"] = [
            _check_section(src, "harvesters", t, _HARVESTER_SPECS, prefix=f"harvesters.{i}") for i, t in enumerate(hs)
        ]
        case = cls(data, src, bool(for_simulation))
        case._check_consistency()
        return case

    def _check_consistency(self) -> None:
        src, d = self.source, self.data
        lay = d["layout"]
        kind = lay["kind"]
        for key in lay:
            if key != "kind" and key not in _LAYOUT_KEYS[kind]:
                raise CaseError(
                    src, f"layout.{key}", f"is not used by kind = {kind!r} (it uses {', '.join(sorted(_LAYOUT_KEYS[kind]))})"
                )
        for a, b in (("spacing", "spacing_b"), ("gap", "gap_b"), ("stagger", "stagger_b")):
            if a in lay and b in lay:
                raise CaseError(src, f"layout.{b}", f"give layout.{a} (m) or layout.{b} (semichords), not both")
        n = self.n
        if kind == "single" and n != 1:
            raise CaseError(src, "layout.n", f"must be 1 for kind = 'single', got {n}")
        if kind == "positions":
            if "positions" not in lay:
                raise CaseError(src, "layout.positions", "is required for kind = 'positions'")
            if "n" in lay and lay["n"] != len(lay["positions"]):
                raise CaseError(src, "layout.n", f"is {lay['n']} but layout.positions has {len(lay['positions'])} entries")
        need = {"vertical": "spacing", "staggered": "spacing", "tandem": "gap"}.get(kind)
        if need and need not in lay and f"{need}_b" not in lay:
            raise CaseError(src, f"layout.{need}", f"is required for kind = {kind!r}: give layout.{need} (m) or layout.{need}_b (semichords)")
        hs = d["harvesters"]
        if hs and len(hs) != n:
            raise CaseError(src, "harvesters", f"has {len(hs)} tables but the layout has n = {n} harvesters")
        for key in _INITIAL_STATE:
            v = d["initial"][key]
            if isinstance(v, list) and len(v) != n:
                raise CaseError(src, f"initial.{key}", f"has {len(v)} values but the layout has n = {n} harvesters")
        steps = d["numerics"]["steps"]
        if not d["output"]["path"].endswith(".nc"):
            raise CaseError(src, "output.path", f"must name a NetCDF file ending in .nc, got {d['output']['path']!r}")
        for i, s in enumerate(d["output"]["snapshots"]):
            if s > steps:
                raise CaseError(src, "output.snapshots", f"item {i} = {s} must be in [0, {steps}] (numerics.steps)")
        # Build what the run needs, so that every remaining fault (harvester parameters, plates that
        # overlap or sit too close) is reported now, naming the key.
        self.harvesters()
        self.layout()
        if self.for_simulation:
            self._check_runnable()

    def _check_runnable(self) -> None:
        """The simulator's own checks, which depend on more than one key (δ at most the chord, the
        initial plunge within limits.max_plunge, ...): a case that loads must not fail when it runs."""
        try:
            from .simulate import check_arguments
        except ImportError:  # no simulator in this build
            return
        layout, speed, steps = self.simulate_args()
        try:
            check_arguments(layout, speed, steps, **self.simulate_kwargs())
        except ValueError as e:
            msg = str(e)
            name = re.match(r"[A-Za-z_][A-Za-z_0-9]*", msg)
            key = _SIMULATE_KEYS.get(name.group(0) if name else "")
            # the initial state's checks, in the case's terms
            if re.match(r"q0\[\d+\]: plunge", msg):
                key, msg = "initial.h", f"{msg} (limits.max_plunge)"
            elif re.match(r"q0\[\d+\]: pitch", msg):
                key, msg = "initial.theta", f"{msg} (limits.max_pitch)"
            elif msg.startswith("q0 puts harvesters"):
                key, msg = "limits.min_gap", f"{msg}: the initial state (initial.h, initial.theta) or limits.min_gap"
            raise CaseError(self.source, key, f"the simulator refuses it: {msg}") from None

    # accessors -------------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.data["name"]

    @property
    def n(self) -> int:
        """Number of harvesters."""
        return _harvester_count(self.data["layout"])

    @property
    def speed(self) -> float:
        """Free-stream speed U∞ (m/s)."""
        return self.data["flow"]["speed"]

    @property
    def steps(self) -> int:
        return self.data["numerics"]["steps"]

    @property
    def panels(self) -> int:
        return self.data["numerics"]["panels"]

    def harvesters(self) -> tuple[Harvester, ...]:
        """One Harvester per position: Harvester.erturk2010() with [harvester] then [[harvesters]] applied."""
        base = _harvester(self.source, "harvester", self.data["harvester"], Harvester.erturk2010())
        hs = self.data["harvesters"]
        if not hs:
            return (base,) * self.n
        return tuple(_harvester(self.source, f"harvesters.{i}", t, base) for i, t in enumerate(hs))

    def layout(self) -> Layout:
        """The aeroharvest.Layout; overlapping or too-close plates raise CaseError naming the pair."""
        lay, hs = self.data["layout"], self.harvesters()
        b = hs[0].b
        kind = lay["kind"]

        def length(name: str, default: float | None = None) -> float | None:
            if name in lay:
                return lay[name]
            if f"{name}_b" in lay:
                return lay[f"{name}_b"] * b
            return default

        try:
            if kind == "vertical":
                return vertical(list(hs), spacing=length("spacing"))
            if kind == "tandem":
                return tandem(list(hs), gap=length("gap"))
            if kind == "staggered":
                return staggered(list(hs), spacing=length("spacing"), stagger=length("stagger", 0.0))
            if kind == "single":
                return single(hs[0])
            return Layout(list(hs), np.array(lay["positions"], dtype=float))
        except ValueError as e:
            key = {"vertical": "spacing", "staggered": "spacing", "tandem": "gap"}.get(kind, "positions")
            if kind == "staggered" and "positions must lie within" in str(e) \
                    and abs(length("stagger", 0.0)) > abs(length("spacing")):
                key = "stagger"  # the row runs too far downstream, not too far up
            if key != "positions" and key not in lay and f"{key}_b" in lay:
                key = f"{key}_b"
            raise CaseError(self.source, f"layout.{key}", str(e)) from None

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, qdot0): arrays (K, 3) of (h, θ, V) and (K, 2) of (ḣ, θ̇), in m, rad, V, m/s, rad/s."""
        ini, n = self.data["initial"], self.n
        cols = {k: np.broadcast_to(np.asarray(ini[k], dtype=float), (n,)).copy() for k in _INITIAL_STATE}
        if ini.get("antiphase", False):
            sign = np.where(np.arange(n) % 2 == 1, -1.0, 1.0)
            cols = {k: v * sign for k, v in cols.items()}
        q0 = np.column_stack([cols["h"], cols["theta"], cols["V"]])
        qdot0 = np.column_stack([cols["hdot"], cols["thetadot"]])
        return q0, qdot0

    def simulate_args(self) -> tuple[Layout, float, int]:
        """The positional arguments of aeroharvest.simulate: (layout, speed (m/s), steps)."""
        return self.layout(), self.speed, self.steps

    def simulate_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of aeroharvest.simulate, so that
        ``simulate(*case.simulate_args(), **case.simulate_kwargs())`` runs the case.

        "auto" values become None (Δt = Δx/U∞, δ = Δx, the default bounds). Keys that this build's
        ``simulate`` does not take (``wake_solver``, ``wake_tol`` before the fast wake) are left out
        while they hold their defaults; a non-default value it cannot honour is a CaseError.
        """
        num, lim, (q0, qdot0) = self.data["numerics"], self.data["limits"], self.initial_state()

        def auto(v: Any) -> Any:
            return None if v in ("auto", "none") else v

        kw = {
            "panels": num["panels"],
            "dt": auto(num["dt"]),
            "delta": auto(num["delta"]),
            "delta_plate": num["delta_plate"],
            "rho": self.data["flow"]["rho"],
            "q0": q0,
            "qdot0": qdot0,
            "tol": num["tol"],
            "max_iterations": num["max_iterations"],
            "snapshots": list(self.data["output"]["snapshots"]),
            "max_plunge": auto(lim["max_plunge"]),
            "max_pitch": lim["max_pitch"],
            "min_gap": auto(lim["min_gap"]),
            "circuit": num["circuit"],
            "wake_solver": num["wake_solver"],
            "wake_tol": num["wake_tol"],
            "wake_chords": auto(num["wake_chords"]),
        }
        accepted = _simulate_parameters()
        if accepted is None:  # no simulator in this build: hand over everything
            return kw
        for key in [k for k in kw if k not in accepted]:
            section = "limits" if key in lim else ("flow" if key == "rho" else "numerics")
            default = SCHEMA[section][key].default if key in SCHEMA.get(section, {}) else None
            if self.data[section].get(key) != default:
                raise CaseError(
                    self.source, f"{section}.{key}", "is not supported by this build's aeroharvest.simulate; leave it out"
                )
            del kw[key]
        return kw

    def output_path(self) -> Path:
        """output.path, relative to the case file's directory when the case came from a file."""
        p = Path(self.data["output"]["path"])
        if not p.is_absolute() and os.path.isfile(self.source):
            p = Path(self.source).parent / p
        return p

    # conversions -----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The normalised case (defaults filled in); ``Case.from_dict(c.to_dict()) == c``."""
        return copy.deepcopy(self.data)

    def to_json(self) -> str:
        """Canonical JSON of :meth:`to_dict` (sorted keys), e.g. for hashing."""
        return json.dumps(self.data, sort_keys=True, separators=(",", ":"), allow_nan=False)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Case) and self.data == other.data

    def __hash__(self) -> int:
        return hash(self.to_json())

    def with_steps(self, steps: int, source: str | None = None) -> Case:
        """The case run for ``steps`` steps instead (e.g. ``aeroharvest run --steps``): wake snapshots
        past the new end are dropped, and the last step is snapshotted instead if any were. ``source``
        names where ``steps`` came from in an error (default: the case's source)."""
        checked = self.with_overrides({"numerics.steps": steps, "output.snapshots": []}, source=source)
        steps = checked.data["numerics"]["steps"]  # a CaseError naming the key if not an integer in range
        snaps = self.data["output"]["snapshots"]
        keep = [s for s in snaps if s <= steps]
        if len(keep) < len(snaps) and steps not in keep:
            keep.append(steps)
        return self.with_overrides({"numerics.steps": steps, "output.snapshots": keep}, source=source)

    def with_overrides(self, overrides: Mapping[str, Any], source: str | None = None) -> Case:
        """A new case with dotted keys replaced, validated again.

        Keys are ``section.key`` (``flow.speed``, ``layout.spacing_b``, ``harvester.R``), ``name``, or
        ``harvesters.I.key`` for harvester I. Setting one of a metres/semichords pair (``spacing`` and
        ``spacing_b``) removes the other; a value of None removes the key.

        ``harvester.key`` sets that parameter of *every* harvester: it also removes the key from the
        per-harvester ``[[harvesters]]`` tables, which would otherwise win over it (a sweep over
        ``harvester.R`` of a case with per-harvester R had run every point with the case's own R).
        ``harvesters.I.key`` is applied after it, so it sets harvester I whatever the order of the keys;
        ``harvester.key = None`` returns every harvester to Harvester.erturk2010()'s value.
        """
        d = self.to_dict()
        # [harvester] keys first: a per-harvester key given with them is the more specific one.
        ordered = sorted(overrides.items(), key=lambda kv: str(kv[0]).split(".")[0] == "harvesters")
        for dotted, value in ordered:
            parts = str(dotted).split(".")
            if parts == ["name"]:
                d["name"] = value
                continue
            if len(parts) == 3 and parts[0] == "harvesters":
                try:
                    i = int(parts[1])
                except ValueError:
                    raise CaseError(source or self.source, dotted, "harvester index must be an integer") from None
                # The layout as overridden so far ([layout] keys come first): `--set layout.n=3
                # --set harvesters.2.R=…` names the third of three harvesters, not of the case's two.
                hs = d["harvesters"] or [{} for _ in range(_harvester_count(d["layout"]))]
                if not 0 <= i < len(hs):
                    raise CaseError(source or self.source, dotted, f"harvester index must be in [0, {len(hs) - 1}]")
                hs[i][parts[2]] = value
                d["harvesters"] = hs
                continue
            if len(parts) != 2 or parts[0] not in SCHEMA:
                raise CaseError(
                    source or self.source, dotted, f"unknown key; use section.key with a section in {', '.join(SCHEMA)}"
                )
            section, key = parts
            if section == "harvester":  # every harvester: the per-harvester tables give this key up
                for table in d["harvesters"]:
                    table.pop(key, None)
                if d["harvesters"] and not any(d["harvesters"]):
                    d["harvesters"] = []  # no per-harvester parameters left: the case without the tables
            if value is None:  # None removes a key (e.g. layout.spacing when switching to tandem)
                d[section].pop(key, None)
                continue
            d[section][key] = value
            if section == "layout" and key in ALTERNATIVES:
                d[section].pop(ALTERNATIVES[key], None)
        return Case.from_dict(d, source=source or self.source, for_simulation=self.for_simulation)


def _harvester_count(layout: Mapping[str, Any]) -> int:
    """Number of harvesters of a [layout] table."""
    if layout["kind"] == "positions" and "positions" in layout:
        return len(layout["positions"])
    return layout.get("n", 2)


def _simulate_parameters() -> set[str] | None:
    """Names of aeroharvest.simulate's parameters, or None when there is no simulator."""
    import inspect

    try:
        from .simulate import simulate
    except ImportError:
        return None
    return set(inspect.signature(simulate).parameters)


def load_case(path: str | os.PathLike, for_simulation: bool = True) -> Case:
    """Read and validate a TOML case file; every fault is a CaseError naming the file (and key or line).
    ``for_simulation``: see :attr:`Case.for_simulation`."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as e:
        raise CaseError(str(path), None, f"cannot read the case file: {e.strerror or e}") from None
    try:
        d = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise CaseError(str(path), None, f"not UTF-8 text: {e}") from None
    except tomllib.TOMLDecodeError as e:
        # tomllib's message ends with "(at line L, column C)".
        raise CaseError(str(path), None, f"invalid TOML: {e}") from None
    return Case.from_dict(d, source=str(path), for_simulation=for_simulation)
