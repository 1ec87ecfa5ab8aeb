"""Compiled loops: numba's ``njit`` with the settings every loop of the package uses.

Some per-step work of the environments is a few dozen numpy calls on a few thousand numbers,
where numpy's cost per call, not the arithmetic, is the time. Such work is written as plain
loops and compiled. ``fastmath`` stays off, so every sum and product is the IEEE operation in
the order written: a compiled loop gives the same bits as the numpy code it replaced, which the
tests check against Python-float references.
"""

from __future__ import annotations

import functools

import numba

jit = functools.partial(numba.njit, cache=True, nogil=True)
"""Compiled on first call and cached beside the module (``__pycache__``), so later processes
load it; no GIL, for the engines' and Ray's threads."""
