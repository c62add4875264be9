"""Benchmark of wake self-induction: aeroharvest's FMM, its direct sum, and Flatiron's fmm2d.

All three run in one invocation, on the same wake-like cloud (two rolled-up sheets, 100 m long),
and are timed from Python (medians of several repeats). fmm2dpy needs numpy<2, so it runs in its own
venv through a subprocess:

    python3 -m venv /work/venv-fmm2d && /work/venv-fmm2d/bin/pip install 'numpy<2' fmm2dpy
    python scripts/bench_fmm.py                     # writes docs/fmm_scaling.{md,png,json}

Accuracy is measured, not assumed: err = max |Δu or Δv| / max |u or v| of the direct sum, over all
targets (N ≤ --full-ref) or over a fixed sample of 2,000 targets (larger N). Each method is timed at
the nominal tolerance (--tol), and at "matched accuracy": the loosest setting of that method whose
measured error on a calibration cloud (N = 3e4, full reference) is at most --target.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import aeroharvest as ah
from aeroharvest import _core

FMM2D_WORKER = r"""
import json, sys, time
import numpy as np, fmm2dpy
d = np.load(sys.argv[1])
eps, reps = float(sys.argv[2]), int(sys.argv[3])
src = np.ascontiguousarray(d["p"].T)
c = d["g"].astype(np.complex128)
ts = []
for _ in range(reps):
    t0 = time.perf_counter()
    out = fmm2dpy.cfmm2d(eps=eps, sources=src, charges=c, pg=2)
    ts.append(time.perf_counter() - t0)
np.save(sys.argv[4], out.grad)
print(json.dumps(ts))
"""


def wake(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Two rolled-up wake sheets (as tests/test_fmm.py and benches/fmm.rs)."""
    rng = np.random.default_rng(seed)
    per = n // 2
    s = np.arange(per) / per * 100.0
    phase = np.mod(s / 0.5, 1.0)
    centre = np.floor(s / 0.5) * 0.5 + 0.25
    ang = 12.0 * phase + rng.uniform(0, 2 * np.pi)
    rad = 0.06 * np.sqrt(phase)
    pts, gam = [], []
    for sign in (1.0, -1.0):
        pts.append(np.column_stack([centre + rad * np.cos(ang), sign * (0.0625 + rad * np.sin(ang))]))
        gam.append(sign * 0.01 * np.sin(6.0 * phase))
    return np.concatenate(pts), np.concatenate(gam)


def median_time(f, repeats: int) -> tuple[float, np.ndarray]:
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def rel_error(vel: np.ndarray, ref: np.ndarray, idx: np.ndarray | None) -> float:
    v = vel if idx is None else vel[idx]
    return float(np.abs(v - ref).max() / np.abs(ref).max())


def sampled_reference(p, g):
    """Direct velocities at 2,000 fixed targets among the sources, and their indices."""
    idx = np.linspace(0, len(g) - 1, 2000).astype(int)
    # A target that coincides with a source gets nothing from it: the self-term is excluded.
    return ah.induced_velocity(p[idx], p, g, method="direct"), idx


class Fmm2d:
    """fmm2dpy in its own venv. Each run is timed with OMP_NUM_THREADS = each of `threads` and the
    fastest median kept: on a shared 2-core machine OpenMP's spinning barriers can make 2 threads
    slower than 1, and the comparison should not penalise fmm2d for that."""

    def __init__(self, python: str, threads: list[int]):
        self.python = python
        self.threads = threads
        self.tmp = tempfile.TemporaryDirectory()
        self.last_threads = None

    def run(self, p, g, eps: float, repeats: int) -> tuple[float, np.ndarray]:
        d = Path(self.tmp.name)
        np.savez(d / "cloud.npz", p=p, g=g)
        best = None
        for th in self.threads:
            res = subprocess.run(
                [self.python, "-c", FMM2D_WORKER, str(d / "cloud.npz"), repr(eps), str(repeats), str(d / "grad.npy")],
                env=dict(os.environ, OMP_NUM_THREADS=str(th)), capture_output=True, text=True, check=True,
            )
            t = float(np.median(json.loads(res.stdout.strip().splitlines()[-1])))
            if best is None or t < best:
                best, self.last_threads = t, th
        grad = np.load(d / "grad.npy")
        # grad = Σ Γ/(z − z_k), so u − i v = (i/2π) grad.
        w = 1j * grad / (2 * np.pi)
        return best, np.column_stack([w.real, -w.imag])


