"""The performance index of a strut from its two losses: the one plain definition.

``PI = max(1 - loss_ageing - loss_shock, 0)``: type I ageing and shock damage, each net of
maintenance, in PI points. The numpy code calls :func:`performance_index`; a compiled loop
keeps its own copy in its file (numba's cache sees a change to a loop's own file only), and
``tests/test_ageing.py`` holds every copy to this one.
"""

from __future__ import annotations

import numpy as np


def performance_index(
    loss_ageing: np.ndarray | float, loss_shock: np.ndarray | float
) -> np.ndarray:
    """PI from the type I loss and the shock loss (never below 0), elementwise."""
    return np.maximum(1.0 - loss_ageing - loss_shock, 0.0)
