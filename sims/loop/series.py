"""Closed loop on a measured input/output series: fit, diagnose, trace, add, report.

Declared model: a linear mass-spring-damper driven by the input, in discrete time (the exact
discretisation of ``m y'' + d y' + k y = u`` is a second-order difference equation):

    y[n] = a1 y[n-1] + a2 y[n-2] + b1 u[n-1] + b2 u[n-2] + c

Candidate effects (each one or two extra terms on the right-hand side; ``v = y[n-1] - y[n-2]``):

- ``cubic_stiffness``: ``y[n-1]^3`` (a progressive gas spring, a hardening spring);
- ``quadratic_damping``: ``v |v|`` (orifice damping);
- ``coulomb_friction``: ``tanh(v / v0)`` (seal friction, smoothed);
- ``bump_stop``: ``max(0, y - s_hi)^3`` and ``min(0, y - s_lo)^3`` (end-of-stroke stops at the
  fit part's 5th / 95th percentiles);
- ``temperature_stiffness``: ``T[n-1] y[n-1]`` for a column named like a temperature
  (P0 V0 = m R T: the gas rate moves with temperature);
- ``payload_stiffness``: ``W[n-1] y[n-1]`` for a column named like a load or payload (eq 3.19);
- ``generic``: when none of the named effects is supported, a sparse regression (PySINDy's
  STLSQ) over polynomial terms of ``y[n-1], v, u[n-1]`` and every other column, naming the terms.

Selection on the fit part only: equation-error least squares per candidate; a candidate is
added if it lowers BIC by more than ``SERIES_BIC_MARGIN`` and its terms are significant (|t| >
``T_MIN``, both in :mod:`.criteria`); the model is then refined for simulation (output-error
iterations) and the loop repeats until no candidate is supported. Errors are free-run simulation
errors on the test part.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from hislo.sims.loop.common import diagnostic_row
from hislo.sims.loop.criteria import (
    SERIES_BIC_MARGIN,
    SERIES_DIAGNOSTIC_ALPHA,
    SERIES_GENERIC_PENALTY,
    T_MIN,
    bic,
)
from hislo.sims.loop.effects import (
    PAYLOAD_COLUMN,
    TEMPERATURE_COLUMN,
    Effect,
    Extension,
    effect_entry,
)
from hislo.sims.loop.report import LoopResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

MAX_EFFECTS = 3
OE_SAMPLES = 15_000


@dataclass
class Series:
    """Input, output and covariates as float arrays of equal length."""

    u: np.ndarray
    y: np.ndarray
    covariates: dict[str, np.ndarray]
    fs_hz: float
    input_name: str = "u"
    output_name: str = "y"


# A term maps (y1, y2, u1, u2, covariates at n-1) arrays to one regressor column.
Term = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]], np.ndarray]


def _declared_terms() -> dict[str, Term]:
    return {
        "a1": lambda y1, y2, u1, u2, c: y1,
        "a2": lambda y1, y2, u1, u2, c: y2,
        "b1": lambda y1, y2, u1, u2, c: u1,
        "b2": lambda y1, y2, u1, u2, c: u2,
        "c": lambda y1, y2, u1, u2, c: np.ones_like(y1),
    }


def _covariate_stiffness(column: str) -> Term:
    """A stiffness term modulated by a covariate: ``x[n-1] y[n-1]``."""
    return lambda y1, y2, u1, u2, c: c[column] * y1


@dataclass
class SeriesContext:
    """What a series effect is fitted against: the data, the fit part, the current model."""

    series: Series
    fit: slice
    model: FittedModel
    bic: float
    """BIC of the current model's equation-error fit on the fit part."""


