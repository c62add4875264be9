"""Costs of the flutter methods (BENCHMARKS.md, "Flutter"). Run from the repo root:

    PYTHONPATH=python python benches/flutter_bench.py [--time30]

Reports medians of repeated runs; the baseline, measured in the same run, is one dense eigen-
decomposition of the full step map (20-chord wake) at a single speed, which a root finder would
need ~20 times.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time

import numpy as np

import aeroharvest as ah
from aeroharvest import reproduce
from aeroharvest.flutter import LinearFlutter


def median_time(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts, out


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--time30", action="store_true", help="also run the time-domain search at N = 30 (minutes)")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    h = ah.Harvester.erturk2010()
    two = ah.vertical(h, 2, h.b)

    lf = LinearFlutter(two, 30, 20.0, None, 1.225)
    step = lf._build(7.78, 20.0)
    m, ts, _ = median_time(lambda: np.linalg.eigvals(step.transition()), 1)
    print(f"baseline: dense eig of the full map, 2 harvesters, N = 30, 20-chord wake "
          f"(size {2 * (step.core + step.geo.wake_slots - 1)}): median {m:.2f} s of {ts}")

    m, ts, r = median_time(lambda: ah.flutter_speed(two, panels=30), args.repeat)
    print(f"linear flutter point, 2 harvesters d/b = 1, N = 30, defaults (2-20 m/s, 25-speed grid, 160-chord "
          f"wake + doubled-wake check): median {m:.2f} s of {[round(t, 2) for t in ts]}; U_F = {r.speed:.5f} m/s")

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        rows = reproduce.fig8(d, progress=False)
        print(f"reproduce fig8 ({len(rows)} spacings + single, N = 30): {time.perf_counter() - t0:.1f} s")
        t0 = time.perf_counter()
        rows = reproduce.table3(d, progress=False)
        print(f"reproduce table3 (N = 10..60 + Theodorsen): {time.perf_counter() - t0:.1f} s; per N: "
              + ", ".join(f"{r['panels']}: {r['seconds']:.1f} s" for r in rows[:-1]))

    if args.time30:
        lin = ah.flutter_speed(ah.single(h), panels=30, convergence_check=False)
        t0 = time.perf_counter()
        r = ah.flutter_speed(ah.single(h), panels=30, method="time", guess=lin.speed, bracket=0.005,
                             duration=2.5, skip=0.8, max_runs=3)
        el = time.perf_counter() - t0
        print(f"time-domain search, 1 harvester, N = 30 ({len(r.diagnostics['runs'])} runs of 2.5 s): "
              f"{el:.0f} s; U_F = {r.speed:.5f} ± {r.diagnostics['uncertainty']:.2g} m/s vs linear "
              f"{lin.speed:.5f} ({100 * (r.speed - lin.speed) / lin.speed:+.3f} %); growth rates "
              f"{[round(s, 5) for s in r.diagnostics['growth_rates']]} 1/s at {[round(u, 4) for u in r.diagnostics['speeds']]} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
