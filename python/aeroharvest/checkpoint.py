"""Checkpoints of one long simulation: everything needed to continue it bit for bit.

A checkpoint holds the case, the records so far, Hamming's history (last four states, three slopes,
the last predictor and corrector), the wake (positions, circulations, shedding plate and step), the
bound circulations and poses of the last time level, and the wake snapshots taken so far. It is one
NetCDF-4 file written atomically (temporary file, fsync, rename), so a crash never leaves a partial
checkpoint behind.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ._version import __version__
from .aero import WakeSnapshot
from .integrity import verified_bytes, write_netcdf
from .results import VARIABLES, ResultFileError

FORMAT_MARK = "aeroharvest-checkpoint-1"
#: A run's checkpoint sits beside its result: ``r.nc`` → ``r.checkpoint.nc``.
SUFFIX = ".checkpoint.nc"
_REQUIRED = ("hamming_y", "hamming_f", "wake_x", "wake_y", "wake_gamma", "wake_plate", "wake_step", "gamma", "poses",
             "far_gamma", "state_scale", "iterations")


class CheckpointError(ValueError):
    """A checkpoint that is missing, truncated, corrupted or not an aeroharvest checkpoint."""


@dataclass
class RunState:
    case: dict
    step: int
    records: dict[str, np.ndarray]
    iterations: np.ndarray
    hamming_y: np.ndarray
    hamming_f: np.ndarray
    hamming_pc: np.ndarray | None
    wake: tuple
    gamma: np.ndarray
    poses: np.ndarray
    far: np.ndarray
    scale: np.ndarray
    snapshots: list = field(default_factory=list)
    #: the aeroharvest version that wrote the checkpoint ("" for checkpoints written before 0.2.1)
    version: str = ""


def checkpoint_for(result: Path) -> Path:
    """The checkpoint beside a result file (``r.nc`` → ``r.checkpoint.nc``)."""
    return result.with_name(result.stem + SUFFIX)


def result_for(checkpoint: Path) -> Path:
    """The result file a checkpoint belongs to (the inverse of :func:`checkpoint_for`)."""
    return checkpoint.with_name(checkpoint.name[: -len(SUFFIX)] + ".nc")


def is_checkpoint(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a regular file holding an aeroharvest checkpoint: its checksum trailer
    verified first (damaged HDF5 can hang the library that parses it, and a FIFO would block), then
    its format attribute."""
    path = Path(path)
    if not path.is_file():
        return False
    try:
        body = verified_bytes(path, "required")
        with xr.open_dataset(io.BytesIO(body), engine="h5netcdf") as ds:
            return ds.attrs.get("format") == FORMAT_MARK
    except Exception:  # no or a bad trailer, not NetCDF-4, unreadable: not a checkpoint  # noqa: BLE001
        return False


def save_checkpoint(path: str | os.PathLike, st: RunState) -> Path:
    """Write ``st`` to ``path`` atomically."""
    path = Path(path)
    data = {name: (("time", "harvester"), arr) for name, arr in st.records.items()}
    data["iterations"] = (("time",), st.iterations)
    data["hamming_y"] = (("hist_y", "harvester", "state"), st.hamming_y)
    data["hamming_f"] = (("hist_f", "harvester", "state"), st.hamming_f)
    if st.hamming_pc is not None:
        data["hamming_pc"] = (("pc", "harvester", "state"), st.hamming_pc)
    wx, wy, wg, wp, ws = st.wake
    data.update(
        wake_x=(("vortex",), wx), wake_y=(("vortex",), wy), wake_gamma=(("vortex",), wg),
        wake_plate=(("vortex",), wp.astype(np.int64)), wake_step=(("vortex",), ws.astype(np.int64)),
        gamma=(("bound",), st.gamma), poses=(("harvester", "pose"), st.poses),
        far_gamma=(("harvester",), st.far),
        state_scale=(("state",), st.scale),
    )
    for i, (step, t, w) in enumerate(st.snapshots):
        for name in ("x", "y", "gamma", "plate", "step"):
            arr = getattr(w, name)
            data[f"snap{i}_{name}"] = ((f"snap{i}_vortex",), arr.astype(np.int64) if arr.dtype.kind in "iu" else arr)
    ds = xr.Dataset(data)
    ds.attrs.update(
        format=FORMAT_MARK,
        case=json.dumps(st.case),
        step=int(st.step),
        snapshot_steps=json.dumps([[int(s), float(t)] for s, t, _ in st.snapshots]),
        aeroharvest_version=__version__,
    )
    return write_netcdf(ds, path)


