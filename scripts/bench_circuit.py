"""Step time with a stiff circuit integrated exactly against the same run on Hamming's method.

    python scripts/bench_circuit.py [--steps 2000] [--repeats 5]

One Erturk harvester, N = 10, Δt/RC = 0.6 (where both integrators are stable and circuit="auto"
takes the exact one), 8 m/s from h = 1 mm; the two alternate, medians are printed (ms per step).
"""

from __future__ import annotations

import argparse
import statistics
import time

import aeroharvest as ah


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    base = ah.Harvester.erturk2010()
    dt = base.chord / 30 / 4.0
    lay = ah.single(base.replace(R=dt / 0.6 / base.C_eq))
    times: dict[str, list[float]] = {"hamming": [], "exact": []}
    for _ in range(a.repeats):
        for circuit, ts in times.items():
            t0 = time.perf_counter()
            ah.simulate(lay, 8.0, a.steps, panels=10, dt=dt, q0=[[1e-3, 0, 0]], circuit=circuit)
            ts.append((time.perf_counter() - t0) / a.steps * 1e3)
    med = {c: statistics.median(ts) for c, ts in times.items()}
    for c, m in med.items():
        print(f"{c}: {m:.3f} ms/step (median of {a.repeats})")
    print(f"exact / hamming: {med['exact'] / med['hamming']:.2f}")


if __name__ == "__main__":
    main()
