"""Arrangements of harvesters: vertical stacks, tandem rows, staggered grids or any positions.

A layout is a list of harvesters (which may differ) and the rest position of each reference point
(x_ref, y_ref) in metres, with x downstream and y up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import checks
from .harvester import Harvester

#: Smallest allowed gap between two plates at rest, as a fraction of the (smaller) chord. Below a tenth
#: of a chord the plates' interaction is carried by a handful of vortex points (3 element lengths at
#: N = 30), and the attached, inviscid flow the model assumes between them no longer holds.
MIN_GAP_CHORDS = 0.1
#: Most harvesters in one layout: every step couples all plates (dense N·n system), so beyond a few
#: hundred a run is out of reach anyway.
MAX_HARVESTERS = 256
#: Farthest a reference point may lie from the origin, in chords: there double precision still
#: resolves an element of a 1000-element plate to ~2e-7 of its length (1e16 m, far beyond, did not).
MAX_POSITION_CHORDS = 1e6

#: Most elements N per plate in a run (simulate, flutter_speed): the same dense system grows as N².
MAX_PANELS = 1000


@dataclass(frozen=True, eq=False)
class Layout:
    """Harvesters and the rest positions (m) of their reference points.

    Two layouts are equal when their harvesters and positions are; a layout can be a dict key.
    """

    harvesters: tuple[Harvester, ...]
    positions: np.ndarray = field(repr=False)

    def __init__(self, harvesters: Sequence[Harvester] | Harvester, positions: np.ndarray | Sequence) -> None:
        try:
            if np.iscomplexobj(positions):  # not cut to their real parts
                raise TypeError
            pos = np.asarray(positions, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"positions must be an (n, 2) array of numbers (m), got {positions!r}") from None
        if pos.ndim == 1 and pos.size == 2:
            pos = pos.reshape(1, 2)
        if pos.ndim != 2 or pos.shape[1] != 2 or not 1 <= pos.shape[0] <= MAX_HARVESTERS:
            raise ValueError(f"positions must have shape (n, 2) with 1 <= n <= {MAX_HARVESTERS}, got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions must be finite")
        hs = _harvesters(harvesters, pos.shape[0])
        chord = min(h.chord for h in hs)
        if np.max(np.abs(pos)) > MAX_POSITION_CHORDS * chord:
            # beyond this, double precision no longer resolves the panels' Δx (1e16 m: a plunge 3e-5 m off)
            raise ValueError(f"positions must lie within {MAX_POSITION_CHORDS:.0e} chords ({MAX_POSITION_CHORDS * chord:.4g} "
                             f"m) of the origin, got {np.max(np.abs(pos)):.4g} m (a unit slip?)")
        object.__setattr__(self, "harvesters", hs)
        object.__setattr__(self, "positions", pos + 0.0)  # a copy, with -0.0 as 0.0 (equal, so hashed alike)
        self.positions.setflags(write=False)
        _check_gaps(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Layout):
            return NotImplemented
        return self.harvesters == other.harvesters and np.array_equal(self.positions, other.positions)

    def __hash__(self) -> int:
        return hash((self.harvesters, self.positions.tobytes()))

    def __repr__(self) -> str:
        # where the plates are is what defines a layout: the positions first, equal harvesters once
        pos = "[" + ", ".join(f"[{x:.6g}, {y:.6g}]" for x, y in self.positions) + "]"
        first = self.harvesters[0]
        hs = (f"{self.n} × {first!r}" if all(h == first for h in self.harvesters)
              else "(" + ", ".join(map(repr, self.harvesters)) + ")")
        return f"Layout(positions={pos} (m), harvesters={hs})"

    @property
    def n(self) -> int:
        """Number of harvesters."""
        return len(self.harvesters)

    def __len__(self) -> int:
        return self.n

    def segments(self) -> np.ndarray:
        """Leading- and trailing-edge positions at rest, shape (n, 2, 2) (m)."""
        return self.segments_at(np.zeros((self.n, 2)))

    def segments_at(self, q: np.ndarray) -> np.ndarray:
        """Leading- and trailing-edge positions at plunge q[:, 0] (m, down) and pitch q[:, 1] (rad,
        nose-up), shape (n, 2, 2) (m): the body frame of MODEL.md, as the core's."""
        q = self._states(q)
        out = np.empty((self.n, 2, 2))
        for i, (h, (x, y)) in enumerate(zip(self.harvesters, self.positions)):
            c, s = math.cos(q[i, 1]), math.sin(q[i, 1])
            for k, arm in enumerate((h.s_le, h.s_te)):
                out[i, k] = (x + arm * c, y - q[i, 0] - arm * s)
        return out

    def _states(self, q) -> np.ndarray:
        """``q`` as an (n, ≥2) float array of finite (h, θ, …) rows, or ValueError naming it."""
        try:
            a = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"q must be an ({self.n}, k) array, k >= 2, of (h, theta, ...) rows (m, rad), "
                             f"got {q!r}") from None
        if a.ndim != 2 or a.shape[0] != self.n or a.shape[1] < 2:
            raise ValueError(f"q must have shape ({self.n}, k) with k >= 2: (h, theta, ...) per harvester "
                             f"(m, rad), got {a.shape}")
        if not np.all(np.isfinite(a[:, :2])):
            raise ValueError("q must be finite")
        return a

    def closest_pair(self, q: np.ndarray | None = None) -> tuple[float, int, int]:
        """Smallest plate-to-plate distance (m) at rest, or at states ``q``, with the pair (i, j)."""
        if self.n < 2:
            return (math.inf, 0, 0)
        seg = self.segments() if q is None else self.segments_at(q)
        d, i, j = _pair_distances(seg)
        k = int(np.argmin(d))  # the first of equal minima, in (i, j) order
        return (float(d[k]), int(i[k]), int(j[k]))

    def to_dict(self) -> dict:
        """The positions (m) and each harvester's parameters, as plain JSON-able data."""
        return {
            "positions": self.positions.tolist(),
            "harvesters": [h.to_dict() for h in self.harvesters],
        }


