"""Simulation results as an xarray Dataset, written to and read from NetCDF-4 (h5netcdf).

The Dataset carries every input in its ``case`` attribute (JSON), so a saved file alone can rerun the
case, and a ``status`` attribute that says whether the run completed or why it stopped.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

VARIABLES = {
    "h": ("m", "plunge of the reference point (positive down)"),
    "theta": ("rad", "pitch (positive nose-up)"),
    "V": ("V", "voltage across the load resistance"),
    "hdot": ("m/s", "plunge rate"),
    "thetadot": ("rad/s", "pitch rate"),
    "lift": ("N/m", "aerodynamic force along +y per unit span"),
    "moment": ("N m/m", "aerodynamic moment about the reference point (nose-up) per unit span"),
    "power": ("W", "electrical power V^2/R of the whole harvester (its span), not per unit span"),
    "bound_circulation": ("m^2/s", "total bound circulation of the plate (clockwise positive)"),
    "wake_circulation": ("m^2/s", "total circulation of the plate's wake (clockwise positive)"),
}

REQUIRED = tuple(VARIABLES) + ("iterations",)
FORMAT_MARK = "aeroharvest-result-1"


class ResultFileError(ValueError):
    """A result file that is missing, truncated, corrupted or not an aeroharvest result."""


class Result:
    """The outcome of a simulation, backed by an :class:`xarray.Dataset` (``.ds``).

    ``ds`` has the time histories h (m), theta (rad), V (V), hdot (m/s), thetadot (rad/s), lift (N/m),
    moment (N m/m), power (W), bound_circulation and wake_circulation (m²/s) on (time (s), harvester),
    each with ``units`` and ``long_name``; the wake snapshots asked for (wake_x, wake_y (m), wake_gamma
    (m²/s) on (snapshot, vortex)); and every input in ``attrs["case"]`` (:attr:`case`), with their
    units in ``attrs["case_units"]`` (JSON, by key: :data:`CASE_UNITS`). ``Result["h"]`` is ``ds["h"]``.
    """

    def __init__(self, ds: xr.Dataset) -> None:
        if not isinstance(ds, xr.Dataset):
            raise TypeError(f"Result wraps an xarray Dataset (of simulate, or Result.load), got {type(ds).__name__}")
        self.ds = ds
        #: wall time (s) of the call that computed it, in all and in the Rust core (``total``,
        #: ``core``, ``steps``): set by simulate and resume; None for a result loaded from a file
        self.timing = None

    def __repr__(self) -> str:
        a, k, n = self.ds.attrs, self.ds.sizes.get("harvester"), self.ds.sizes.get("time")
        steps = a.get("steps_completed")
        # a Dataset cut with .isel/.sel keeps the whole run's steps_completed: say both
        span = (f"{steps} steps" if steps is None or n is None or n == int(steps) + 1
                else f"{n} samples of a {steps}-step run")
        return f"Result({k} harvester{'' if k == 1 else 's'}, {span}, status={a.get('status')!r})"

    def __getitem__(self, name: str) -> xr.DataArray:
        return self.ds[name]

    @property
    def case(self) -> dict:
        """Every input of the run, as the simulator resolved it (units by key in
        ``ds.attrs["case_units"]``): the arguments of :func:`aeroharvest.simulate` with defaults
        filled in (``dt``, ``delta``, ``min_gap`` the values used), the layout as a dict (positions
        and harvesters; :func:`aeroharvest.simulate.layout_from_dict` makes it a Layout again) and
        the circuit as the integrator chosen per harvester (``circuit_exact``), so not a keyword
        set to pass back to simulate as it is."""
        return json.loads(self.ds.attrs["case"])

    @property
    def completed(self) -> bool:
        """True when the run reached its last step; a run that stopped itself (diverged, a bound,
        touching plates) says why in ``ds.attrs["status"]``."""
        return self.ds.attrs.get("status") == "completed"

    def mean_power(
        self, window: tuple[float, float] | float | None = None, whole_cycles: bool | None = None
    ) -> xr.DataArray:
        """Mean electrical power V²/R (W) per harvester over a time window.

        ``window`` is (t0, t1) in seconds, or a float: the last that many seconds; by default the
        last quarter of the run. It must lie within the run. The average is taken over the whole
        cycles of the voltage inside the window (between the first and last upward, or downward,
        crossings of its mean, whichever span more cycles; the mean of the two averages when they span
        as many), which removes the bias of a partial
        cycle for any periodic V; for the detected steady window of the
        limit cycle, use :func:`aeroharvest.analysis.mean_power`.

        ``whole_cycles``: None (default) takes whole cycles where the window holds at least one and
        otherwise the plain mean of its samples, with a UserWarning; True insists on whole cycles (a
        window holding less than one whole voltage cycle of an oscillating harvester is a
        ValueError); False gives the plain mean of the samples. Anything else is a TypeError. The
        result's ``long_name`` says which mean each value is, and its coordinate ``power_cycles``
        counts the whole cycles averaged per harvester (0: the plain mean, exact for a constant power).
        """
        import warnings

        from . import analysis, checks

        whole_cycles = checks.flag("whole_cycles", whole_cycles, allow_none=True)
        t = self.ds["time"].values
        span = float(t[-1] - t[0])
        if window is None:
            t0, t1 = t[0] + 0.75 * span, t[-1]
        elif np.ndim(window) == 0:
            w = checks.real("window", window, 0.0, span, unit="s (the run's length)", lo_open=True)
            t0, t1 = t[-1] - w, t[-1]
        else:
            try:
                t0, t1 = (float(x) for x in window)
            except (TypeError, ValueError):
                raise ValueError(f"window must be a number of seconds or a pair (t0, t1) in s, got {window!r}") from None
            slack = 1e-9 * max(span, 1e-300)
            if not (t[0] - slack <= t0 < t1 <= t[-1] + slack):
                raise ValueError(
                    f"window must have t0 < t1 within the run ({t[0]:.6g}, {t[-1]:.6g}) s, got ({t0}, {t1})"
                )
        mp, said = analysis._mean_power(self.ds, window=(float(t0), float(t1)), whole_cycles=whole_cycles)
        if said:  # the fallback to a plain mean, said where the caller asked for it
            warnings.warn(said, UserWarning, stacklevel=2)
        # 0 cycles: the plain mean, of a partial cycle or of a constant power (exact then)
        plain = np.asarray(mp.cycles, dtype=np.int64) == 0
        span_s = f"{mp.window[0]:.4g}..{mp.window[1]:.4g} s"  # the samples' bounds, as the warning says
        if whole_cycles is False:
            long_name = f"mean power, plain mean of the samples in {span_s}"
        elif plain.all():
            why = "less than one whole voltage cycle in it" if np.any(mp.partial) else "a constant power"
            long_name = f"mean power, plain mean of the samples in {span_s}: {why}"
        elif plain.any():
            idx = ", ".join(str(int(h)) for h in self.ds["harvester"].values[plain])
            long_name = (f"mean power over the whole cycles in {span_s}; for harvester(s) {idx} the plain mean of "
                         "the samples (less than one whole cycle in it, or a constant power)")
        else:
            long_name = f"mean power over the whole cycles in {span_s}"
        return xr.DataArray(
            mp.per_harvester,
            coords={"harvester": ("harvester", self.ds["harvester"].values, dict(self.ds["harvester"].attrs)),
                    "power_cycles": ("harvester", np.asarray(mp.cycles, dtype=np.int64),
                                     {"units": "1", "long_name": "whole voltage cycles averaged (0: the plain mean)"})},
            dims=("harvester",),
            name="mean_power",
            attrs={"units": "W", "long_name": long_name},
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write NetCDF-4 atomically (a unique temporary file, then rename; nothing half-written is
        left on failure) with the sha256 trailer that the readers check.

        A directory that does not exist (or is not a directory) is an error naming ``path``, as is
        any failure to create the temporary file beside it."""
        from .integrity import write_netcdf

        given, path = path, Path(path)
        if not path.name:  # "" and "." (a directory is an IsADirectoryError below, as the OS says)
            raise ValueError(f"path must name a file, got {os.fspath(given)!r}")
        parent = path.parent
        if not parent.is_dir():
            what = "does not exist" if not parent.exists() else "is not a directory"
            cls = FileNotFoundError if not parent.exists() else NotADirectoryError
            raise cls(errno.ENOENT if cls is FileNotFoundError else errno.ENOTDIR,
                      f"cannot save the result: its directory {str(parent)!r} {what}", str(path))
        try:
            return write_netcdf(self.ds, path, invalid_netcdf=False)
        except OSError as e:
            # the temporary file beside path ('.name.XXXX.tmp') is an implementation detail: name path
            tmp = Path(e.filename).name if isinstance(e.filename, (str, os.PathLike)) else ""
            if tmp.startswith(f".{path.name}.") and tmp.endswith(".tmp") and e.errno is not None:
                raise type(e)(e.errno, f"cannot save the result to {str(path)!r}: {e.strerror}", str(path)) from None
            raise

    @classmethod
    def load(cls, path: str | os.PathLike) -> Result:
        """Read a result written by :meth:`save`; a truncated or foreign file raises ResultFileError."""
        import io

        from .integrity import verified_bytes

        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"{path}: no such result file")
        body = verified_bytes(path, "auto")  # before HDF5 sees a damaged file (it can hang on some)
        try:
            ds = xr.load_dataset(io.BytesIO(body) if body is not None else path, engine="h5netcdf")
        except Exception as exc:  # h5py/h5netcdf raise many types for damaged files  # noqa: BLE001
            raise ResultFileError(f"{path}: not a readable NetCDF-4 file ({type(exc).__name__}: {exc})") from None
        from .checkpoint import (
            FORMAT_MARK as CHECKPOINT_MARK,  # here: checkpoint imports this module
        )

        if ds.attrs.get("format") == CHECKPOINT_MARK:
            try:
                finished = int(ds.attrs["step"]) == json.loads(ds.attrs["case"])["steps"]
            except (KeyError, TypeError, ValueError):
                finished = False
            if finished:  # kept by --keep-checkpoint
                raise ResultFileError(f"{path}: the checkpoint of a finished run, not a result (the result is "
                                      f"beside it; `aeroharvest run --resume --steps N --out {path.parent}` extends "
                                      f"the run, or aeroharvest.resume)")
            raise ResultFileError(f"{path}: a checkpoint of an unfinished run, not a result; finish the run with "
                                  f"`aeroharvest run --resume --out {path.parent}` (or aeroharvest.resume)")
        point = "sweep_point" in ds.attrs  # a sweep's point file: its outputs, a whole result only if asked
        missing = [v for v in REQUIRED if v not in ds]
        if point and (ds.attrs.get("format") != FORMAT_MARK or missing):
            raise ResultFileError(f"{path}: a sweep point file holding the sweep's outputs, not a whole simulation "
                                  "result; list \"result\" in the sweep's outputs to keep whole results (simulation "
                                  "sweeps), or read the sweep's index.nc")
        if ds.attrs.get("format") != FORMAT_MARK:
            raise ResultFileError(f"{path}: not an aeroharvest result (format attribute missing)")
        if missing:
            raise ResultFileError(f"{path}: incomplete result, missing variables {missing}")
        _check_content(path, ds)
        return cls(ds)


