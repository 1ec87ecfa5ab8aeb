"""The series loop's candidate effects: extra terms of the model (forward ``v = y[k-1] - y[k-2]``,
inverse ``v = q'``).

- ``cubic_stiffness``: ``y[k-1]^3`` (a hardening spring); inverse: ``q^3``;
- ``quadratic_damping``: ``v |v|`` (orifice damping);
- ``coulomb_friction``: ``tanh(v / v0)`` (dry friction, smoothed; v0 a tenth of the fit part's
  velocity scale, forward, or :data:`INVERSE_V0_FRACTION` of it, inverse);
- ``bump_stop``: ``max(0, y - s_hi)^3`` and ``min(0, y - s_lo)^3`` (the fit part's 5th / 95th
  percentiles); forward only;
- ``position_stiffness``: ``q``; inverse only;
- ``temperature_stiffness`` / ``payload_stiffness``: ``x[k-1] y[k-1]`` for a column named like
  a temperature or a load (forward only);
- ``generic``: a sparse regression (PySINDy's STLSQ) over polynomial terms of the state, the
  input and every other column, naming the terms (with a BIC handicap).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hislo.sims.loop.criteria import SERIES_GENERIC_PENALTY
from hislo.sims.loop.effects import PAYLOAD_COLUMN, TEMPERATURE_COLUMN
from hislo.sims.loop.series_model import (
    ModelKind,
    Series,
    SeriesFitter,
    Structure,
    Term,
    TermEffect,
    fit_rows,
    inverse_signals,
    parallel_filter,
    term_state,
)

INVERSE_V0_FRACTION = 0.001
"""The inverse model's Coulomb term ``tanh(v / v0)`` takes v0 as this fraction of the fit
part's velocity spread: measured velocities are smooth (filtered), so a nearly sharp sign
function is identifiable (on EMPS the validation part's error is 4.10 % at 0.001, 4.33 % at
0.01); the forward model keeps a tenth (its velocity is simulated)."""


def covariate_stiffness(column: str) -> Term:
    """A stiffness term modulated by a covariate: ``x[k-1] y[k-1]``."""
    return lambda y1, y2, u1, u2, c: c[column] * y1


def named_effects(series: Series, fit: slice, kind: ModelKind = "forward") -> list[TermEffect]:
    """The named effect library for this series (covariate effects only where a column fits).

    :param series: the data.
    :param fit: the part whose spread and percentiles scale the terms.
    :param kind: the model the terms are for.
    """
    if kind == "inverse":
        _, v, _, _ = inverse_signals(series)
        v0 = INVERSE_V0_FRACTION * (float(np.std(v[fit])) or 1.0)
        return [
            TermEffect("coulomb_friction", {"Fc": lambda q, v, a, _, c: np.tanh(v / v0)}),
            TermEffect("quadratic_damping", {"c2": lambda q, v, a, _, c: v * np.abs(v)}),
            TermEffect("position_stiffness", {"k": lambda q, v, a, _, c: q}),
            TermEffect("cubic_stiffness", {"k3": lambda q, v, a, _, c: q**3}),
        ]
    y_fit = series.y[fit]
    v_scale = float(np.std(np.diff(y_fit))) or 1.0
    lo, hi = (float(x) for x in np.percentile(y_fit, [5, 95]))
    effects = [
        TermEffect("cubic_stiffness", {"k3": lambda y1, y2, u1, u2, c: y1**3}),
        TermEffect("quadratic_damping", {"c2": lambda y1, y2, u1, u2, c: (y1 - y2) * abs(y1 - y2)}),
        TermEffect(
            "coulomb_friction",
            {"f_c": lambda y1, y2, u1, u2, c: np.tanh((y1 - y2) / (0.1 * v_scale))},
        ),
        TermEffect(
            "bump_stop",
            {
                "k_stop_hi": lambda y1, y2, u1, u2, c: np.maximum(0.0, y1 - hi) ** 3,
                "k_stop_lo": lambda y1, y2, u1, u2, c: np.minimum(0.0, y1 - lo) ** 3,
            },
        ),
    ]
    for name in series.covariates:
        if TEMPERATURE_COLUMN.search(name):
            effects.append(
                TermEffect(
                    f"temperature_stiffness[{name}]", {f"k_T[{name}]": covariate_stiffness(name)}
                )
            )
        if PAYLOAD_COLUMN.search(name):
            effects.append(
                TermEffect(
                    f"payload_stiffness[{name}]", {f"k_W[{name}]": covariate_stiffness(name)}
                )
            )
    return effects


def generic_effect(
    fitter: SeriesFitter, structure: Structure, part: slice, residual: np.ndarray
) -> TermEffect | None:
    """Sparse regression (PySINDy STLSQ) of the residual on polynomial terms of the state.

    Columns are standardised with the part's own spread (the estimation part: nothing from the
    validation or test part shapes the search).

    :param fitter: the series and its signals.
    :param structure: the current structure (its kind decides the state variables).
    :param part: the part the residual is on.
    :param residual: the current model's equation-error residual at ``fit_rows(structure, part)``.
    :return: the terms found as an effect named after them (with the generic handicap), or None
        when no term survives the threshold.
    """
    import pysindy as ps

    series = fitter.series
    idx = fit_rows(structure, part)
    inverse = structure.kind == "inverse"
    # Inverse: the candidate columns pass the parallel filter, as the model's own columns do.
    rows = np.arange(len(series.y)) if inverse else idx
    x1, x2, x3, _, cov = term_state(structure, series, rows, fitter.signals)
    if inverse:
        base = {"q": x1, "v": x2, "a": x3, **cov}
        skip_cube = "q"
    else:
        base = {
            "y[n-1]": x1,
            "v": x1 - x2,
            "u[n-1]": x3,
            **{f"{k}[n-1]": v for k, v in cov.items()},
        }
        skip_cube = "y[n-1]"
    names = list(base)
    cols, labels = [], []
    for i, a in enumerate(names):
        for b in names[i:]:
            cols.append(base[a] * base[b])
            labels.append(f"{a}*{b}")
        if a != skip_cube:  # the cube of the displacement is the named cubic stiffness
            cols.append(base[a] ** 3)
            labels.append(f"{a}^3")
    if inverse:
        cols = [parallel_filter(c, series)[idx] for c in cols]
    theta = np.column_stack(cols)
    scale = theta.std(axis=0)
    scale[scale == 0] = 1.0
    opt = ps.STLSQ(threshold=0.05, alpha=1e-3)
    opt.fit(theta / scale, residual / (float(np.std(residual)) or 1.0))
    chosen = np.flatnonzero(np.abs(np.asarray(opt.coef_).ravel()) > 0)
    if not len(chosen):
        return None
    terms = {f"g[{labels[j]}]": _generic_term(labels[j], structure.kind) for j in chosen}
    return TermEffect(
        "generic: " + " + ".join(labels[j] for j in chosen), terms, penalty=SERIES_GENERIC_PENALTY
    )


def _generic_column(
    kind: ModelKind, name: str, x1: Any, x2: Any, x3: Any, c: dict[str, Any]
) -> Any:
    """The state variable a generic label names (as :func:`generic_effect` labels them)."""
    if kind == "inverse":
        return {"q": x1, "v": x2, "a": x3}[name] if name in ("q", "v", "a") else c[name]
    if name == "y[n-1]":
        return x1
    if name == "v":
        return x1 - x2
    if name == "u[n-1]":
        return x3
    return c[name[: -len("[n-1]")]]


def _generic_term(label: str, kind: ModelKind) -> Term:
    """The term a generic label names: ``a*b`` or ``a^3``."""
    if label.endswith("^3"):
        base = label[:-2]
        return lambda x1, x2, x3, x4, c: _generic_column(kind, base, x1, x2, x3, c) ** 3
    a, b = label.split("*")
    return lambda x1, x2, x3, x4, c: (
        _generic_column(kind, a, x1, x2, x3, c) * _generic_column(kind, b, x1, x2, x3, c)
    )
