"""Sweeps over any case parameter, on any ``concurrent.futures.Executor``, resumable after a kill.

A sweep is a base :class:`~aeroharvest.case.Case` and a list of points, each a set of dotted overrides
(``{"flow.speed": 9.0, "layout.spacing_b": 2}``, see :meth:`Case.with_overrides`): the cartesian
product of ``[sweep.grid]`` and/or an explicit ``[[sweep.points]]`` list. Each point is one call of a
*point function* ``func(params) -> xarray.Dataset``; the default, :func:`run_point`, runs
``aeroharvest.simulate`` or ``aeroharvest.flutter_speed`` and keeps the chosen outputs.

The store is a directory:

- ``<hash>.nc``: one NetCDF-4 file per finished point, named by the sha256 of the canonical JSON of its
  full parameters (the whole case, the kind, the outputs and the options). It is written to a
  temporary file in the same directory, fsynced and renamed (``os.replace``), so a point file is
  either complete or absent. It carries the parameters (``sweep_params``) and a sha256 of its decoded
  contents (``payload_sha256``), and ends with a sha256 trailer of its bytes, which the reader checks
  before HDF5 parses the file (a damaged HDF5 file can make the library hang), so a corrupted or
  truncated file is an error, never a hang or a silent partial read.
- ``<hash>.error.json``: the error (and traceback) of a point that failed; the sweep goes on without
  it. A run that stops itself (``SimulationError``: divergence, a bound, touching plates) is not a
  failure but an outcome: its point file holds the run up to there, NaN outputs, and the reason in
  its ``status`` attribute (a failure of the machinery inside a run, such as running out of memory,
  is a failed point). A worker process that dies takes only its own point down: the pool is
  restarted and the points that were in flight are rerun one at a time.
- ``index.nc``: the scalar (and per-harvester) outputs of every point along a ``point`` dimension, with
  one coordinate per swept parameter, ``status`` (completed / stopped / failed / pending; stopped: the
  run ended itself, its outputs are NaN), ``error`` and
  ``run_status`` (the point's own status) variables. An output is NaN where a point has no value
  (failed or pending); :func:`run_point`'s outputs are there even when no point has finished. A
  boolean output (``steady_detected``) is an int8 flag: 1, 0, or -1 where the point stopped, failed or
  is pending (its ``flag_values`` and ``flag_meanings`` say so). A swept key's coordinate is what each
  point ran with (a ``harvester.X`` a point leaves alone: its harvesters' values, a list when they
  differ), with the schema's units, a ``long_name`` naming the quantity ("load resistance R"), a
  short ``symbol`` for legends and the dotted ``case_key``. It is derived from the point files and
  rewritten atomically; the point files are the truth.
- ``.lock``: locked (``flock``) by the running sweep; a second sweep on the same store stops with an
  error instead of deleting the first one's temporary files.

A point file also names the point function that computed it (``point_function``) and the aeroharvest
version (``aeroharvest_version``); a rerun with another function, or by another version, recomputes
the point instead of reusing it (``reuse_other_versions`` keeps another version's points).

Rerunning a sweep skips the finished points (and recomputes any whose file fails the check), so a sweep
killed with SIGKILL resumes where it stopped and ends with every point exactly once.

A point's override ``harvester.X`` sets X for every harvester, over the base case's per-harvester
``[[harvesters]]`` values (:meth:`Case.with_overrides`); ``harvesters.I.X`` sets harvester I alone.

Everything is checked before any point runs, in a sweep file and in :meth:`Sweep.grid` alike
(:func:`check_options`): the options (``window``, ``flutter``, ``function``; an unknown one is an
error), and ``[sweep.flutter]``, whose keys are flutter_speed's, each for the methods that use it --
all methods: ``method``, ``speed_range``, ``rho``; "linear" and "time": ``panels``, ``dt``; "linear":
``wake_chords``, ``grid``, ``xtol``, ``convergence_check``, ``mode_phase``; "time": ``guess``,
``bracket``, ``duration``, ``skip``, ``max_runs``, ``rtol``, ``q0``, and the simulator's options its
runs take (``delta``, ``delta_plate``, ``tol``, ``max_iterations``, ``max_plunge``, ``max_pitch``,
``min_gap``, ``circuit``, ``wake_solver``, ``wake_tol``; the point's case gives them otherwise).

The local pool starts its workers with "spawn", which imports the main module in each: a script that
calls :func:`run_sweep` must do so under ``if __name__ == "__main__":`` (without it every worker dies
running the script again, and run_sweep says so instead of recording the points as failed).

Sweep files are TOML: the case tables (or ``sweep.base``, a case file relative to the sweep file) plus

.. code-block:: toml

    [sweep]
    kind = "flutter"                      # "simulate" | "flutter"
    outputs = ["flutter_speed"]           # simulate: "mean_power", "lco_amplitude", "result";
                                          # flutter: "flutter_speed" (frequency included)
    store = "fig8-time.sweep"             # directory, relative to the sweep file
    window = 8.0                          # simulate: the last `window` seconds, or "auto" (default): detected steady window
    function = "mypackage.points:f"       # optional: another point function f(params) -> Dataset
    [sweep.flutter]                       # keyword arguments of aeroharvest.flutter_speed
    method = "time"
    [sweep.grid]                          # cartesian product
    "layout.spacing_b" = [1.0, 2.0, 3.0]
    [[sweep.points]]                      # and/or explicit points (combined with every grid point)
    "flow.speed" = 9.0
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
import re
import time
import tomllib
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import checks
from ._errors import PicklableError
from .case import SCHEMA, Case, CaseError, quantity

# one table of flutter_speed options for a flutter case's [flutter] and a sweep's [sweep.flutter]
from .flutter_case import check_flutter_options as _check_flutter_options
from .integrity import (
    append_checksum,
    checksum_trailer,
    coordinate_encoding,
    netcdf_bytes,
    to_netcdf_file,
    try_lock,
    write_atomically,
)
from .integrity import verified_bytes as _verified_bytes

__all__ = [
    "ResultFileError",
    "StoreError",
    "StoreWriteError",
    "Sweep",
    "SweepStore",
    "SweepTerminated",
    "append_checksum",
    "as_grid",
    "canonical_json",
    "dask_executor",
    "load_result_checked",
    "load_sweep",
    "local_executor",
    "point_hash",
    "run_point",
    "run_sweep",
]

KINDS = ("simulate", "flutter")
OUTPUTS = {"simulate": ("mean_power", "lco_amplitude", "result"), "flutter": ("flutter_speed",)}
DEFAULT_OUTPUTS = {"simulate": ("mean_power",), "flutter": ("flutter_speed",)}
#: Variables every Result file has (results.VARIABLES); load_result_checked's default.
RESULT_VARIABLES = ("h", "theta", "V", "hdot", "thetadot", "lift", "moment", "power")
#: The most points one sweep may have (a grid typed 100 × 100 × 100 by mistake is refused at once,
#: before its cases are built and checked, about 1.5 ms each).
MAX_POINTS = 100_000
_INDEX = "index.nc"
#: A store's own files: points and their error records (by the hash), and points moved aside.
_POINT_FILE = re.compile(r"[0-9a-f]{64}(\.nc|\.error\.json|\.nc\.corrupt.*)")
_TMP_PREFIX = ".tmp-"


try:  # one error type for every damaged file, shared with results.py
    from .results import ResultFileError
except ImportError:  # pragma: no cover - a build without the simulator

    class ResultFileError(ValueError):  # type: ignore[no-redef]
        """A result or point file that is missing, unreadable, truncated, incomplete or corrupted."""


class StoreError(ResultFileError):
    """A sweep store that cannot be used (a corrupted point file, a foreign directory ...)."""


class StoreWriteError(StoreError):
    """A point, an error record or the index that could not be written (a full disk, a read-only
    store): the sweep stops, keeping every point written before it."""


# --- canonical parameters and hashing ---------------------------------------------------------------


def canonical_json(obj: Any, strict: bool = True) -> str:
    """JSON with sorted keys and no spaces; floats as Python's shortest round-trip repr. ``strict``
    (hashes, stored parameters) refuses NaN and inf; messages take them as JavaScript writes them."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=not strict)


def point_hash(params: Mapping[str, Any]) -> str:
    """sha256 (hex) of the canonical JSON of a point's full parameters (``overrides`` excluded)."""
    full = {k: v for k, v in params.items() if k != "overrides"}
    return hashlib.sha256(canonical_json(full).encode()).hexdigest()


def _payload_digest(ds: xr.Dataset) -> str:
    """sha256 of the decoded values, dtypes and shapes of every variable and coordinate, and of the
    attributes (but ``payload_sha256`` itself)."""
    h = hashlib.sha256()
    for k in sorted(ds.attrs):
        if k != "payload_sha256":
            h.update(canonical_json([k, np.asarray(ds.attrs[k]).tolist()]).encode())
    for name in sorted(map(str, ds.variables)):
        v = ds.variables[name]
        a = np.asarray(v.values)
        h.update(canonical_json([name, list(v.dims), list(a.shape)]).encode())
        if a.dtype.kind in "OUS":
            h.update(canonical_json([str(x) for x in a.ravel().tolist()]).encode())
        else:
            h.update(a.dtype.str.encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# --- checked reading ---------------------------------------------------------------------------------


def load_result_checked(
    path: str | os.PathLike,
    variables: Sequence[str] = RESULT_VARIABLES,
    marker: str = "status",
    require_completed: bool = False,
    checksum: str = "auto",
) -> xr.Dataset:
    """Open a NetCDF result fully into memory, or raise ResultFileError saying what is wrong.

    Checks, in order: the checksum trailer of :func:`append_checksum` (``checksum="auto"``: when
    present; ``"required"``: always; ``"none"``: never); that the file opens as NetCDF-4; that every
    name in ``variables`` is there; that the completion marker attribute ``marker`` is present (a
    Result's ``status``; ``"completed"`` when ``require_completed``); that every value can be read (a
    truncated file fails here); and, if the file has a ``payload_sha256`` attribute (sweep point
    files), that its decoded contents match it. Without a trailer a damaged file is usually an error
    from HDF5, but HDF5 can also hang on some damaged metadata: write files with a trailer.
    """
    path = Path(path)
    if not path.is_file():
        raise ResultFileError(f"{path}: no such result file")
    body = None if checksum == "none" else _verified_bytes(path, checksum)
    try:
        source = io.BytesIO(body) if body is not None else path
        with xr.open_dataset(source, engine="h5netcdf") as ds:
            ds = ds.load()
    except Exception as e:  # h5py raises OSError, KeyError, ValueError ... on damaged files  # noqa: BLE001
        raise ResultFileError(
            f"{path}: not a readable NetCDF-4 file (truncated or corrupted?): {type(e).__name__}: {e}"
        ) from None
    missing = [v for v in variables if v not in ds.variables]
    if missing:
        raise ResultFileError(f"{path}: incomplete result, missing variables {', '.join(missing)}")
    if marker not in ds.attrs:
        raise ResultFileError(f"{path}: no completion marker attribute {marker!r}; the file was not finished")
    if require_completed and ds.attrs[marker] != "completed":
        raise ResultFileError(f"{path}: the run did not complete: {marker} = {ds.attrs[marker]!r}")
    expected = ds.attrs.get("payload_sha256")
    if expected is not None and _payload_digest(ds) != expected:
        raise ResultFileError(f"{path}: contents do not match payload_sha256; the file is corrupted")
    return ds


# --- the sweep definition ----------------------------------------------------------------------------


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"layout": {"n": [1, 2]}} -> {"layout.n": [1, 2]}; quoted dotted keys pass through."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


