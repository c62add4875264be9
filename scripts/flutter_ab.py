"""The linear flutter search of another revision against this checkout's, alternated in one process
(BENCHMARKS.md, "Flutter"). Run from the repo root with the package installed:

    python scripts/flutter_ab.py REV [--repeats 3]

REV's ``python/aeroharvest/flutter.py`` is written beside this one as ``aeroharvest._flutter_ab``
(removed at exit), so both searches share every other module; with ``--linear`` REV's
``flutter_linear.py`` too (as ``aeroharvest._flutter_linear_ab``, which the old flutter.py then
imports), else the old search must work with this checkout's ``flutter_linear``. Prints, per case,
the median wall time of each and both speeds (the full repr).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import time
import warnings
from pathlib import Path

import aeroharvest as ah


def cases():
    h = ah.Harvester.erturk2010()
    h2 = h.replace(a=-0.3)
    return {
        "2 harvesters, d/b = 1, N = 30, defaults (the default point)": (ah.vertical(h, 2, h.b), {}),
        "1 harvester, N = 30, defaults": (ah.single(h), {}),
        "2 harvesters, d/b = 8, a = -0.3, N = 10 (divergence)": (ah.vertical(h2, 2, 8 * h2.b), {"panels": 10}),
        "3 harvesters, d/b = 2, a = -0.3, N = 10 (divergence)": (ah.vertical(h2, 3, 2 * h2.b), {"panels": 10}),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="git revision whose flutter.py is the baseline")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--linear", action="store_true", help="take REV's flutter_linear.py as well")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    here = Path(ah.__file__).parent

    def show(name: str) -> str:
        return subprocess.run(["git", "show", f"{args.rev}:python/aeroharvest/{name}"], check=True,
                              capture_output=True, text=True).stdout

    old_path = here / "_flutter_ab.py"
    lin_path = here / "_flutter_linear_ab.py"
    text = show("flutter.py")
    if args.linear:
        lin_path.write_text(show("flutter_linear.py"))
        for a, b in (("from . import flutter_linear as fl", "from . import _flutter_linear_ab as fl"),
                     ("from .flutter_linear import", "from ._flutter_linear_ab import")):
            if a not in text:
                raise SystemExit(f"{args.rev}'s flutter.py has no {a!r}: --linear cannot swap its flutter_linear")
            text = text.replace(a, b)
    old_path.write_text(text)
    try:
        old = importlib.import_module("aeroharvest._flutter_ab")
        new = importlib.import_module("aeroharvest.flutter")
        for name, (layout, kw) in cases().items():
            times = {"old": [], "new": []}
            speeds = {}
            for r in range(args.repeats):
                order = (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old))
                for label, mod in order:
                    t0 = time.perf_counter()
                    speeds[label] = mod.flutter_speed(layout, **kw).speed
                    times[label].append(time.perf_counter() - t0)
            print(f"{name}: {args.rev} {statistics.median(times['old']):.2f} s ({speeds['old']!r}), "
                  f"this checkout {statistics.median(times['new']):.2f} s ({speeds['new']!r})", flush=True)
    finally:
        old_path.unlink(missing_ok=True)
        lin_path.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
