"""The x1–x2 phase-plane grid of DPCT (DESIGN §2.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Grid:
    """N1 columns on x1 = r in [0, 1] and N2 rows on x2 = ṙ in [0, x2_max].

    Attributes:
        x1: column positions α / N1, shape (N1 + 1,).
        x2: row speeds β δ, shape (N2 + 1,) [1/s].
        final_row: the row of the final node (N1, final_row): Nt, where x2 equals the part
            speed x̃2, for tracking; 0 (rest) for the time-optimal traverse.
    """

    x1: np.ndarray
    x2: np.ndarray
    final_row: int

    def __post_init__(self) -> None:
        for name in ("x1", "x2"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or len(value) < 2 or np.any(np.diff(value) <= 0):
                raise ValueError(f"Grid.{name} must be increasing with at least 2 points")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not 0 <= self.final_row < len(self.x2):
            raise ValueError("Grid.final_row is outside the grid")

    @property
    def n1(self) -> int:
        """Number of columns N1 (segments along r)."""
        return len(self.x1) - 1

    @property
    def n2(self) -> int:
        """Number of row divisions N2."""
        return len(self.x2) - 1

    @property
    def dx1(self) -> float:
        """Column spacing Δx1 = 1 / N1."""
        return 1.0 / self.n1

    @property
    def x2_max(self) -> float:
        """Top row speed [1/s]."""
        return float(self.x2[-1])

    @classmethod
    def tracking(cls, n1: int, n2: int, x2_max: float, part_speed: float) -> Grid:
        """A grid with the part speed x̃2 exactly on row Nt < N2.

        Nt is the row nearest to x̃2 N2 / x2_max, kept in [1, N2 - 1]; the row step is then
        x̃2 / Nt, so the top row lands within half a step of the requested x2_max.

        Args:
            n1: columns N1.
            n2: row divisions N2.
            x2_max: requested top row [1/s], above the part speed.
            part_speed: x̃2 [1/s].
        """
        target = int(np.clip(round(n2 * part_speed / x2_max), 1, n2 - 1))
        step = part_speed / target
        return cls(np.linspace(0.0, 1.0, n1 + 1), step * np.arange(n2 + 1), target)

    @classmethod
    def traverse(cls, n1: int, n2: int, x2_max: float) -> Grid:
        """A uniform grid for the rest-to-rest traverse, ending at rest (row 0)."""
        return cls(np.linspace(0.0, 1.0, n1 + 1), np.linspace(0.0, x2_max, n2 + 1), 0)