@dataclass(frozen=True)
class Sweep:
    """A base case and the overrides of each point; ``kind`` says which call each point is."""

    base: Case
    points: tuple[dict[str, Any], ...]
    kind: str = "simulate"
    outputs: tuple[str, ...] = ("mean_power",)
    options: dict[str, Any] = field(default_factory=dict)
    store: Path | None = None
    source: str = "<sweep>"

    @classmethod
    def grid(
        cls,
        base: Case,
        grid: Mapping[str, Sequence[Any]] | None = None,
        points: Sequence[Mapping[str, Any]] | None = None,
        kind: str = "simulate",
        outputs: Sequence[str] | None = None,
        options: Mapping[str, Any] | None = None,
        store: str | os.PathLike | None = None,
        source: str = "<sweep>",
    ) -> Sweep:
        """The cartesian product of ``grid`` (dotted key -> values), times each explicit point."""
        if kind not in KINDS:
            raise CaseError(source, "sweep.kind", f"must be one of {', '.join(map(repr, KINDS))}, got {kind!r}")
        if outputs is not None and not len(outputs):
            raise CaseError(source, "sweep.outputs", f"must name at least one output of kind = {kind!r} (leave it out "
                            f"for the default, {list(DEFAULT_OUTPUTS[kind])}); allowed: {', '.join(OUTPUTS[kind])}")
        outputs = tuple(outputs or DEFAULT_OUTPUTS[kind])
        for o in outputs:
            if o not in OUTPUTS[kind]:
                raise CaseError(
                    source, "sweep.outputs", f"{o!r} is not an output of kind = {kind!r}; allowed: {', '.join(OUTPUTS[kind])}"
                )
        # One spelling per meaning, as each point's hash sees it: reordered outputs had made a rerun
        # compute every point again (a review)
        outputs = tuple(o for o in OUTPUTS[kind] if o in outputs)
        from .case import _plain

        options = _normal_options(check_options(kind, options, source))
        grid = {k: _plain(v) for k, v in (grid or {}).items()}
        for key, values in grid.items():
            if not isinstance(values, (list, tuple)) or not values:
                raise CaseError(source, f"sweep.grid.{key}", f"must be a non-empty list of values, got {values!r}")
        explicit = [{k: _plain(v) for k, v in p.items()} for p in (points or [{}])]
        for i, p in enumerate(explicit):  # ([{}] without points)
            for key in p:
                if key in grid:  # each point is crossed with the grid: it would replace every grid value
                    raise CaseError(source, f"sweep.points.{i}.{key}", f"is swept by [sweep.grid] too, and a point "
                                    f"is combined with every grid value (so the grid of {key} would collapse into "
                                    "this one value); set it in one of the two")
        size = math.prod(len(v) for v in grid.values()) * len(explicit)
        if size > MAX_POINTS:  # one list typed too long; checked before millions of cases are built
            factors = [f"{len(v)}" for v in grid.values()] + ([f"{len(explicit)} points"] if points else [])
            key = "sweep.grid" if grid else "sweep.points"
            raise CaseError(source, key, f"makes {size:,} points ({' × '.join(factors)}), more than {MAX_POINTS:,}: "
                            "each point is a whole simulation or flutter search; sweep coarser, or split the sweep")
        combos = [dict(zip(grid, vals)) for vals in itertools.product(*grid.values())]
        pts = tuple({**c, **p} for c in combos for p in explicit)
        sweep = cls(base, pts, kind, outputs, options, Path(store) if store else None, source)
        sweep.check(sweep.cases())  # validate every point now, before anything runs
        return sweep

    def check(self, cases: Sequence[Case]) -> None:
        """Everything that can be checked before a point runs (``cases``: :meth:`cases`): the options
        (:func:`check_options`), a fixed window against each point's run (:meth:`check_window`) and
        the flutter options against each point's case (:meth:`check_flutter`); a CaseError naming
        the key (and the point) otherwise."""
        check_options(self.kind, self.options, self.source)
        self.check_pairs()
        self.check_window(cases)
        self.check_flutter(cases)

    def check_pairs(self) -> None:
        """A CaseError when the points set both keys of a metres/semichords pair (layout.spacing and
        layout.spacing_b, ...), in one point or across points: one of the two would be dropped where
        both are set, and the index would label points with a value they did not run with, or hold a
        coordinate for each key with the other's points missing."""
        from .case import ALTERNATIVES

        for a, b in ALTERNATIVES.items():
            ka, kb = f"layout.{a}", f"layout.{b}"
            for i, p in enumerate(self.points):
                if p.get(ka) is not None and p.get(kb) is not None:
                    raise CaseError(self._point_source(i), kb, f"give {ka} (m) or {kb} (semichords), not both")
            if any(ka in p for p in self.points) and any(kb in p for p in self.points):
                raise CaseError(self.source, kb, f"some points set {ka} (m) and some {kb} (semichords): sweep one of the "
                                f"two, so that the index has one coordinate that every point ran with")

    def swept_keys(self) -> list[str]:
        """The dotted keys that some point overrides, in first-seen order."""
        keys: dict[str, None] = {}
        for p in self.points:
            keys.update(dict.fromkeys(p))
        return list(keys)

    def _point_source(self, i: int) -> str:
        # for messages only: a NaN or inf in a point is reported by the value check it fails, by name
        return f"{self.source} (point {i}: {canonical_json(self.points[i], strict=False)})"

    def cases(self) -> list[Case]:
        """The case of each point: the base case with the point's overrides. A point that sets
        ``numerics.steps`` but not ``output.snapshots`` drops the base case's snapshots past its end
        (and snapshots its last step instead, if it dropped any), as ``aeroharvest run --steps`` does
        (:meth:`Case.with_steps`); snapshots the point sets itself are checked as given."""
        out = []
        for i, p in enumerate(self.points):
            steps = p.get("numerics.steps")
            if isinstance(steps, int) and not isinstance(steps, bool) and "output.snapshots" not in p:
                rest = {k: v for k, v in p.items() if k != "numerics.steps"}
                out.append(self.base.with_overrides(rest, source=self._point_source(i)).with_steps(steps))
            else:
                out.append(self.base.with_overrides(p, source=self._point_source(i)))
        return out

    def check_window(self, cases: Sequence[Case]) -> None:
        """A CaseError naming ``sweep.window`` and the point when a fixed window (s) of a simulate sweep
        is longer than some point's run (``cases``: :meth:`cases`), steps × Δt (Δt = Δx/U∞ when "auto",
        as the simulator takes it): refused before any point runs, not found after each one has."""
        window = self.options.get("window")
        if self.kind != "simulate" or not isinstance(window, (int, float)) or isinstance(window, bool):
            return  # "auto" (the detected steady window) fits any run; run_point checks anything else
        try:
            from .simulate import default_dt
        except ImportError:  # pragma: no cover - a build without the simulator: no point will run
            return
        for i, case in enumerate(cases):
            dt = case.data["numerics"]["dt"]
            dt = default_dt(case.layout(), case.speed, case.panels) if dt == "auto" else float(dt)
            duration = case.steps * dt  # the run's t[-1] - t[0], bit for bit (time = step × Δt)
            if not 0.0 < window <= duration:
                raise CaseError(
                    self._point_source(i), "sweep.window",
                    f"must be in (0, {duration:g}] s (the point's run: {case.steps} steps of Δt = {dt:g} s), got {window!r}",
                )

    def check_flutter(self, cases: Sequence[Case]) -> None:
        """The ``[sweep.flutter]`` options of a flutter sweep against each point's case: the method's
        number of harvesters (theodorsen: one; mode_phase: two), ``q0``'s rows, no plate core
        (numerics.delta_plate), and no option that a point's swept
        key also sets (``panels`` and ``numerics.panels``: the option would win, and the index would
        label the point with a value it did not run with)."""
        if self.kind != "flutter":
            return
        fl = self.options.get("flutter", {})
        method = fl.get("method", "linear")
        try:
            from .flutter_case import (
                CASE_KEYS_READ,
                case_flutter_options,
                reads_case_key,
            )
        except ImportError:  # pragma: no cover - a build without flutter: no point will run
            return
        for i, (case, point) in enumerate(zip(cases, self.points)):
            src = self._point_source(i)
            for opt, key in _FLUTTER_CASE_KEYS.items():
                if fl.get(opt) is not None and key in point:
                    raise CaseError(src, f"sweep.flutter.{opt}",
                                    f"is set, and so is the swept {key}: the option would win at every point (and "
                                    f"the index would label the points with {key} values they did not run with); "
                                    f"give one of the two")
            try:
                case_flutter_options(case, src, method)
            except ValueError as e:  # a plate core: only the time method's runs have one
                raise CaseError(src, "numerics.delta_plate", str(e).removeprefix(f"{src}: ")) from None
            n = case.n
            if method == "theodorsen" and n != 1:
                raise CaseError(src, "sweep.flutter.method",
                                f"'theodorsen' takes one harvester; the point's layout has n = {n} (use 'linear' for arrays)")
            if fl.get("mode_phase") is not None and n != 2:
                raise CaseError(src, "sweep.flutter.mode_phase", f"applies to two harvesters; the point's layout has n = {n}")
            q0 = fl.get("q0")
            if q0 is not None and len(q0) != n:
                raise CaseError(src, "sweep.flutter.q0",
                                f"has {len(q0)} rows [h, theta, V] but the point's layout has n = {n} harvesters")
            for key in point:
                if not reads_case_key(key, method):
                    raise CaseError(src, key, f"is swept, but the {method} flutter search does not read it: every point "
                                    f"would give the same answer, labelled with a value it did not use (it reads "
                                    f"{CASE_KEYS_READ[method]})")

    def point_params(self, cases: Sequence[Case] | None = None) -> list[dict[str, Any]]:
        """The full parameters of every point: case, kind, outputs, options and (not hashed) overrides
        (``cases``: :meth:`cases`, if the caller has them)."""
        return [
            {
                "kind": self.kind,
                "outputs": list(self.outputs),
                "options": self.options,
                "case": c.to_dict(),
                "overrides": p,
            }
            for c, p in zip(self.cases() if cases is None else cases, self.points)
        ]


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read a sweep TOML file; faults are CaseErrors naming the file and the key."""
    path = Path(path)
    src = str(path)
    try:
        d = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise CaseError(src, None, f"cannot read the sweep file: {e.strerror or e}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise CaseError(src, None, f"invalid TOML: {e}") from None
    spec = d.pop("sweep", None)
    if spec is None and "flutter" in d:
        raise CaseError(src, "sweep", "this is a flutter case (it has a [flutter] table and no [sweep] table), not a "
                                      f"sweep file: run it with `aeroharvest flutter {src}`")
    if not isinstance(spec, dict):
        raise CaseError(src, "sweep", "a sweep file needs a [sweep] table (a case without one: `aeroharvest run FILE`)")
    if "flutter" in d:
        raise CaseError(src, "flutter", "a sweep file takes flutter_speed options in [sweep.flutter], not in [flutter]")
    allowed = {"kind", "outputs", "store", "window", "base", "grid", "points", "flutter", "function"}
    for k in spec:
        if k not in allowed:
            raise CaseError(src, f"sweep.{k}", f"unknown key; allowed keys of [sweep]: {', '.join(sorted(allowed))}")
    kind = spec.get("kind", "simulate")
    if kind not in KINDS:
        raise CaseError(src, "sweep.kind", f"must be one of {', '.join(map(repr, KINDS))}, got {kind!r}")
    if "base" in spec:
        if d:
            raise CaseError(src, "sweep.base", "give the base case either as sweep.base or as tables here, not both")
        if not isinstance(spec["base"], str):
            raise CaseError(src, "sweep.base", "must be the path of a case file (a string)")
        from .case import load_case

        where = path.parent / spec["base"]
        if not where.is_file():  # say which key names it (load_case's message names only the file)
            what = "a directory" if where.is_dir() else "no such file"
            raise CaseError(src, "sweep.base", f"must be the path of a case file, relative to the sweep file; "
                            f"{where} is {what}")
        base = load_case(where, for_simulation=kind != "flutter")
    else:
        base = Case.from_dict(d, source=src, for_simulation=kind != "flutter")
    outputs = spec.get("outputs")
    if outputs is not None and (not isinstance(outputs, list) or not all(isinstance(o, str) for o in outputs)):
        raise CaseError(src, "sweep.outputs", "must be a list of strings")
    # window, flutter and function: checked (names, types, ranges, the kind and method each applies
    # to) by check_options, as Sweep.grid checks them for a sweep built in Python.
    options = check_options(kind, {k: spec[k] for k in OPTIONS if k in spec}, src)
    grid = spec.get("grid", {})
    if not isinstance(grid, dict):
        raise CaseError(src, "sweep.grid", "must be a table of dotted key = [values]")
    points = spec.get("points")
    if points is not None and (not isinstance(points, list) or not all(isinstance(p, dict) for p in points)):
        raise CaseError(src, "sweep.points", "must be an array of tables ([[sweep.points]])")
    grid = _flatten(grid)
    # The swept keys are all case keys: check them up front so the message names sweep.grid.<key>.
    for key in grid:
        _check_dotted(src, f"sweep.grid.{key}", key)
    for i, p in enumerate(points or []):
        for key in _flatten(p):
            _check_dotted(src, f"sweep.points.{i}.{key}", key)
    store = spec.get("store", f"{path.stem}.sweep")
    if not isinstance(store, str) or not store.strip():
        raise CaseError(src, "sweep.store", "must be a directory path (a non-empty string; the default is "
                        f"{path.stem}.sweep beside the sweep file)")
    return Sweep.grid(
        base,
        grid,
        [_flatten(p) for p in points] if points else None,
        kind=kind,
        outputs=outputs,
        options=options,
        store=Path(os.path.normpath(path.parent / store)),
        source=src,
    )


#: The options of a sweep ([sweep] keys other than its definition; ``Sweep.grid(options=...)``) and
#: the kinds each applies to.
OPTIONS = {"window": ("simulate",), "flutter": ("flutter",), "function": KINDS}


#: [sweep.flutter] options that replace a case key at every point (run_point passes them over the case's).
_FLUTTER_CASE_KEYS = {"panels": "numerics.panels", "rho": "flow.rho", "dt": "numerics.dt",
                      **{k: f"numerics.{k}" for k in ("delta", "delta_plate", "tol", "max_iterations", "circuit",
                                                      "wake_solver", "wake_tol")},
                      **{k: f"limits.{k}" for k in ("max_plunge", "max_pitch", "min_gap")}}


def check_options(kind: str, options: Mapping[str, Any] | None, source: str = "<sweep>") -> dict[str, Any]:
    """A sweep's options (``window``, ``flutter``, ``function``) checked as the sweep file's [sweep]
    keys are, before anything runs: names, types, ranges, the kind each applies to, and for
    ``flutter`` (the keyword arguments of aeroharvest.flutter_speed) the method each applies to.
    Returns them with numpy values as Python numbers; raises CaseError (a ValueError) naming the
    source, the key (``sweep.window``, ``sweep.flutter.max_runs``) and what is allowed."""
    from .case import _plain

    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise CaseError(source, "sweep options", f"must be a mapping of option -> value, got {type(options).__name__}")
    options = {str(k): _plain(v) if not isinstance(v, Mapping) else v for k, v in options.items()}
    allowed = [k for k, kinds in OPTIONS.items() if kind in kinds]
    for key in options:
        if key not in OPTIONS:
            raise CaseError(source, f"sweep.{key}", f"unknown option; allowed options of kind = {kind!r}: {', '.join(allowed)}")
        if kind not in OPTIONS[key]:
            what = {"window": "the averaging window of simulated runs", "flutter": "flutter_speed's options"}[key]
            raise CaseError(source, f"sweep.{key}", f"({what}) is for kind = {OPTIONS[key][0]!r} only; this sweep is "
                                                   f"kind = {kind!r}, whose options are {', '.join(allowed)}")
    if "window" in options:
        w = options["window"]
        if w != "auto" and (not isinstance(w, (int, float)) or isinstance(w, bool) or not w > 0 or not math.isfinite(w)):
            raise CaseError(source, "sweep.window",
                            f'must be "auto" (the detected steady window) or a number of seconds > 0, got {w!r}')
    if "function" in options:
        try:
            resolve_function(options["function"])
        except ImportError as e:  # the workers import it by name too: it must be on their path
            raise CaseError(source, "sweep.function", f'must name a point function as "module:name" of a module '
                            f'Python can import (installed, or its directory on PYTHONPATH, for this process and '
                            f'the workers alike: `PYTHONPATH=DIR aeroharvest sweep ...`): {e}') from None
        except (TypeError, ValueError, AttributeError) as e:
            raise CaseError(source, "sweep.function", f'must name a point function as "module:name": {e}') from None
    if "flutter" in options:
        options["flutter"] = _check_flutter_options(options["flutter"], source)
    return options


def _check_dotted(src: str, where: str, key: str) -> None:
    parts = key.split(".")
    if parts == ["name"]:
        return
    if len(parts) == 3 and parts[0] == "harvesters" and parts[1].isdigit() and parts[2] in SCHEMA["harvester"]:
        return
    if len(parts) == 2 and parts[0] in SCHEMA and parts[1] in SCHEMA[parts[0]]:
        return
    raise CaseError(src, where, f"{key!r} is not a case key (section.key, e.g. flow.speed, layout.spacing_b, harvester.R)")


# --- the default point function -----------------------------------------------------------------


def _normal_options(options: dict[str, Any]) -> dict[str, Any]:
    """Checked options in one spelling of their meaning, since they are hashed with each point: a
    default given (window "auto", flutter method "linear") as left out, whole numbers of a real
    option (window = 1, speed_range = [2, 20]) as floats. The meaning is unchanged."""
    from .flutter_case import FLUTTER_OPTIONS

    out = dict(options)
    if out.get("window") == "auto":
        del out["window"]
    elif isinstance(out.get("window"), int) and not isinstance(out["window"], bool):
        out["window"] = float(out["window"])
    if "flutter" in out:
        fl = {}
        for key, value in out["flutter"].items():
            check = FLUTTER_OPTIONS[key][0]
            if key == "method" and value == "linear":
                continue
            if key == "speed_range" and isinstance(value, (list, tuple)):
                value = [float(v) for v in value]
            elif getattr(check, "kind", None) == "float" and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            fl[key] = value
        out["flutter"] = fl
        if not fl:
            del out["flutter"]
    return out


def resolve_function(name: str) -> Callable[[Mapping[str, Any]], xr.Dataset]:
    """The function named "package.module:function" (for ``sweep.function``)."""
    import importlib

    if not isinstance(name, str) or name.count(":") != 1:
        raise ValueError(f"expected 'module:function', got {name!r}")
    mod, attr = name.split(":")
    f = getattr(importlib.import_module(mod), attr)
    if not callable(f):
        raise TypeError(f"{name} is not callable")
    return f


def run_point(params: Mapping[str, Any]) -> xr.Dataset:
    """One sweep point: ``aeroharvest.simulate`` or ``aeroharvest.flutter_speed`` on ``params["case"]``.

    Outputs (``params["outputs"]``):

    - simulate: ``mean_power`` (W, per harvester, over whole cycles of the window; with
      ``mean_power_cycles``, how many, 0 where the window holds less than one and the value is a plain
      mean of its samples, said then in the attribute ``mean_power_note``), ``lco_amplitude``
      (plunge m and pitch rad amplitudes per harvester, from the ellipse fit of aeroharvest.analysis
      over the window), ``result`` (the whole Result Dataset). The window is ``options["window"]``:
      the last that many seconds, or with "auto" (the default) the detected steady window of the
      limit cycle (:func:`aeroharvest.analysis.steady_window`; the last quarter when none is found);
      it is stored as ``window_start``, ``window_end`` (s) and ``steady_detected``, with each
      harvester's ``growth_rate`` (1/s) of its plunge amplitude over the window (about 0 on a limit
      cycle, < 0 a transient dying out, > 0 one still growing);
    - flutter: ``flutter_speed`` (m/s, NaN when there is none) and ``flutter_frequency`` (Hz, 0 for a
      static divergence), ``flutter_speed_uncertainty`` (m/s, the time method's ±), with the mode's
      ``pitch_plunge`` (°/mm), ``voltage_plunge`` (V/mm) and
      ``power_plunge`` (mW/mm²) per harvester when flutter_speed gives them, and (linear method) its
      shape: ``plunge_amplitude`` (each plate's |h| relative to the largest) and ``plunge_phase`` (deg);
      attributes ``flutter_status`` (:attr:`aeroharvest.FlutterResult.status`) and, where the result has
      one, ``flutter_note`` (its caveat).
    """
    import aeroharvest as ah  # the simulator and flutter modules are imported lazily, in the worker

    case = Case.from_dict(params["case"], source="<sweep point>", for_simulation=params["kind"] != "flutter")
    outputs, options = params["outputs"], params.get("options", {})
    if params["kind"] == "flutter":
        from .flutter_case import case_flutter_options

        fl = options.get("flutter", {})
        fr = ah.flutter_speed(case.layout(), **{**case_flutter_options(case, "<sweep point>", fl.get("method", "linear")),
                                                **fl})
        speed = np.nan if fr.speed is None else float(fr.speed)
        freq = np.nan if getattr(fr, "frequency", None) is None else float(fr.frequency)
        ds = xr.Dataset(
            {
                "flutter_speed": ((), speed, dict(_POINT_VARIABLES["flutter_speed"][2])),
                "flutter_frequency": ((), freq, dict(_POINT_VARIABLES["flutter_frequency"][2])),
            }
        )
        if fl.get("method", "linear") == "time":  # its speed is a fit's, with an error bar
            du = (getattr(fr, "diagnostics", None) or {}).get("uncertainty") if fr.speed is not None else None
            ds["flutter_speed_uncertainty"] = ((), np.nan if du is None else float(du),
                                               dict(_POINT_VARIABLES["flutter_speed_uncertainty"][2]))
        # The flutter mode per harvester, when the result has it: its ratios (paper Table 3, Fig. 9) and
        # (linear method) its shape across the array, which plates move, in or out of phase.
        diag = (getattr(fr, "diagnostics", None) or {}) if fr.speed is not None else {}
        per_harvester = (("pitch_plunge", getattr(fr, "pitch_plunge", None), "degree/mm", "θ/h of the flutter mode"),
                         ("voltage_plunge", getattr(fr, "voltage_plunge", None), "V/mm", "V/h of the flutter mode"),
                         ("power_plunge", getattr(fr, "power_plunge", None), "mW/mm^2", "P/h² of the flutter mode"),
                         ("plunge_amplitude", diag.get("plunge_amplitude"), "1",
                          "|h| relative to the largest, flutter mode"),
                         ("plunge_phase", diag.get("plunge_phase_deg"), "degree", "phase of h from the largest, flutter mode"))
        for name, vals, units, long_name in per_harvester:
            if vals is not None and len(vals) == case.n:
                ds[name] = ("harvester", np.asarray(vals, dtype=float), {"units": units, "long_name": long_name})
        ds.attrs["status"] = "completed" if fr.speed is not None else f"no flutter: {getattr(fr, 'message', '')}"
        # what the search found (FlutterResult.status), and its caveat (a flutter search stopped short
        # of a divergence, a wake too short to double): a number alone would drop them
        ds.attrs["flutter_status"] = str(getattr(fr, "status", ""))
        if diag.get("note"):
            ds.attrs["flutter_note"] = str(diag["note"])
        return ds
    stopped = None
    try:
        from .simulate import at_rest_said

        with at_rest_said():  # run_sweep said it once for the whole sweep
            res = ah.simulate(*case.simulate_args(), **case.simulate_kwargs())
    except ah.SimulationError as e:
        # A run that diverged, passed a bound or made the plates touch is an outcome of this point
        # (a bifurcation diagram needs it), not a fault of the sweep: keep it, with NaN outputs. A
        # failure of the machinery (out of memory, the core) is not: the point fails, to be retried.
        if getattr(e, "result", None) is None or not getattr(e, "physical", True):
            raise
        res, stopped = e.result, str(e)
    full = res.ds
    out = full.copy() if "result" in outputs else xr.Dataset(coords={"harvester": full.harvester})
    out.attrs = dict(full.attrs)
    if stopped is not None:
        out.attrs["status"] = stopped
        out.attrs["run_stopped"] = 1  # the index's "stopped" (a point function's own status is its own)
    if not {"mean_power", "lco_amplitude"} & set(outputs):
        return out
    from . import analysis

    nan = np.full(case.n, np.nan)
    window = options.get("window")
    if stopped:
        w, detected = (np.nan, np.nan), False
    elif window in (None, "auto"):
        # The detected steady window of the limit cycle, else the last quarter (detected = False).
        w, detected = analysis.steady_window(full)
    else:
        t = full["time"].values
        w = (float(t[-1]) - checks.real("sweep.window", window, 0.0, float(t[-1] - t[0]),
                                        unit="s (the run's length)", lo_open=True), float(t[-1]))
        detected = False
    out["window_start"] = ((), w[0], dict(_POINT_VARIABLES["window_start"][2]))
    out["window_end"] = ((), w[1], dict(_POINT_VARIABLES["window_end"][2]))
    out["steady_detected"] = ((), bool(detected), dict(_POINT_VARIABLES["steady_detected"][2]))
    # whether a point without a steady limit cycle was dying out (below flutter) or still growing
    g = nan if stopped else np.array([np.nan if r is None else r.sigma for r in analysis.plunge_growth_rates(full, w)])
    out["growth_rate"] = ("harvester", g, dict(_POINT_VARIABLES["growth_rate"][2]))
    if "mean_power" in outputs:
        # a window of less than one voltage cycle: the point says so (mean_power_cycles = 0 and a note),
        # instead of a worker's UserWarning on stderr that names no point
        mp, said = (None, None) if stopped else analysis._mean_power(full, window=w)
        out["mean_power"] = ("harvester", nan if mp is None else mp.per_harvester,
                             dict(_POINT_VARIABLES["mean_power"][2]))
        out["mean_power_cycles"] = ("harvester", nan if mp is None else mp.cycles.astype(float),
                                    dict(_POINT_VARIABLES["mean_power_cycles"][2]))
        if said:
            out.attrs["mean_power_note"] = said
    if "lco_amplitude" in outputs:
        steady = None if stopped else full.sel(time=slice(*w))
        for var, rate, units in (("h", "hdot", "m"), ("theta", "thetadot", "rad")):
            amp = nan if stopped else np.array([_lco(steady, var, rate, k) for k in range(case.n)])
            out[f"lco_{var}"] = ("harvester", amp, dict(_POINT_VARIABLES[f"lco_{var}"][2]))
    return out


def _lco(steady: xr.Dataset, var: str, rate: str, k: int) -> float:
    """LCO amplitude of ``var`` of harvester k in the window ``steady``; NaN when the window holds less
    than one cycle (an ellipse fitted to an arc says nothing of the cycle)."""
    from . import analysis

    x, t = steady[var][:, k].values, steady["time"].values
    # a whole cycle between two up-crossings or between two down-crossings: a mirror pair (x, −x)
    # has the one where the other has the other, and had got NaN for one plate only (a review)
    if max(len(analysis.up_crossings(x, t)), len(analysis.up_crossings(-x, t))) < 2:
        return float("nan")
    return float(analysis.lco_amplitude(x, steady[rate][:, k].values))


#: The scalar and per-harvester variables of run_point's Datasets: name -> (per harvester, dtype, attrs).
_POINT_VARIABLES: dict[str, tuple[bool, str, dict[str, str]]] = {
    "window_start": (False, "f8", {"units": "s", "long_name": "start of the averaging window"}),
    "window_end": (False, "f8", {"units": "s", "long_name": "end of the averaging window"}),
    "steady_detected": (False, "bool", {"long_name": "the window is a detected steady limit cycle"}),
    "growth_rate": (True, "f8", {"units": "1/s", "long_name": "growth rate of the plunge amplitude",
                                 "comment": "over the averaging window: about 0 on a limit cycle; < 0 a decaying "
                                            "transient (below flutter, or settling onto a smaller cycle); > 0 "
                                            "still growing; NaN: too few cycles, a stopped run, or a point "
                                            "reused from a version before 0.2.4"}),
    # long_names short enough for a plot's axis label; the details in "comment"
    "mean_power": (True, "f8", {"units": "W", "long_name": "mean harvested power",
                                "comment": "over whole voltage cycles of the window; the plain mean of its samples "
                                           "where it holds less than one"}),
    "mean_power_cycles": (True, "f8", {"units": "1", "long_name": "whole voltage cycles of the mean power",
                                       "comment": "how many whole cycles of V the mean power runs over; 0: a "
                                                  "plain mean of the window's samples, biased by the partial "
                                                  "cycle where the power oscillates (the window holds less than "
                                                  "one whole cycle: lengthen the run or the window); NaN: a "
                                                  "stopped run, or a point computed before this output existed"}),
    "lco_h": (True, "f8", {"units": "m", "long_name": "LCO amplitude of h",
                           "comment": "NaN: less than one whole cycle in the window"}),
    "lco_theta": (True, "f8", {"units": "rad", "long_name": "LCO amplitude of theta",
                               "comment": "NaN: less than one whole cycle in the window"}),
    "flutter_speed": (False, "f8", {"units": "m/s", "long_name": "flutter speed"}),
    "flutter_speed_uncertainty": (False, "f8", {"units": "m/s", "long_name": "uncertainty of the flutter speed",
                                                "comment": "the time method's measurement uncertainty (its root "
                                                           "finding and growth-rate fits); NaN where no flutter "
                                                           "was found"}),
    "flutter_frequency": (False, "f8", {"units": "Hz", "long_name": "flutter frequency"}),
}


def point_variables(kind: str, outputs: Sequence[str], method: str = "linear") -> dict[str, xr.DataArray]:
    """The index variables every :func:`run_point` of this kind and outputs (and flutter ``method``)
    returns (the flutter mode's ratios only when flutter_speed gives them, so not here), as empty
    prototypes (dims, dtype and attributes): the index carries them even when no point has finished
    (every one failed)."""
    if kind == "flutter":
        names = ["flutter_speed", "flutter_frequency"] + (["flutter_speed_uncertainty"] if method == "time" else [])
    else:
        names = []
        if {"mean_power", "lco_amplitude"} & set(outputs):
            names += ["window_start", "window_end", "steady_detected", "growth_rate"]
        if "mean_power" in outputs:
            names += ["mean_power", "mean_power_cycles"]
        if "lco_amplitude" in outputs:
            names += ["lco_h", "lco_theta"]
    out = {}
    for name in names:
        per_k, dtype, attrs = _POINT_VARIABLES[name]
        out[name] = xr.DataArray(np.zeros((0,) if per_k else (), dtype=dtype), dims=("harvester",) if per_k else (),
                                 attrs=dict(attrs))
    return out


# --- executors ----------------------------------------------------------------------------------


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _init_worker(threads: int) -> None:
    # Before the first Rust call in this process, so rayon's global pool takes this size.
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    _die_with_parent()
    # tqdm's write lock is a multiprocessing semaphore by default: one made in a worker that the
    # pool's stop then kills is never unlinked, and the resource tracker warns of "leaked semaphore
    # objects" at exit. A worker's bars (if any) need only a thread lock.
    import threading

    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())


def _die_with_parent() -> None:
    """Linux: end this worker when the sweep process dies (a SIGKILL of the sweep had left its
    workers computing points nobody would store, competing with the resumed sweep)."""
    parent = os.getppid()
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) != 0:  # PR_SET_PDEATHSIG
            return
    except (OSError, AttributeError):  # not Linux
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _pool_size(workers: int | None, threads: int | None) -> tuple[int, int]:
    """The local pool's (workers, threads per worker), checked; None takes the default (one worker
    per core, the cores split evenly). 0 is an error, not the default."""
    cores = available_cores()
    workers = cores if workers is None else workers
    if workers < 1 or workers > cores:
        raise ValueError(f"workers must be in [1, {cores}] (the cores available), got {workers}")
    threads = max(1, cores // workers) if threads is None else threads
    if threads < 1:
        raise ValueError(f"threads must be in [1, {cores // workers}] (the {cores} cores over {workers} workers), got {threads}")
    if workers * threads > cores:
        raise ValueError(
            f"workers x threads = {workers} x {threads} must not exceed the {cores} cores available"
        )
    return workers, threads


def local_executor(workers: int | None = None, threads: int | None = None) -> ProcessPoolExecutor:
    """A process pool started with "spawn" (never fork: rayon's threads do not survive a fork).

    ``workers`` × ``threads`` (RAYON_NUM_THREADS in each worker) must not exceed the cores, so the
    Rust threads and the workers share the machine without oversubscribing it. By default (None) there
    is one worker per core and the cores are split evenly; 0 is an error like a negative count.
    """
    workers, threads = _pool_size(workers, threads)
    # One BLAS/OpenMP thread per worker, as dask's workers have: LAPACK's results (the flutter mode
    # shapes) depend on its thread count in the last bits, and a sweep must agree bit for bit whichever
    # executor runs it. Spawned workers inherit the environment; this process's BLAS is already loaded,
    # so only the workers see the change.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker, initargs=(threads,)
    )


def _quiet_worker_logs() -> None:
    """In a dask worker: only errors from distributed's loggers (a closing sweep cancels its points)."""
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while worker processes start, so that they inherit it (Python keeps an ignored
    SIGINT ignored): a terminal's Ctrl-C, which reaches the whole process group, then stops the sweep,
    which closes the cluster, instead of also dumping each worker's KeyboardInterrupt traceback. Only
    the main thread may set handlers; elsewhere nothing changes."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def dask_executor(address: str | None = None, workers: int | None = None,
                  threads: int | None = None) -> tuple[Executor, Callable[[], None]]:
    """An Executor on dask.distributed and a function that closes what was opened.

    With ``address`` it connects to that scheduler (``tcp://host:8786``); the cluster's workers must
    have aeroharvest installed and should run with ``--nthreads 1`` and RAYON_NUM_THREADS set to the
    cores per worker process (so ``workers`` and ``threads`` are theirs to set, not ours: giving them
    is an error). Without it, a LocalCluster of ``workers`` processes (one Python thread each, and
    ``threads`` Rust threads), checked against the cores as the local pool's.
    """
    if address is not None:
        if not isinstance(address, str) or not address.strip():
            raise ValueError(f"scheduler: give an address such as tcp://host:8786, got {address!r}")
        if workers is not None or threads is not None:
            raise ValueError("workers and threads size a local pool or a local dask cluster; a scheduler's workers "
                             "are sized where they are started (dask worker --nthreads 1, RAYON_NUM_THREADS)")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("dask sweeps need the optional extra: pip install '.[dask]' (from the aeroharvest checkout)") from None
    if address is not None:
        client = Client(address)
        return client.get_executor(), client.close
    cores = available_cores()
    if workers is not None:
        workers = checks.integer("workers (local dask worker processes)", workers, 1, cores)
    if threads is not None:
        threads = checks.integer("threads (Rust threads per local dask worker)", threads, 1, cores)
    workers, threads = _pool_size(workers, threads)  # workers x threads within the cores, as the local pool's
    with _sigint_ignored():  # inherited by the workers: the terminal's Ctrl-C is the sweep's to handle
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env={"RAYON_NUM_THREADS": str(threads)},
        )
    client = Client(cluster)

    def close() -> None:
        with contextlib.suppress(Exception):  # the cancelled points' warnings are the sweep's to say
            client.run(_quiet_worker_logs)
        client.close()
        cluster.close()

    return client.get_executor(), close


# --- the store -------------------------------------------------------------------------------------


class SweepStore:
    """A directory of point files named by the hash of their parameters (see the module docstring)."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise StoreError(f"sweep store {self.root}: not a directory (a store is a directory of point files)") from None

    def lock(self):
        """An exclusive lock on the store (``.lock``, released when the returned file is closed or
        the process ends), or a StoreError when another sweep holds it, or when the directory is not
        a store (:meth:`check_not_foreign`; before the lock file is made, which marks a store)."""
        self.check_not_foreign()
        fh = try_lock(self.root / ".lock", "the sweep store against a second sweep")
        if fh is None:
            raise StoreError(f"sweep store {self.root} is in use by another running sweep; wait for it or give "
                             "another store")
        return fh

    def point_path(self, h: str) -> Path:
        return self.root / f"{h}.nc"

    def error_path(self, h: str) -> Path:
        return self.root / f"{h}.error.json"

    @property
    def index_path(self) -> Path:
        return self.root / _INDEX

    def finished(self) -> list[str]:
        """Hashes of the point files present (not checked)."""
        return sorted(p.stem for p in self.root.glob("*.nc") if p.name != _INDEX and not p.name.startswith("."))

    def check_not_foreign(self) -> None:
        """A StoreError for a directory that holds files but nothing of a sweep store (no lock, point,
        error record or index of one), or an ``index.nc`` a store did not write: a sweep there would
        overwrite the user's index.nc and index.png. An empty or new directory is a new store."""
        # hidden files (.DS_Store, a user's .tmp-notes) are neither ours nor in the way
        entries = [p for p in self.root.iterdir() if not p.name.startswith(".") or p.name == ".lock"]
        ours = [p for p in entries if p.name == ".lock" or _POINT_FILE.fullmatch(p.name)]
        index = self.index_path
        if index.exists():
            kind = _sweep_index_kind(index)
            if kind == "index" or (kind == "damaged" and ours):  # a store's damaged index is rewritten
                return
            why = "is damaged" if kind == "damaged" else "is not a sweep's index (no 'swept' attribute)"
            raise StoreError(f"sweep store {self.root}: its index.nc {why}, and no point of a sweep is beside it; a "
                             "sweep would overwrite it: give another store directory")
        if entries and not ours:
            names = ", ".join(sorted(p.name for p in entries)[:3]) + (", ..." if len(entries) > 3 else "")
            raise StoreError(f"sweep store {self.root}: the directory holds other files ({names}) and no sweep "
                             "store; give an empty or new directory (sweep.store, --store)")

    def clean_temporaries(self) -> int:
        """Remove temporary files left by a writer of this store that was killed; returns how many."""
        n = 0
        for p in self.root.glob(f"{_TMP_PREFIX}*"):
            if p.suffix not in (".nc", ".json"):  # ours are point, error and index files
                continue
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                n += 1
        return n

    def _atomic(self, final: Path, write: Callable[[Path], None]) -> None:
        # temporaries named as clean_temporaries finds them
        try:
            write_atomically(final, lambda tmp: write(Path(tmp)), prefix=_TMP_PREFIX, suffix=final.suffix)
        except OSError as e:
            raise StoreWriteError(f"sweep store {self.root}: could not write {final.name}: {e.strerror or e}") from e

    def _write_netcdf(self, final: Path, ds: xr.Dataset) -> None:
        """``ds`` signed (``payload_sha256``, the digest of what a reader decodes, so writer and
        reader agree exactly) and with the checksum trailer, written atomically. The file is made in
        memory and written with one plain write: HDF5 writing to the disk itself had, on a full disk,
        left a half-written file whose finaliser crashed the process in a later write (a review)."""
        enc = coordinate_encoding(ds)
        body = netcdf_bytes(ds, encoding=enc)
        if body is None:  # see netcdf_bytes
            self._atomic(final, lambda tmp: self._write_netcdf_on_disk(tmp, ds, enc))
            return
        signed = ds.copy()
        signed.attrs["payload_sha256"] = _payload_digest(xr.load_dataset(io.BytesIO(body), engine="h5netcdf"))
        body = netcdf_bytes(signed, encoding=enc)

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                f.write(body + checksum_trailer(body))

        self._atomic(final, write)

    @staticmethod
    def _write_netcdf_on_disk(tmp: Path, ds: xr.Dataset, enc: dict) -> None:
        """For an xarray that writes h5netcdf to files only."""
        import h5py

        to_netcdf_file(ds, tmp, encoding=enc)
        with xr.open_dataset(tmp, engine="h5netcdf") as back:
            digest = _payload_digest(back.load())
        with h5py.File(tmp, "a") as f:
            f.attrs["payload_sha256"] = digest
        append_checksum(tmp)

    def write_point(self, h: str, params: Mapping[str, Any], ds: xr.Dataset, function: str | None = None) -> None:
        """Write a finished point atomically (and drop any earlier error record of it); ``function``
        names the point function ("module:qualname") that computed it."""
        ds = ds.copy()
        ds.attrs.pop("payload_sha256", None)
        ds.attrs["sweep_point"] = h
        if function is not None:
            ds.attrs["point_function"] = function
        ds.attrs["sweep_params"] = canonical_json(params)
        ds.attrs.setdefault("status", "completed")
        from . import __version__

        ds.attrs.setdefault("aeroharvest_version", __version__)
        self._write_netcdf(self.point_path(h), ds)
        with contextlib.suppress(FileNotFoundError):
            self.error_path(h).unlink()

    def write_error(self, h: str, params: Mapping[str, Any], error: str) -> None:
        text = json.dumps({"point": h, "params": params, "error": error}, indent=1, sort_keys=True)
        self._atomic(self.error_path(h), lambda p: p.write_text(text))

    def read_error(self, h: str) -> str | None:
        try:
            return json.loads(self.error_path(h).read_text())["error"]
        except (FileNotFoundError, ValueError, KeyError):
            return None

    def load_point(self, h: str) -> xr.Dataset:
        """The point's Dataset, checked; StoreError if it is missing, corrupted or not this point."""
        path = self.point_path(h)
        try:
            ds = load_result_checked(path, variables=(), marker="payload_sha256", checksum="required")
        except ResultFileError as e:
            raise StoreError(f"sweep store {self.root}: point {h}: {e}") from None
        if ds.attrs.get("sweep_point") != h:
            raise StoreError(f"sweep store {self.root}: {path.name} holds point {ds.attrs.get('sweep_point')!r}")
        return ds

    def quarantine(self, h: str) -> Path:
        """Move a bad point file aside (``<hash>.nc.corrupt``) so that it is recomputed."""
        bad = self.point_path(h).with_suffix(".nc.corrupt")
        os.replace(self.point_path(h), bad)
        return bad

    def write_index(self, index: xr.Dataset) -> None:
        self._write_netcdf(self.index_path, index)

    def load_index(self) -> xr.Dataset:
        try:
            return load_result_checked(
                self.index_path, variables=("status",), marker="payload_sha256", checksum="required"
            )
        except ResultFileError as e:
            raise StoreError(f"sweep store {self.root}: {e}") from None


def _sweep_index_kind(path: Path) -> str:
    """"index" for a sweep's index file, "damaged" for a file whose checksum trailer fails or that
    HDF5 cannot read, "other" for any other file. Only the attributes are read, and only after the
    trailer is verified (HDF5 can hang on a damaged file)."""
    try:
        body = _verified_bytes(path, "auto")
        import h5py

        with h5py.File(io.BytesIO(body) if body is not None else path, "r") as f:
            attrs = set(f.attrs)
    except Exception:  # a failed trailer (ResultFileError), or not HDF5 at all  # noqa: BLE001
        return "damaged"
    return "index" if {"swept", "sweep_kind"} <= attrs else "other"


def _scalar_outputs(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """Numeric variables with no dimension or only ``harvester``: what the index gathers."""
    return {
        str(k): v
        for k, v in ds.data_vars.items()
        if set(v.dims) <= {"harvester"} and v.dtype.kind in "biuf"
    }


def _point_value(p: Mapping[str, Any], key: str) -> Any:
    """The value of a swept key at a point: its override, else what the point's case ran with (a
    point that does not sweep the key takes it from the base case, not "null")."""
    if key in p["overrides"]:
        return p["overrides"][key]
    case = p["case"]
    parts = key.split(".")
    if parts[0] in ("harvester", "harvesters") and len(parts) == (2 if parts[0] == "harvester" else 3):
        # What the harvesters ran with: [[harvesters]] over [harvester] over Table 2 (the case lists
        # only what it changes); harvester.X of a case whose harvesters differ in X: the list of them.
        from .harvester import Harvester

        name = parts[-1]
        default = case.get("harvester", {}).get(name, getattr(Harvester.erturk2010(), name, None))
        tables = case.get("harvesters") or []
        if parts[0] == "harvesters":
            i = int(parts[1]) if parts[1].isdigit() else -1
            return tables[i].get(name, default) if 0 <= i < len(tables) else default
        values = [t.get(name, default) for t in tables]
        return values if len(set(values)) > 1 else (values[0] if values else default)
    node: Any = case
    for part in parts:
        if not (isinstance(node, Mapping) and part in node):
            return None
        node = node[part]
    return node


#: Case units that are not UDUNITS units: the file says "1" and names the length in its long_name.
_RELATIVE_UNITS = {"semichords": "b of harvester 0", "chords": "in chords"}


def _key_attrs(key: str) -> dict[str, str]:
    """The attributes of a swept case key's coordinate: its units from the case schema ("flow.speed"
    -> m/s, "harvesters.1.R" -> ohm; "1" for a pure number), a long_name that names the quantity
    ("free-stream speed U∞"; "swept <key>" for a numeric key without a name), a short ``symbol`` for
    legends ("U∞") and the key itself (``case_key``); for a key the schema does not know as a number
    (e.g. a whole harvester table) only "swept <key>" as long_name."""
    parts = key.split(".")
    section, name = ("harvester", parts[2]) if parts[0] == "harvesters" and len(parts) == 3 else (parts[0], parts[-1])
    spec = SCHEMA.get(section, {}).get(name) if len(parts) <= 3 else None
    if spec is None or spec.kind not in ("float", "int", "auto_float", "float_list", "int_list"):
        return {"long_name": f"swept {key}"}
    long_name, symbol = quantity(key) or (f"swept {key}", key)
    attrs = {"units": spec.units or "1", "long_name": long_name, "symbol": symbol, "case_key": key}
    if spec.units in _RELATIVE_UNITS:
        attrs.update(units="1", long_name=f"{long_name}, {_RELATIVE_UNITS[spec.units]}")
    return attrs


#: Flags (boolean outputs) in the index: name -> (flag_meanings of -1, 0, 1; comment). Others: the default.
_INDEX_FLAGS = {
    "steady_detected": ("no_window not_detected detected",
                        ("1: the averaging window is a detected steady limit cycle; 0: it is not (a fixed sweep.window, "
                         "or the last quarter of the run when no steady state was found); -1: no window (the run "
                         "stopped, or the point failed or is pending)")),
}
_DEFAULT_FLAG = ("no_value false true", "1: true, 0: false, -1: no value (the point stopped, failed or is pending)")


def build_index(
    params: Sequence[Mapping[str, Any]], hashes: Sequence[str], outputs: Mapping[str, xr.Dataset], errors: Mapping[str, str],
    expected: Mapping[str, xr.DataArray] | None = None, harvesters: int = 0, base: Case | None = None,
) -> xr.Dataset:
    """The index Dataset: one entry per point, the swept parameters as coordinates along ``point``.

    Each scalar or per-harvester output is a variable along ``point`` (and ``harvester``): NaN where a
    point has no value (failed, pending; a stopped run's outputs are NaN already). A boolean output
    (``steady_detected``) is an int8 flag, 1 / 0, and -1 where the point has none or stopped, as its
    ``flag_values`` and ``flag_meanings`` say. ``expected`` are the variables every point would have
    (prototypes, :func:`point_variables`), there even when no point has finished; ``harvesters`` the
    most harvesters of any point, the width of the per-harvester ``expected`` variables. Its attributes
    say the sweep: the swept keys, ``sweep_kind``, ``outputs``, ``options`` and (``base``) the base case
    (JSON), so that the index alone tells what every point ran with."""
    n = len(hashes)
    keys: dict[str, None] = {}
    for p in params:
        keys.update(dict.fromkeys(p["overrides"]))
    coords: dict[str, Any] = {
        "point": ("point", np.arange(n), {"units": "1", "long_name": "point index (the sweep's order)"}),
        "point_hash": ("point", np.array(hashes, dtype=object),
                       {"long_name": "hash of the point's parameters (its file's name in the store)"}),
    }
    for key in keys:
        vals = [_point_value(p, key) for p in params]
        attrs = _key_attrs(key)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            arr = np.array(vals, dtype=float if any(isinstance(v, float) for v in vals) else np.int64)
        elif all(isinstance(v, str) for v in vals):  # plain text, so that .sel(...) takes the value itself
            arr = np.array(vals, dtype=object)
        else:  # lists, tables, mixed types: one JSON text each
            arr = np.array([canonical_json(v) for v in vals], dtype=object)
            attrs["comment"] = "each point's value as JSON text, as .sel takes it (e.g. '[0.02,-0.02]')"
        coords[key] = ("point", arr, attrs)
    status = [_index_status(outputs[h]) if h in outputs else ("failed" if h in errors else "pending") for h in hashes]
    data: dict[str, Any] = {
        "status": ("point", np.array(status, dtype=object),
                   {"long_name": "point status: completed, stopped (the run ended itself), failed or pending"}),
        "error": ("point", np.array([errors.get(h, "") for h in hashes], dtype=object),
                  {"long_name": "error of a failed point"}),
    }

    def point_attr(name: str) -> np.ndarray:  # a text attribute of each point's output ("" without one)
        return np.array([outputs[h].attrs.get(name, "") if h in outputs else "" for h in hashes], dtype=object)

    # The point's own status: "completed", or why its run stopped (diverged, plates touched ...).
    data["run_status"] = ("point", point_attr("status"), {"long_name": "the run's own status: completed, or why it stopped"})
    if any("flutter_status" in ds.attrs for ds in outputs.values()) or (params and params[0].get("kind") == "flutter"):
        # what each search found: a static divergence's speed (0 Hz) is no flutter speed, and a plot of
        # flutter_speed alone would mix the two
        data["flutter_status"] = ("point", point_attr("flutter_status"),
                                  {"long_name": "what the flutter search found (aeroharvest.FlutterResult.status)",
                                   "comment": "flutter, divergence (a static divergence: flutter_speed is its "
                                              "speed, at 0 Hz), none_in_range, unstable_at_low_end, "
                                              "search_stopped or no_neutral_speed; empty where the point has "
                                              "none (failed, pending, or stored before this variable existed)"})
        data["flutter_note"] = ("point", point_attr("flutter_note"), {"long_name": "the flutter result's caveat, where it has one"})
    names: dict[str, xr.DataArray] = dict(expected or {})
    k_max = harvesters if any("harvester" in v.dims for v in names.values()) else 0
    for ds in outputs.values():
        for name, v in _scalar_outputs(ds).items():
            names.setdefault(name, v)
            if "harvester" in v.dims:
                k_max = max(k_max, v.sizes["harvester"])
    for name, proto in names.items():
        per_k = "harvester" in proto.dims
        flag = proto.dtype.kind == "b"
        attrs = dict(proto.attrs)
        if flag:  # 1 / 0, -1 for none: a stopped run's False (no window) is not a "not detected"
            arr = np.full((n, k_max) if per_k else (n,), -1, dtype=np.int8)
            meanings, comment = _INDEX_FLAGS.get(name, _DEFAULT_FLAG)
            attrs.update(flag_values=np.array([-1, 0, 1], dtype=np.int8), flag_meanings=meanings, comment=comment)
        else:
            arr = np.full((n, k_max) if per_k else (n,), np.nan)
        for i, h in enumerate(hashes):
            if h in outputs and name in outputs[h] and not (flag and status[i] == "stopped"):
                v = np.asarray(outputs[h][name].values, dtype=arr.dtype)
                if per_k:
                    arr[i, : v.shape[0]] = v
                else:
                    arr[i] = v
        data[name] = (("point", "harvester") if per_k else ("point",), arr, attrs)
    if k_max:
        coords["harvester"] = ("harvester", np.arange(k_max), {"units": "1", "long_name": "harvester index (the case's layout order)"})
    index = xr.Dataset(data, coords=coords)
    index.attrs["swept"] = canonical_json(list(keys))
    index.attrs["points"] = n
    kind = params[0].get("kind") if params else None
    if kind is not None:
        index.attrs["sweep_kind"] = kind
        index.attrs["outputs"] = canonical_json(list(params[0].get("outputs", [])))
        index.attrs["options"] = canonical_json(params[0].get("options", {}))
    if base is not None:
        index.attrs["base_case"] = canonical_json(base.to_dict())
    if kind == "simulate":  # a flutter sweep has no window (a point function's sweep is of kind simulate)
        window = params[0].get("options", {}).get("window")
        # how steady_detected reads: a fixed window is never "detected", which says nothing of the run
        index.attrs["window"] = "auto" if window in (None, "auto") else f"the last {float(window):g} s"
    for what in ("completed", "stopped", "failed", "pending"):
        index.attrs[what] = sum(s == what for s in status)
    from . import __version__

    index.attrs["aeroharvest_version"] = __version__
    # as a result file's (no CF "Conventions": the coordinates are named by dotted case keys, which CF
    # names cannot be)
    name = base.data.get("name") if base is not None else None
    index.attrs["title"] = f"aeroharvest sweep: {name}" if name else "aeroharvest sweep"
    index.attrs["source"] = (f"aeroharvest {__version__}: the index of a sweep's points (one "
                             f"{'flutter search' if kind == 'flutter' else 'run'} each)")
    return index


def as_grid(index: xr.Dataset) -> xr.Dataset:
    """The index with its swept parameters as dimensions (``index.set_index(...).unstack``), for
    ``.sel(...)`` by value and ``.plot()``, each in ascending order; combinations that were not
    swept are NaN.

    Example: ``as_grid(report.index).mean_power.sel(harvester=0).plot(x="flow.speed", hue="harvester.R")``.
    """
    keys = json.loads(index.attrs["swept"])
    if not keys:
        return index
    attrs = {k: dict(index[k].attrs) for k in keys}
    if len(keys) == 1:  # one key: a plain index, nothing to unstack; in order, as unstack leaves two
        # (a grid listed 9.0, 8.5, 8.7 had drawn a line that doubles back, and refused .sel(slice))
        grid = index.swap_dims(point=keys[0]).drop_vars("point").sortby(keys[0])
    else:
        # combinations not swept: a flag's "none" (-1) keeps it an int8 flag, text is empty, numbers NaN
        try:  # xarray's own default: promote the dtype and fill with its missing value
            from xarray.core.dtypes import NA
        except ImportError:  # pragma: no cover - moved in some future xarray
            NA = np.nan
        fill = {}
        for name, v in index.variables.items():  # data and coordinates: every one unstack fills
            if name in keys or name == "point" or "point" not in v.dims:
                continue
            if "flag_values" in v.attrs and v.dtype.kind in "iu":
                fill[name] = -1
            elif v.dtype.kind in "OUS":
                fill[name] = ""
            else:  # every name: before 2025.9 xarray took a missing one as a KeyError
                fill[name] = NA
        grid = index.set_index(point=keys).unstack("point", fill_value=fill)
    for k in keys:
        grid[k].attrs.update(attrs[k])
    return grid


def _index_status(part: xr.Dataset) -> str:
    """A stored point's entry in the index: "completed", or "stopped" for a simulate run that ended
    itself (diverged, a bound, touching plates; its outputs are NaN and ``run_status`` says why). A
    flutter point without flutter is completed: "no flutter" is its answer."""
    return "stopped" if int(part.attrs.get("run_stopped", 0)) else "completed"


# --- running -------------------------------------------------------------------------------------


@dataclass
class SweepReport:
    """What a run of :func:`run_sweep` did; ``index`` is the index Dataset. ``stopped_points`` says why
    each stopped point's run ended (point number -> its ``run_status``, e.g. the plates touching), as
    the index's ``error`` says why each failed point failed."""

    index: xr.Dataset
    store: Path
    total: int
    skipped: int
    computed: int
    failed: int
    recomputed_corrupt: int
    seconds: float
    recomputed_other_version: int = 0

    @property
    def stopped_points(self) -> dict[int, str]:
        """Point number -> its ``run_status``, for each stopped point (from the index)."""
        status, why = self.index.status.values, self.index.run_status.values
        return {i: str(why[i]) for i in range(len(status)) if status[i] == "stopped"}


def run_sweep(
    sweep: Sweep,
    store: str | os.PathLike | None = None,
    executor: Executor | None = None,
    func: Callable[[Mapping[str, Any]], xr.Dataset] | None = None,
    workers: int | None = None,
    threads: int | None = None,
    retry_failed: bool = True,
    progress: bool = True,
    index_interval: float = 5.0,
    max_pending: int | None = None,
    reuse_other_versions: bool = False,
) -> SweepReport:
    """Run every point of ``sweep`` not already in the store, writing each as it finishes.

    ``executor`` is any concurrent.futures.Executor (e.g. ``distributed.Client(...).get_executor()``);
    by default a :func:`local_executor` with ``workers`` and ``threads``, shut down at the end. Points
    are computed by ``func`` (default: ``sweep.function`` of the sweep file, else :func:`run_point`)
    in the workers and written by this process, so the store need not be
    visible to the workers. A point that raises is recorded in ``<hash>.error.json`` and the sweep goes
    on; it is retried on the next run unless ``retry_failed`` is false. At most ``max_pending``
    points are submitted at a time (default: twice the workers of the local pool; all at once on a
    given executor, whose size is unknown here). The index is rewritten every ``index_interval`` s.
    A stored point computed by another aeroharvest version is recomputed (with a warning), unless
    ``reuse_other_versions``: results of two versions are not mixed silently. A point function gets
    the options as :meth:`Sweep.grid` keeps them (``_normal_options``: a default such as window
    "auto" left out).

    Raises StoreError for a store that cannot be used (another sweep holds it; a directory of other
    files), StoreWriteError when a point or the index cannot be written (a full disk: the points
    written before are kept), and SweepTerminated (a SystemExit, status 143 or 129) at SIGTERM or
    SIGHUP in the main thread, after writing the index of what is done.
    """
    from . import __version__

    if _bootstrapping():
        # A spawned worker importing a main module that runs this sweep at its top level: say so in
        # the worker's traceback (the sweep process below reports it too), do not start a sweep here.
        raise RuntimeError(_GUARD_HINT_WORKER)
    unguarded = _unguarded_main_call() if executor is None else None
    t0 = time.perf_counter()
    if func is None:
        func = resolve_function(sweep.options["function"]) if "function" in sweep.options else run_point
    if func is run_point:
        _preflight(sweep.kind)
    cases = sweep.cases()
    sweep.check(cases)  # a Sweep built without Sweep.grid: still before any point runs
    if executor is None:
        workers, threads = _pool_size(workers, threads)  # a bad --workers is an error even with nothing to do
    root = Path(store) if store is not None else sweep.store
    if root is None:
        raise ValueError("store: give a directory for the sweep's results")
    st = SweepStore(root)
    lock = st.lock()  # held to the end: a second sweep on this store would delete our temporaries
    st.clean_temporaries()
    params = sweep.point_params(cases)
    # The point function is part of what a stored point means: one given here (not in the sweep
    # file, whose `function` is hashed with the options) is recorded with each point, and a stored
    # point of another function is recomputed, not reused.
    fname = f"{getattr(func, '__module__', '?')}:{getattr(func, '__qualname__', repr(func))}"
    hashes = [point_hash(p) for p in params]
    case_of = dict(zip(hashes, cases))
    unique = dict(zip(hashes, params))  # a grid may name the same point twice; run it once
    hashes, params = list(unique), list(unique.values())
    outputs: dict[str, xr.Dataset] = {}
    errors: dict[str, str] = {}
    corrupt = 0
    other_versions: collections.Counter[str] = collections.Counter()
    present = set(st.finished())
    todo: list[str] = []
    for h in unique:
        if h in present:
            try:
                stored = st.load_point(h)
                version = str(stored.attrs.get("aeroharvest_version", "unknown"))
                if stored.attrs.get("point_function", fname) == fname:  # older stores did not record it
                    if version == __version__ or reuse_other_versions:
                        outputs[h] = _index_part(stored)
                        continue
                    other_versions[version] += 1
            except StoreError as e:
                warnings.warn(f"{e}; moved aside to {st.quarantine(h).name} and recomputed", stacklevel=2)
                corrupt += 1
        err = st.read_error(h)
        if err is not None and not retry_failed:
            errors[h] = err
            continue
        todo.append(h)
    skipped = len(outputs) + len(errors)
    orphans = len(present - set(unique))
    if orphans and not skipped:
        warnings.warn(f"{st.root}: none of its {orphans} stored point files is a point of this sweep (each point is "
                      "stored by the hash of all its inputs: an edited case, numerics, window or outputs makes new "
                      "points); they are kept, outside the index", stacklevel=2)
    if other_versions:
        found = ", ".join(f"{n} by {v}" for v, n in sorted(other_versions.items()))
        warnings.warn(f"{st.root}: stored points computed by another aeroharvest version ({found}; this is "
                      f"{__version__}) are recomputed; reuse_other_versions=True (--reuse-other-versions) "
                      f"keeps them", stacklevel=2)

    if func is run_point and sweep.kind == "simulate":  # of the points this call computes
        from .simulate import starts_at_rest

        at_rest = sum(starts_at_rest(*case_of[h].initial_state()) for h in todo)
        if at_rest:
            warnings.warn(f"{at_rest} of {len(todo)} points start at rest (initial.* all zero): flat plates in a "
                          f"uniform stream feel no load, so nothing moves in them (0 W at any speed); set initial.h "
                          f"(e.g. 0.01 m) in the sweep's case", stacklevel=2)
    # run_point's variables are in the index even before (or when none) of its points finish
    expected = (point_variables(sweep.kind, sweep.outputs, sweep.options.get("flutter", {}).get("method", "linear"))
                if func is run_point else None)
    most = max((c.n for c in cases), default=0)

    def write_index() -> xr.Dataset:
        index = build_index(params, hashes, outputs, errors, expected, most, sweep.base)
        st.write_index(index)
        return index

    own = executor is None
    if own and todo:
        executor = local_executor(workers, threads)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(unique), initial=skipped, unit="point", desc="sweep", dynamic_ncols=True)
        bar.set_postfix(done=len(outputs), failed=len(errors), left=len(todo))
    failed = 0
    pool_finished = 0  # points the local pool returned (a value or an exception of the point's own)
    queue: collections.deque[str] = collections.deque(todo)
    pending: dict[Future, str] = {}

    def record(h: str, ds: xr.Dataset | None, e: BaseException | None) -> None:
        nonlocal failed
        try:
            if e is not None:
                raise e
            if not isinstance(ds, xr.Dataset):
                raise TypeError(f"the point function returned {type(ds).__name__}, not an xarray.Dataset")
            st.write_point(h, unique[h], ds, fname)
            outputs[h] = _index_part(ds)
            errors.pop(h, None)
        except StoreWriteError:  # the store's fault, not the point's: stop (a rerun computes it again)
            raise
        except Exception as err:  # the point failed: record it and go on  # noqa: BLE001
            msg = f"{type(err).__name__}: {err}"
            st.write_error(h, unique[h], msg + "\n" + "".join(traceback.format_exception(err)))
            errors[h] = msg
            failed += 1
        if bar is not None:
            left = len(unique) - len(outputs) - len(errors)
            bar.set_postfix(done=len(outputs), failed=len(errors), left=left, refresh=False)
            bar.update(1)

    terminations = contextlib.ExitStack()
    asked = terminations.enter_context(_terminations_recorded())  # SIGTERM, SIGHUP: stop as at Ctrl-C, index written
    try:
        # A bounded number of points in flight: finished results are dropped as soon as they are
        # written (a Result can be large), and an interrupted sweep has little work to cancel.
        limit = max_pending or (2 * workers if own else len(todo))
        last, indexed = time.monotonic(), len(outputs) + len(errors)
        suspects: collections.deque[str] = collections.deque()  # in flight when a worker died
        alone: set[str] = set()  # suspects run one at a time, so a second death names the culprit
        while queue or pending or suspects:
            pool_broke = False
            while True:
                if suspects:
                    if pending:
                        break
                    source = suspects
                elif queue and len(pending) < limit:
                    source = queue
                else:
                    break
                h = source.popleft()
                try:
                    fut = executor.submit(func, unique[h])
                except BrokenProcessPool:
                    if not own:
                        raise
                    source.appendleft(h)
                    pool_broke = True
                    break
                if source is suspects:
                    alone.add(h)
                pending[fut] = h
            # with a timeout, so that a recorded SIGTERM is seen within seconds; longer for very many
            # futures in flight (a given executor's), since each wait costs O(pending)
            timeout = max(1.0, 5e-5 * len(pending))
            done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED) if pending else (set(), set())
            _check_terminated(asked)
            broken = []
            for fut in done:
                h = pending.pop(fut)
                e = fut.exception()
                if own and isinstance(e, BrokenProcessPool):
                    broken.append(h)
                else:
                    pool_finished += 1
                    record(h, None if e else fut.result(), e)
            if (broken or pool_broke) and not pool_finished and unguarded:
                # Every worker died before running a point, and the script calls run_sweep outside an
                # `if __name__ == "__main__":` guard: each spawned worker re-ran the script instead of
                # the points. Not the points' fault: record nothing, say what to change.
                raise RuntimeError(_GUARD_HINT.format(where=unguarded))
            if broken or pool_broke:
                # A worker died (killed, out of memory, a crash in native code) and every point in
                # flight failed with it. Start a new pool and rerun those points one at a time: the
                # innocent ones then finish, and only a point that kills its worker alone fails.
                broken += [pending.pop(f) for f in list(pending)]
                executor.shutdown(wait=True, cancel_futures=True)
                executor = local_executor(workers, threads)
                for h in broken:
                    if h in alone:
                        record(h, None, BrokenProcessPool("the worker process died while running this point alone"))
                    else:
                        suspects.append(h)
            if time.monotonic() - last > index_interval and len(outputs) + len(errors) != indexed:
                write_index()  # only when a point was recorded since the last one
                last, indexed = time.monotonic(), len(outputs) + len(errors)
        _check_terminated(asked)
        index = write_index()  # the last points, while SIGTERM and SIGHUP still stop as below
        _check_terminated(asked)
    except BaseException as stop:
        # Ctrl-C (or a failure of the sweep itself): keep the points that finished meanwhile, stop
        # our pool's workers at once (a shutdown would wait for every point handed to the pool, and
        # drop them), then the index of what is done, so that open_sweep shows the finished points; a
        # rerun goes on from the store either way
        for fut, h in list(pending.items()):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                with contextlib.suppress(Exception):
                    record(h, fut.result(), None)
        if own and executor is not None and isinstance(stop, (KeyboardInterrupt, SystemExit, StoreWriteError)):
            _stop_pool(executor)  # nobody waits for the points in flight, or can store them
            executor = None
        try:
            write_index()
        except Exception as err:  # the store is what counts; the index is rebuilt by a rerun  # noqa: BLE001
            warnings.warn(f"the sweep's index was not written: {err}", RuntimeWarning, stacklevel=2)
        lock.close()  # not held by a traceback kept alive (an interactive session's): a rerun may go on
        raise
    finally:
        if bar is not None:
            bar.close()
        try:
            if own and executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)
        finally:
            terminations.close()  # last: a signal before here finds the index written, or writes it
    lock.close()
    _check_terminated(asked)  # asked for after the final check: the sweep is done, the caller still told
    return SweepReport(index, st.root, len(unique), skipped, len(todo) - failed, failed, corrupt, time.perf_counter() - t0,
                       sum(other_versions.values()))