def _check_content(path: Path, ds: xr.Dataset) -> None:
    """What the analysis and figures rely on and a hand-edited copy may have lost: the case (JSON,
    with the layout's positions), a time that increases, and SI units (a variable converted to mm
    but read as m would be drawn 1000× too large; see ``_SCALED_UNITS``)."""
    try:
        case = json.loads(ds.attrs["case"])
    except KeyError:
        raise ResultFileError(f"{path}: the attribute 'case' (the run's inputs, JSON) is missing; the figures and "
                              "the analysis need its layout") from None
    except (TypeError, ValueError) as e:
        raise ResultFileError(f"{path}: the attribute 'case' is not valid JSON ({e})") from None
    layout = case.get("layout") if isinstance(case, dict) else None
    if not isinstance(layout, dict) or "positions" not in layout:
        raise ResultFileError(f"{path}: the attribute 'case' holds no layout positions (case['layout']['positions'])")
    from .analysis import _completed  # here: analysis imports this module

    try:
        t = np.asarray(ds["time"].values[:_completed(ds)], dtype=float)
    except (TypeError, ValueError):
        raise ResultFileError(f"{path}: the attribute 'steps_completed' is not a whole number "
                              f"({ds.attrs.get('steps_completed')!r})") from None
    if t.size > 1 and not np.all(np.diff(t) > 0):
        i = int(np.flatnonzero(~(np.diff(t) > 0))[0])
        raise ResultFileError(f"{path}: time does not increase (sample {i + 1}: {float(t[i + 1])!r} s after {float(t[i])!r} s)")
    for name, scaled in _SCALED_UNITS.items():
        got = ds[name].attrs.get("units") if name in ds.variables else None
        if isinstance(got, str) and got.strip() in scaled:
            si = "s" if name == "time" else VARIABLES[name][0]
            raise ResultFileError(f"{path}: {name} is in {got!r}, not {si!r}: aeroharvest reads results in the SI "
                                  f"units it writes; convert it back, or read the file with xarray")


