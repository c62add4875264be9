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

_FLUTTER_KEYS = {"panels", "method", "speed_range", "wake_chords", "dt", "rho", "grid", "xtol", "mode_phase",
                 "convergence_check", "guess", "duration", "skip", "bracket", "max_runs"}


def _length(table: dict, name: str, b: float, default: float | None = None) -> float:
    if name in table:
        return float(table[name])
    if f"{name}_b" in table:
        return float(table[f"{name}_b"]) * b
    if default is None:
        raise ValueError(f"[layout] needs '{name}' (m) or '{name}_b' (in semichords)")
    return default


def load_flutter_case(path: str | Path) -> tuple[Layout, dict]:
    """(layout, flutter_speed keyword arguments) from a TOML case file.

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
    unknown = set(fl_table) - _FLUTTER_KEYS
    if unknown:
        raise ValueError(f"{path}: [flutter] has unknown keys {sorted(unknown)}; allowed: {sorted(_FLUTTER_KEYS)}")
    opts = dict(fl_table)
    if "speed_range" in opts:
        sr = opts["speed_range"]
        if not (isinstance(sr, list) and len(sr) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                             for v in sr)):
            raise ValueError(f"{path}: [flutter] speed_range must be a list of two speeds [lo, hi] in m/s, got {sr!r}")
        if not 0.0 < sr[0] < sr[1] < float("inf"):
            raise ValueError(f"{path}: [flutter] speed_range must be [lo, hi] with 0 < lo < hi (m/s), got {sr!r}")
        opts["speed_range"] = (float(sr[0]), float(sr[1]))
    try:
        from .case import Case
    except ImportError:
        Case = None
    if Case is not None:
        case = Case.from_dict(data, source=str(path), for_simulation=False)
        for key, value in case_flutter_options(case, source=str(path)).items():
            opts.setdefault(key, value)
        return case.layout(), opts
    return _minimal_layout(data), opts


def case_flutter_options(case, source: str = "<case>") -> dict:
    """The flutter_speed options a case's tables fix: panels, flow.rho and numerics.dt (unless
    "auto"). A plate core (numerics.delta_plate > 0) is refused: the flutter methods have none, and
    taking the case without it would answer another question."""
    num = case.data["numerics"]
    if num.get("delta_plate", 0.0):
        raise ValueError(f"{source}: numerics.delta_plate = {num['delta_plate']} m: flutter_speed models no plate "
                         "core; remove it (the default is 0) to compute the flutter speed")
    opts = {"panels": case.panels, "rho": case.data["flow"]["rho"]}
    if num.get("dt", "auto") != "auto":
        opts["dt"] = float(num["dt"])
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