def _harvesters(h: Sequence[Harvester] | Harvester, n: int) -> tuple[Harvester, ...]:
    if isinstance(h, Harvester):
        return (h,) * n
    # a string or a mapping iterates, but into characters or keys, never into harvesters
    if isinstance(h, (str, bytes, dict)) or not hasattr(h, "__iter__"):
        raise TypeError(f"the harvesters must be a Harvester or a sequence of Harvesters, got {type(h).__name__}")
    hs = tuple(h)
    if len(hs) != n:
        raise ValueError(f"{len(hs)} harvesters given for {n} positions")
    for i, x in enumerate(hs):
        if not isinstance(x, Harvester):
            raise TypeError(f"harvesters[{i}] must be a Harvester, got {type(x).__name__}")
    return hs


def _pair_distances(seg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances (m) of every pair i < j of segments ``seg`` (n, 2, 2), with i and j, all pairs at once
    (a layout of 256 plates has 32,640): 0 if the two cross, else the least distance of an end of one
    from the other."""
    i, j = np.triu_indices(seg.shape[0], k=1)
    a0, a1, b0, b1 = seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1]

    def point_seg(p, s0, s1):
        d = s1 - s0
        dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        t = np.clip(np.einsum("ij,ij->i", p - s0, d) / dd, 0.0, 1.0)
        return np.hypot(*(s0 + t[:, None] * d - p).T)

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    crossing = (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)
    d = np.minimum.reduce([point_seg(a0, b0, b1), point_seg(a1, b0, b1), point_seg(b0, a0, a1), point_seg(b1, a0, a1)])
    return np.where(crossing, 0.0, d), i, j


def _check_gaps(layout: Layout) -> None:
    if layout.n < 2:
        return
    d, i, j = _pair_distances(layout.segments())
    chord = np.array([h.chord for h in layout.harvesters])
    c = np.minimum(chord[i], chord[j])
    # The least gap itself is allowed: positions built from it (centred stacks, i·spacing − offset)
    # round, which left 0.1 chord refused for some n (6, 8-11), so the gaps get a slack of 1e-9 of it.
    bad = np.flatnonzero(d < MIN_GAP_CHORDS * c * (1.0 - 1e-9))
    if bad.size:
        k = bad[0]  # the first pair in (i, j) order, as a loop over the pairs would find
        what = "overlap or touch" if d[k] <= 0.0 else f"are {d[k]:.4g} m apart"
        raise ValueError(
            f"harvesters {i[k]} and {j[k]} {what}: plates must be at least {MIN_GAP_CHORDS} chord "
            f"({MIN_GAP_CHORDS * c[k]:.4g} m) apart at rest"
        )


def vertical(h: Harvester | Sequence[Harvester], n: int | None = None, spacing: float | None = None) -> Layout:
    """``n`` harvesters stacked vertically, reference points ``spacing`` (m) apart, centred on y = 0.

    Harvester 0 is at the bottom and y grows with the index. ``spacing`` is the paper's d (d/b = 1
    means ``spacing = h.b``).
    """
    return Layout(h, _stack(h, n, spacing, "vertical"))


def _stack(h, n, spacing, kind: str) -> np.ndarray:
    """Positions (m) of ``n`` reference points ``spacing`` apart in y, centred on y = 0."""
    n = _count(h, n)
    if spacing is None:
        raise ValueError(f"spacing (m) is required for a {kind} layout")
    spacing = _positive("spacing", spacing)
    y = (np.arange(n) - (n - 1) / 2.0) * spacing
    return np.column_stack([np.zeros(n), y])


def tandem(h: Harvester | Sequence[Harvester], n: int | None = None, gap: float | None = None) -> Layout:
    """``n`` harvesters in a row along the stream, ``gap`` (m) from each trailing edge to the next leading edge."""
    n = _count(h, n)
    if gap is None:
        raise ValueError("gap (m) is required for a tandem layout")
    gap = _positive("gap", gap)
    hs = _harvesters(h, n)
    x = [0.0]
    for i in range(1, n):
        x.append(x[-1] + hs[i - 1].s_te + gap - hs[i].s_le)
    return Layout(hs, np.column_stack([np.array(x), np.zeros(n)]))


def staggered(
    h: Harvester | Sequence[Harvester], n: int | None = None, spacing: float | None = None, stagger: float = 0.0
) -> Layout:
    """A vertical stack (``spacing`` m between reference points, required) whose harvester i is
    shifted ``i * stagger`` (m) downstream."""
    pos = _stack(h, n, spacing, "staggered")
    # The gaps are checked on the staggered plates only: a small spacing with a large stagger is valid.
    pos[:, 0] = np.arange(len(pos)) * checks.real("stagger", stagger, unit="m")
    return Layout(h, pos)


def single(h: Harvester | None = None) -> Layout:
    """One harvester at the origin (default: ``Harvester.erturk2010()``)."""
    if h is not None and not isinstance(h, Harvester):
        raise TypeError(f"h must be a Harvester or None, got {type(h).__name__}")
    return Layout(h or Harvester.erturk2010(), np.zeros((1, 2)))


def _count(h, n) -> int:
    if n is None:
        if isinstance(h, Harvester):
            raise ValueError("n (number of harvesters) is required with a single Harvester")
        n = len(h)
    return checks.integer("n", n, 1, MAX_HARVESTERS)


def _positive(name: str, x: float) -> float:
    return checks.real(name, x, 0.0, None, unit="m", lo_open=True)