#: Per variable the figures and analysis read (time, and VARIABLES in their SI units): the scaled
#: units a hand-converted copy may carry (a copy in mm read as m would be drawn 1000× too large). Other spellings of SI (meter,
#: second) are accepted.
_SCALED_UNITS = {
    "time": {"ms", "millisecond", "milliseconds", "us", "µs", "min", "minute", "minutes", "h", "hour"},
    "h": {"mm", "millimeter", "millimetre", "cm", "centimeter", "centimetre", "um", "µm", "km", "in"},
    "theta": {"deg", "degree", "degrees", "°", "mrad"},
    "V": {"mV", "kV", "millivolt"},
    "hdot": {"mm/s", "cm/s", "mm s-1", "km/h"},
    "thetadot": {"deg/s", "degree/s", "°/s", "deg s-1"},
    "power": {"mW", "µW", "uW", "kW", "milliwatt", "microwatt"},
}


#: What the analysis and plotting functions take as a run's result: its Dataset, or the Result around it.
ResultLike = xr.Dataset | Result


#: Global attributes aeroharvest writes itself (results, sweeps, post-flutter), which simulate(attrs=...)
#: may not set.
RESERVED_ATTRS = ("Conventions", "format", "case", "status", "steps_completed", "aeroharvest_version", "sign_conventions",
                  "sweep_point", "point_function", "sweep_params", "payload_sha256", "run_stopped", "postflutter_spec",
                  "postflutter_wall_s")


