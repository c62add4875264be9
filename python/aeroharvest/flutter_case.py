"""Case files for ``aeroharvest flutter CASE.toml``: the case loader's tables plus a [flutter] table of
``flutter_speed`` options, and that table's checks (:data:`FLUTTER_OPTIONS`), which a sweep's
[sweep.flutter] shares.

    [layout]
    kind = "vertical"    # "single" | "vertical" | "tandem" | "staggered"
    n = 2
    spacing_b = 1.0      # d/b (or spacing = metres); tandem: gap_b / gap; staggered: stagger_b / stagger
    [flutter]            # optional keyword arguments of flutter_speed
    panels = 30
    method = "linear"
    speed_range = [2.0, 20.0]
"""

from __future__ import annotations

import math
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .case import Case, CaseError, Spec
from .checks import DT_RANGE, RHO_MAX, SPEED_RANGE
from .layout import Layout

_ALL_METHODS = ("linear", "time", "theodorsen")
#: [flutter] and [sweep.flutter]: the keyword arguments of aeroharvest.flutter_speed a file may set -> (their
#: check: a case Spec, or the name of a special check; the methods that use them). A key outside its
#: methods is an error, not silently ignored (flutter_speed itself passes method="time"'s options on
#: to the simulator and ignores the linear method's grid, xtol, ... under the other methods).
FLUTTER_OPTIONS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "method": (Spec("choice", choices=_ALL_METHODS), _ALL_METHODS),
    "speed_range": ("speed_range", _ALL_METHODS),
    "rho": (Spec("float", lo=0.0, hi=RHO_MAX, lo_open=True, units="kg/m^3"), _ALL_METHODS),
    "panels": (Spec("int", lo=2, hi=1000), ("linear", "time")),
    "dt": (Spec("float", lo=DT_RANGE[0], hi=DT_RANGE[1], units="s"), ("linear", "time")),
    "wake_chords": (Spec("float", lo=0.0, lo_open=True, units="chords"), ("linear",)),
    "grid": (Spec("int", lo=2, hi=10_000), ("linear",)),
    "xtol": (Spec("float", lo=0.0, lo_open=True, units="m/s"), ("linear",)),
    "convergence_check": (Spec("bool"), ("linear",)),
    "mode_phase": (Spec("choice", choices=("in-phase", "anti-phase")), ("linear",)),
    "guess": (Spec("float", lo=0.0, lo_open=True, units="m/s"), ("time",)),
    "bracket": (Spec("float", lo=0.0, hi=0.5, lo_open=True, hi_open=True, units="relative half-width"), ("time",)),
    "duration": (Spec("float", lo=0.0, hi=1e4, lo_open=True, units="s"), ("time",)),
    "skip": (Spec("float", lo=0.0, hi=1e4, units="s"), ("time",)),
    "max_runs": (Spec("int", lo=2, hi=1000), ("time",)),
    "rtol": (Spec("float", lo=0.0, hi=0.5, lo_open=True), ("time",)),
    "q0": ("q0", ("time",)),
    # the simulator's options that the time method passes on to its runs (flutter_time.TIME_SIM_OPTIONS
    # but qdot0, the start being q0's), with the ranges simulate takes; a case's numerics and limits
    # give them too (flutter_case.case_flutter_options)
    "delta": (Spec("float", lo=0.0, units="m"), ("time",)),
    "delta_plate": (Spec("float", lo=0.0, units="m"), ("time",)),
    "tol": (Spec("float", lo=0.0, hi=1e-3, lo_open=True), ("time",)),
    "max_iterations": (Spec("int", lo=1, hi=1000), ("time",)),
    "max_plunge": (Spec("float", lo=0.0, lo_open=True, units="m"), ("time",)),
    "max_pitch": (Spec("float", lo=0.0, hi=math.pi / 2, lo_open=True, units="rad"), ("time",)),
    "min_gap": (Spec("float", lo=0.0, lo_open=True, units="m"), ("time",)),
    "circuit": (Spec("choice", choices=("auto", "exact", "hamming")), ("time",)),
    "wake_solver": (Spec("choice", choices=("auto", "direct", "fmm")), ("time",)),
    "wake_tol": (Spec("float", lo=1e-13, hi=1e-6), ("time",)),
}
#: Options that flutter_speed takes as None for its default (a Python sweep may pass None).
FLUTTER_NONE_OK = {"dt", "mode_phase", "guess", "q0", "bracket", "max_runs", "delta", "max_plunge", "min_gap"}

def _flutter_default(name: str, method: str) -> Any:
    """The default of a flutter_speed (or, for method="time", time_flutter) keyword argument."""
    import inspect

    try:
        if method == "time" and name in ("duration", "skip", "guess"):
            from .flutter_time import time_flutter as f
        else:
            from .flutter import flutter_speed as f
        return inspect.signature(f).parameters[name].default
    except (ImportError, KeyError):  # pragma: no cover - a build without flutter
        return {"speed_range": (2.0, 20.0), "grid": 25, "duration": 6.0, "skip": 1.0}.get(name)