class SweepTerminated(PicklableError, SystemExit):
    """:func:`run_sweep` stopped by SIGTERM (a batch scheduler's time limit, ``kill``) or SIGHUP (a
    closed terminal), after writing the index of the points done: a SystemExit of status 128 + the
    signal's number (143, 129). ``signal`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signal = signum


@contextlib.contextmanager
def _terminations_recorded(on_signal: Callable[[], None] | None = None):
    """SIGTERM and SIGHUP, while the sweep runs in the main thread and where their handlers are the
    default (which would end the process with a stale index), are recorded in the yielded dict's
    ``"signal"``; the sweep's loop raises :class:`SweepTerminated` where it checks
    (:func:`_check_terminated`: after each wait, which lasts at most a few seconds, and after the
    final index). The handler itself does not raise: an exception raised at an arbitrary line had
    been swallowed by a weakref callback (CI), and could leave a future's lock held or the pool's
    shutdown waiting for every point (a review). A program's own handlers, and other threads, are
    left alone. ``on_signal`` (which must not raise) runs in the handler too: what cannot wait for
    the loop's next check, e.g. raising the pool's stop flag before a freed worker takes a queued point."""
    import signal
    import threading

    old: dict = {}
    asked: dict = {"signal": None}
    if threading.current_thread() is threading.main_thread():
        def handle(signum, frame):
            asked["signal"] = signum
            if on_signal is not None:
                on_signal()

        for name in ("SIGTERM", "SIGHUP"):
            sig = getattr(signal, name, None)
            if sig is not None and signal.getsignal(sig) is signal.SIG_DFL:
                old[sig] = signal.signal(sig, handle)
    try:
        yield asked
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _check_terminated(asked: dict) -> None:
    """Raise SweepTerminated if :func:`_terminations_recorded` recorded a SIGTERM or SIGHUP."""
    if asked["signal"] is not None:
        raise SweepTerminated(asked["signal"])


def _stop_pool(executor: ProcessPoolExecutor, grace_s: float = 10.0) -> None:
    """End a local pool now: its queued points are cancelled and its workers terminated mid-point
    (after the terminal's Ctrl-C, which reaches them too, they would take the points already in the
    pool's call queue, which no cancel reaches, and compute them for nobody).

    SIGTERM lets a worker's checkpointed run write its checkpoint (atomically) and end; a worker that
    then waits on the pool's queue can wait for ever (another worker, terminated while it read the
    queue, held its lock) and would outlive us; the reproduction's workers ignore SIGTERM while idle.
    So the workers still alive are killed (SIGKILL) once the CPU time of every one has stood still for
    _STALL_S, or after ``grace_s`` seconds."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = time.monotonic() + grace_s
    last: dict[int, tuple[float, float]] = {}  # pid -> (CPU s, when it last changed)
    while (alive := [p for p in procs if p.is_alive()]) and time.monotonic() < deadline:
        time.sleep(0.1)
        now = time.monotonic()
        stalled = 0
        for p in alive:
            cpu = _cpu_seconds(p.pid)
            if cpu is None:
                continue
            if p.pid not in last or last[p.pid][0] != cpu:
                last[p.pid] = (cpu, now)
            elif now - last[p.pid][1] >= _STALL_S:
                stalled += 1
        # all at once, when none works any more: a worker's death has the standard pool SIGTERM the
        # others, which would stop one still writing its checkpoint at once
        if stalled == len(alive):
            break
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.kill()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=5.0)


