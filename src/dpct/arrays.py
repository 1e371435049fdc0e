"""Read-only arrays for dpct's value objects, without freezing the caller's own.

A frozen dataclass holding a NumPy array is only as immutable as the array, so every value
object keeps its arrays read-only. It must not make the caller's array read-only to do it:
``Limits(..., torque_max=mine)`` followed by ``mine[0] = 2.0`` is the caller's business, and
must change neither their array's flags nor the object.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, DTypeLike


def frozen(value: ArrayLike, dtype: DTypeLike = float, contiguous: bool = False) -> np.ndarray:
    """A read-only array of ``value``: the caller's writable array is copied, not frozen.

    An array that is already read-only (another value object's) is shared as it is.

    Args:
        value: the entries.
        dtype: the array's type.
        contiguous: also C-contiguous (as the compiled kernels take it).
    """
    array = np.ascontiguousarray(value, dtype) if contiguous else np.asarray(value, dtype)
    if (
        array.flags.writeable
        and isinstance(value, np.ndarray)
        and np.may_share_memory(array, value)
    ):
        array = array.copy()
    array.setflags(write=False)
    return array
