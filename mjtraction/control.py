"""State-feedback laws of section 3.2: eq. (18) and eq. (22), with optional saturation.

u is the normalized drive, u = r τ / J [m/s²]; saturation |u| <= u_max is a torque limit
|τ| <= J u_max / r.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import check_finite, check_positive

__all__ = ["CONTROLLERS", "Controller", "PDController", "SlipController"]


@dataclass(frozen=True)
class Controller:
    """Base: u = law(x_r, x, v, v_s), clipped to ±u_max when u_max is set."""

    G1: float = 1.0
    G2: float = 1.414
    u_max: float | None = None

    name: ClassVar[str] = ""
    uses_slip: ClassVar[bool] = False

    def __post_init__(self) -> None:
        for g in ("G1", "G2"):
            object.__setattr__(self, g, check_finite(f"{self.name}.{g}", getattr(self, g)))
        if self.u_max is not None:
            object.__setattr__(self, "u_max", check_positive("u_max", self.u_max))

    def law(self, x_r: ArrayLike, x: ArrayLike, v: ArrayLike, v_s: ArrayLike) -> NDArray:
        raise NotImplementedError

    def __call__(
        self, x_r: ArrayLike, x: ArrayLike, v: ArrayLike, v_s: ArrayLike | None = None
    ) -> NDArray:
        """Drive u [m/s²] at position x [m], velocity v [m/s], slip velocity v_s [m/s]."""
        if self.uses_slip and v_s is None:
            raise ValueError(f"the {self.name} controller needs the slip velocity v_s")
        u = self.law(x_r, x, v, 0.0 if v_s is None else v_s)
        if self.u_max is not None:
            u = np.clip(u, -self.u_max, self.u_max)
        return np.asarray(u, dtype=float)


@dataclass(frozen=True)
class PDController(Controller):
    """u = G1 (x_r − x) − G2 v, eq. (18): designed for rolling without slipping."""

    name: ClassVar[str] = "pd"

    def law(self, x_r, x, v, v_s):
        return self.G1 * (np.asarray(x_r) - x) - self.G2 * np.asarray(v)


@dataclass(frozen=True)
class SlipController(Controller):
    """u = G1 (x_r − x) − G2 v − G3 v_s, eq. (22): slip-velocity feedback.

    Defaults are the paper's Figure 7 gains, G1 = 1, G2 = 4, G3 = 25.
    """

    G2: float = 4.0
    G3: float = 25.0

    name: ClassVar[str] = "slip"
    uses_slip: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "G3", check_finite("slip.G3", self.G3))

    def law(self, x_r, x, v, v_s):
        return self.G1 * (np.asarray(x_r) - x) - self.G2 * np.asarray(v) - self.G3 * np.asarray(v_s)


CONTROLLERS: dict[str, type[Controller]] = {c.name: c for c in (PDController, SlipController)}
