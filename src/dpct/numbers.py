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


def real_array(value: object) -> np.ndarray | None:
    """``value`` as a float array when every entry is a real number (:func:`is_number`).

    None for anything else: a bool or a string among the entries, ragged nesting, or an int
    too large for a float; ``np.asarray(value, dtype=float)`` would make 1.0 of a bool and a
    number of a string.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind != "O":  # by its dtype, at once
        return value.astype(float) if value.dtype.kind in "iuf" else None
    try:
        entries = np.asarray(value, dtype=object)
    except (TypeError, ValueError):
        return None
    if not all(is_number(entry) for entry in entries.flat):
        return None
    try:
        return entries.astype(float)
    except OverflowError:  # an int too large for a float
        return None


#: How far from 1 a quaternion's norm may be [1].
QUATERNION_TOLERANCE = 1e-6


def unit_norm_problem(quaternion: np.ndarray) -> str | None:
    """What is wrong with a quaternion that should be of unit norm, or None."""
    norm = float(np.linalg.norm(quaternion))
    if abs(norm - 1.0) <= QUATERNION_TOLERANCE:
        return None
    return f"the quaternion's norm is {norm:.9g}, not 1 (within {QUATERNION_TOLERANCE:g})"


def figures(*values: float) -> tuple[str, ...]:
    """``values`` printed with 6 significant digits, or as many more as tell them apart.

    A message that compares two numbers must not print them equal: ``t = 2.0000001 s`` is
    outside ``[0, 2]`` only when the figures say so.
    """
    for digits in range(6, 18):
        printed = tuple(f"{float(v):.{digits}g}" for v in values)
        if len(set(printed)) == len({float(v) for v in values}):
            return printed
    return tuple(repr(float(v)) for v in values)
