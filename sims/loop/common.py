"""Pieces every kind of ``hislo loop`` shares: diagnostic rows and the generic sparse search."""

from __future__ import annotations

from typing import Any

import numpy as np

from hislo.sims.loop.criteria import DIAGNOSTIC_ALPHA


def diagnostic_row(
    test: str, statistic: float, p_value: float, alpha: float = DIAGNOSTIC_ALPHA
) -> dict[str, Any]:
    """One residual test as the report lists it; "structure" when ``p_value < alpha``.

    :param test: the test's name.
    :param statistic: its statistic.
    :param p_value: its p-value.
    :param alpha: the level below which the residual is said to have structure.
    """
    return {
        "test": test,
        "statistic": statistic,
        "p_value": p_value,
        "verdict": "structure" if p_value < alpha else "no significant structure",
    }


def sparse_columns(
    columns: dict[str, np.ndarray], rows: np.ndarray, residual: np.ndarray
) -> tuple[str, np.ndarray] | None:
    """PySINDy's STLSQ of ``residual`` on the standardised columns and their squares.

    :param columns: candidate variables, full length (standardised with the fit rows' mean
        and spread: no statistic of the held-out rows shapes the search).
    :param rows: the rows the regression may see (the fit part).
    :param residual: the residual at ``rows``.
    :return: ``("generic: <terms>", design)`` with the chosen terms' full-length columns, or
        None when no term survives the threshold.
    """
    labels: list[str] = []
    design_cols: list[np.ndarray] = []
    for name, v in columns.items():
        v = np.asarray(v, dtype=np.float64)
        if np.ptp(v[rows]) == 0:
            continue
        z = (v - v[rows].mean()) / v[rows].std()  # fit-row statistics only
        labels += [name, f"{name}^2"]
        design_cols += [z, z**2]
    if not design_cols:
        return None
    return sparse_terms(labels, np.column_stack(design_cols), rows, residual)


def sparse_terms(
    labels: list[str], design: np.ndarray, rows: np.ndarray, residual: np.ndarray
) -> tuple[str, np.ndarray] | None:
    """PySINDy's STLSQ of ``residual`` on given design columns (already scaled).

    :param labels: one name per column.
    :param design: full-length columns.
    :param rows: the rows the regression may see (the fit part).
    :param residual: the residual at ``rows``.
    :return: ``("generic: <terms>", chosen columns)``, or None when no term survives.
    """
    import pysindy as ps

    opt = ps.STLSQ(threshold=0.1, alpha=1e-2)
    opt.fit(design[rows], residual / (np.std(residual) or 1.0))
    chosen = np.flatnonzero(np.abs(np.asarray(opt.coef_).ravel()) > 0)
    if not len(chosen):
        return None
    return "generic: " + " + ".join(labels[j] for j in chosen), design[:, chosen]


def additive_fit(
    design: np.ndarray, rows: np.ndarray, residual: np.ndarray
) -> tuple[np.ndarray, float]:
    """Least squares of ``residual`` (at ``rows``) on ``design[rows]``: coefficients and RSS."""
    coef, *_ = np.linalg.lstsq(design[rows], residual, rcond=None)
    return coef, float(np.sum((residual - design[rows] @ coef) ** 2))


def generic_values(coef: np.ndarray) -> dict[str, float]:
    """The coefficients of a generic effect's terms as the report names them."""
    return {f"beta_{i}": float(c) for i, c in enumerate(coef)}
