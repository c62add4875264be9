"""The package version (from the installed metadata, else the compiled core's)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("aeroharvest")
except PackageNotFoundError:  # running from a source tree
    pass