@dataclass
class TermEffect:
    """An effect that extends the difference equation by extra regressor terms.

    :param name: the effect's name in the report.
    :param terms: the extra terms, by parameter name.
    :param penalty: added to its BIC change before admission (the generic search's handicap).
    """

    name: str
    terms: dict[str, Term]
    penalty: float = 0.0

    @property
    def parameters(self) -> tuple[str, ...]:
        """The parameters it adds: one coefficient per term."""
        return tuple(self.terms)

    def extend(self, context: SeriesContext) -> Extension[FittedModel] | None:
        """Equation-error least squares of the current terms plus these on the fit part.

        :param context: the series, its fit part and the current model.
        :return: the extended model (its effects list ending with this one), or None when the
            model has this effect already.
        """
        model = context.model
        if any(e.name == self.name for e in model.effects):
            return None
        trial_terms = {**model.terms, **self.terms}
        theta, stderr, rss, n = fit_equation_error(context.series, context.fit, trial_terms)
        k = len(self.terms)
        t_max = float(np.abs(theta[-k:] / np.maximum(stderr[-k:], 1e-300)).max())
        delta_bic = bic(rss, n, len(trial_terms)) - context.bic + self.penalty
        return Extension(
            name=self.name,
            parameters=self.parameters,
            model=FittedModel(trial_terms, theta, [*model.effects, self], stderr),
            delta_bic=delta_bic,
            admitted=delta_bic < -SERIES_BIC_MARGIN and t_max > T_MIN,
            evidence=f"BIC {delta_bic:+.1f} on the fit part (equation error), "
            f"largest |t| {t_max:.1f}",
            values={p: float(v) for p, v in zip(self.terms, theta[-k:], strict=True)},
        )


@dataclass
class GenericTerms:
    """The generic search as a candidate: PySINDy picks polynomial terms that explain the
    current residual (:func:`generic_effect`), and those compete like a named effect, with the
    handicap ``SERIES_GENERIC_PENALTY``; at most one generic effect per model."""

    name: str = "generic"
    parameters: tuple[str, ...] = ()

    def extend(self, context: SeriesContext) -> Extension[FittedModel] | None:
        """The search on the current model's equation-error residual, then its terms' fit.

        :param context: the series, its fit part and the current model.
        :return: the extension by the terms found, or None when the model has a generic effect
            already or the search keeps no term.
        """
        series, fit, model = context.series, context.fit, context.model
        if any(e.name.startswith(self.name) for e in model.effects):
            return None
        idx = np.arange(max(fit.start or 0, 2), fit.stop)
        resid = series.y[idx] - _design(model.terms, _lagged(series, idx)) @ model.theta
        found = generic_effect(series, fit, resid, idx)
        return None if found is None else found.extend(context)


def named_effects(series: Series, fit: slice) -> list[TermEffect]:
    """The named effect library for this series (covariate effects only where a column fits)."""
    y_fit = series.y[fit]
    v_scale = float(np.std(np.diff(y_fit))) or 1.0
    lo, hi = (float(x) for x in np.percentile(y_fit, [5, 95]))
    effects = [
        TermEffect("cubic_stiffness", {"k3": lambda y1, y2, u1, u2, c: y1**3}),
        TermEffect(
            "quadratic_damping", {"c2": lambda y1, y2, u1, u2, c: (y1 - y2) * np.abs(y1 - y2)}
        ),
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
                    f"temperature_stiffness[{name}]",
                    {f"k_T[{name}]": _covariate_stiffness(name)},
                )
            )
        if PAYLOAD_COLUMN.search(name):
            effects.append(
                TermEffect(
                    f"payload_stiffness[{name}]",
                    {f"k_W[{name}]": _covariate_stiffness(name)},
                )
            )
    return effects


def candidate_effects(series: Series, fit: slice) -> list[Effect[SeriesContext, FittedModel]]:
    """Every candidate of a loop step: the named effects, then the generic search (last, so a
    named effect wins a tie)."""
    return [*named_effects(series, fit), GenericTerms()]


