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