#: A terminated worker whose CPU time has not moved for this long (s) is idle, not checkpointing.
_STALL_S = 1.0


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time (s) of process ``pid`` from /proc (None where there is no /proc)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return None


_GUARD_HINT = (
    "the sweep's worker processes died before running any point: {where} calls run_sweep at its top "
    "level, outside an `if __name__ == \"__main__\":` block. The local pool starts its workers with "
    "\"spawn\", which imports the main module in every worker, so each worker ran the script (and this "
    "sweep) again instead of its points. Put the run_sweep call (and any other code that should run "
    "once) under `if __name__ == \"__main__\":`, as the multiprocessing documentation asks; nothing "
    "was recorded as failed"
)


_GUARD_HINT_WORKER = (
    "run_sweep was called while this process, a worker of a sweep's process pool, imports the main "
    "module: the script calls run_sweep at its top level, outside an `if __name__ == \"__main__\":` "
    "block (the \"spawn\" start method imports the main module in every worker). Put the call under "
    "`if __name__ == \"__main__\":`"
)


def _bootstrapping() -> bool:
    """True in a spawned child process while it imports its parent's main module (multiprocessing
    sets ``_inheriting`` on the current process for that time; its own check of starting a process
    then is the same)."""
    return bool(getattr(multiprocessing.current_process(), "_inheriting", False))


