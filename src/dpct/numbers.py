"""What counts as a number, and as a count, in dpct's inputs.

A bool is an ``int`` to Python, but ``True`` given as a limit or a grid size is a mistake, so
neither test accepts it. NumPy's scalars are accepted.
"""

from __future__ import annotations

from typing import TypeGuard

import numpy as np


def is_number(value: object) -> TypeGuard[int | float | np.integer | np.floating]:
    """Whether ``value`` is a real number: an int or a float (NumPy's too), not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def is_count(value: object) -> TypeGuard[int | np.integer]:
    """Whether ``value`` is an integer (NumPy's too), not a bool."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
