"""Direct regularised self-induction: the Rust kernel against its usual peers, side by side in one run.

    PYTHONPATH=python python scripts/bench_kernel.py                 # N = 2000, 5000, 20000
    PYTHONPATH=python python scripts/bench_kernel.py --sizes 20000 --repeats 9
    PYTHONPATH=python python scripts/bench_kernel.py --sizes 20000 --paths     # + each SIMD path, 1 thread

Peers (numba is a benchmark-only dependency):
- ``numpy``: the vectorised O(N²) sum of NumPy vortex codes, in blocks of target rows so that the
  (rows × N) temporaries stay near 64 MB;
- ``numba``, ``numba-fastmath``: ``@njit(parallel=True)`` with ``prange`` over targets and a plain
  inner loop over sources, with and without ``fastmath=True``. Compile time is excluded (one warm-up
  call each).

Every implementation is timed in rounds (one call of each per round, in turn), so that the load of a
shared machine falls on all of them alike, and the median over rounds is reported as pair
interactions per second (N² per call, counting the N self-pairs that contribute nothing). The
speed-up of Rust is the median of the per-round ratios. Each peer's result is checked against the
Rust one. The flop rate counts 11 flops per pair for the plain formula (2 subtractions, 2 squares,
2 additions, 1 division, 2 products and 2 accumulations); the peak is measured by
scripts/peak_flops.c or given with --peak-gflops.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import time

import numpy as np

import aeroharvest as ah
from aeroharvest import _core

FLOPS_PER_PAIR = 11
INV_TWO_PI = 1.0 / (2.0 * np.pi)


def numpy_self(points: np.ndarray, gamma: np.ndarray, delta: float, block_bytes: float = 64e6) -> np.ndarray:
    """The usual vectorised NumPy sum, in row blocks (m/s)."""
    x, y = points[:, 0], points[:, 1]
    n = x.size
    rows = max(1, int(block_bytes / (8 * n)))
    out = np.empty((n, 2))
    d2 = delta * delta
    for a in range(0, n, rows):
        b = min(n, a + rows)
        dx = x[a:b, None] - x[None, :]
        dy = y[a:b, None] - y[None, :]
        r2 = dx * dx + dy * dy + d2
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(r2 > 0.0, gamma[None, :] / r2, 0.0)
        out[a:b, 0] = (w * dy).sum(axis=1) * INV_TWO_PI
        out[a:b, 1] = -(w * dx).sum(axis=1) * INV_TWO_PI
    return out


def numba_kernels():
    """The usual numba kernel, with and without fastmath (None if numba is missing)."""
    try:
        import numba
    except ImportError:
        return {}

    def make(fastmath: bool):
        @numba.njit(parallel=True, fastmath=fastmath, cache=False)
        def kernel(x, y, g, d2, out):
            n = x.shape[0]
            for i in numba.prange(n):
                ui = 0.0
                vi = 0.0
                xi = x[i]
                yi = y[i]
                for k in range(n):
                    dx = xi - x[k]
                    dy = yi - y[k]
                    w = g[k] / (dx * dx + dy * dy + d2)  # δ > 0: the self-pair adds 0
                    ui += w * dy
                    vi -= w * dx
                out[i, 0] = ui * INV_TWO_PI
                out[i, 1] = vi * INV_TWO_PI

        def call(points, gamma, delta):
            out = np.empty((points.shape[0], 2))
            kernel(np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1]), gamma, delta * delta, out)
            return out

        return call

    return {"numba": make(False), "numba-fastmath": make(True)}


def cloud(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A wake-like cloud: a strip 0.05 m high, one vortex per 4 mm along x, random-sign circulations."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 4e-3 * n, n)
    pts = np.column_stack([x + 1e-4 * rng.standard_normal(n), 0.05 * rng.random(n)])
    gamma = 1e-2 * rng.standard_normal(n)
    return pts, gamma


def timed(f, *args) -> tuple[float, float, np.ndarray]:
    """Wall time, process CPU time (summed over threads) and the result of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    r = f(*args)
    return time.perf_counter() - t0, time.process_time() - c0, r


