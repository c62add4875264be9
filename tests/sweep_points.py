"""Cheap, picklable point functions for the sweep tests (module level, so spawn workers import them).

Each takes a sweep point's ``params`` (see aeroharvest.sweep) and returns an xarray Dataset, like the
real ``aeroharvest.sweep.run_point`` does.
"""

from __future__ import annotations

import os
import time

import numpy as np
import xarray as xr
from aeroharvest.case import Case


def _plates(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """Vortex points (M, 2) and a circulation per point of every plate of the case's layout at rest."""
    layout = case.layout()
    pts, gam = [], []
    for h, (x, y) in zip(layout.harvesters, layout.positions):
        s_vp, _ = h.lattice(case.panels)
        pts.append(np.column_stack([x + s_vp, np.full_like(s_vp, y)]))
        # An elliptic-like loading scaled by the speed: a smooth, case-dependent input.
        gam.append(case.speed * h.b * np.sqrt(np.clip(1.0 - (s_vp - s_vp.mean()) ** 2 / h.b**2, 0.0, None)))
    return np.vstack(pts), np.concatenate(gam)


def kernel_point(params: dict) -> xr.Dataset:
    """A real computation through the Rust core: velocities induced by the plates' vortex sheets at
    points one chord downstream, reduced to a few outputs (scalar and per harvester)."""
    from aeroharvest import _core, induced_velocity

    case = Case.from_dict(params["case"])
    src, gam = _plates(case)
    layout = case.layout()
    tgt = src + np.array([2.0 * layout.harvesters[0].chord, 0.0])
    uv = induced_velocity(tgt, src, gam, delta=case.data["numerics"]["delta"] if case.data["numerics"]["delta"] != "auto" else 0.01)
    k = case.n
    per = np.array_split(np.hypot(uv[:, 0], uv[:, 1]), k)
    return xr.Dataset(
        {
            "speed_sum": ((), float(np.sum(uv)), {"units": "m/s"}),
            "downwash": ("harvester", np.array([float(p.mean()) for p in per]), {"units": "m/s"}),
            "field": (("target", "component"), uv, {"units": "m/s"}),
        },
        attrs={"status": "completed", "threads": int(_core.thread_count())},
    )


def slow_point(params: dict) -> xr.Dataset:
    """kernel_point after a pause (seconds in the env variable SWEEP_TEST_SLEEP), so a test can kill
    the sweep while some points are written and some are not."""
    time.sleep(float(os.environ.get("SWEEP_TEST_SLEEP", "0.2")))
    return kernel_point(params)


def slow_above_nine(params: dict) -> xr.Dataset:
    """kernel_point at once below 9 m/s, after 30 s from 9 m/s on: a sweep interrupted with points
    finished and points in flight."""
    if params["case"]["flow"]["speed"] >= 9.0:
        time.sleep(30.0)
    return kernel_point(params)


def failing_point(params: dict) -> xr.Dataset:
    """Fails for speeds above 9 m/s, like a diverging run; works otherwise."""
    case = Case.from_dict(params["case"])
    if case.speed > 9.0:
        raise FloatingPointError(f"diverged at speed {case.speed}")
    return kernel_point(params)


def threads_point(params: dict) -> xr.Dataset:
    """Reports the worker's RAYON_NUM_THREADS and rayon pool size."""
    from aeroharvest import _core

    return xr.Dataset(
        {"rayon_threads": ((), int(_core.thread_count())), "pid": ((), os.getpid())},
        attrs={"env": os.environ.get("RAYON_NUM_THREADS", "")},
    )


def not_a_dataset(params: dict):
    return 42


def crashing_point(params: dict) -> xr.Dataset:
    """Kills its worker process (like a segfault or the OOM killer) at 9.5 m/s; works otherwise."""
    case = Case.from_dict(params["case"])
    if case.speed == 9.5:
        os._exit(13)
    time.sleep(0.2)
    return kernel_point(params)
