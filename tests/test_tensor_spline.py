"""The tensor-product spline behind the seat-metric tables: scipy's values, batch-independent
bits, and the several-axes basis equal to each axis alone."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from hislo.sims.truck.tensor_spline import TensorSpline, _basis, padded_knots


@pytest.fixture(scope="module")
def spline() -> TensorSpline:
    """A 3-axis table with uneven nodes, two values per node."""
    rng = np.random.default_rng(0)
    axes = (
        np.sort(rng.uniform(0.2, 1.2, 11)),
        np.linspace(0.0, 0.05, 5),
        np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, 5)), [1.0]]),
    )
    grid = np.meshgrid(*axes, indexing="ij")
    values = np.stack([np.sin(3 * grid[0]) + grid[1] * grid[2], np.exp(grid[2]) * grid[0]], -1)
    return TensorSpline.interpolate(axes, values)


def _points(spline: TensorSpline, n: int, seed: int) -> np.ndarray:
    """Random points inside the table, a third of each axis on a knot, the ends included."""
    rng = np.random.default_rng(seed)
    cols = []
    for t in spline.knots:
        lo, hi = t[3], t[-4]
        x = rng.uniform(lo, hi, n)
        x[: n // 3] = rng.choice(t[3:-3], n // 3)
        x[0], x[-1] = lo, hi
        cols.append(x)
    return np.column_stack(cols)


def test_values_are_scipys_tensor_product_spline(spline) -> None:
    pts = _points(spline, 300, seed=1)
    reference = NdBSpline(spline.knots, spline.coef, 3)(pts)
    np.testing.assert_allclose(spline(pts), reference, rtol=1e-12, atol=1e-12)


def test_a_point_alone_has_the_bits_it_has_in_a_batch(spline) -> None:
    pts = _points(spline, 257, seed=2)
    batch = spline(pts)
    for i in (0, 1, 100, 256):
        assert np.array_equal(spline(pts[i : i + 1])[0], batch[i])
    lines = spline.line(pts[:, 1:])
    assert np.array_equal(spline.line(pts[5:6, 1:])[0], lines[5])
    hours = np.sort(np.random.default_rng(3).uniform(0.3, 1.1, (257, 8)), axis=1)
    on = spline.on_line(lines, hours)
    assert np.array_equal(spline.on_line(lines[7:8], hours[7:8])[0], on[7])


def test_basis_of_several_axes_at_once_equals_each_axis_alone(spline) -> None:
    trailing = spline.knots[1:]
    padded = padded_knots(trailing)
    x = _points(spline, 40, seed=4)[:, 1:].T  # (axes, points)
    first, values = _basis(padded, x)
    for a, t in enumerate(trailing):
        first_a, values_a = _basis(t, x[a])
        assert np.array_equal(first[a], first_a)
        for v, v_a in zip(values, values_a, strict=True):
            assert np.array_equal(v[a], v_a) and np.array_equal(np.signbit(v[a]), np.signbit(v_a))


def _basis_one_point(t: np.ndarray, x: float) -> tuple[int, list[float]]:
    """Piegl & Tiller's algorithm A2.2 for one point in Python floats: IEEE additions,
    products and quotients, so the same bits on every machine."""
    k = 3
    n_coef = len(t) - k - 1
    span = min(max(int(np.searchsorted(t, x, side="right")) - 1, k), n_coef - 1)
    left = [0.0] + [x - float(t[span + 1 - d]) for d in range(1, k + 1)]
    right = [0.0] + [float(t[span + d]) - x for d in range(1, k + 1)]
    values = [1.0] + [0.0] * k
    for d in range(1, k + 1):
        saved = 0.0
        for r in range(d):
            temp = values[r] / (right[r + 1] + left[d - r])
            values[r] = saved + right[r + 1] * temp
            saved = left[d - r] * temp
        values[d] = saved
    return span - k, values


def test_basis_is_the_textbook_recursion_bit_for_bit(spline) -> None:
    points = _points(spline, 60, seed=5)
    for axis, t in enumerate(spline.knots):
        x = points[:, axis]
        first, values = _basis(t, x)
        for i, xi in enumerate(x):
            first_i, values_i = _basis_one_point(t, float(xi))
            assert first[i] == first_i
            assert [v[i] for v in values] == values_i, (xi, [v[i] for v in values], values_i)


def test_line_sums_its_terms_in_order(spline) -> None:
    """A line's coefficients: the trailing axes' basis products times the table's columns,
    summed from 0.0 combination after combination (axis 2's basis slowest)."""
    fixed = _points(spline, 5, seed=6)[:, 1:]
    lines = spline.line(fixed)
    for row, (x2, x3) in enumerate(fixed):
        f2, v2 = _basis_one_point(spline.knots[1], float(x2))
        f3, v3 = _basis_one_point(spline.knots[2], float(x3))
        for i in range(spline.coef.shape[0]):
            for m in range(spline.coef.shape[-1]):
                total = 0.0
                for a in range(4):
                    for b in range(4):
                        total += v2[a] * v3[b] * float(spline.coef[i, f2 + a, f3 + b, m])
                assert lines[row, i, m] == total
