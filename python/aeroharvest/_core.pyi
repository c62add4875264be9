"""Typing for the compiled core (rust/bindings.rs)."""

import numpy as np
import numpy.typing as npt

__version__: str
FMM_AUTO_CROSSOVER: int
FMM_AUTO_CROSSOVER_CORE: int

def induced_velocity(
    targets: npt.NDArray[np.float64],
    sources: npt.NDArray[np.float64],
    gamma: npt.NDArray[np.float64],
    delta: float = 0.0,
    method: str = "auto",
    tol: float = 1e-10,
) -> npt.NDArray[np.float64]: ...
def self_induced_velocity(
    points: npt.NDArray[np.float64],
    gamma: npt.NDArray[np.float64],
    delta: float = 0.0,
    method: str = "auto",
    tol: float = 1e-10,
) -> npt.NDArray[np.float64]: ...
def thread_count() -> int: ...
def simd_level() -> str: ...

class AeroCore:
    step: int
    wake_size: int
    def __init__(
        self,
        b: npt.NDArray[np.float64],
        a: npt.NDArray[np.float64],
        x_ref: npt.NDArray[np.float64],
        y_ref: npt.NDArray[np.float64],
        panels: int,
        u_inf: float,
        rho: float,
        delta_plate: float,
        delta_wake: float,
        poses: npt.NDArray[np.float64],
        wake_solver: str = "auto",
        wake_tol: float = 1e-10,
        wake_cutoff: float | None = None,
    ) -> None: ...
    def evaluate(
        self, poses: npt.NDArray[np.float64], tau: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def commit(self) -> None: ...
    def convect(self, dt: float) -> None: ...
    def bound_gamma(self) -> npt.NDArray[np.float64]: ...
    def bound_circulation(self) -> npt.NDArray[np.float64]: ...
    def wake_circulation(self) -> npt.NDArray[np.float64]: ...
    def far_circulation(self) -> npt.NDArray[np.float64]: ...
    def set_far_circulation(self, gamma: npt.NDArray[np.float64]) -> None: ...
    def poses(self) -> npt.NDArray[np.float64]: ...
    def restore(
        self,
        wake_x: npt.NDArray[np.float64],
        wake_y: npt.NDArray[np.float64],
        wake_gamma: npt.NDArray[np.float64],
        wake_plate: npt.NDArray[np.uint32],
        wake_step: npt.NDArray[np.uint32],
        gamma: npt.NDArray[np.float64],
        poses: npt.NDArray[np.float64],
        step: int,
    ) -> None: ...
    def wake(
        self,
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.uint32],
        npt.NDArray[np.uint32],
    ]: ...
    def influence_matrix(self, poses: npt.NDArray[np.float64], tau: float) -> npt.NDArray[np.float64]: ...
    def min_plate_distance(self, poses: npt.NDArray[np.float64]) -> tuple[float, int, int]: ...
