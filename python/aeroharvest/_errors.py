"""Pickling of the package's exceptions whose ``__init__`` takes other arguments than their ``args``.

Such an exception crosses a process pool (a sweep's or a reproduction's workers, Dask) by pickle,
which rebuilds it as ``cls(*args)``: ``RunTerminated(143)`` had failed (``checkpoint`` missing), the
pool's result reader broke the pool, and ``SweepTerminated(143)`` had come back as status 271.
"""

from __future__ import annotations

from typing import Any


class PicklableError:
    """Mixin (before the builtin exception base): pickled by its ``args`` and attributes, rebuilt
    without calling ``__init__`` again."""

    def __reduce__(self) -> tuple[Any, ...]:
        return _rebuild, (type(self), self.args, dict(self.__dict__))


def _rebuild(cls: type, args: tuple, state: dict) -> BaseException:
    e = cls.__new__(cls, *args)
    # the builtin base's own __init__ (SystemExit's sets ``code`` from args), not the class's
    next(b for b in cls.__mro__ if b.__module__ == "builtins").__init__(e, *args)
    e.__dict__.update(state)
    return e
