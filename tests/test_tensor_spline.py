"""The tensor-product spline behind the seat-metric tables: scipy's values, batch-independent
bits, and the compiled basis equal to the textbook recursion in Python floats, bit for bit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from hislo.sims.truck.tensor_spline import TensorSpline, basis_at, padded_knots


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


def test_basis_on_a_padded_knot_vector_reads_only_its_own_knots(spline) -> None:
    """The trailing axes' knots are stacked into one padded array: each row, read up to its
    length, gives the basis of its own knot vector."""
    trailing = spline.knots[1:]
    padded = padded_knots(trailing)
    x = _points(spline, 40, seed=4)[:, 1:].T  # (axes, points)
    for a, t in enumerate(trailing):
        for xi in x[a]:
            alone = basis_at(t, len(t), xi)
            stacked = basis_at(padded[a], len(t), xi)
            assert alone == stacked
            assert [np.signbit(v) for v in alone[1:]] == [np.signbit(v) for v in stacked[1:]]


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
        for xi in points[:, axis]:
            first, *values = basis_at(t, len(t), xi)
            assert (first, values) == _basis_one_point(t, float(xi)), xi


def test_on_line_sums_its_four_terms_in_order(spline) -> None:
    """A value on a line: the first axis's four basis values times the line's coefficients,
    added one after another."""
    lines = spline.line(_points(spline, 3, seed=7)[:, 1:])
    hours = _points(spline, 12, seed=8)[:, :1].reshape(3, 4)
    values = spline.on_line(lines, hours)
    for row in range(3):
        for j, xi in enumerate(hours[row]):
            first, basis = _basis_one_point(spline.knots[0], float(xi))
            for m in range(spline.coef.shape[-1]):
                total = basis[0] * float(lines[row, first, m])
                for o in range(1, 4):
                    total += basis[o] * float(lines[row, first + o, m])
                assert values[row, j, m] == total


def test_a_one_axis_table_evaluates_its_own_spline_whatever_line_is_passed() -> None:
    """With one axis every line is the spline itself (the environments keep no lines for it)."""
    axis = np.linspace(0.3, 1.0, 8)
    one = TensorSpline.interpolate((axis,), np.stack([np.sin(4 * axis), axis**2], -1))
    x = np.array([[0.3, 0.55, 1.0]])
    expected = NdBSpline(one.knots, one.coef, 3)(x.reshape(-1, 1)).reshape(1, 3, 2)
    np.testing.assert_allclose(one.on_line(np.zeros((1, 8, 2)), x), expected, rtol=1e-12)
    np.testing.assert_allclose(one.on_line(one.line(np.zeros((1, 0))), x), expected, rtol=1e-12)


def _four_axis_spline() -> TensorSpline:
    rng = np.random.default_rng(12)
    axes = tuple(np.sort(rng.uniform(0, 1, k)) for k in (6, 5, 7, 4))
    return TensorSpline.interpolate(axes, rng.normal(size=(6, 5, 7, 4, 2)))


@pytest.mark.parametrize("table", ["three axes", "four axes"])
def test_line_sums_its_terms_in_order(spline, table: str) -> None:
    """A line's coefficients: the trailing axes' basis products times the table's columns,
    summed from 0.0 combination after combination (axis 2's basis slowest)."""
    s = spline if table == "three axes" else _four_axis_spline()
    fixed = _points(s, 5, seed=6)[:, 1:]
    lines = s.line(fixed)
    for row, point in enumerate(fixed):
        bases = [_basis_one_point(t, float(x)) for t, x in zip(s.knots[1:], point, strict=True)]
        for i in range(s.coef.shape[0]):
            for m in range(s.coef.shape[-1]):
                total = 0.0
                for combination in itertools.product(range(4), repeat=len(bases)):
                    weight = 1.0
                    for (_, values), j in zip(bases, combination, strict=True):
                        weight *= values[j]
                    at = tuple(first + j for (first, _), j in zip(bases, combination, strict=True))
                    total += weight * float(s.coef[(i, *at, m)])
                assert lines[row, i, m] == total


def test_on_line_takes_points_of_any_shape_one_line_per_row(spline) -> None:
    lines = spline.line(_points(spline, 3, seed=9)[:, 1:])
    hours = _points(spline, 24, seed=10)[:, 0].reshape(3, 2, 4)
    values = spline.on_line(lines, hours)
    assert values.shape == (3, 2, 4, spline.coef.shape[-1])
    assert np.array_equal(values.reshape(3, 8, -1), spline.on_line(lines, hours.reshape(3, 8)))
    with pytest.raises(ValueError, match="one per row"):
        spline.on_line(lines[:2], hours)


SIGNATURES = """
import numpy as np
from hislo.sims.truck import tensor_spline as ts
axes = (np.linspace(0.0, 1.0, 6),)
one = ts.TensorSpline.interpolate(axes, np.linspace(0.0, 1.0, 6)[:, None] ** 2)
three = ts.TensorSpline.interpolate(
    (axes[0], np.linspace(0, 1, 5), np.linspace(0, 1, 4)), np.ones((6, 5, 4, 2))
)
x = np.linspace(0.1, 0.9, 8).reshape(4, 2)
frozen = x.copy()
frozen.flags.writeable = False
for spline in (one, three):
    for n, points in ((4, x), (1, x[:1]), (4, frozen), (4, np.asfortranarray(x))):
        line = spline.line(np.full((n, spline.n_axes - 1), 0.5))
        spline.on_line(line, points)
print(len(ts._on_line_loop.dispatcher.signatures), len(ts._line_loop.dispatcher.signatures))
"""


def test_the_spline_loops_compile_one_signature_whatever_the_arrays() -> None:
    # A second signature, from a read-only, broadcast or Fortran-ordered array, would cost
    # another compile (a few seconds on a machine's first run).
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", SIGNATURES], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["1", "1"]