def _input_coords(case: dict) -> dict:
    """Scalar (and per-harvester) coordinates of a run's main inputs, each with units and long_name."""
    out = {key: ((), case[key], {"units": units, "long_name": long_name})
           for key, units, long_name in (("speed", "m/s", "free-stream speed U∞"), ("dt", "s", "time step"),
                                         ("panels", "1", "elements per plate N"),
                                         ("delta", "m", "Krasny core at wake vortices"),
                                         ("rho", "kg/m^3", "air density"))}
    out["load_resistance"] = ("harvester", np.array([float(h["R"]) for h in case["layout"]["harvesters"]]),
                              {"units": "ohm", "long_name": "load resistance R of each harvester's circuit"})
    return out


#: The units of the numbers in a result's ``case`` attribute (the inputs of ``simulate``), by key;
#: "layout.harvesters[].<field>" for each harvester's parameters (harvester.UNITS). Written beside
#: the case as the ``case_units`` attribute (an audit: the case's ~30 numbers had no units).
CASE_UNITS: dict[str, str] = {
    "layout.positions": "m (rest x, y of each harvester's reference point)",
    "speed": "m/s", "steps": "1", "panels": "1 (elements per plate)", "dt": "s", "delta": "m",
    "delta_plate": "m", "rho": "kg/m^3", "q0": "[m, rad, V] per harvester (h, theta, V)",
    "qdot0": "[m/s, rad/s] per harvester (hdot, thetadot)", "tol": "1 (relative)", "max_iterations": "1",
    "snapshots": "1 (step numbers)", "max_plunge": "m", "max_pitch": "rad", "min_gap": "m",
    "circuit_exact": "1 (per harvester: the exact circuit integrator)", "wake_solver": "1 (a name)",
    "wake_tol": "1 (relative)", "wake_chords": "chords, downstream of each plate (null: the whole wake)",
}


