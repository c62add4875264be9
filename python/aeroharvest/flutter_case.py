"""A minimal TOML case reader for ``aeroharvest flutter CASE.toml``.

It reads only what flutter needs; the full case loader (``aeroharvest.case``) is used instead when present.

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

_FLUTTER_KEYS = {"panels", "method", "speed_range", "wake_chords", "dt", "rho", "grid", "xtol"}


def _length(table: dict, name: str, b: float, default: float | None = None) -> float:
    if name in table:
        return float(table[name])
    if f"{name}_b" in table:
        return float(table[f"{name}_b"]) * b
    if default is None:
        raise ValueError(f"[layout] needs '{name}' (m) or '{name}_b' (in semichords)")
    return default


def load_flutter_case(path: str | Path) -> tuple[Layout, dict]:
    """(layout, flutter_speed keyword arguments) from a TOML case file."""
    try:
        from .case import load_case  # the full loader, when it exists
    except ImportError:
        load_case = None
    text = Path(path).read_text()
    data = tomllib.loads(text)
    opts = {k: v for k, v in data.get("flutter", {}).items() if k in _FLUTTER_KEYS}
    unknown = set(data.get("flutter", {})) - _FLUTTER_KEYS
    if unknown:
        raise ValueError(f"[flutter] has unknown keys {sorted(unknown)}; allowed: {sorted(_FLUTTER_KEYS)}")
    if "speed_range" in opts:
        opts["speed_range"] = tuple(opts["speed_range"])
    if load_case is not None and "layout" not in data:
        case = load_case(path)
        return case.layout(), opts
    h = Harvester.erturk2010().replace(**data.get("harvester", {}))
    lay = data.get("layout", {})
    kind = lay.get("kind", "single")
    n = int(lay.get("n", 1))
    if kind == "single":
        return single(h), opts
    if kind == "vertical":
        return vertical(h, n, _length(lay, "spacing", h.b)), opts
    if kind == "tandem":
        return tandem(h, n, _length(lay, "gap", h.b)), opts
    if kind == "staggered":
        return staggered(h, n, _length(lay, "spacing", h.b), _length(lay, "stagger", h.b, 0.0)), opts
    raise ValueError(f"[layout] kind must be 'single', 'vertical', 'tandem' or 'staggered', got {kind!r}")
