"""Wake self-induction with the Krasny core on simulator wakes: the FMM (with its core correction)
against the direct sum, at several tolerances.

    python scripts/bench_fmm_core.py                  # writes docs/fmm_core.{md,json,png}, ~6 min
    python scripts/bench_fmm_core.py --replot         # only the figure, from docs/fmm_core.json

The wakes are those of the default paper case (N = 30, U∞ = 8.7 m/s, Δt = Δx/U∞, δ = Δx): one
harvester from h(0) = 20 mm, and two at d/b = 1 from ±20 mm, stored as snapshots at the given steps
of one run each (run with the FMM at tol 1e-8). Rolled-up clusters make these clouds much harder
than the synthetic sheet of scripts/bench_fmm.py. Times are medians of --repeats calls from Python,
errors err = max|Δu or Δv| / max|u or v| of the direct sum over all targets.
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_fmm import machine  # noqa: E402  (CPU model, cores and load, as that benchmark records them)

import numpy as np

import aeroharvest as ah
from aeroharvest import _core



#: Heading of the .md table (BENCHMARKS.md, "With the Krasny core: simulator wakes", explains it).
CORE_TITLE = ("# FMM with the Krasny core on the simulator's own wakes\n\n"
              "One wake self-induction (δ = Δx) of the default case's wakes (one harvester, and two at d/b = 1) "
              "stored at the given steps: the direct sum against the FMM at the tolerances of the columns, times in ms "
              "(medians), the FMM's error against the direct sum in brackets.")

def wakes(harvesters: int, steps: list[int]) -> list[tuple[int, np.ndarray, np.ndarray]]:
    h = ah.Harvester.erturk2010()
    lay = ah.single(h) if harvesters == 1 else ah.vertical(h, harvesters, h.b)
    q0 = [[0.02 * (-1) ** i, 0, 0] for i in range(harvesters)]
    r = ah.simulate(lay, 8.7, max(steps), panels=30, q0=q0, snapshots=steps, wake_solver="fmm",
                    wake_tol=1e-8)
    out = []
    for i, s in enumerate(r["snapshot_step"].values):
        x, y, g = (r[k].values[i] for k in ("wake_x", "wake_y", "wake_gamma"))
        keep = np.isfinite(x)
        out.append((int(s), np.column_stack([x[keep], y[keep]]), g[keep]))
    return out


def timed(f, repeats: int) -> tuple[float, np.ndarray]:
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts), out


def plot(rows: list[dict], tols: list[float], path: Path) -> None:
    """Log-log time against N: the direct sum and the FMM at each tol, for both wake families."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    for k, marker in ((1, "o"), (2, "s")):
        sel = [r for r in rows if r["harvesters"] == k]
        n = [r["N"] for r in sel]
        ax.loglog(n, [r["direct_ms"] for r in sel], marker=marker, color="k", ls="-",
                  label=f"direct, {k} harvester{'s' if k > 1 else ''}")
        for tol, color in zip(tols, ("C0", "C1", "C2")):
            ax.loglog(n, [r[f"fmm_ms_{tol:g}"] for r in sel], marker=marker, color=color,
                      ls="-" if k == 1 else "--", label=f"FMM tol {tol:g}, {k} harvester{'s' if k > 1 else ''}")
    ax.set_xlabel("wake vortices N")
    ax.set_ylabel("one wake self-induction (ms)")
    ax.set_title("Simulator wakes, Krasny core δ = Δx (2 cores)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--one", type=int, nargs="+", default=[1000, 2000, 3000, 4000, 6000, 9000, 13700])
    ap.add_argument("--two", type=int, nargs="+", default=[1000, 2000, 3000, 6000, 13700])
    ap.add_argument("--tols", type=float, nargs="+", default=[1e-10, 1e-8, 1e-6])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="docs/fmm_core")
    ap.add_argument("--dump", default=None, help="directory for the wakes as (x, y, Γ) float64 rows")
    ap.add_argument("--replot", action="store_true", help="only redraw the figure from OUT.json")
    a = ap.parse_args()
    if a.replot:
        data = json.loads(Path(a.out + ".json").read_text())
        tols = sorted({float(k[len("fmm_ms_"):]) for k in data["rows"][0] if k.startswith("fmm_ms_")})[::-1]
        plot(data["rows"], tols, Path(a.out + ".png"))
        return
    delta = 0.25 / 30  # Δx of the Erturk plate (chord 0.25 m) at N = 30: MODEL.md's δ = Δx
    rows = []
    for k, steps in ((1, a.one), (2, a.two)):
        for s, p, g in wakes(k, steps):
            if a.dump:
                Path(a.dump).mkdir(parents=True, exist_ok=True)
                np.column_stack([p, g]).astype("<f8").tofile(Path(a.dump) / f"wake_{k}_{s}.bin")
            t_direct, ref = timed(lambda: ah.self_induced_velocity(p, g, delta, method="direct"), a.repeats)
            row = {"harvesters": k, "step": s, "N": len(g), "direct_ms": t_direct}
            for tol in a.tols:
                t, got = timed(lambda: ah.self_induced_velocity(p, g, delta, method="fmm", tol=tol), a.repeats)
                err = float(np.abs(got - ref).max() / np.abs(ref).max())
                row[f"fmm_ms_{tol:g}"], row[f"err_{tol:g}"] = t, err
            rows.append(row)
            print(json.dumps(row), flush=True)
    meta = {"date": datetime.now(timezone.utc).isoformat(timespec="minutes"), "machine": machine(),
            "threads": _core.thread_count(), "simd": _core.simd_level(), "delta_m": delta,
            "auto_crossover_core": _core.FMM_AUTO_CROSSOVER_CORE}
    Path(a.out + ".json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    head = "| harvesters | step | N | direct (ms) | " + " | ".join(
        f"FMM {t:g} (ms) [err]" for t in a.tols) + " | direct / FMM at " + f"{a.tols[0]:g} |"
    lines = [CORE_TITLE, "", head, "|" + "---|" * (5 + len(a.tols))]
    for r in rows:
        cells = [str(r["harvesters"]), f"{r['step']:,}", f"{r['N']:,}", f"{r['direct_ms']:.2f}"]
        cells += [f"{r[f'fmm_ms_{t:g}']:.2f} [{r[f'err_{t:g}']:.1e}]" for t in a.tols]
        cells.append(f"{r['direct_ms'] / r[f'fmm_ms_{a.tols[0]:g}']:.2f}×")
        lines.append("| " + " | ".join(cells) + " |")
    note = (f"\n{meta['date']}, {meta['machine']}, {meta['threads']} threads, SIMD {meta['simd']}, δ = {delta:.6g} m; "
            f"`{shlex.join(['python', 'scripts/bench_fmm_core.py', *sys.argv[1:]])}`\n")
    Path(a.out + ".md").write_text("\n".join(lines) + "\n" + note)
    plot(rows, sorted(a.tols, reverse=True), Path(a.out + ".png"))
    print("\n".join(lines) + note)


if __name__ == "__main__":
    main()
