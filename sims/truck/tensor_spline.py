"""Tensor-product cubic splines, evaluated by compiled loops, fast for many points at once.

scipy builds the interpolant (``make_interp_spline``, not-a-knot, along each axis in turn: the
tensor-product spline through the table); evaluation is done here because the environments ask
for thousands of points per step, where scipy's ``RegularGridInterpolator(method="cubic")``
refits splines on every call (about 0.6 ms for 8 points) and ``NdBSpline`` costs about 1.7 us a
point. Only the four nonzero basis functions per axis are computed (de Boor's recursion), and
every sum runs in a fixed order, so a point's value does not depend on which other points are
evaluated with it: a batch of trucks and one truck give the same numbers, bit for bit.

The loops are compiled (:mod:`hislo.sims.compiled`): the same bits as the numpy version they
replaced and as the textbook recursion in Python floats that the tests hold them to. The numpy
version cost about 40 array operations a call, most of the time at the environments' sizes.

The common query of the environments is a *line*: the trailing axes fixed per truck (e.g. oil
lost and orifice wear) and the first axis (nitrogen fraction or PI) at every hour of a step.
:meth:`TensorSpline.line` contracts the trailing axes once per truck; :meth:`TensorSpline.on_line`
evaluates the first axis on it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

from hislo.sims.compiled import c_writable, entry_point, jit

DEGREE = 3


@jit
def basis_at(knots: np.ndarray, n_knots: int, x: float) -> tuple[int, float, float, float, float]:
    """First coefficient index and the four nonzero cubic B-spline basis values at ``x``.

    Piegl & Tiller's algorithm A2.2 (the Cox / de Boor recursion) unrolled for degree 3, in the
    order of its loops, so each value has the bits of the textbook recursion.

    :param knots: a knot vector; only its first ``n_knots`` entries are read (the rest may pad
        it, as in a stacked ``(axes, K)`` array).
    :param x: a point within the spline's base interval.
    :return: ``(first, b0, b1, b2, b3)``: basis value ``b_j`` multiplies coefficient
        ``first + j``.
    """
    n_coef = n_knots - DEGREE - 1
    lo, hi = 0, n_knots  # searchsorted(knots, x, side="right"): the knots <= x counted
    while lo < hi:
        mid = (lo + hi) >> 1
        if x < knots[mid]:
            hi = mid
        else:
            lo = mid + 1
    span = min(max(lo - 1, DEGREE), n_coef - 1)
    # left_d = x - t[span + 1 - d], right_d = t[span + d] - x, d = 1..3
    left1, left2, left3 = x - knots[span], x - knots[span - 1], x - knots[span - 2]
    right1, right2, right3 = knots[span + 1] - x, knots[span + 2] - x, knots[span + 3] - x
    # d = 1 (0.0 + term: the recursion's `saved` starts at 0.0)
    temp = 1.0 / (right1 + left1)
    v0, v1 = 0.0 + right1 * temp, left1 * temp
    # d = 2
    temp = v0 / (right1 + left2)
    v0, saved = 0.0 + right1 * temp, left2 * temp
    temp = v1 / (right2 + left1)
    v1, v2 = saved + right2 * temp, left1 * temp
    # d = 3
    temp = v0 / (right1 + left3)
    v0, saved = 0.0 + right1 * temp, left3 * temp
    temp = v1 / (right2 + left2)
    v1, saved = saved + right2 * temp, left2 * temp
    temp = v2 / (right3 + left1)
    v2, v3 = saved + right3 * temp, left1 * temp
    return span - DEGREE, v0, v1, v2, v3


@entry_point
def _line_loop(
    knots: np.ndarray,
    n_knots: np.ndarray,
    strides: np.ndarray,
    columns: np.ndarray,
    fixed: np.ndarray,
) -> np.ndarray:
    """Line coefficients ``(N, n_1, n_values)`` at trailing-axis points ``fixed`` ``(N, A)``.

    Every combination of the four nonzero basis functions of each trailing axis, the first
    trailing axis slowest (C order), weighs its coefficient column: the weight is the product
    of the basis values in axis order, and the columns are summed from 0.0 one combination
    after another, so a row's value does not depend on the other rows.

    :param knots: the trailing axes' knot vectors, ``(A, K)``, each padded at its end.
    :param n_knots: each one's length, ``(A,)``.
    :param strides: each axis's stride in the flattened trailing coefficients, ``(A,)``.
    :param columns: the coefficients with the trailing axes flattened and first, ``(C, n_1,
        n_values)``.
    """
    n, n_axes = fixed.shape
    _, n_first, n_values = columns.shape
    out = np.zeros((n, n_first, n_values))
    first = np.empty(n_axes, dtype=np.int64)
    basis = np.empty((n_axes, DEGREE + 1))
    for row in range(n):
        for a in range(n_axes):
            f, b0, b1, b2, b3 = basis_at(knots[a], n_knots[a], fixed[row, a])
            first[a] = f
            basis[a, 0], basis[a, 1], basis[a, 2], basis[a, 3] = b0, b1, b2, b3
        digit = np.zeros(n_axes, dtype=np.int64)  # the combination: a counter in C order
        for _ in range((DEGREE + 1) ** n_axes):
            weight, index = 1.0, 0  # 1.0 * b has b's own bits
            for a in range(n_axes):
                weight = weight * basis[a, digit[a]]
                index += (first[a] + digit[a]) * strides[a]
            for i in range(n_first):
                for m in range(n_values):
                    out[row, i, m] += weight * columns[index, i, m]
            a = n_axes - 1  # next combination: the last axis is the fastest digit
            while a >= 0 and digit[a] == DEGREE:
                digit[a] = 0
                a -= 1
            if a >= 0:
                digit[a] += 1
    return out


@entry_point
def _on_line_loop(knots: np.ndarray, lines: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Values ``(N, H, n_values)`` on lines ``(N, n_1, n_values)`` at first-axis points
    ``x`` ``(N, H)``: the four basis values times their coefficients, summed in order."""
    n, h = x.shape
    n_values = lines.shape[2]
    out = np.empty((n, h, n_values))
    for row in range(n):
        for j in range(h):
            f, b0, b1, b2, b3 = basis_at(knots, knots.shape[0], x[row, j])
            for m in range(n_values):
                value = b0 * lines[row, f, m]
                value += b1 * lines[row, f + 1, m]
                value += b2 * lines[row, f + 2, m]
                value += b3 * lines[row, f + 3, m]
                out[row, j, m] = value
    return out