def check_flutter_options(table: Any, source: str, prefix: str = "sweep.flutter") -> dict[str, Any]:
    """[sweep.flutter] (or a flutter case's [flutter], ``prefix="flutter"``), checked: see
    :data:`FLUTTER_OPTIONS`. The values are kept as given; a sweep then writes some of them in one
    spelling (``sweep._normal_options``: they are part of each point's hash)."""
    from .case import _check_value, _plain

    if not isinstance(table, Mapping):
        raise CaseError(source, prefix, f"must be a table of flutter_speed options, got {table!r}")
    table = {str(k): _plain(v) for k, v in table.items()}
    method = table.get("method", "linear")
    _check_value(source, f"{prefix}.method", FLUTTER_OPTIONS["method"][0], method)
    for key, value in table.items():
        where = f"{prefix}.{key}"
        if key not in FLUTTER_OPTIONS:
            mine = [k for k, (_, methods) in FLUTTER_OPTIONS.items() if method in methods]
            raise CaseError(source, where, f"unknown option of flutter_speed; allowed with method = {method!r}: "
                                           f"{', '.join(mine)}")
        check, methods = FLUTTER_OPTIONS[key]
        if method not in methods:
            raise CaseError(source, where, f"applies to method = {' or '.join(map(repr, methods))} only, not to "
                                           f"method = {method!r} (it would be ignored or refused at every point)")
        if value is None and key in FLUTTER_NONE_OK:
            continue
        if check == "speed_range":
            if (not isinstance(value, (list, tuple)) or len(value) != 2
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
                    or not (SPEED_RANGE[0] <= value[0] < value[1] <= SPEED_RANGE[1])):
                raise CaseError(source, where, f"must be [lo, hi], two speeds with {SPEED_RANGE[0]:g} <= lo < hi <= "
                                               f"{SPEED_RANGE[1]:g} (m/s), got {value!r}")
        elif check == "q0":
            if (not isinstance(value, (list, tuple)) or not value
                    or not all(isinstance(r, (list, tuple)) and len(r) == 3
                               and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                       for v in r) for r in value)):
                raise CaseError(source, where, "must be a list of one [h (m), theta (rad), V (V)] row of finite numbers "
                                               f"per harvester, got {value!r}")
        else:
            if check.kind == "int" and not (isinstance(value, int) and not isinstance(value, bool)):
                raise CaseError(source, where, f"must be {check.describe()}, got {value!r}")
            _check_value(source, where, check, value)
    # checks that involve two options (or an option and a default)
    lo, hi = table.get("speed_range") or _flutter_default("speed_range", method)
    guess = table.get("guess")
    if guess is not None and not lo <= guess <= hi:
        raise CaseError(source, f"{prefix}.guess", f"must be within speed_range [{lo:g}, {hi:g}] m/s, got {guess!r}")
    if method == "time":
        skip = table.get("skip", _flutter_default("skip", method))
        duration = table.get("duration", _flutter_default("duration", method))
        if duration <= skip:
            raise CaseError(source, f"{prefix}.duration",
                            f"must be longer than skip = {skip:g} s (the start transient left out), got {duration!r}")
    if method == "linear" and "xtol" in table:
        grid = table.get("grid", _flutter_default("grid", method))
        spacing = (hi - lo) / (grid - 1)
        if table["xtol"] > spacing:
            raise CaseError(source, f"{prefix}.xtol",
                            f"must be at most the grid spacing (hi - lo)/(grid - 1) = {spacing:g} m/s, got {table['xtol']!r}")
    return table