def peak_gflops() -> float | None:
    """Measured AVX-512 FMA peak of all cores (GFLOP/s), via scripts/peak_flops.c, or None."""
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peak_flops.c")
    exe = "/tmp/aeroharvest_peak_flops"
    try:
        subprocess.run(["gcc", "-O2", "-mavx512f", "-mfma", src, "-o", exe], check=True, capture_output=True)
        out = subprocess.run([exe], check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    print("  " + out.strip())
    per_core = float(out.split("peak")[1].split("GFLOP")[0])
    return per_core * (os.cpu_count() or 1)


_PATH_PROBE = """
import sys, time, numpy as np, aeroharvest as ah
n, delta, repeats = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rng = np.random.default_rng(0)
pts, g = rng.uniform(0, 1, (n, 2)), rng.standard_normal(n)
ah.self_induced_velocity(pts, g, delta, method="direct")
cpu = []
for _ in range(repeats):
    c0 = time.process_time()
    ah.self_induced_velocity(pts, g, delta, method="direct")
    cpu.append(time.process_time() - c0)
print(min(cpu))
"""


def per_path(n: int, delta: float, repeats: int, peak_core: float | None) -> None:
    """Every SIMD path on one thread, in pairs per CPU-second (best of `repeats`)."""
    import sys

    print(f"\n  SIMD paths, one thread (RAYON_NUM_THREADS=1), N = {n}, best of {repeats}, process CPU time")
    print(f"  {'path':>11} {'pairs/cpu-s':>11} {'GFLOP/s':>8} {'% core peak':>11}")
    for path in ["scalar", "avx2", "avx512-div", "avx512"]:
        env = dict(os.environ, RAYON_NUM_THREADS="1", AEROHARVEST_SIMD=path)
        out = subprocess.run(
            [sys.executable, "-c", _PATH_PROBE, str(n), str(delta), str(repeats)],
            env=env, check=True, capture_output=True, text=True,
        ).stdout
        rate = n * n / float(out)
        gf = rate * FLOPS_PER_PAIR / 1e9
        pk = f"{100 * gf / peak_core:10.1f}%" if peak_core else "        n/a"
        print(f"  {path:>11} {rate:>11.3e} {gf:>8.1f} {pk}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 5000, 20000])
    ap.add_argument("--repeats", type=int, default=7, help="rounds per size (median reported)")
    ap.add_argument("--numpy-max", type=int, default=20000, help="skip NumPy above this N")
    ap.add_argument("--numpy-repeats", type=int, default=3, help="rounds that include NumPy (it is slow)")
    ap.add_argument("--delta", type=float, default=1e-3, help="Krasny core (m)")
    ap.add_argument("--peak-gflops", type=float, default=None, help="machine peak; measured if omitted")
    ap.add_argument("--paths", action="store_true", help="also time every SIMD path on one thread")
    args = ap.parse_args()

    model = next(
        (ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")),
        platform.processor(),
    )
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}  {model}, {os.cpu_count()} cores")
    flags = next((ln for ln in open("/proc/cpuinfo") if ln.startswith("flags")), "").split()
    simd = getattr(_core, "simd_level", None)
    simd = simd() if simd else (
        f"auto (cpu has avx512f: {'avx512f' in flags}, avx2+fma: {'avx2' in flags and 'fma' in flags}; "
        f"AEROHARVEST_SIMD={os.environ.get('AEROHARVEST_SIMD', 'unset')})"
    )
    print(f"  aeroharvest {ah.__version__}, rayon threads {_core.thread_count()}, SIMD {simd}, numpy {np.__version__}")
    print(f"  load average before the run: {os.getloadavg()[0]:.2f} (1 min)")
    peak = args.peak_gflops or peak_gflops()

    def rust(points, gamma, delta):
        # The direct sum, never the FMM that method="auto" picks for large sets.
        return ah.self_induced_velocity(points, gamma, delta, method="direct")

    impls = {"rust": rust, "numpy": numpy_self, **numba_kernels()}
    try:
        import numba

        print(f"  numba {numba.__version__}, threads {numba.get_num_threads()}")
    except ImportError:
        print("  numba not installed: numba peers skipped")
    # Warm-up (numba compiles here, excluded from the timings).
    p0, g0 = cloud(256, 1)
    for f in impls.values():
        f(p0, g0, args.delta)

    print(f"\n  delta = {args.delta} m, {args.repeats} rounds, medians; pairs/s = N^2 / time")
    print("  pairs/cpu-s = N^2 / process CPU time (all threads): efficiency, less sensitive to other load")
    print(f"  {'N':>7} {'impl':>15} {'time (s)':>10} {'pairs/s':>10} {'pairs/cpu-s':>11} {'GFLOP/s':>8} "
          f"{'% peak':>7} {'rust x':>7} {'max rel err':>11}")
    for n in args.sizes:
        pts, g = cloud(n)
        names = [k for k in impls if not (k == "numpy" and n > args.numpy_max)]
        times = {k: [] for k in names}
        cpu = {k: [] for k in names}
        rust_t = {k: [] for k in names}
        results = {}
        for r in range(args.repeats):
            for k in names:
                if k == "numpy" and r >= args.numpy_repeats:
                    continue
                t, c, res = timed(impls[k], pts, g, args.delta)
                times[k].append(t)
                cpu[k].append(c)
                results[k] = res
            for k in names:  # the Rust time of the same round, for the ratio
                if len(rust_t[k]) < len(times[k]):
                    rust_t[k].append(times["rust"][-1])
        ref = results["rust"]
        scale = np.abs(ref).max()
        for k in names:
            t = statistics.median(times[k])
            rate = n * n / t
            cpu_rate = n * n / statistics.median(cpu[k])
            gf = rate * FLOPS_PER_PAIR / 1e9
            pk = f"{100 * gf / peak:6.1f}%" if peak else "    n/a"
            ratio = statistics.median(tk / tr for tk, tr in zip(times[k], rust_t[k]))
            err = np.abs(results[k] - ref).max() / scale
            print(f"  {n:>7} {k:>15} {t:>10.4f} {rate:>10.3e} {cpu_rate:>11.3e} {gf:>8.1f} {pk:>7} "
                  f"{ratio:>7.2f} {err:>11.1e}")
    if args.paths:
        per_path(10_000, args.delta, 5, peak / (os.cpu_count() or 1) if peak else None)


if __name__ == "__main__":
    main()
