"""Harvester parameters and structural matrices (MODEL.md, "Parameters" and "Equations of motion").

One harvester is a rigid flat plate on plunge and pitch springs with a piezoelectric circuit; its
generalised coordinates are q = (h, θ, V): plunge of the reference point (m, positive down), pitch
(rad, nose-up) and the voltage across the load (V). The structural and aerodynamic quantities are
per unit span; the circuit's (λ, C_eq, R, the voltage and the power V²/R) are the whole harvester's,
of span l (MODEL.md's equations of motion).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .checks import integer

#: Units of every parameter, for attributes and messages.
UNITS: dict[str, str] = {
    "m": "kg/m",
    "m_f": "kg/m",
    "I_p": "kg m",
    "b": "m",
    "a": "1",
    "x_theta": "1",
    "span": "m",
    "k_h": "N/m^2",
    "k_theta": "N",
    "d_h": "N s/m^2",
    "d_theta": "N s",
    "lam": "N/V",
    "C_eq": "F",
    "R": "ohm",
}

#: Fields that must be > 0, and >= 0 (case files check the same ranges).
#: How the open and short circuits are given (R = inf and 0 are outside the model's range).
R_LIMITS_SAID = "an open circuit is a large R, e.g. 1e12 ohm, a short circuit a small one, e.g. 1e-3 ohm"
POSITIVE_FIELDS = ("m", "I_p", "b", "span", "k_h", "k_theta", "C_eq", "R")
NON_NEGATIVE_FIELDS = ("m_f", "d_h", "d_theta", "lam")


@dataclass(frozen=True)
class Harvester:
    """Parameters of one piezoaeroelastic harvester (SI units; per unit span but the circuit's λ, C_eq, R).

    Attributes
    ----------
    m : airfoil mass (kg/m), > 0.
    m_f : fixture mass, plunge only (kg/m), ≥ 0.
    I_p : pitch inertia about the reference point (kg m), > (m x_θ b)²/(m + m_f) (a positive-definite
        mass matrix).
    b : semichord (m), > 0; the chord is 2b.
    a : reference point (spring joint) at b(1 + a) aft of the leading edge (dimensionless, in
        semichords; in [-1, 1]); -0.5 is the quarter chord.
    x_theta : mass centre aft of the reference point by x_theta·b (dimensionless, in semichords; any sign).
    span : span l (m), > 0, which enters the electromechanical term λ/l.
    k_h, k_theta : plunge (N/m²) and pitch (N) stiffness, > 0.
    d_h, d_theta : plunge (N s/m²) and pitch (N s) damping, ≥ 0.
    lam : electromechanical coupling λ (N/V), ≥ 0.
    C_eq : equivalent capacitance of the piezo layers (F), > 0.
    R : load resistance (Ω), > 0.
    """

    m: float = 1.7799
    m_f: float = 2.8425
    I_p: float = 7.06445e-3
    b: float = 0.125
    a: float = -0.5
    x_theta: float = 0.260
    span: float = 0.5
    k_h: float = 4.6808e3
    k_theta: float = 1.67540
    d_h: float = 0.9611
    d_theta: float = 1.32504e-2
    lam: float = 1.55e-3
    C_eq: float = 120e-9
    R: float = 100e3

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(f"Harvester.{f.name} must be a real number, got {value!r}")
            try:
                value = float(value)
            except OverflowError:  # an int beyond the double range
                raise ValueError(f"Harvester.{f.name} must be finite, got an integer of {len(str(abs(value)))} "
                                 f"digits") from None
            if not math.isfinite(value):
                hint = f" ({R_LIMITS_SAID})" if f.name == "R" else ""
                raise ValueError(f"Harvester.{f.name} must be finite, got {value}{hint}")
            object.__setattr__(self, f.name, value)
        for name in POSITIVE_FIELDS:
            if getattr(self, name) <= 0.0:
                hint = f" ({R_LIMITS_SAID})" if name == "R" else ""
                raise ValueError(f"Harvester.{name} must be > 0 {UNITS[name]}, got {getattr(self, name)}{hint}")
        for name in NON_NEGATIVE_FIELDS:
            if getattr(self, name) < 0.0:
                raise ValueError(f"Harvester.{name} must be >= 0 {UNITS[name]}, got {getattr(self, name)}")
        if not -1.0 <= self.a <= 1.0:
            raise ValueError(f"Harvester.a must lie in [-1, 1] (the reference point on the chord), got {self.a}")
        self._check_rates()
        s = self.m * self.x_theta * self.b
        i_min = s * s / (self.m + self.m_f)
        if self.I_p <= i_min:
            raise ValueError(
                f"Harvester.I_p = {self.I_p} kg m must exceed (m x_theta b)^2/(m + m_f) = {i_min:.6g} kg m "
                f"for a positive-definite mass matrix (x_theta = {self.x_theta})"
            )

    def _check_rates(self) -> None:
        """The rates the equations of motion divide out must be finite and the circuit's time constant
        positive: each field may be in range while a ratio of them overflows (C_eq = 1e-320 F makes
        λ²/(l C_eq) inf; an R C_eq that underflows to 0 s makes 1/(R C_eq) inf)."""
        mh = self.m + self.m_f
        rates = (  # (expression, its value, the fields in it)
            ("k_h/(m + m_f)", self.k_h / mh, ("k_h", "m", "m_f")),
            ("k_theta/I_p", self.k_theta / self.I_p, ("k_theta", "I_p")),
            ("d_h/(m + m_f)", self.d_h / mh, ("d_h", "m", "m_f")),
            ("d_theta/I_p", self.d_theta / self.I_p, ("d_theta", "I_p")),
            ("lam/(span (m + m_f))", self.lam / (self.span * mh), ("lam", "span", "m", "m_f")),
            ("1/(R C_eq)", 1.0 / self.R / self.C_eq, ("R", "C_eq")),
            ("lam/(span C_eq)", self.lam / self.span / self.C_eq, ("lam", "span", "C_eq")),
            ("lam^2/(span C_eq (m + m_f))", self.lam / self.span * (self.lam / self.C_eq) / mh,
             ("lam", "span", "C_eq", "m", "m_f")),
        )
        for expr, value, names in rates:
            if not math.isfinite(value):
                given = ", ".join(f"{n} = {getattr(self, n):g} {UNITS[n]}" for n in names)
                raise ValueError(f"Harvester: {expr} overflows the double range ({given}): the parameters "
                                 f"are too far apart")

    @classmethod
    def erturk2010(cls) -> Harvester:
        """The paper's harvester (Table 2 of Roccia et al. 2020, after Erturk et al. 2010, plus MODEL.md)."""
        return cls()

    def replace(self, **changes: float) -> Harvester:
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Every parameter by name, in SI units (as the constructor takes them)."""
        return dataclasses.asdict(self)

    @property
    def chord(self) -> float:
        """Chord c = 2b (m)."""
        return 2.0 * self.b

    @property
    def s_le(self) -> float:
        """Chordwise offset of the leading edge from the reference point (m, negative)."""
        return -self.b * (1.0 + self.a)

    @property
    def s_te(self) -> float:
        """Chordwise offset of the trailing edge from the reference point (m)."""
        return self.s_le + self.chord

    def lattice(self, panels: int) -> tuple[np.ndarray, np.ndarray]:
        """Chordwise offsets (m, aft of the reference point) of the vortex and control points."""
        panels = integer("panels", panels, 1, 100_000)
        dx = self.chord / panels
        j = np.arange(panels)
        return self.s_le + (j + 0.25) * dx, self.s_le + (j + 0.75) * dx

    # Structural matrices of MODEL.md: M q̈ + C q̇ + K q = (−L, M, 0).
    @property
    def M(self) -> np.ndarray:
        """Mass matrix (3×3): [[m + m_f, m x_θ b, 0], [m x_θ b, I_p, 0], [0, 0, 0]]."""
        s = self.m * self.x_theta * self.b
        return np.array([[self.m + self.m_f, s, 0.0], [s, self.I_p, 0.0], [0.0, 0.0, 0.0]])

    @property
    def C(self) -> np.ndarray:
        """Damping matrix (3×3): [[d_h, 0, 0], [0, d_θ, 0], [λ, 0, C_eq]]."""
        return np.array([[self.d_h, 0.0, 0.0], [0.0, self.d_theta, 0.0], [self.lam, 0.0, self.C_eq]])

    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix (3×3): [[k_h, 0, −λ/l], [0, k_θ, 0], [0, 0, 1/R]]."""
        return np.array(
            [[self.k_h, 0.0, -self.lam / self.span], [0.0, self.k_theta, 0.0], [0.0, 0.0, 1.0 / self.R]]
        )

    @property
    def rc_time(self) -> float:
        """Electrical time constant R C_eq (s)."""
        return self.R * self.C_eq