def load_flutter_case(path: str | Path, method: str | None = None,
                      overrides: Mapping[str, Any] | None = None) -> tuple[Layout, dict]:
    """(layout, flutter_speed keyword arguments) from a TOML case file; ``method`` (e.g. the command
    line's) replaces its [flutter] method before the options are checked against it. ``overrides``
    (the command line's ``--set``): dotted keys of the case (``harvester.R``, ``layout.spacing_b``)
    and of its [flutter] table (``flutter.panels``), None removing one, checked as the file is.

    An optional [flutter] table holds flutter_speed options. The rest of the file is read by the full
    case loader (:mod:`aeroharvest.case`: layout, harvesters, numerics.panels, flow.rho), or, without
    it, by the minimal reader of this module.
    """
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"cannot read the case file {path}: {getattr(e, 'strerror', None) or e}") from None
    fl_table = data.pop("flutter", {})
    case_overrides = {}
    for key, value in (overrides or {}).items():
        if key.startswith("flutter."):
            if not isinstance(fl_table, dict):
                break  # the table's own error below
            fl_table = dict(fl_table)
            if value is None:
                fl_table.pop(key[len("flutter."):], None)
            else:
                fl_table[key[len("flutter."):]] = value
        else:
            case_overrides[key] = value
    if method is not None and isinstance(fl_table, dict):
        # the file's options of its own method that the given one does not take: said, then left out
        other = sorted(k for k in fl_table if k in FLUTTER_OPTIONS and method not in FLUTTER_OPTIONS[k][1])
        if other:
            warnings.warn(f"{path}: [flutter] {', '.join(other)} do not apply to method = {method!r}; left out",
                          stacklevel=2)
        fl_table = {**{k: v for k, v in fl_table.items() if k not in other}, "method": method}
    # The same checks as a sweep's [sweep.flutter]: names, types, ranges, the method each applies to.
    opts = dict(check_flutter_options(fl_table, str(path), prefix="flutter"))
    if "speed_range" in opts:
        opts["speed_range"] = (float(opts["speed_range"][0]), float(opts["speed_range"][1]))
    method = opts.get("method", "linear")
    case = Case.from_dict(data, source=str(path), for_simulation=False)
    if case_overrides:
        case = case.with_overrides(case_overrides, source="--set")
        unread = [k for k, v in case_overrides.items() if v is not None and not reads_case_key(k, method)]
        if unread:  # checked, but no part of the answer: said, as a sweep refuses such a key
            warnings.warn(f"--set {', '.join(unread)}: the {method} flutter search does not read "
                          f"{'it' if len(unread) == 1 else 'them'} (flow.speed is its answer; it reads "
                          f"{CASE_KEYS_READ[method]}): the answer is the same without", stacklevel=2)
        # a case key the [flutter] table sets too (checked above, so a table): the table's value is taken
        shadowed = {k: k.split(".")[-1] for k, v in case_overrides.items() if v is not None and k not in unread
                    and k.split(".")[0] in ("numerics", "flow", "limits") and k.split(".")[-1] in fl_table}
        if shadowed:
            said = ", ".join(f"{k} (the table's {opt} = {fl_table[opt]!r})" for k, opt in shadowed.items())
            warnings.warn(f"--set {said}: the [flutter] table's value is the one the search takes; set "
                          f"flutter.{next(iter(shadowed.values()))} to change it", stacklevel=2)
    for key, value in case_flutter_options(case, source=str(path), method=method).items():
        opts.setdefault(key, value)
    return case.layout(), opts


def case_flutter_options(case, source: str = "<case>", method: str = "linear") -> dict:
    """The flutter_speed options a case's tables fix: panels, flow.rho and numerics.dt (unless
    "auto"), and for ``method="time"``, whose runs are the simulator's, the simulator's own numerics
    and limits that the case sets (numerics.delta, delta_plate, tol, max_iterations, circuit,
    wake_solver, wake_tol; limits.*: the time method's ``TIME_SIM_OPTIONS``). A plate core is refused
    for the other methods: they model none, and taking the case without it would answer another
    question."""
    num = case.data["numerics"]
    if num.get("delta_plate", 0.0) and method != "time":
        raise ValueError(f"{source}: numerics.delta_plate = {num['delta_plate']} m: the {method} flutter method "
                         "models no plate core; remove it (the default is 0), or use method = \"time\", whose "
                         "simulated runs take it")
    if method == "theodorsen":  # no lattice: numerics.panels and dt are not read (CASE_KEYS_READ)
        return {"rho": case.data["flow"]["rho"]}
    opts = {"panels": case.panels, "rho": case.data["flow"]["rho"]}
    if num.get("dt", "auto") != "auto":
        opts["dt"] = float(num["dt"])
    if method == "time":
        from .case import SCHEMA
        from .flutter_time import TIME_SIM_OPTIONS

        sim = case.simulate_kwargs()
        # what the case sets away from the defaults (the initial state is the time method's own q0)
        for k in TIME_SIM_OPTIONS:
            section = "limits" if k in SCHEMA["limits"] else "numerics"
            if k != "qdot0" and k in SCHEMA[section] and case.data[section].get(k) != SCHEMA[section][k].default:
                opts[k] = sim[k]
    return opts


#: What each flutter method reads of a case, in words (for a message refusing a swept key it ignores).
CASE_KEYS_READ = {
    "linear": "the layout, the harvesters, flow.rho, numerics.panels and numerics.dt",
    "theodorsen": "the harvester and flow.rho",
    "time": "the layout, the harvesters, flow.rho, numerics.panels, numerics.dt, and the simulator's numerics "
            "and limits that case_flutter_options passes on",
}


def reads_case_key(key: str, method: str = "linear") -> bool:
    """Whether the ``method`` flutter search depends on the dotted case key ``key``: the layout and the
    harvesters, and what :func:`case_flutter_options` takes (flow.speed is its answer, not an input;
    steps, the initial state and the output are the simulator's; theodorsen reads one harvester)."""
    from .case import SCHEMA
    from .flutter_time import TIME_SIM_OPTIONS

    section = key.split(".")[0]
    if section in ("harvester", "harvesters") or key == "flow.rho":
        return True
    if method == "theodorsen":
        return False
    if section == "layout" or key in ("numerics.panels", "numerics.dt"):
        return True
    sim = {f"{'limits' if k in SCHEMA['limits'] else 'numerics'}.{k}" for k in TIME_SIM_OPTIONS}
    return method == "time" and key in sim
