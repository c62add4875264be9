"""File integrity: a sha256 trailer on every NetCDF file aeroharvest writes.

HDF5 ignores bytes past its end-of-file address, so a file with the trailer is still an ordinary
NetCDF-4 file for any tool. Readers check the digest before HDF5 parses anything, because some damaged
HDF5 metadata makes the library loop forever instead of failing (found by flipping single bits).
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .results import ResultFileError


def _file_mode() -> int:
    """0o666 less the process's umask, read once at import: reading it means setting it, which is not
    safe while other threads create files."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


#: The mode open() gives a new file here; the atomic writers' temporaries (private, from mkstemp) get it.
FILE_MODE = _file_mode()

#: Every file aeroharvest writes atomically ends with this tag and the sha256 (hex) of the bytes before it. HDF5
#: ignores bytes past its end-of-file address, so the file stays an ordinary NetCDF-4 file; the reader
#: checks the digest *before* HDF5 parses anything, because some damaged HDF5 metadata makes the
#: library loop forever instead of failing (found by flipping single bits of a point file).
_TRAILER_TAG = b"\naeroharvest-sha256:"
_TRAILER_LEN = len(_TRAILER_TAG) + 64 + 1


def _temporary_prefix(path: Path) -> str:
    """How :func:`write_netcdf`'s temporaries beside ``path`` begin ('.name.XXXX.tmp')."""
    return f".{path.name}."


def remove_stale_temporaries(path: str | os.PathLike, age: float = 600.0) -> None:
    """Remove the temporaries a killed :func:`write_netcdf` of ``path`` left beside it, once they are
    ``age`` s old: a live writer (another run on the same file) finishes in seconds, so a temporary
    that old is a leftover. A directory that cannot be listed is left alone."""
    import time

    path = Path(path)
    now, prefix = time.time(), _temporary_prefix(path)
    try:
        for f in path.parent.iterdir():
            if f.name.startswith(prefix) and f.name.endswith(".tmp") and f.is_file() \
                    and now - f.stat().st_mtime >= age:
                f.unlink(missing_ok=True)
    except OSError:
        pass  # the write itself says what is wrong with the directory


def coordinate_encoding(ds: Any, encoding: dict | None = None) -> dict:
    """``encoding`` (per variable, as ``to_netcdf`` takes it) with no fill value for float coordinates:
    CF forbids missing values in coordinates, and xarray would give them a NaN ``_FillValue``."""
    enc = {k: dict(v) for k, v in (encoding or {}).items()}
    for name, c in ds.coords.items():
        if c.dtype.kind == "f" and "_FillValue" not in c.encoding:
            enc.setdefault(name, {}).setdefault("_FillValue", None)
    return enc


def write_atomically(path: str | os.PathLike, write: Callable[[str], None], prefix: str | None = None,
                     suffix: str = ".tmp") -> Path:
    """Have ``write(tmp)`` write a unique temporary file beside ``path`` ('.name.XXXX.tmp', which
    :func:`remove_stale_temporaries` knows, unless ``prefix`` and ``suffix`` say otherwise: the sweep
    store's own), then fsync it, rename it into place and fsync the directory. On any failure (a full
    disk, Ctrl-C) the temporary is removed and ``path`` keeps its previous content."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=_temporary_prefix(path) if prefix is None else prefix, suffix=suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, FILE_MODE)  # as open() would create it (mkstemp makes it private)
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)
    return path


def try_lock(path: str | os.PathLike, what: str):
    """An exclusive ``flock`` on ``path`` (created if missing): the open file, held until it is closed
    or the process ends; None when another process holds it. Where there is no lock to take (not
    POSIX; a file system without locks, e.g. Lustre without -o flock: ENOSYS) the file is returned
    unlocked, with a RuntimeWarning that ``what`` would not be protected."""
    fh = open(path, "a+")  # noqa: SIM115 (held open: the lock lasts as long as the file)
    try:
        import fcntl

        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # not POSIX: no lock
        pass
    except BlockingIOError:  # held by another process
        fh.close()
        return None
    except OSError as e:
        import warnings

        warnings.warn(f"cannot lock {path} ({e.strerror or e}); {what} would not be protected", RuntimeWarning,
                      stacklevel=3)
    return fh


def write_netcdf(ds: Any, path: str | os.PathLike, **kw: Any) -> Path:
    """Write the xarray Dataset ``ds`` to ``path`` as NetCDF-4 with the checksum trailer, atomically.

    The file is serialised in memory where xarray can (no HDF5 handle on disk to fail half-way),
    written to a unique temporary file beside ``path``, fsynced and renamed into place; the
    directory is fsynced too. On any failure (a full disk) the temporary file is removed and
    ``path`` keeps its previous content.
    """
    enc = coordinate_encoding(ds, kw.pop("encoding", None))
    if enc:
        kw["encoding"] = enc

    def write(tmp: str) -> None:
        body = netcdf_bytes(ds, **kw)
        if body is None:
            to_netcdf_file(ds, tmp, **kw)
            append_checksum(tmp)
        else:
            with open(tmp, "wb") as f:
                f.write(body + checksum_trailer(body))

    return write_atomically(path, write)


def netcdf_bytes(ds: Any, **kw: Any) -> bytes | None:
    """``ds`` as the bytes of a NetCDF-4 file (h5netcdf), made in memory (so that a full disk fails
    one plain write, not HDF5 half-way); None for an xarray that writes h5netcdf to files only.

    With a dask.distributed Client in this process xarray would lock the write with a distributed
    lock named after the in-memory buffer, which fails ("Semaphore or Lock not known": Result.save
    in such a session) or hangs; dask's synchronous scheduler, for this call, gives it a plain
    lock. Our Datasets hold NumPy arrays, so nothing else changes."""
    try:
        with _plain_write_lock():
            return bytes(ds.to_netcdf(engine="h5netcdf", **kw))
    except ValueError:  # an xarray that writes h5netcdf to files only
        return None


def to_netcdf_file(ds: Any, path: str | os.PathLike, **kw: Any) -> None:
    """``ds.to_netcdf(path)`` (h5netcdf) for an xarray that cannot write to memory. A write that fails
    half-way (a full disk) leaves an open HDF5 file in the exception's frames, whose finaliser crashes
    the process in a later write: the frames are cleared and collected here, which narrows that but
    does not remove it (measured 2026-12-24 under a file-size limit: HDF5's own cleanup of the failed
    file still crashed). The in-memory path of :func:`netcdf_bytes`, which the current xarray takes,
    is the safe one."""
    import traceback

    try:
        with _plain_write_lock():
            ds.to_netcdf(path, engine="h5netcdf", **kw)
    except BaseException as e:
        traceback.clear_frames(e.__traceback__)
        gc.collect()
        raise


@contextlib.contextmanager
def _plain_write_lock():
    """dask's synchronous scheduler while a dask.distributed Client is active (see netcdf_bytes)."""
    import sys

    if "distributed" not in sys.modules:  # no Client without it
        yield
        return
    import dask

    with dask.config.set(scheduler="synchronous"):
        yield


