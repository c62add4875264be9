"""Case files for ``aeroharvest flutter CASE.toml``: the full case loader plus a [flutter] table.

Without ``aeroharvest.case`` a minimal reader takes the [harvester] and [layout] tables below.

    [harvester]          # optional overrides of Harvester.erturk2010() (SI units)
    R = 1e5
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

import tomllib
from pathlib import Path

from .harvester import Harvester
from .layout import Layout, single, staggered, tandem, vertical


def _length(table: dict, name: str, b: float, default: float | None = None) -> float:
    if name in table:
        return float(table[name])
    if f"{name}_b" in table:
        return float(table[f"{name}_b"]) * b
    if default is None:
        raise ValueError(f"[layout] needs '{name}' (m) or '{name}_b' (in semichords)")
    return default


def load_flutter_case(path: str | Path, method: str | None = None) -> tuple[Layout, dict]:
    """(layout, flutter_speed keyword arguments) from a TOML case file; ``method`` (e.g. the command
    line's) replaces its [flutter] method before the options are checked against it.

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
    if method is not None and isinstance(fl_table, dict):
        from .sweep import _FLUTTER_OPTIONS

        # the file's options of its own method that the given one does not take: said, then left out
        other = sorted(k for k in fl_table if k in _FLUTTER_OPTIONS and method not in _FLUTTER_OPTIONS[k][1])
        if other:
            import warnings

            warnings.warn(f"{path}: [flutter] {', '.join(other)} do not apply to method = {method!r}; left out",
                          stacklevel=2)
        fl_table = {**{k: v for k, v in fl_table.items() if k not in other}, "method": method}
    # The same checks as a sweep's [sweep.flutter]: names, types, ranges, the method each applies to.
    from .sweep import _check_flutter_options

    opts = dict(_check_flutter_options(fl_table, str(path), prefix="flutter"))
    if "speed_range" in opts:
        opts["speed_range"] = (float(opts["speed_range"][0]), float(opts["speed_range"][1]))
    method = opts.get("method", "linear")
    try:
        from .case import Case
    except ImportError:
        Case = None
    if Case is not None:
        case = Case.from_dict(data, source=str(path), for_simulation=False)
        for key, value in case_flutter_options(case, source=str(path), method=method).items():
            opts.setdefault(key, value)
        return case.layout(), opts
    return _minimal_layout(data), opts


def case_flutter_options(case, source: str = "<case>", method: str = "linear") -> dict:
    """The flutter_speed options a case's tables fix: panels, flow.rho and numerics.dt (unless
    "auto"), and for ``method="time"``, whose runs are the simulator's, the simulator's own numerics
    and limits that the case sets (numerics.delta, delta_plate, tol, max_iterations, circuit,
    wake_solver, wake_tol; limits.*: the time method's ``TIME_SIM_OPTIONS``). A plate core is refused
    for the other methods: they model none, and taking the case without it would answer another
    question."""
    num = case.data["numerics"]
    opts = {"panels": case.panels, "rho": case.data["flow"]["rho"]}
    if num.get("delta_plate", 0.0) and method != "time":
        raise ValueError(f"{source}: numerics.delta_plate = {num['delta_plate']} m: the {method} flutter method "
                         "models no plate core; remove it (the default is 0), or use method = \"time\", whose "
                         "simulated runs take it")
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


def _minimal_layout(data: dict) -> Layout:
    h = Harvester.erturk2010().replace(**data.get("harvester", {}))
    lay = data.get("layout", {})
    kind = lay.get("kind", "single")
    n = int(lay.get("n", 1))
    if kind == "single":
        return single(h)
    if kind == "vertical":
        return vertical(h, n, _length(lay, "spacing", h.b))
    if kind == "tandem":
        return tandem(h, n, _length(lay, "gap", h.b))
    if kind == "staggered":
        return staggered(h, n, _length(lay, "spacing", h.b), _length(lay, "stagger", h.b, 0.0))
    raise ValueError(f"[layout] kind must be 'single', 'vertical', 'tandem' or 'staggered', got {kind!r}")
