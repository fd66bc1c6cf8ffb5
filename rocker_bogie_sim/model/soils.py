"""Soil classes: coulomb friction and, for deformable soil, Bekker's parameters (thesis Sec. 2.1,
3.5; assumptions 12-15). The one table of the soils a terrain node can have."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import TerrainError

__all__ = ["SoilSpec", "ROCK", "SAND", "SAND_BEKKER"]


@dataclass(frozen=True)
class SoilSpec:
    """A soil class: coulomb friction and, for deformable soil, Bekker's parameters.

    ``bekker`` holds (n, k_c, k_phi) in Bekker's units (lb, in), as the thesis uses them
    (Eq. 3.17 and docs/model.md Sec. 9); ``None`` means rigid, no rolling resistance
    (assumption 13).
    """

    name: str
    mu: float
    bekker: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mu) and 0.0 < self.mu <= 2.0):
            raise TerrainError(f"soil '{self.name}': mu = {self.mu!r} must be in (0, 2]")
        if self.bekker is not None:
            n, k_c, k_phi = self.bekker
            if not (0.0 < n < 3.0):
                raise TerrainError(f"soil '{self.name}': bekker n = {n!r} must be in (0, 3)")
            if not (k_c >= 0.0 and k_phi >= 0.0 and k_c + k_phi > 0.0):
                raise TerrainError(
                    f"soil '{self.name}': bekker k_c, k_phi = {k_c!r}, {k_phi!r} must be >= 0, not both 0"
                )

    @property
    def deformable(self) -> bool:
        return self.bekker is not None


#: Rock: mu 0.8, rigid (assumptions 12, 13, 15).
ROCK = SoilSpec("rock", 0.8, None)
#: Bekker's set 12 sand: n 1.1, k_c 0.1, k_phi 3.9 (lb, in units, as the thesis takes them;
#: assumption 14). The sand soil's, and the default of a soil file's partial ``bekker``.
SAND_BEKKER = (1.1, 0.1, 3.9)
#: Sand: mu 0.3, Bekker's set 12 (``SAND_BEKKER``).
SAND = SoilSpec("sand", 0.3, SAND_BEKKER)