def fsync_dir(path: str | os.PathLike) -> None:
    """fsync a directory, so that a rename into it survives a crash (where the filesystem allows)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def checksum_trailer(body: bytes) -> bytes:
    """The trailer that :func:`append_checksum` appends to a file holding ``body``."""
    return _TRAILER_TAG + hashlib.sha256(body).hexdigest().encode() + b"\n"


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _is_whole_hdf5(data: bytes) -> bool:
    """True when ``data`` is an HDF5 file (superblock version 0-3 at offset 0) exactly as long as its
    superblock says: a file another tool rewrote, as opposed to one cut short."""
    if not data.startswith(_HDF5_SIGNATURE) or len(data) < 48:
        return False
    version = data[8]
    if version in (2, 3):  # signature, versions, sizes, flags, then base, extension, EOF addresses
        size = data[9]
        if size != 8:
            return False
        eof = int.from_bytes(data[12 + 2 * size : 12 + 3 * size], "little")
    elif version in (0, 1):  # base, free-space, EOF addresses follow 16 (version 1: 20) bytes of header
        size = data[13]
        start = 24 if version == 0 else 28
        if size != 8 or len(data) < start + 4 * size:
            return False
        eof = int.from_bytes(data[start + 2 * size : start + 3 * size], "little")
    else:
        return False
    return eof == len(data)


def append_checksum(path: str | os.PathLike) -> None:
    """Append the checksum trailer to a finished NetCDF file (before it is renamed into place)."""
    with open(path, "rb+") as f:
        f.write(checksum_trailer(f.read()))


def verified_bytes(path: Path, checksum: str) -> bytes | None:
    """The file's HDF5 bytes after the trailer check; None when there is no trailer and it is optional."""
    data = path.read_bytes()
    tail = data[-_TRAILER_LEN:]
    if len(data) < _TRAILER_LEN or not tail.startswith(_TRAILER_TAG):
        if checksum == "required":
            if _is_whole_hdf5(data):
                raise ResultFileError(f"{path}: no checksum trailer, though the file is whole HDF5: it was rewritten by "
                                      "another tool (netCDF4 or h5py opened it for writing, which drops the trailer) or "
                                      "written by an early aeroharvest, before its files kept checksums, so "
                                      "aeroharvest cannot vouch for it; annotate a copy instead")
            raise ResultFileError(f"{path}: no checksum trailer; the file is truncated or was not written by aeroharvest")
        return None
    body, digest = data[:-_TRAILER_LEN], tail[len(_TRAILER_TAG) : -1]
    if hashlib.sha256(body).hexdigest().encode() != digest or not tail.endswith(b"\n"):
        raise ResultFileError(f"{path}: sha256 checksum mismatch; the file is corrupted")
    return body


