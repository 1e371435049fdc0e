import numpy as np
import pytest

from dpct.planning.grid import Grid


def test_square_rows_hold_the_part_speed_and_step_rdd_uniformly():
    """Rows uniform in x2²: the part speed is a row, and every edge's r̈ is a whole step."""
    grid = Grid.tracking(50, 233, 0.8, 2 / 3, "square")
    assert grid.x2[grid.final_row] == 2 / 3 and grid.x2[0] == 0.0
    squares = np.diff(grid.x2**2)
    np.testing.assert_allclose(squares, squares[0], rtol=1e-12)
    assert abs(grid.x2_max**2 - 0.8**2) <= 0.5 * squares[0] + 1e-12
    rdd = (grid.x2[None, :] ** 2 - grid.x2[:, None] ** 2) / (2.0 * grid.dx1)
    steps = rdd / (squares[0] / (2.0 * grid.dx1))
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert grid.spacing == "square"


def test_spacing_names_the_rows():
    assert Grid.tracking(50, 100, 4 / 3, 2 / 3).spacing == "speed"
    assert Grid.traverse(50, 100, 2.0).spacing == "speed"
    assert Grid.traverse(50, 100, 2.0, "square").spacing == "square"
    assert Grid(np.linspace(0, 1, 3), np.array([0.0, 1.0, 1.5, 3.0]), 1).spacing == "custom"
    with pytest.raises(ValueError, match="spacing"):
        Grid.traverse(50, 100, 2.0, "log")
