"""The default case's row of REPRODUCTION.md ("The default case: d/b = 1, 8.7 m/s"), from result files.

    aeroharvest run --out OUT/cut && aeroharvest run --full-wake --out OUT/full
    python scripts/default_case_table.py OUT/full/result.nc OUT/cut/result.nc

Prints, for each file, the mean power per harvester over the last 8 s as a plain mean and over whole
cycles (``Result.mean_power(8.0)``, the API's default), over the detected steady window, the peak
pitch and voltage over the last 8 s, and how far the two harvesters' powers agree.
"""

from __future__ import annotations

import sys

import numpy as np

import aeroharvest as ah
from aeroharvest.analysis import mean_power


def row(path: str) -> dict[str, str]:
    res = ah.Result.load(path)
    plain = res.mean_power(8.0, whole_cycles=False).values
    whole = res.mean_power(8.0).values
    steady = mean_power(res.ds)
    t = res.ds.time.values
    last = t >= t[-1] - 8.0
    theta = np.degrees(np.abs(res.ds.theta.values[last])).max()
    volt = np.abs(res.ds.V.values[last]).max()
    return {
        "file": path,
        "wake": "whole" if res.case.get("wake_chords") is None else f"{res.case['wake_chords']:g}-chord cutoff",
        "plain mean, last 8 s (mW)": " / ".join(f"{1e3 * p:.3f}" for p in plain),
        "whole cycles, last 8 s (mW)": " / ".join(f"{1e3 * p:.3f}" for p in whole),
        "detected steady window (mW)": " / ".join(f"{1e3 * p:.3f}" for p in steady.per_harvester)
        + f" ({steady.window[0]:.1f}–{steady.window[1]:.1f} s)" + ("" if steady.detected else ", not detected"),
        "max abs θ (deg), max abs V (V), last 8 s": f"{theta:.2f}, {volt:.1f}",
        "powers agree to": f"{abs(whole[0] - whole[1]) / whole.mean():.1e}",
    }


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    rows = [row(p) for p in sys.argv[1:]]
    keys = list(rows[0])
    print("| quantity | " + " | ".join(r["wake"] for r in rows) + " |")
    print("|---|" + "---|" * len(rows))
    for k in keys[2:]:
        print(f"| {k} | " + " | ".join(r[k] for r in rows) + " |")


if __name__ == "__main__":
    main()
