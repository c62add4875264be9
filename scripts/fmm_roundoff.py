"""How far the FMM's two-harvester run drifts from the direct sum's, against round-off.

    python scripts/fmm_roundoff.py [--steps 3000] [--start mirror|one-plate]      # ~60 s
    python scripts/fmm_roundoff.py --fmm-tols 1e-10 1e-11 1e-12 1e-13               # ~30 s
    python scripts/fmm_roundoff.py --fmm-tols 1e-10 --speed 5                       # below flutter, ~20 s

With ``--fmm-tols``: how the deviation from the direct run grows step by step, for the FMM at each
tolerance and for the 1e-14 perturbation of h(0) (whether a tighter FMM gets any closer).

Runs the default case (two harvesters, d/b = 1, 8.7 m/s unless ``--speed``, N = 30, h(0) = ±20 mm, mirror-symmetric;
or, with ``--start one-plate``, h(0) = 20 mm on the lower plate only) four times: the direct sum,
the FMM at tol 1e-10, the direct sum with h(0) of the first plate changed by 1e-14 (relative), and
the same direct sum on the scalar kernels (``AEROHARVEST_SIMD=scalar``, in a child process: the same
formula, other instructions, so other round-off). Prints max |a − direct| / max |direct| of h, θ and
V over the whole run and over its first half, and how far the perturbed run's wake vortices have
moved from the direct run's (m) every 100 steps: the free wake's point-vortex dynamics amplifies any
perturbation, whatever the start, so the FMM can only be as close as round-off allows.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

import aeroharvest as ah
from aeroharvest import _core


def rel(a, b, v, n=None) -> float:
    x, y = a[v].values[:n], b[v].values[:n]
    return float(np.abs(x - y).max() / np.abs(y).max())


def scalar_direct(steps: int, start: str, speed: float) -> xr.Dataset:
    """The direct run in a child process on the scalar kernels (the SIMD path is chosen once per process)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "scalar.nc"
        env = dict(os.environ, AEROHARVEST_SIMD="scalar")
        subprocess.run([sys.executable, __file__, "--steps", str(steps), "--start", start, "--speed", str(speed),
                        "--direct-only", str(out)], env=env, check=True)
        return xr.load_dataset(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--start", choices=("mirror", "one-plate"), default="mirror",
                    help="h(0) = ±20 mm (mirror-symmetric, the default case) or 20 mm on plate 0 only")
    ap.add_argument("--speed", type=float, default=8.7,
                    help="free-stream speed U (m/s), > 0; 8.7 is the default case, 5 a pair below flutter")
    ap.add_argument("--fmm-tols", type=float, nargs="+", metavar="TOL",
                    help="print the deviation's growth for the FMM at these tolerances (and the perturbation)")
    ap.add_argument("--direct-only", metavar="NC", help=argparse.SUPPRESS)  # the child's job
    a = ap.parse_args()
    if not (a.speed > 0 and np.isfinite(a.speed)):
        ap.error(f"--speed must be a finite speed > 0 m/s, got {a.speed}")
    h = ah.Harvester.erturk2010()
    lay = ah.vertical(h, 2, h.b)
    h1 = -0.02 if a.start == "mirror" else 0.0
    q0 = [[0.02, 0.0, 0.0], [h1, 0.0, 0.0]]
    if a.direct_only:
        r = ah.simulate(lay, a.speed, a.steps, panels=30, q0=q0, wake_solver="direct")
        r.ds[["h", "theta", "V"]].to_netcdf(a.direct_only)
        return
    if a.fmm_tols:
        growth(lay, q0, h1, a.steps, a.fmm_tols, a.speed)
        return
    snaps = list(range(100, a.steps + 1, 100))
    d = ah.simulate(lay, a.speed, a.steps, panels=30, q0=q0, wake_solver="direct", snapshots=snaps)
    f = ah.simulate(lay, a.speed, a.steps, panels=30, q0=q0, wake_solver="fmm", wake_tol=1e-10)
    q0p = [[0.02 * (1 + 1e-14), 0.0, 0.0], [h1, 0.0, 0.0]]
    p = ah.simulate(lay, a.speed, a.steps, panels=30, q0=q0p, wake_solver="direct", snapshots=snaps)
    s = scalar_direct(a.steps, a.start, a.speed)
    print(f"kernels: {_core.simd_level()} (direct, FMM, perturbed) and scalar")
    print(f"start: {a.start}; h(0) of plate 0 perturbed by 1e-14 (relative) = {0.02e-14:.0e} m")
    moved = [float(np.nanmax(np.hypot(p.ds.wake_x[i] - d.ds.wake_x[i], p.ds.wake_y[i] - d.ds.wake_y[i])))
             for i in range(len(snaps))]
    print("wake vortices, max distance between perturbed and direct run (m):")
    print("  " + "  ".join(f"{s}: {m:.1e}" for s, m in zip(snaps, moved)))
    half = a.steps // 2 + 1
    for v in ("h", "theta", "V"):
        print(f"{v:5s}  FMM − direct {rel(f, d, v):.2e}   h(0)·(1 + 1e-14) − direct {rel(p, d, v):.2e}"
              f"   scalar direct − direct {rel(s, d, v):.2e}   | first {half - 1} steps: "
              f"{rel(f, d, v, half):.2e}, {rel(p, d, v, half):.2e}, {rel(s, d, v, half):.2e}")


def growth(lay, q0, h1, steps: int, tols, speed: float) -> None:
    """max |h − h_direct| / max |h_direct| over the steps up to k, for the perturbed start and the FMM
    at each tolerance, and the whole run's h, θ, V."""
    d = ah.simulate(lay, speed, steps, panels=30, q0=q0, wake_solver="direct", progress=False)
    runs = {"h(0)·(1 + 1e-14)": ah.simulate(lay, speed, steps, panels=30, q0=[[0.02 * (1 + 1e-14), 0.0, 0.0],
                                                                            [h1, 0.0, 0.0]],
                                           wake_solver="direct", progress=False)}
    for tol in tols:
        runs[f"FMM tol {tol:g}"] = ah.simulate(lay, speed, steps, panels=30, q0=q0, wake_solver="fmm", wake_tol=tol,
                                               progress=False)
    ks = [k for k in (200, 400, 500, 600, 800, 1000, 1500, 2000, steps) if k <= steps]
    print(f"kernels: {_core.simd_level()}; deviation of h up to step k, then the whole run's h, θ, V")
    print("| run | " + " | ".join(f"k = {k:,}" for k in ks) + " | h | θ | V |")
    print("|---" * (len(ks) + 4) + "|")
    for name, r in runs.items():
        cells = [f"{rel(r, d, 'h', k + 1):.1e}" for k in ks] + [f"{rel(r, d, v):.1e}" for v in ("h", "theta", "V")]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
