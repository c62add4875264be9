"""Hamming's modified fourth-order predictor–corrector, started with classical RK4.

Generic over any first-order system y' = f(t, y) with y an ndarray of any shape (MODEL.md, "Time
integration and coupling"). With y_n, f_n the solution and slope at t_n:

- predictor: p = y_{n−3} + (4Δt/3)(2f_n − f_{n−1} + 2f_{n−2})
- modifier:  m = p − (112/121)(p_n − c_n)
- corrector: c = (9y_n − y_{n−2})/8 + (3Δt/8)(f(t_{n+1}, m) + 2f_n − f_{n−1}), iterated with m ← c
  until the change is below a relative tolerance
- final:     y_{n+1} = c + (9/121)(p − c)

The first three steps are RK4, which builds the history. Every step ends with one evaluation
f(t_{n+1}, y_{n+1}), so the last call of ``f`` in a step is always at the accepted state: a coupled
caller can treat it as the final load evaluation of the step.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._errors import PicklableError

Rhs = Callable[[float, np.ndarray], np.ndarray]
Norm = Callable[[np.ndarray, np.ndarray], float]


def relative_change(delta: np.ndarray, y: np.ndarray) -> float:
    """max|Δ| / max|y| (0 when both vanish)."""
    scale = float(np.max(np.abs(y))) if y.size else 0.0
    err = float(np.max(np.abs(delta))) if delta.size else 0.0
    return err / scale if scale > 0.0 else err


class ConvergenceError(PicklableError, RuntimeError):
    """The corrector did not reach the tolerance within the iteration limit."""

    def __init__(self, step: int, residual: float, iterations: int, tol: float) -> None:
        super().__init__(
            f"corrector did not converge at step {step}: residual {residual:.3e} after {iterations} "
            f"iterations (tolerance {tol:.1e})"
        )
        self.step, self.residual, self.iterations, self.tol = step, residual, iterations, tol


@dataclass
class StepInfo:
    """Diagnostics of one step: corrector evaluations (RK4 steps report their 3 stage evaluations),
    the final relative change, and whether it was an RK4 starting step."""

    iterations: int
    residual: float
    rk4: bool


class Hamming:
    """Integrator state: the last four solutions, last three slopes, and the last predictor/corrector.

    Parameters
    ----------
    f : right-hand side f(t, y) -> dy/dt.
    t0, y0 : initial time (s) and state.
    dt : step (s).
    f0 : slope at (t0, y0) if already known (otherwise evaluated once).
    tol : relative tolerance of the corrector iteration.
    max_iterations : corrector evaluations allowed per step.
    norm : norm(change, y) -> relative change; default :func:`relative_change`.
    """

    RK4_STEPS = 3

    def __init__(
        self,
        f: Rhs,
        t0: float,
        y0: np.ndarray,
        dt: float,
        f0: np.ndarray | None = None,
        tol: float = 1e-10,
        max_iterations: int = 20,
        norm: Norm | None = None,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0 (s), got {dt}")
        if not (tol > 0):
            raise ValueError(f"tol must be > 0, got {tol}")
        if int(max_iterations) < 1:
            raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
        self.f = f
        self.dt = float(dt)
        self.tol = float(tol)
        self.max_iterations = int(max_iterations)
        self.norm = norm or relative_change
        self.n = 0
        self.t0 = float(t0)
        y0 = np.array(y0, dtype=float)
        self.y: deque[np.ndarray] = deque([y0], maxlen=4)  # y[-1] = y_n
        self.fs: deque[np.ndarray] = deque([np.array(f(t0, y0) if f0 is None else f0, dtype=float)], maxlen=3)
        self.pc: tuple[np.ndarray, np.ndarray] | None = None  # (p_n, c_n) of the last Hamming step

    @property
    def t(self) -> float:
        """Time of the current solution (s)."""
        return self.t0 + self.n * self.dt

    @property
    def y_n(self) -> np.ndarray:
        return self.y[-1]

    @property
    def f_n(self) -> np.ndarray:
        return self.fs[-1]

    def step(self) -> StepInfo:
        """Advance one step; returns its diagnostics."""
        info = self._rk4() if self.n < self.RK4_STEPS else self._hamming()
        self.n += 1
        return info

    def _accept(self, y_new: np.ndarray) -> None:
        t1 = self.t0 + (self.n + 1) * self.dt
        f_new = np.asarray(self.f(t1, y_new), dtype=float)
        self.y.append(y_new)
        self.fs.append(f_new)

    def _rk4(self) -> StepInfo:
        dt, t, y = self.dt, self.t, self.y_n
        k1 = self.f_n
        k2 = self.f(t + 0.5 * dt, y + 0.5 * dt * k1)
        k3 = self.f(t + 0.5 * dt, y + 0.5 * dt * k2)
        k4 = self.f(t + dt, y + dt * k3)
        self._accept(y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
        self.pc = None
        return StepInfo(iterations=3, residual=0.0, rk4=True)

    def _hamming(self) -> StepInfo:
        dt = self.dt
        t1 = self.t + dt
        y_n, y_n2, y_n3 = self.y[-1], self.y[-3], self.y[-4]
        f_n, f_n1, f_n2 = self.fs[-1], self.fs[-2], self.fs[-3]
        p = y_n3 + (4.0 * dt / 3.0) * (2.0 * f_n - f_n1 + 2.0 * f_n2)
        m = p if self.pc is None else p - (112.0 / 121.0) * (self.pc[0] - self.pc[1])
        base = (9.0 * y_n - y_n2) / 8.0 + (3.0 * dt / 8.0) * (2.0 * f_n - f_n1)
        c_prev = m
        residual = np.inf
        for it in range(1, self.max_iterations + 1):
            c = base + (3.0 * dt / 8.0) * np.asarray(self.f(t1, c_prev), dtype=float)
            residual = self.norm(c - c_prev, c)
            c_prev = c
            if residual <= self.tol:
                break
        else:
            raise ConvergenceError(self.n + 1, residual, self.max_iterations, self.tol)
        self._accept(c + (9.0 / 121.0) * (p - c))
        self.pc = (p, c)
        return StepInfo(iterations=it, residual=residual, rk4=False)