def load_checkpoint(path: str | os.PathLike) -> RunState:
    """Read a checkpoint; anything damaged or foreign raises :class:`CheckpointError`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        body = verified_bytes(path, "required")  # checked before HDF5, which can hang on damage
    except ResultFileError as exc:
        msg = str(exc)
        head = str(path) if msg.startswith(str(path)) else ""  # the path as it is ("result.checkpoint.nc")
        raise CheckpointError(head + msg[len(head):].replace("result", "checkpoint")) from None
    try:
        ds = xr.load_dataset(io.BytesIO(body), engine="h5netcdf")
    except Exception as exc:  # damaged HDF5 raises many types  # noqa: BLE001
        raise CheckpointError(f"{path}: not a readable NetCDF-4 checkpoint ({type(exc).__name__}: {exc})") from None
    fmt = ds.attrs.get("format")
    if fmt != FORMAT_MARK:
        if isinstance(fmt, str) and fmt.startswith("aeroharvest-result"):  # a run's result, not its checkpoint
            what = ("a sweep point file, not a checkpoint" if "sweep_point" in ds.attrs else
                    "a result, not a checkpoint: resume reads the file a run was given as simulate's "
                    "checkpoint= (`aeroharvest run` keeps its *.checkpoint.nc once finished only with "
                    "--keep-checkpoint)")
            raise CheckpointError(f"{path}: {what}")
        said = "format attribute missing" if fmt is None else f"format {fmt!r}"
        raise CheckpointError(f"{path}: not an aeroharvest checkpoint ({said})")
    missing = [v for v in _REQUIRED if v not in ds]
    if missing:
        raise CheckpointError(f"{path}: incomplete checkpoint, missing {missing}")
    try:
        case = json.loads(ds.attrs["case"])
        step = int(ds.attrs["step"])
        snaps_meta = json.loads(ds.attrs["snapshot_steps"])
    except (KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: damaged checkpoint attributes ({exc})") from None
    records = {name: ds[name].values for name in VARIABLES}
    if any(v.shape[0] != step + 1 for v in records.values()) or ds["iterations"].shape[0] != step + 1:
        raise CheckpointError(f"{path}: records do not match the checkpoint step {step}")
    snapshots = []
    for i, (s, t) in enumerate(snaps_meta):
        w = WakeSnapshot(*(ds[f"snap{i}_{n}"].values for n in ("x", "y", "gamma", "plate", "step")))
        snapshots.append((s, t, WakeSnapshot(w.x, w.y, w.gamma, w.plate.astype(np.uint32), w.step.astype(np.uint32))))
    return RunState(
        case=case,
        step=step,
        records=records,
        iterations=ds["iterations"].values.astype(np.int32),
        hamming_y=ds["hamming_y"].values,
        hamming_f=ds["hamming_f"].values,
        hamming_pc=ds["hamming_pc"].values if "hamming_pc" in ds else None,
        wake=(ds["wake_x"].values, ds["wake_y"].values, ds["wake_gamma"].values,
              ds["wake_plate"].values.astype(np.uint32), ds["wake_step"].values.astype(np.uint32)),
        gamma=ds["gamma"].values,
        poses=np.ascontiguousarray(ds["poses"].values),
        far=np.ascontiguousarray(ds["far_gamma"].values),
        scale=ds["state_scale"].values,
        snapshots=snapshots,
        version=str(ds.attrs.get("aeroharvest_version", "")),
    )