def case_units(case: dict) -> dict[str, str]:
    """The units of the keys of ``case`` (a result's inputs) that :data:`CASE_UNITS` and the
    harvester's UNITS know; the others (e.g. a caller's ``attrs``) are left out."""
    from .harvester import UNITS as HARVESTER_UNITS

    out = {k: u for k, u in CASE_UNITS.items() if k.split(".")[0] in case}
    for field in {f for h in case.get("layout", {}).get("harvesters", []) for f in h}:
        if field in HARVESTER_UNITS:
            out[f"layout.harvesters[].{field}"] = HARVESTER_UNITS[field]
    return dict(sorted(out.items()))


def build_dataset(
    time: np.ndarray,
    records: dict[str, np.ndarray],
    iterations: np.ndarray,
    snapshots: list[tuple[int, float, object]],
    case: dict,
    status: str,
    version: str,
) -> xr.Dataset:
    """Assemble the Dataset from recorded arrays (time rows, harvester columns)."""
    k = records["h"].shape[1]
    data = {
        name: (("time", "harvester"), records[name], {"units": u, "long_name": ln})
        for name, (u, ln) in VARIABLES.items()
    }
    data["iterations"] = (("time",), iterations, {"units": "1", "long_name": "coupling iterations of the step"})
    pos = np.asarray(case["layout"]["positions"], dtype=float).reshape(k, 2)
    coords = {
        "time": ("time", time, {"units": "s", "long_name": "time"}),
        "harvester": ("harvester", np.arange(k), {"units": "1", "long_name": "harvester index (the case's layout order)"}),
        # which harvester is where: the rest position of each plate's reference point (elastic axis)
        "x_ref": ("harvester", pos[:, 0], {"units": "m", "long_name": "rest x of the reference point (downstream)"}),
        "y_ref": ("harvester", pos[:, 1], {"units": "m", "long_name": "rest y of the reference point (up)"}),
        # the main inputs, labelled and with units for any NetCDF tool (the whole case is the `case`
        # attribute, JSON)
        **_input_coords(case),
    }
    if snapshots:
        size = max(len(s[2].x) for s in snapshots)
        wx = np.full((len(snapshots), size), np.nan)
        wy = np.full_like(wx, np.nan)
        wg = np.full_like(wx, np.nan)
        wp = np.full((len(snapshots), size), -1, dtype=np.int32)
        for i, (_, _, w) in enumerate(snapshots):
            n = len(w.x)
            wx[i, :n], wy[i, :n], wg[i, :n], wp[i, :n] = w.x, w.y, w.gamma, w.plate
        data["wake_x"] = (("snapshot", "vortex"), wx, {"units": "m", "long_name": "wake vortex x"})
        data["wake_y"] = (("snapshot", "vortex"), wy, {"units": "m", "long_name": "wake vortex y"})
        data["wake_gamma"] = (("snapshot", "vortex"), wg, {"units": "m^2/s", "long_name": "wake circulation"})
        data["wake_plate"] = (("snapshot", "vortex"), wp, {"units": "1", "long_name": "shedding plate (-1: none)"})
        coords["snapshot_step"] = ("snapshot", np.array([s[0] for s in snapshots]),
                                   {"units": "1", "long_name": "time step of the wake snapshot"})
        coords["snapshot_time"] = ("snapshot", np.array([s[1] for s in snapshots]),
                                   {"units": "s", "long_name": "time of the wake snapshot"})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        {
            # CF-1.8 as cfchecker 4.1 reads it (no errors); no "history": a timestamp would make the
            # files of equal runs differ
            "Conventions": "CF-1.8",
            "title": "aeroharvest simulation",  # simulate(attrs={"title": ...}) names it (source too)
            "source": f"aeroharvest {version}: 2D unsteady vortex-lattice method with free wakes, rigid plates "
                      "on plunge and pitch springs with a piezoelectric circuit",
            "references": "Roccia et al. 2020, J. Intell. Mater. Syst. Struct., doi:10.1177/1045389X20930093; "
                          "the model's conventions: docs/MODEL.md",
            "format": FORMAT_MARK,
            "case": json.dumps(case),
            "case_units": json.dumps(case_units(case)),
            "status": status,
            "steps_completed": int(len(time) - 1),
            "aeroharvest_version": version,
            # not CF's "Conventions": the signs of the model (MODEL.md)
            "sign_conventions": "x downstream, y up; h positive down; theta nose-up; circulation clockwise",
        }
    )
    ds.attrs.update(case.get("attrs", {}))  # the caller's own (simulate(attrs=...)), never one of the above
    return ds
