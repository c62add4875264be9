"""Simulator cost: Python-side vs Rust-side time per step at given wake sizes, and full-run wall time.

    python scripts/bench_simulate.py overhead [--wakes 1000 5000] [--steps 200] [--solver direct] [--harvesters 1]
    python scripts/bench_simulate.py full [--harvesters 1] [--steps 13700] [--solver direct] [--tol 1e-10] [--wake-chords 40]

"overhead" runs one harvester (or H at d/b = 1; N = 30, 8.7 m/s) until the wake holds W vortices, checkpoints, then
times `steps` further steps from the checkpoint (median over repeats) and splits each step into time
inside the Rust core (convection + aerodynamic evaluations) and everything else (Python).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import aeroharvest as ah
from aeroharvest.checkpoint import load_checkpoint
from aeroharvest.simulate import _case_with_steps, _Run, layout_from_dict


def cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except Exception:
        return platform.processor()


def overhead(wakes, steps, repeats, solver, harvesters=1):
    h = ah.Harvester.erturk2010()
    lay = ah.single(h) if harvesters == 1 else ah.vertical(h, harvesters, h.b)
    q0 = [[1e-3 * (-1) ** i, 0, 0] for i in range(harvesters)]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for w in wakes:
            ck = Path(d) / f"ck{w}.nc"
            kw = {} if solver is None else {"wake_solver": solver}
            # one vortex per plate and step: w // harvesters steps give a wake of w
            at = max(1, w // harvesters)
            ah.simulate(lay, 8.7, at, panels=30, q0=q0, checkpoint=ck, **kw)  # the checkpoint holds step `at`
            st = load_checkpoint(ck)
            case = _case_with_steps(st.case, at + steps)  # as resume(ck, steps=at + steps)
            totals, cores = [], []
            for _ in range(repeats):
                run = _Run(layout_from_dict(case["layout"]), case)
                run.restore(st)
                run.execute(False)
                totals.append(run.timing.total / steps)
                cores.append(run.timing.core / steps)
            t, c = statistics.median(totals), statistics.median(cores)
            rows.append({"harvesters": harvesters, "wake": w, "step_ms": 1e3 * t, "core_ms": 1e3 * c, "python_ms": 1e3 * (t - c),
                         "python_fraction": (t - c) / t})
    return rows


def full(harvesters, steps, solver, wake_chords=None, tol=None):
    h = ah.Harvester.erturk2010()
    lay = ah.single(h) if harvesters == 1 else ah.vertical(h, harvesters, h.b)
    q0 = [[0.02 * (-1) ** i, 0, 0] for i in range(harvesters)]
    import resource

    kw = {} if solver is None else {"wake_solver": solver}
    if tol is not None:
        kw["wake_tol"] = tol
    t0 = time.perf_counter()
    r = ah.simulate(lay, 8.7, steps, panels=30, q0=q0, progress=True, wake_chords=wake_chords, **kw)
    wall = time.perf_counter() - t0
    # the last 8 s (whole cycles), or the last half of a run shorter than 16 s (13,700 steps at
    # 8.7 m/s and N = 30 last 13.1 s: their last 6.56 s)
    window = min(8.0, 0.5 * float(r["time"][-1]))
    return {"harvesters": harvesters, "steps": steps, "wake_chords": wake_chords, "solver": solver,
            "wake_tol": tol, "wall_s": wall,
            "core_s": r.timing.core, "python_s": wall - r.timing.core,
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "mean_power_mW": [1e3 * float(x) for x in r.mean_power(window).values],
            "mean_power_window_s": window}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("what", choices=["overhead", "full"])
    p.add_argument("--wakes", type=int, nargs="+", default=[1000, 5000])
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--harvesters", type=int, default=1)
    p.add_argument("--solver", default=None, help="wake solver (direct|fmm|auto)")
    p.add_argument("--tol", type=float, default=None, help="FMM relative tolerance (wake_tol)")
    p.add_argument("--wake-chords", type=float, default=None, help="far-wake cutoff (chords); default: whole wake")
    a = p.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')} · {cpu()} · threads {ah._core.thread_count()}")
    if a.what == "overhead":
        for row in overhead(a.wakes, a.steps or 200, a.repeats, a.solver, a.harvesters):
            print(json.dumps(row))
    else:
        print(json.dumps(full(a.harvesters, a.steps or 13_700, a.solver, a.wake_chords, a.tol)))


if __name__ == "__main__":
    main()
