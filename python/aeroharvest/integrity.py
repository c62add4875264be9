"""File integrity: a sha256 trailer on every NetCDF file aeroharvest writes.

HDF5 ignores bytes past its end-of-file address, so a file with the trailer is still an ordinary
NetCDF-4 file for any tool. Readers check the digest before HDF5 parses anything, because some damaged
HDF5 metadata makes the library loop forever instead of failing (found by flipping single bits).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from .results import ResultFileError

#: Every file the store writes ends with this tag and the sha256 (hex) of the bytes before it. HDF5
#: ignores bytes past its end-of-file address, so the file stays an ordinary NetCDF-4 file; the reader
#: checks the digest *before* HDF5 parses anything, because some damaged HDF5 metadata makes the
#: library loop forever instead of failing (found by flipping single bits of a point file).
_TRAILER_TAG = b"\naeroharvest-sha256:"
_TRAILER_LEN = len(_TRAILER_TAG) + 64 + 1


def append_checksum(path: str | os.PathLike) -> None:
    """Append the checksum trailer to a finished NetCDF file (before it is renamed into place)."""
    with open(path, "rb+") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
        f.write(_TRAILER_TAG + digest.encode() + b"\n")


def verified_bytes(path: Path, checksum: str) -> bytes | None:
    """The file's HDF5 bytes after the trailer check; None when there is no trailer and it is optional."""
    data = path.read_bytes()
    tail = data[-_TRAILER_LEN:]
    if len(data) < _TRAILER_LEN or not tail.startswith(_TRAILER_TAG):
        if checksum == "required":
            raise ResultFileError(f"{path}: no checksum trailer; the file is truncated or was not written by the store")
        return None
    body, digest = data[:-_TRAILER_LEN], tail[len(_TRAILER_TAG) : -1]
    if hashlib.sha256(body).hexdigest().encode() != digest or not tail.endswith(b"\n"):
        raise ResultFileError(f"{path}: sha256 checksum mismatch; the file is corrupted")
    return body