def padded_knots(knots: tuple[np.ndarray, ...]) -> np.ndarray:
    """Knot vectors stacked ``(A, K)``, each padded at its end with ``inf``: the layout in
    which the compiled loops take several axes at once."""
    width = max(len(t) for t in knots)
    return np.stack([np.pad(t, (0, width - len(t)), constant_values=np.inf) for t in knots])


@dataclass(frozen=True)
class TensorSpline:
    """A tensor-product cubic spline with vector values (one per metric).

    :param knots: knot vector per axis.
    :param coef: B-spline coefficients, shape ``(n_1, ..., n_D, n_values)``.
    """

    knots: tuple[np.ndarray, ...]
    coef: np.ndarray

    @classmethod
    def interpolate(cls, axes: tuple[np.ndarray, ...], values: np.ndarray) -> TensorSpline:
        """The not-a-knot cubic spline through ``values`` (shape ``(*grid, n_values)``).

        :param axes: strictly increasing nodes per axis, at least 4 each.
        """
        coef = np.asarray(values, dtype=np.float64)
        knots = []
        for ax, nodes in enumerate(axes):
            if len(nodes) < DEGREE + 1:
                raise ValueError(
                    f"axis {ax} has {len(nodes)} nodes; a cubic table needs at least 4 per axis"
                )
            spline = make_interp_spline(nodes, np.moveaxis(coef, ax, 0), k=DEGREE, axis=0)
            coef = np.moveaxis(spline.c, 0, ax)
            knots.append(np.asarray(spline.t, dtype=np.float64))
        return cls(tuple(knots), np.ascontiguousarray(coef))

    def select(self, values: list[int]) -> TensorSpline:
        """The spline of some of the values (each is its own spline: the same numbers)."""
        return TensorSpline(self.knots, np.ascontiguousarray(self.coef[..., values]))

    @property
    def n_axes(self) -> int:
        """Number of axes ``D``."""
        return len(self.knots)

    def line(self, fixed: np.ndarray) -> np.ndarray:
        """Coefficients along the first axis with the other axes fixed, one set per row.

        :param fixed: ``(N, D - 1)`` values of axes 2..D.
        :return: ``(N, n_1, n_values)``.
        """
        fixed = np.asarray(fixed, dtype=np.float64)
        n = fixed.shape[0]
        if self.n_axes == 1:
            return np.broadcast_to(self.coef, (n, *self.coef.shape))
        fixed = c_writable(fixed.reshape(n, self.n_axes - 1), np.float64)
        return _line_loop(
            self._trailing_knots, self._trailing_n_knots, self._strides, self._trailing_first, fixed
        )

    @functools.cached_property
    def _trailing_knots(self) -> np.ndarray:
        """The knot vectors of axes 2..D, ``(D - 1, K)``, padded at their ends with ``inf``
        (the layout of the compiled loops for several axes at once)."""
        return padded_knots(self.knots[1:])

    @functools.cached_property
    def _trailing_n_knots(self) -> np.ndarray:
        """Length of each knot vector of axes 2..D, ``(D - 1,)``."""
        return np.array([len(t) for t in self.knots[1:]], dtype=np.int64)

    @functools.cached_property
    def _strides(self) -> np.ndarray:
        """Strides of axes 2..D in their flattened (C-order) coefficients, ``(D - 1,)``."""
        trailing = self.coef.shape[1:-1]
        return np.cumprod((1, *trailing[:0:-1]))[::-1].astype(np.int64)

    @functools.cached_property
    def _trailing_first(self) -> np.ndarray:
        """The coefficients with axes 2..D flattened and first: ``(n_2 * ... * n_D, n_1,
        n_values)``, so each combination of a line reads one contiguous block."""
        flat = self.coef.reshape(self.coef.shape[0], -1, self.coef.shape[-1])
        return np.ascontiguousarray(flat.transpose(1, 0, 2))

    def on_line(self, line: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Values on lines from :meth:`line` at first-axis points ``x`` (``(N, ...)``: row ``i``
        on line ``i``).

        :return: ``(*x.shape, n_values)``.
        """
        x = np.asarray(x, dtype=np.float64)
        n = x.shape[0]
        if self.n_axes == 1:  # every line is the spline itself, whatever was passed
            line = np.repeat(self.coef[None], n, axis=0)
        elif line.shape[0] != n:
            raise ValueError(f"{line.shape[0]} lines for {n} rows of points; give one per row")
        # C-ordered, writable float64 arrays only: one compiled signature (a read-only or
        # strided array would cost another compile, a few seconds on a machine's first run).
        line = c_writable(line, np.float64)
        flat = c_writable(x.reshape(n, -1), np.float64)
        return _on_line_loop(self.knots[0], line, flat).reshape(*x.shape, line.shape[2])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Values at points ``(P, D)``: ``(P, n_values)``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, self.n_axes)
        return self.on_line(self.line(pts[:, 1:]), pts[:, :1])[:, 0]
