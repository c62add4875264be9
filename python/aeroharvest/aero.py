"""The aerodynamics of an array, over the Rust core: one evaluation per call, wake kept in Rust.

State arrays use the simulator's layout, one row per harvester: y = (h, θ, V, ḣ, θ̇) in
(m, rad, V, m/s, rad/s). The plates' poses are the columns (h, θ, ḣ, θ̇).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .layout import Layout

POSE_COLUMNS = [0, 1, 3, 4]
_POSE_INDEX = np.array(POSE_COLUMNS)


@dataclass(frozen=True)
class WakeSnapshot:
    """The free vortices at one instant: positions (m), circulations (m²/s, clockwise positive),
    the plate that shed each one, and the step at which it was shed."""

    x: np.ndarray
    y: np.ndarray
    gamma: np.ndarray
    plate: np.ndarray
    step: np.ndarray


class Aerodynamics:
    """UVLM of the plates of ``layout`` in a free stream ``speed`` (m/s) along +x.

    Parameters
    ----------
    layout : the harvesters and their rest positions.
    speed : free-stream speed U∞ (m/s).
    panels : elements N per plate.
    rho : air density (kg/m³).
    delta : Krasny core (m) for velocities at wake vortices.
    delta_plate : core (m) at points on the plates; 0 is the singular kernel (MODEL.md).
    y0 : initial state (K, 5); the plates start at its poses with no circulation (impulsive start).
    wake_solver : "auto" | "direct" | "fmm": how wake-induced velocities are summed.
    wake_tol : relative tolerance of the FMM.
    wake_cutoff : optional far-wake cutoff (m downstream of each reference point); None keeps the
        whole wake (MODEL.md).
    """

    def __init__(
        self,
        layout: Layout,
        speed: float,
        panels: int,
        rho: float,
        delta: float,
        delta_plate: float,
        y0: np.ndarray,
        wake_solver: str = "auto",
        wake_tol: float = 1e-10,
        wake_cutoff: float | None = None,
    ) -> None:
        hs = layout.harvesters
        self.layout = layout
        self.speed = float(speed)
        self.core = _core.AeroCore(
            np.array([h.b for h in hs]),
            np.array([h.a for h in hs]),
            np.ascontiguousarray(layout.positions[:, 0]),
            np.ascontiguousarray(layout.positions[:, 1]),
            int(panels),
            float(speed),
            float(rho),
            float(delta_plate),
            float(delta),
            poses(y0),
            wake_solver,
            float(wake_tol),
            None if wake_cutoff is None else float(wake_cutoff),
        )

    def loads(self, y: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Lift (N/m, +y) and moment (N m/m, nose-up) per plate at state ``y``, time t_n + ``tau``."""
        return self.core.evaluate(poses(y), tau)

    def commit(self) -> None:
        """Accept the last evaluation as the new time level (sheds its vortices)."""
        self.core.commit()

    def convect(self, dt: float) -> None:
        """Move the wake over ``dt`` (s) with its velocities at the current time level."""
        self.core.convect(dt)

    @property
    def wake_size(self) -> int:
        return self.core.wake_size

    def wake(self) -> WakeSnapshot:
        return WakeSnapshot(*self.core.wake())

    def circulation(self) -> tuple[np.ndarray, np.ndarray]:
        """Total bound and wake circulation of each plate (m²/s)."""
        return self.core.bound_circulation(), self.core.wake_circulation()

    def min_distance(self, y: np.ndarray) -> tuple[float, int, int]:
        """Smallest distance (m) between two plates at state ``y``, with the pair."""
        return self.core.min_plate_distance(poses(y))


def poses(y: np.ndarray) -> np.ndarray:
    """Plate poses (K, 4) = (h, θ, ḣ, θ̇) from states (K, 5)."""
    # take() on a float array gives a fresh C-ordered copy, six times faster than fancy indexing
    return np.asarray(y, dtype=float).take(_POSE_INDEX, axis=1)
