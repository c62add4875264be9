"""How far the FMM's two-harvester run drifts from the direct sum's, against round-off.

    python scripts/fmm_roundoff.py [--steps 3000]      # ~40 s

Runs the default case (two harvesters, d/b = 1, 8.7 m/s, N = 30, h(0) = ±20 mm) three times: the
direct sum, the FMM at tol 1e-10, and the direct sum with h(0) of the first plate changed by 1e-14
(relative). Prints max |a − direct| / max |direct| of h, θ and V over the whole run and over its
first half: the flow amplifies any perturbation, so the FMM can only be as close as round-off allows.
"""

from __future__ import annotations

import argparse

import numpy as np

import aeroharvest as ah


def rel(a, b, v, n=None) -> float:
    x, y = a[v].values[:n], b[v].values[:n]
    return float(np.abs(x - y).max() / np.abs(y).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    a = ap.parse_args()
    h = ah.Harvester.erturk2010()
    lay = ah.vertical(h, 2, h.b)
    q0 = [[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]]
    d = ah.simulate(lay, 8.7, a.steps, panels=30, q0=q0, wake_solver="direct")
    f = ah.simulate(lay, 8.7, a.steps, panels=30, q0=q0, wake_solver="fmm", wake_tol=1e-10)
    q0p = [[0.02 * (1 + 1e-14), 0.0, 0.0], [-0.02, 0.0, 0.0]]
    p = ah.simulate(lay, 8.7, a.steps, panels=30, q0=q0p, wake_solver="direct")
    half = a.steps // 2 + 1
    for v in ("h", "theta", "V"):
        print(f"{v:5s}  FMM − direct {rel(f, d, v):.2e}   h(0)·(1 + 1e-14) − direct {rel(p, d, v):.2e}"
              f"   | first {half - 1} steps: {rel(f, d, v, half):.2e} vs {rel(p, d, v, half):.2e}")


if __name__ == "__main__":
    main()