def _lagged(
    series: Series, idx: np.ndarray, y: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    yy = series.y if y is None else y
    return (
        yy[idx - 1],
        yy[idx - 2],
        series.u[idx - 1],
        series.u[idx - 2],
        {k: v[idx - 1] for k, v in series.covariates.items()},
    )


def _design(terms: dict[str, Term], lag: tuple[Any, ...]) -> np.ndarray:
    return np.column_stack([t(*lag) for t in terms.values()])


@dataclass
class FittedModel:
    """Parameters of the declared model plus effects, fitted on the fit part."""

    terms: dict[str, Term]
    theta: np.ndarray
    effects: list[TermEffect] = field(default_factory=list)
    stderr: np.ndarray | None = None

    @property
    def params(self) -> dict[str, float]:
        return {k: float(v) for k, v in zip(self.terms, self.theta, strict=True)}

    def simulate(self, series: Series, start: int, stop: int) -> np.ndarray:
        """Free-run simulation over ``[start, stop)`` from the two measured outputs before it."""
        y = series.y.astype(np.float64).tolist()
        u = series.u.astype(np.float64).tolist()
        cov = {k: v.astype(np.float64).tolist() for k, v in series.covariates.items()}
        funcs = list(self.terms.values())
        theta = [float(t) for t in self.theta]
        bound = 1e3 * (float(np.max(np.abs(series.y))) + 1e-12)
        empty: dict[str, Any] = {}
        for n in range(max(start, 2), stop):
            c_n = {k: v[n - 1] for k, v in cov.items()} if cov else empty
            y1, y2, u1, u2 = y[n - 1], y[n - 2], u[n - 1], u[n - 2]
            value = 0.0
            for th, f in zip(theta, funcs, strict=True):
                value += th * float(f(y1, y2, u1, u2, c_n))
            if not abs(value) < bound:  # diverged (or NaN)
                return np.full(stop - start, np.nan)
            y[n] = value
        return np.asarray(y[start:stop])


def _ls(phi: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
    resid = target - phi @ theta
    rss = float(resid @ resid)
    dof = max(len(target) - phi.shape[1], 1)
    cov = np.linalg.pinv(phi.T @ phi) * rss / dof
    return theta, np.sqrt(np.maximum(np.diag(cov), 0.0)), rss


def fit_equation_error(
    series: Series, fit: slice, terms: dict[str, Term]
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """One-step (equation-error) least squares on the fit part."""
    idx = np.arange(max(fit.start or 0, 2), fit.stop)
    phi = _design(terms, _lagged(series, idx))
    theta, se, rss = _ls(phi, series.y[idx])
    return theta, se, rss, len(idx)


def refine_output_error(
    series: Series, fit: slice, model: FittedModel, max_samples: int = OE_SAMPLES
) -> FittedModel:
    """Simulation-error refinement: least squares on the free-run error over the fit part.

    Uses the first ``max_samples`` samples of the fit part (a free-run simulation is a Python
    loop); kept only if it lowers the free-run error there.
    """
    from scipy.optimize import least_squares

    start = fit.start or 0
    part = slice(start, min(fit.stop, start + max_samples))
    target = series.y[part]

    def residual(theta: np.ndarray) -> np.ndarray:
        sim = FittedModel(model.terms, theta).simulate(series, part.start, part.stop)
        r = target - sim
        return np.where(np.isfinite(r), r, 10.0 * np.std(target))

    base = _sim_rmse(series, part, model)
    sol = least_squares(residual, model.theta, x_scale=np.abs(model.theta) + 1e-9, max_nfev=60)
    # Standard errors of the simulation-error fit from its Jacobian.
    dof = max(len(target) - len(sol.x), 1)
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * (2 * sol.cost / dof)
    stderr = np.sqrt(np.maximum(np.diag(cov), 0.0))
    trial = FittedModel(model.terms, sol.x, model.effects, stderr)
    return trial if _sim_rmse(series, part, trial) < base else model


def _sim_rmse(series: Series, part: slice, model: FittedModel) -> float:
    sim = model.simulate(series, part.start or 0, part.stop)
    if not np.all(np.isfinite(sim)):
        return float("inf")
    return float(np.sqrt(np.mean((series.y[part] - sim) ** 2)))


def errors(series: Series, part: slice, model: FittedModel) -> dict[str, float]:
    """Free-run simulation RMSE and NRMSE (RMSE / std of the measured output) on a part."""
    rmse = _sim_rmse(series, part, model)
    std = float(np.std(series.y[part]))
    return {"rmse": rmse, "nrmse": rmse / std if std > 0 else float("inf")}


def generic_effect(
    series: Series, fit: slice, residual: np.ndarray, idx: np.ndarray
) -> TermEffect | None:
    """Sparse regression (PySINDy STLSQ) of the residual on polynomial terms of the columns.

    :param series: the series.
    :param fit: its fit part.
    :param residual: the current model's equation-error residual at ``idx``.
    :param idx: the sample indices of the residual.
    :return: the terms found as an effect named after them (with the generic handicap), or None
        when no term survives the threshold.
    """
    import pysindy as ps

    y1, y2, u1, _, cov = _lagged(series, idx)
    base = {"y[n-1]": y1, "v": y1 - y2, "u[n-1]": u1, **{f"{k}[n-1]": v for k, v in cov.items()}}
    names = list(base)
    cols, labels = [], []
    for i, a in enumerate(names):
        for b in names[i:]:
            cols.append(base[a] * base[b])
            labels.append(f"{a}*{b}")
        if a != "y[n-1]":  # y^3 is the named cubic stiffness: the generic search adds the rest
            cols.append(base[a] ** 3)
            labels.append(f"{a}^3")
    theta = np.column_stack(cols)
    scale = theta.std(axis=0)
    scale[scale == 0] = 1.0
    target_scale = float(np.std(residual)) or 1.0
    opt = ps.STLSQ(threshold=0.05, alpha=1e-3)
    opt.fit(theta / scale, residual / target_scale)
    coef = np.asarray(opt.coef_).ravel()
    chosen = [j for j in np.flatnonzero(np.abs(coef) > 0)]
    if not chosen:
        return None
    terms: dict[str, Term] = {}
    for j in chosen:
        label = labels[j]
        terms[f"g[{label}]"] = _generic_term(label, series)
    return TermEffect(
        "generic: " + " + ".join(labels[j] for j in chosen), terms, penalty=SERIES_GENERIC_PENALTY
    )


def _generic_term(label: str, series: Series) -> Term:
    def column(
        name: str, y1: np.ndarray, y2: np.ndarray, u1: np.ndarray, c: dict[str, np.ndarray]
    ) -> np.ndarray:
        if name == "y[n-1]":
            return y1
        if name == "v":
            return y1 - y2
        if name == "u[n-1]":
            return u1
        return c[name[: -len("[n-1]")]]

    if label.endswith("^3"):
        base = label[:-2]
        return lambda y1, y2, u1, u2, c: column(base, y1, y2, u1, c) ** 3
    a, b = label.split("*")
    return lambda y1, y2, u1, u2, c: column(a, y1, y2, u1, c) * column(b, y1, y2, u1, c)


def diagnose(series: Series, fit: slice, model: FittedModel) -> list[dict[str, Any]]:
    """Residual tests on the fit part: whiteness, input correlation, RESET, effect features."""
    from scipy import stats
    from statsmodels.stats.diagnostic import acorr_ljungbox

    idx = np.arange(max(fit.start or 0, 2), fit.stop)
    lag = _lagged(series, idx)
    phi = _design(model.terms, lag)
    pred = phi @ model.theta
    resid = series.y[idx] - pred
    out: list[dict[str, Any]] = []
    lb = acorr_ljungbox(resid, lags=[20], return_df=True)
    out.append(
        _row("ljung_box_lag20", float(lb["lb_stat"].iloc[0]), float(lb["lb_pvalue"].iloc[0]))
    )
    u1 = lag[2]
    r = float(np.corrcoef(resid, u1)[0, 1]) if np.std(u1) > 0 else 0.0
    out.append(_row("residual_input_xcorr_lag1", r, _corr_p(r, len(resid))))
    # RESET: do powers of the prediction explain the residual beyond the regressors?
    aug = np.column_stack([phi, pred**2, pred**3])
    _, _, rss_aug = _ls(aug, resid + pred)
    rss = float(resid @ resid)
    df1, df2 = 2, max(len(resid) - aug.shape[1], 1)
    f_stat = ((rss - rss_aug) / df1) / (rss_aug / df2) if rss_aug > 0 else 0.0
    out.append(_row("reset_f", float(f_stat), float(stats.f.sf(f_stat, df1, df2))))
    for effect in named_effects(series, fit):
        feature = _design(effect.terms, lag)[:, 0]
        if np.std(feature) == 0:
            continue
        r = float(np.corrcoef(resid, feature)[0, 1])
        out.append(_row(f"corr_residual_{effect.name}", r, _corr_p(r, len(resid))))
    return out


def _corr_p(r: float, n: int) -> float:
    from scipy import stats

    if abs(r) >= 1:
        return 0.0
    t = r * np.sqrt((n - 2) / (1 - r * r))
    return float(2 * stats.t.sf(abs(t), n - 2))


def _row(test: str, statistic: float, p: float) -> dict[str, Any]:
    return diagnostic_row(test, statistic, p, alpha=SERIES_DIAGNOSTIC_ALPHA)


def structure_left(diagnostics: list[dict[str, Any]]) -> bool:
    """Whether the residual still shows structure: RESET or an effect-feature correlation."""
    return any(
        d["verdict"] == "structure"
        for d in diagnostics
        if d["test"] == "reset_f" or d["test"].startswith("corr_residual_")
    )


@dataclass
class SeriesLoopResult(LoopResult):
    """The loop on a series: the report, and the declared and final models for the figure."""

    series: Series
    fit: slice
    declared: FittedModel
    final: FittedModel
    kind: ClassVar[str] = "series"

    def figure(self) -> Figure:
        """Free-run residual on the fit part, declared model and with the effects."""
        from hislo.sims.loop.report import residual_figure

        return residual_figure(self.series, self.fit, self.declared, self.final)


def run_series_loop(series: Series, fit: slice, test: slice) -> SeriesLoopResult:
    """The whole loop on a series (see the module docstring).

    :param series: input, output and covariates.
    :param fit: the part every choice is made on.
    :param test: the part the errors are reported on.
    :return: the report and the declared and final models.
    """
    terms = _declared_terms()
    theta, se, _, n = fit_equation_error(series, fit, terms)
    declared = refine_output_error(series, fit, FittedModel(dict(terms), theta, [], se))
    before = errors(series, test, declared)
    diagnostics = diagnose(series, fit, declared)
    model = declared
    added: list[dict[str, Any]] = []
    while len(model.effects) < MAX_EFFECTS and structure_left(diagnose(series, fit, model)):
        _, _, rss_now, n = fit_equation_error(series, fit, model.terms)
        context = SeriesContext(series, fit, model, bic(rss_now, n, len(model.terms)))
        extensions = [e.extend(context) for e in candidate_effects(series, fit)]
        supported = [x for x in extensions if x is not None and x.admitted]
        if not supported:
            break
        best = min(supported, key=lambda x: x.delta_bic)
        model = refine_output_error(series, fit, best.model)
        k = len(best.parameters)
        new = list(model.terms)[-k:]
        se_final = model.stderr if model.stderr is not None else best.model.stderr
        assert se_final is not None  # the equation-error fit always gives standard errors
        added.append(
            effect_entry(
                best.name,
                best.evidence,
                {p: model.params[p] for p in new},
                {
                    p: [
                        float(model.theta[-k + i] - 1.96 * se_final[-k + i]),
                        float(model.theta[-k + i] + 1.96 * se_final[-k + i]),
                    ]
                    for i, p in enumerate(new)
                },
            )
        )
    after = errors(series, test, model)
    final_diag = diagnose(series, fit, model)
    report = {
        "declared_model": "linear mass-spring-damper, second-order difference equation "
        "y[n] = a1 y[n-1] + a2 y[n-2] + b1 u[n-1] + b2 u[n-2] + c",
        "n_fit": int(fit.stop - (fit.start or 0)),
        "n_test": int(test.stop - (test.start or 0)),
        "before": {**before, "params": declared.params},
        "diagnostics": diagnostics,
        "effects_added": added,
        "after": {**after, "params": model.params},
        "diagnostics_after": final_diag,
        "residual_structure_left": structure_left(final_diag),
    }
    return SeriesLoopResult(report, series, fit, declared, model)
