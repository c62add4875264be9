"""Sweep throughput (points per minute) on the local process pool, for 1 and 2 workers.

The point (``--point aero``, the default) is a real, cheap aerodynamic run through the Rust core: a
plate held at the pitch angle initial.theta in a uniform stream, started impulsively, for
numerics.steps steps of the free-wake UVLM (convect, solve, shed), returning the lift over its
thin-airfoil value (Wagner's function at the final time). It needs only the core, not the simulator.
``--point simulate`` uses aeroharvest.sweep.run_point instead: a coupled run of one harvester (N = 30,
from h = 1 mm, speeds 8.0, 8.2, ... m/s) with its mean power; ``--point flutter`` calls
aeroharvest.flutter_speed (once it exists).

Every configuration runs the whole sweep into a fresh store (pool start-up, hashing, atomic NetCDF
writes and the index included) ``--repeats`` times and reports the median; the baseline is the same
points run serially in this process, without a pool or a store, measured in the same run.

    PYTHONPATH=python python scripts/bench_sweep.py --points 8 --steps 800 --repeats 3
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import tempfile
import time

import numpy as np
import xarray as xr

from aeroharvest.case import Case
from aeroharvest.sweep import Sweep, available_cores, run_point, run_sweep


def aero_point(params: dict) -> xr.Dataset:
    """Impulsive start of a plate at fixed pitch: final lift / (2π θ ½ρU² c), and the wake size."""
    from aeroharvest import _core

    case = Case.from_dict(params["case"])
    layout = case.layout()
    (q0, _), num = case.initial_state(), case.data["numerics"]
    hs = layout.harvesters
    n, speed, rho = case.panels, case.speed, case.data["flow"]["rho"]
    dx = hs[0].chord / n
    dt = dx / speed if num["dt"] == "auto" else num["dt"]
    delta = dx if num["delta"] == "auto" else num["delta"]
    poses = np.column_stack([q0[:, 0], q0[:, 1], np.zeros(layout.n), np.zeros(layout.n)])
    core = _core.AeroCore(
        np.array([h.b for h in hs]),
        np.array([h.a for h in hs]),
        np.ascontiguousarray(layout.positions[:, 0]),
        np.ascontiguousarray(layout.positions[:, 1]),
        n,
        speed,
        rho,
        0.0,
        delta,
        poses,
    )
    for _ in range(case.steps):
        core.convect(dt)
        lift, _moment = core.evaluate(poses, dt)
        core.commit()
    steady = 2 * np.pi * q0[:, 1] * 0.5 * rho * speed**2 * np.array([h.chord for h in hs])
    return xr.Dataset(
        {
            "lift_ratio": ("harvester", lift / steady, {"units": "1", "long_name": "lift / thin-airfoil lift"}),
            "wake_size": ((), int(core.wake_size)),
        }
    )


def make_sweep(points: int, steps: int, kind: str) -> Sweep:
    base = Case.from_dict(
        {
            "layout": {"kind": "single"},
            "numerics": {"panels": 30, "steps": steps},
            "initial": {"theta": 0.03},
        }
    )
    if kind == "aero":
        return Sweep.grid(base, {"initial.theta": [0.01 + 0.005 * i for i in range(points)]})
    if kind == "flutter":
        return Sweep.grid(
            base.with_overrides({"layout.kind": "vertical", "layout.n": 2, "layout.spacing_b": 1.0}),
            {"layout.spacing_b": [1.0 + 0.5 * i for i in range(points)]},
            kind="flutter",
        )
    base = base.with_overrides({"initial.theta": 0.0, "initial.h": 0.001})
    return Sweep.grid(base, {"flow.speed": [8.0 + 0.2 * i for i in range(points)]}, kind="simulate")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--steps", type=int, default=800, help="time steps per point (aero, simulate)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--point", choices=["aero", "flutter", "simulate"], default="aero")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()

    sweep = make_sweep(args.points, args.steps, args.point)
    func = aero_point if args.point == "aero" else run_point
    params = sweep.point_params()
    func(params[0])  # warm imports before timing the serial baseline

    def serial() -> float:
        t = time.perf_counter()
        for p in params:
            func(p)
        return time.perf_counter() - t

    def pooled(workers: int) -> float:
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            rep = run_sweep(sweep, d, func=func, workers=workers, progress=False)
            dt = time.perf_counter() - t
            if rep.failed:
                raise SystemExit(f"{rep.failed} points failed: {rep.index.error.values}")
        return dt

    cores = available_cores()
    rows = {"serial (in-process, no store)": [], **{f"{w} worker(s) x {max(1, cores // w)} rayon": [] for w in args.workers}}
    for _ in range(args.repeats):  # interleaved, so load changes on the shared machine hit all alike
        rows["serial (in-process, no store)"].append(serial())
        for w in args.workers:
            rows[f"{w} worker(s) x {max(1, cores // w)} rayon"].append(pooled(w))
    base = statistics.median(rows["serial (in-process, no store)"])
    model = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((ln.split(":", 1)[1].strip() for ln in model.splitlines() if ln.startswith("Model name")), platform.processor())
    print(f"# sweep throughput: {args.points} points of '{args.point}' ({args.steps} steps, N = 30), {args.repeats} repeats")
    print(f"# {model}, {cores} cores, {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, RAYON_NUM_THREADS(serial) = {os.environ.get('RAYON_NUM_THREADS', 'default')}")
    print("| configuration | median wall (s) | points/min | vs serial | all runs (s) |")
    print("|---|---|---|---|---|")
    out = {}
    for name, ts in rows.items():
        med = statistics.median(ts)
        out[name] = {"median_s": med, "points_per_min": 60 * args.points / med, "runs_s": ts}
        print(f"| {name} | {med:.2f} | {60 * args.points / med:.1f} | {base / med:.2f}x | {', '.join(f'{t:.2f}' for t in ts)} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"points": args.points, "steps": args.steps, "point": args.point, "cpu": model, "cores": cores, "rows": out}, f, indent=1)


if __name__ == "__main__":
    main()
