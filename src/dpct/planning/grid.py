"""The x1–x2 phase-plane grid of DPCT (docs/design.md §2.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.arrays import frozen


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
            value = frozen(getattr(self, name))
            if value.ndim != 1 or len(value) < 2 or np.any(np.diff(value) <= 0):
                raise ValueError(f"Grid.{name} must be increasing with at least 2 points")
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

    @property
    def spacing(self) -> str:
        """How the rows are spaced: ``"speed"``, ``"square"`` or ``"custom"``.

        ``"speed"``: uniform in x2 (the paper's grid); ``"square"``: uniform in x2².
        """
        for name, values in (("speed", self.x2), ("square", self.x2**2)):
            steps = np.diff(values)
            if np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
                return name
        return "custom"

    @classmethod
    def tracking(
        cls, n1: int, n2: int, x2_max: float, part_speed: float, spacing: str = "speed"
    ) -> Grid:
        """A grid with the part speed x̃2 exactly on row Nt < N2.

        Nt is the row nearest to where x̃2 falls among N2 rows up to x2_max, kept in
        [1, N2 - 1]; the rows then step by x̃2 / Nt (``"speed"``) or their squares by
        x̃2² / Nt (``"square"``), so the top row lands within about half a step of the
        requested x2_max.

        Args:
            n1: columns N1.
            n2: row divisions N2.
            x2_max: requested top row [1/s], above the part speed.
            part_speed: x̃2 [1/s].
            spacing: ``"speed"``, rows uniform in x2 (the paper's), or ``"square"``, rows
                uniform in x2², on which the edges' r̈ = Δ(x2²) / (2 Δx1) take the same
                steps at every speed.
        """
        power = _power(spacing)
        target = int(np.clip(round(n2 * (part_speed / x2_max) ** power), 1, n2 - 1))
        if power == 1:
            rows = part_speed / target * np.arange(n2 + 1)
        else:
            rows = part_speed * np.sqrt(np.arange(n2 + 1) / target)
        return cls(np.linspace(0.0, 1.0, n1 + 1), rows, target)

    @classmethod
    def traverse(cls, n1: int, n2: int, x2_max: float, spacing: str = "speed") -> Grid:
        """A grid for the rest-to-rest traverse, ending at rest (row 0).

        Args:
            n1: columns N1.
            n2: row divisions N2.
            x2_max: top row [1/s].
            spacing: as in :meth:`tracking`.
        """
        if _power(spacing) == 1:
            rows = np.linspace(0.0, x2_max, n2 + 1)
        else:
            rows = x2_max * np.sqrt(np.arange(n2 + 1) / n2)
        return cls(np.linspace(0.0, 1.0, n1 + 1), rows, 0)


def _power(spacing: str) -> int:
    """The power of x2 in which the rows are uniform."""
    if spacing not in ("speed", "square"):
        raise ValueError(f"Grid spacing must be 'speed' or 'square', not {spacing!r}")
    return 1 if spacing == "speed" else 2