def calibrate(fmm2d: Fmm2d | None, target: float, ours_tols, eps_list):
    p, g = wake(30_000, seed=1)
    ref = ah.self_induced_velocity(p, g, method="direct")
    ours = {t: rel_error(ah.self_induced_velocity(p, g, method="fmm", tol=t), ref, None) for t in ours_tols}
    theirs = {}
    if fmm2d is not None:
        for e in eps_list:
            theirs[e] = rel_error(fmm2d.run(p, g, e, 1)[1], ref, None)
    pick = lambda errs: max((k for k, e in errs.items() if e <= target), default=min(errs))  # noqa: E731
    return ours, theirs, pick(ours), (pick(theirs) if theirs else None)


def crossover(tol: float, repeats: int) -> tuple[int | None, list]:
    rows = []
    for n in (300, 500, 700, 1000, 1500, 2000, 3000, 5000):
        p, g = wake(n)
        td, _ = median_time(lambda: ah.self_induced_velocity(p, g, method="direct"), repeats)
        tf, _ = median_time(lambda: ah.self_induced_velocity(p, g, method="fmm", tol=tol), repeats)
        rows.append((n, td, tf))
    first = next((n for n, td, tf in rows if tf < td), None)
    return first, rows


def machine() -> str:
    try:
        model = next(
            line.split(":", 1)[1].strip()
            for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()
            if line.startswith("Model name")
        )
    except (StopIteration, OSError):
        model = platform.processor()
    return f"{model}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6])
    ap.add_argument("--tol", type=float, default=1e-10, help="nominal tolerance of both FMMs")
    ap.add_argument("--target", type=float, default=1e-10, help="measured accuracy to match")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--direct-max", type=float, default=1e5, help="largest N for the timed direct sum")
    ap.add_argument("--full-ref", type=float, default=3e4, help="largest N with an all-target reference")
    ap.add_argument("--fmm2d-max", type=float, default=3e5, help="largest N for fmm2d")
    ap.add_argument("--fmm2d-python", default="/work/venv-fmm2d/bin/python")
    ap.add_argument("--fmm2d-threads", type=int, nargs="+", default=[1, 2],
                    help="OMP_NUM_THREADS values to try for fmm2d; the fastest is kept")
    ap.add_argument("--out", default="docs/fmm_scaling", help="prefix of the .md, .png and .json outputs")
    args = ap.parse_args()

    threads = _core.thread_count()
    fmm2d = Fmm2d(args.fmm2d_python, args.fmm2d_threads) if Path(args.fmm2d_python).exists() else None
    if fmm2d is None:
        print(f"fmm2d skipped: {args.fmm2d_python} not found", file=sys.stderr)
    started = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    info = machine()
    print(f"{started}; {info}; rayon threads {threads}; fmm2d OMP_NUM_THREADS best of {args.fmm2d_threads}")

    ours_tols = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13]
    eps_list = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14]
    cal_ours, cal_theirs, tol_m, eps_m = calibrate(fmm2d, args.target, ours_tols, eps_list)
    print(f"calibration (N=3e4): ours {cal_ours}\n  fmm2d {cal_theirs}\n  matched: ours tol={tol_m}, fmm2d eps={eps_m}")

    rows = []
    for nf in args.sizes:
        n = int(nf)
        p, g = wake(n)
        reps = args.repeats if n <= 100_000 else max(2, args.repeats // 2)
        row = {"n": n}
        if n <= args.direct_max:
            rd = 3 if n >= 30_000 else reps
            row["direct_s"], full = median_time(lambda: ah.self_induced_velocity(p, g, method="direct"), rd)
        else:
            full = None
        if n <= args.full_ref and full is not None:
            ref, idx = full, None
        else:
            ref, idx = sampled_reference(p, g)
        for label, tol in (("ours", args.tol), ("ours_matched", tol_m)):
            t, vel = median_time(lambda: ah.self_induced_velocity(p, g, method="fmm", tol=tol), reps)
            row[f"{label}_s"], row[f"{label}_err"] = t, rel_error(vel, ref, idx)
        if fmm2d is not None and n <= args.fmm2d_max:
            for label, eps in (("fmm2d", args.tol), ("fmm2d_matched", eps_m)):
                t, vel = fmm2d.run(p, g, eps, reps)
                row[f"{label}_s"], row[f"{label}_err"] = t, rel_error(vel, ref, idx)
                row[f"{label}_threads"] = fmm2d.last_threads
        rows.append(row)
        print(json.dumps(row))

    first, cross_rows = crossover(args.tol, 15)
    print(f"crossover: FMM faster from N = {first}: {cross_rows}")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(date=started, machine=info, threads=threads, tol=args.tol, target=args.target,
                matched_tol=tol_m, matched_eps=eps_m, calibration_ours=cal_ours,
                calibration_fmm2d=cal_theirs, fmm2d_threads=args.fmm2d_threads, crossover=first, crossover_rows=cross_rows,
                command=" ".join([Path(sys.executable).name, *sys.argv]))
    out.with_suffix(".json").write_text(json.dumps(dict(meta=meta, rows=rows), indent=1))
    write_table(out.with_suffix(".md"), rows, meta)
    plot(out.with_suffix(".png"), rows, meta)
    print(out.with_suffix(".md").read_text())


#: Heading of the .md table (BENCHMARKS.md, "Fast wake (FMM)", explains it).
SCALING_TITLE = ("# Wake self-induction: our FMM, our direct sum and fmm2d (fmm2dpy)\n\n"
                 "The wake-like cloud of scripts/bench_fmm.py (two rolled-up sheets), singular kernel; times in ms "
                 "(medians), the measured error against the direct sum (max |Δu| / max |u|) in brackets.")


def ms(x):
    return f"{1e3 * x:.1f}" if x is not None else "–"


def write_table(path: Path, rows, meta) -> None:
    hdr = (f"| N | direct (ms) | ours tol {meta['tol']:g} (ms) [err] | fmm2d eps {meta['tol']:g} (ms) [err] "
           f"| ours tol {meta['matched_tol']:g} (ms) [err] | fmm2d eps {meta['matched_eps']} (ms) [err] "
           "| direct/ours | fmm2d/ours (matched) |")
    lines = [SCALING_TITLE, "", hdr, "|" + "---|" * 8]
    for r in rows:
        g = r.get

        def cell(k):
            return f"{ms(g(k + '_s'))} [{g(k + '_err'):.1e}]" if g(k + "_s") is not None else "–"

        sd = f"{g('direct_s') / g('ours_s'):.0f}×" if g("direct_s") else "–"
        sf = f"{g('fmm2d_matched_s') / g('ours_matched_s'):.1f}×" if g("fmm2d_matched_s") else "–"
        lines.append(f"| {r['n']:,} | {ms(g('direct_s'))} | {cell('ours')} | {cell('fmm2d')} | "
                     f"{cell('ours_matched')} | {cell('fmm2d_matched')} | {sd} | {sf} |")
    lines += ["", f"Machine: {meta['machine']}; aeroharvest {meta['threads']} rayon threads, fmm2d the faster of "
              f"OMP_NUM_THREADS in {meta['fmm2d_threads']}; {meta['date']}.",
              f"Command: `{meta['command']}`.",
              f"Matched accuracy: the loosest setting with measured error ≤ {meta['target']:g} at N = 3e4 "
              f"(ours tol = {meta['matched_tol']:g}, fmm2d eps = {meta['matched_eps']}).",
              f"Crossover (FMM faster than direct, medians of 15): N = {meta['crossover']}."]
    path.write_text("\n".join(lines) + "\n")


def plot(path: Path, rows, meta) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for key, label, style in (
        ("direct_s", "aeroharvest direct", "k-o"),
        ("ours_s", f"aeroharvest FMM, tol {meta['tol']:g}", "C0-s"),
        ("ours_matched_s", f"aeroharvest FMM, tol {meta['matched_tol']:g} (matched)", "C0--^"),
        ("fmm2d_s", f"fmm2dpy, eps {meta['tol']:g}", "C3-s"),
        ("fmm2d_matched_s", f"fmm2dpy, eps {meta['matched_eps']} (matched)", "C3--^"),
    ):
        pts = [(r["n"], r[key]) for r in rows if r.get(key) is not None]
        if pts:
            x, y = zip(*pts)
            ax.loglog(x, y, style, label=label, ms=4)
    ax.set_xlabel("vortices N")
    ax.set_ylabel("wake self-induction time (s), median")
    ax.set_title(f"Wake-like cloud, {meta['threads']} threads, matched error ≤ {meta['target']:g}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