def _unguarded_main_call() -> str | None:
    """"FILE:LINE" when the caller of run_sweep is the top-level code of a main module that the spawn
    start method runs again in every worker (a script, or ``python -m module``), outside any ``if``
    on ``__name__``; None otherwise (also when the source cannot be read: no false alarms)."""
    import ast
    import linecache
    import sys

    main = sys.modules.get("__main__")
    if main is None:
        return None
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None and (name == "__main__" or name.endswith(".__main__")):
        return None  # spawn does not run a package's __main__ again
    if name is None and not getattr(main, "__file__", None):
        return None  # interactive, -c, stdin: nothing is imported again
    frame, top = sys._getframe(1), None
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is vars(main):
            top = frame
        frame = frame.f_back
    if top is None:
        return None
    filename, line = top.f_code.co_filename, top.f_lineno
    try:
        tree = ast.parse("".join(linecache.getlines(filename)) or Path(filename).read_text())
    except (OSError, SyntaxError, ValueError):
        return None

    def guarded(body: list[ast.stmt]) -> bool | None:
        """Whether the statement of ``body`` holding ``line`` is under an ``if`` on __name__ (None:
        no statement holds it)."""
        for node in body:
            if not node.lineno <= line <= (node.end_lineno or node.lineno):
                continue
            if isinstance(node, ast.If) and any(isinstance(n, ast.Name) and n.id == "__name__" for n in ast.walk(node.test)):
                return True
            inner = [getattr(node, f, []) for f in ("body", "orelse", "finalbody", "handlers")]
            for part in inner:
                found = guarded([s for s in part if isinstance(s, ast.stmt)] + [
                    s for h in part if isinstance(h, ast.ExceptHandler) for s in h.body])
                if found is not None:
                    return found
            return False
        return None

    return None if guarded(tree.body) in (True, None) else f"{filename}:{line}"


def _preflight(kind: str) -> None:
    """Fail at once, not once per point, when this build lacks the function the points call."""
    import aeroharvest as ah

    need = "flutter_speed" if kind == "flutter" else "simulate"
    if not hasattr(ah, need):
        raise RuntimeError(f"kind = {kind!r} sweeps call aeroharvest.{need}, which this build of aeroharvest lacks")


def _index_part(ds: xr.Dataset) -> xr.Dataset:
    """Only the variables the index needs, so a long sweep does not keep every Result in memory."""
    part = xr.Dataset(_scalar_outputs(ds)).load()
    part.attrs["status"] = str(ds.attrs.get("status", "completed"))
    part.attrs["run_stopped"] = int(ds.attrs.get("run_stopped", 0))
    return part


def open_sweep(store: str | os.PathLike) -> tuple[xr.Dataset, Callable[[str], xr.Dataset]]:
    """The index of a store and a function that loads (checked) the point with a given hash."""
    st = SweepStore(store)
    return st.load_index(), st.load_point
