"""Case and layout construction times (BENCHMARKS.md, "Case and layout construction").

    python scripts/bench_case.py [--repeats 7]

Times, as medians: the closest pair of 256 vertical plates (32,640 pairs) all at once against the
pairwise loop the checks used before (the tests' oracle, tests/test_validation.py), ``ah.vertical``
with its gap check, ``Case.from_dict`` of a two-harvester case (the simulator's argument checks
included), and the cases of a 500-point sweep grid (speed × d/b).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import aeroharvest as ah
from aeroharvest.case import Case
from aeroharvest.sweep import Sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_validation import _segment_distance  # noqa: E402  (the pairwise oracle)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def pairwise_closest(layout: ah.Layout) -> float:
    seg = layout.segments()
    n = len(seg)
    return min(_segment_distance(seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1]) for i in range(n) for j in range(i + 1, n))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    h = ah.Harvester.erturk2010()
    lay = ah.vertical(h, 256, h.b)
    assert abs(pairwise_closest(lay) - lay.closest_pair()[0]) <= 1e-14 * h.b
    rows = [
        ("closest pair of 256 vertical plates, pairwise loop (the old checks)", lambda: pairwise_closest(lay), 1),
        ("closest pair of 256 vertical plates, all pairs at once", lambda: lay.closest_pair(), a.repeats),
        ("ah.vertical(h, 256, h.b) (its gap check)", lambda: ah.vertical(h, 256, h.b), a.repeats),
        ("Case.from_dict, two harvesters, simulator checks included",
         lambda: Case.from_dict({"layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0}}), a.repeats),
    ]
    base = Case.from_dict({"layout": {"kind": "vertical", "n": 2, "spacing_b": 1.0}})
    speeds = [7.0 + 0.1 * k for k in range(25)]
    spacings = [1.0 + 0.25 * k for k in range(20)]
    rows.append(("500-point sweep grid (speed x d/b): Sweep.grid, which builds and checks its cases",
                 lambda: Sweep.grid(base, {"flow.speed": speeds, "layout.spacing_b": spacings}), 3))
    for what, fn, reps in rows:
        t = median_time(fn, max(1, min(reps, a.repeats)))
        print(f"{what}: {t * 1e3:.2f} ms (median of {max(1, min(reps, a.repeats))})")


if __name__ == "__main__":
    main()
