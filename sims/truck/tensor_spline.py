"""Tensor-product cubic splines evaluated in numpy, fast for many points at once.

scipy builds the interpolant (``make_interp_spline``, not-a-knot, along each axis in turn: the
tensor-product spline through the table); evaluation is done here because the environments ask
for thousands of points per step, where scipy's ``RegularGridInterpolator(method="cubic")``
refits splines on every call (about 0.6 ms for 8 points) and ``NdBSpline`` costs about 1.7 us a
point. Only the four nonzero basis functions per axis are computed (de Boor's recursion), and
every sum runs in a fixed order, so a point's value does not depend on which other points are
evaluated with it: a batch of trucks and one truck give the same numbers, bit for bit.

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

DEGREE = 3


def _basis(knots: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """First coefficient index and the ``DEGREE + 1`` nonzero B-spline basis values at ``x``.

    :param knots: knot vector of a degree-3 spline; or ``(A, K)``, the knot vectors of ``A``
        axes (each padded at its end with ``inf``) with ``x`` shaped ``(A, ...)``: ``x[a]`` on
        knot vector ``a``, each value as if alone.
    :param x: points, any shape; must lie within the spline's base interval.
    :return: ``(first, values)``: ``first`` shaped like ``x``, ``values`` four arrays like ``x``.
    """
    k = DEGREE
    if knots.ndim == 1:
        flat, base = knots, 0
        n_coef: int | np.ndarray = len(knots) - k - 1
        at = np.searchsorted(knots, x, side="right")
    else:
        # Several axes at once: the knots <= x counted (what searchsorted's "right" side
        # returns), and each axis's knots found at its own offset in the flattened array.
        per_axis = (slice(None),) + (None,) * (x.ndim - 1)
        flat, base = knots.reshape(-1), (np.arange(len(knots)) * knots.shape[1])[per_axis]
        n_coef = (np.isfinite(knots).sum(axis=1) - k - 1)[per_axis]
        at = (knots[(*per_axis, slice(None))] <= x[..., None]).sum(axis=-1)
    span = np.minimum(np.maximum(at - 1, k), n_coef - 1)
    # Knots span-2 .. span+3 in one gather, each a contiguous array:
    # left[d] = x - t[span+1-d], right[d] = t[span+d] - x.
    near = flat[(span + base)[None] + np.arange(1 - k, k + 1).reshape((-1,) + (1,) * x.ndim)]
    left = [x - near[k - d] for d in range(1, k + 1)]  # left[d - 1]
    right = [near[k - 1 + d] - x for d in range(1, k + 1)]  # right[d - 1]
    values = [np.ones(x.shape)]
    for d in range(1, k + 1):  # de Boor / Cox recursion (Piegl & Tiller, algorithm A2.2)
        saved: np.ndarray | float = 0.0  # 0.0 + term: the same bits as from an array of zeros
        for r in range(d):
            temp = values[r] / (right[r] + left[d - r - 1])
            values[r] = saved + right[r] * temp
            saved = left[d - r - 1] * temp
        values.append(np.asarray(saved))
    return span - k, values


def padded_knots(knots: tuple[np.ndarray, ...]) -> np.ndarray:
    """Knot vectors stacked ``(A, K)``, each padded at its end with ``inf``: the layout in
    which :func:`_basis` takes several axes at once."""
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
        fixed = fixed.reshape(n, self.n_axes - 1)
        # Every combination of the four nonzero basis functions of each trailing axis, the
        # first axis slowest (C order): its weight, the product of its basis values in axis
        # order, and its coefficient column in the flattened trailing axes, shape (C, N).
        first, values = _basis(self._trailing_knots, fixed.T)  # all trailing axes in one
        basis = np.stack(values, axis=1)  # (D - 1, 4, N)
        offsets = np.arange(DEGREE + 1)[:, None]
        weight, index = basis[0], (first[0] + offsets) * self._strides[0]
        for ax in range(1, self.n_axes - 1):
            weight = (weight[:, None] * basis[ax][None]).reshape(-1, n)
            index = (index[:, None] + ((first[ax] + offsets) * self._strides[ax])[None]).reshape(
                -1, n
            )
        terms = weight[:, :, None, None] * np.take(self._trailing_first, index, axis=0)
        # Summed one combination after another from zero (a reduction over the leading axis of
        # a C-ordered array runs in order; numpy sums pairwise only along the innermost axis,
        # which this is not while n_1 >= 4, as `interpolate` requires), so a row's value does
        # not depend on the other rows.
        return np.add.reduce(terms, axis=0, initial=0.0)  # (N, n_1, n_values)

    @functools.cached_property
    def _trailing_knots(self) -> np.ndarray:
        """The knot vectors of axes 2..D, ``(D - 1, K)``, padded at their ends with ``inf``
        (the layout of :func:`_basis` for several axes at once)."""
        return padded_knots(self.knots[1:])

    @functools.cached_property
    def _strides(self) -> tuple[int, ...]:
        """Strides of axes 2..D in their flattened (C-order) coefficients."""
        trailing = self.coef.shape[1:-1]
        return tuple(int(v) for v in np.cumprod((1, *trailing[:0:-1]))[::-1])

    @functools.cached_property
    def _trailing_first(self) -> np.ndarray:
        """The coefficients with axes 2..D flattened and first: ``(n_2 * ... * n_D, n_1,
        n_values)``, so one gather gives a truck's line coefficients contiguous."""
        flat = self.coef.reshape(self.coef.shape[0], -1, self.coef.shape[-1])
        return np.ascontiguousarray(flat.transpose(1, 0, 2))

    def on_line(self, line: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Values on lines from :meth:`line` at first-axis points ``x`` (``(N, H)``).

        :return: ``(N, H, n_values)``.
        """
        x = np.asarray(x, dtype=np.float64)
        n, n_coef, n_values = line.shape
        first, values = _basis(self.knots[0], x)
        if self.n_axes == 1:  # every line is the spline itself
            flat, base = self.coef, first
        else:
            # Flat row index into (N * n_1, n_values): np.take on one axis is the cheap gather.
            flat = np.ascontiguousarray(line).reshape(n * n_coef, n_values)
            base = (np.arange(n) * n_coef).reshape((n,) + (1,) * (x.ndim - 1)) + first
        out = values[0][..., None] * np.take(flat, base, axis=0)
        for o in range(1, DEGREE + 1):
            out += values[o][..., None] * np.take(flat, base + o, axis=0)
        return out

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Values at points ``(P, D)``: ``(P, n_values)``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, self.n_axes)
        return self.on_line(self.line(pts[:, 1:]), pts[:, :1])[:, 0]
