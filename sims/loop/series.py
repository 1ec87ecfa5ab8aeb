"""Closed loop on a measured input/output series: fit, diagnose, trace, add, report.

The declared model (:mod:`.series_model`: ``"forward"``, a difference equation simulated free
run, or ``"inverse"``, the force from the measured motion) is fitted on the fit part, and
candidate effects (:mod:`.series_effects`) are added, one a round, while the residual on the
estimation part still shows structure (at most :data:`MAX_EFFECTS` rounds). Every choice is made
on the fit part; the test part only gives the reported error.

The fit part is split in time into an estimation part (first 75 %) and a validation part (last
25 %, :data:`.criteria.VALIDATION_FRACTION`). The forward model's order starts at 2 and grows by
one while the validation part supports it (up to :data:`MAX_ORDER`). Every model is fitted on
the estimation part to convergence (forward: from two starts, the equation-error least squares
and the current model's own optimum with the new terms at zero, so an extension can only do
better than the converged current fit; inverse: convex least squares), and the convergence is
reported. BIC of the equation-error fit **ranks** the candidates (and drops those that do not
lower it by more than ``SERIES_BIC_MARGIN``); a candidate is **admitted** only when its error on
the validation part is lower than the current model's by a block t-test at the Bonferroni level
of :func:`.criteria.per_test_alpha` over every order step, candidate and round. A candidate whose
free-run simulation diverges there is rejected as unstable. The model tested is the one
validated (fitted on the estimation part): nothing is refitted after the choice.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from hislo.sims.loop.common import diagnostic_row
from hislo.sims.loop.criteria import (
    SERIES_BIC_MARGIN,
    SERIES_DIAGNOSTIC_ALPHA,
    VALIDATION_FRACTION,
    bic,
    per_test_alpha,
    validation_gain_p,
)
from hislo.sims.loop.effects import Extension, effect_entry
from hislo.sims.loop.report import LoopResult, Residuals
from hislo.sims.loop.series_effects import generic_effect, named_effects
from hislo.sims.loop.series_model import (
    FittedModel,
    ModelKind,
    Series,
    SeriesFitter,
    Structure,
    TermEffect,
    design,
    fit_rows,
    ols,
    target,
    term_state,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

MAX_EFFECTS = 3
"""At most this many effects (rounds) are added."""
DECLARED_ORDER = 2
"""The mass-spring-damper's order, where the order search starts."""
MAX_ORDER = 6
"""The highest order of the linear part the validation part may ask for."""
INVERSE_BORDER = 50
"""Samples left out at each end of every part of the inverse model, where the zero-phase
filters and the central differences see the record's ends."""


# -- diagnostics and errors ---------------------------------------------------------------------
def diagnose(
    fitter: SeriesFitter, part: slice, model: FittedModel, effects: list[TermEffect]
) -> list[dict[str, Any]]:
    """Residual tests of the equation-error residual on a part: whiteness, input correlation,
    RESET, correlation with each named effect's feature.

    :return: one :func:`.common.diagnostic_row` per test.
    """
    from scipy import stats
    from statsmodels.stats.diagnostic import acorr_ljungbox

    s = model.structure
    idx = fit_rows(s, part)
    phi = design(s, fitter.series, idx, fitter.signals)
    pred = phi @ model.theta
    resid = target(s, fitter.series, idx, fitter.signals) - pred
    out: list[dict[str, Any]] = []
    lb = acorr_ljungbox(resid, lags=[20], return_df=True)
    out.append(
        _row("ljung_box_lag20", float(lb["lb_stat"].iloc[0]), float(lb["lb_pvalue"].iloc[0]))
    )
    state = term_state(s, fitter.series, idx, fitter.signals)
    u1 = state[2]
    r = float(np.corrcoef(resid, u1)[0, 1]) if np.std(u1) > 0 else 0.0
    out.append(_row("residual_input_xcorr_lag1", r, _corr_p(r, len(resid))))
    # RESET: do powers of the prediction explain the residual beyond the regressors?
    aug = np.column_stack([phi, pred**2, pred**3])
    _, _, rss_aug = ols(aug, resid + pred)
    rss = float(resid @ resid)
    df1, df2 = 2, max(len(resid) - aug.shape[1], 1)
    f_stat = ((rss - rss_aug) / df1) / (rss_aug / df2) if rss_aug > 0 else 0.0
    out.append(_row("reset_f", float(f_stat), float(stats.f.sf(f_stat, df1, df2))))
    for effect in effects:
        feature = np.broadcast_to(next(iter(effect.terms.values()))(*state), (len(idx),))
        if np.std(feature) == 0:
            continue
        r = float(np.corrcoef(resid, feature)[0, 1])
        out.append(_row(f"corr_residual_{effect.name}", r, _corr_p(r, len(resid))))
    return out


def _corr_p(r: float, n: int) -> float:
    """Two-sided p of a correlation ``r`` on ``n`` samples (t-test)."""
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


def errors(
    fitter: SeriesFitter, model: FittedModel, part: slice, windows: tuple[slice, ...] = ()
) -> dict[str, Any]:
    """RMSE, NRMSE (RMSE / std of the measured output) and relative error (||e|| / ||y||) on
    a part, and on windows of it (relative to its start) read from the same run over the whole
    part; every error None, with ``stable`` false, when the free-run simulation diverges."""
    err = fitter.errors(model, part)
    seed = model.structure.seed
    start = (part.start or 0) + seed
    y = target(model.structure, fitter.series, np.arange(start, part.stop), fitter.signals)
    out: dict[str, Any] = {**_error_stats(err, y), "stable": err is not None}
    if windows:
        out["windows"] = [
            {
                "window": f"{w.start}:{w.stop}",
                **_error_stats(
                    None if err is None else err[max(w.start - seed, 0) : w.stop - seed],
                    y[max(w.start - seed, 0) : w.stop - seed],
                ),
            }
            for w in windows
        ]
    return out


def _error_stats(err: np.ndarray | None, y: np.ndarray) -> dict[str, float | None]:
    if err is None or not len(err):
        return {"rmse": None, "nrmse": None, "relative_error": None}
    rmse = float(np.sqrt(np.mean(err**2)))
    std, norm = float(np.std(y)), float(np.sqrt(np.mean(y**2)))
    return {
        "rmse": rmse,
        "nrmse": rmse / std if std > 0 else None,
        "relative_error": rmse / norm if norm > 0 else None,
    }


# -- weighing a candidate -----------------------------------------------------------------------
@dataclass
class SeriesContext:
    """What a series candidate is weighed against: the fitter, the estimation and validation
    parts, the current converged fit, its validation errors, and the test level."""

    fitter: SeriesFitter
    estimation: slice
    validation: slice
    model: FittedModel
    val_errors: np.ndarray
    alpha: float

    def delta_bic(self, structure: Structure, penalty: float = 0.0) -> float:
        """BIC change of the equation-error fit on the estimation part, plus ``penalty``."""
        f, est = self.fitter, self.estimation
        _, _, rss_now, n_now = f.equation_error(self.model.structure, est)
        theta, _, rss, n = f.equation_error(structure, est)
        # on the same number of samples: a higher order starts a few samples later
        now = bic(rss_now * n / n_now, n, len(self.model.theta))
        return bic(rss, n, len(theta)) - now + penalty

    def weigh(
        self, structure: Structure, name: str, penalty: float = 0.0
    ) -> Extension[FittedModel]:
        """Rank by BIC (equation error, estimation part); admit by the validation test.

        :param structure: the candidate's structure (the current one extended).
        :param name: the candidate's name in the report.
        :param penalty: added to the BIC change (the generic handicap).
        :return: the candidate fitted on the estimation part (the current model when it is not
            ranked), with its evidence.
        """
        f, est = self.fitter, self.estimation
        delta_bic = self.delta_bic(structure, penalty)
        new = [p for p in structure.names() if p not in self.model.structure.names()]
        ext = Extension(name, tuple(new), self.model, delta_bic, False, "", {})
        if not delta_bic < -SERIES_BIC_MARGIN:
            ext.evidence = f"BIC {delta_bic:+.1f} (equation error): not ranked"
            return ext
        fitted = f.fit(structure, est, self.model)
        ext.model, ext.values = fitted, {p: fitted.params[p] for p in new}
        err = f.errors(fitted, self.validation)
        if err is None:
            ext.evidence = (
                f"BIC {delta_bic:+.1f}; free-run simulation unstable on the validation part"
            )
            return ext
        now = _nrmse(self.val_errors, f, self.validation, fitted)
        cand = _nrmse(err, f, self.validation, fitted)
        n_common = min(len(err), len(self.val_errors))
        p = validation_gain_p(self.val_errors[-n_common:], err[-n_common:])
        ext.admitted = p < self.alpha
        ext.evidence = (
            f"BIC {delta_bic:+.1f} on the estimation part (equation error); validation NRMSE "
            f"{now:.2%} -> {cand:.2%}, block t-test p = {p:.2g} (level {self.alpha:.2g})"
        )
        return ext


def _nrmse(err: np.ndarray, fitter: SeriesFitter, part: slice, model: FittedModel) -> float:
    """RMSE of ``err`` (the last samples of ``part``) over the spread of the target there."""
    idx = np.arange(part.stop - len(err), part.stop)
    std = float(np.std(target(model.structure, fitter.series, idx, fitter.signals))) or 1.0
    return float(np.sqrt(np.mean(err**2))) / std


def _candidate_row(ext: Extension[FittedModel]) -> dict[str, Any]:
    return {
        "name": ext.name,
        "delta_bic": ext.delta_bic,
        "admitted": ext.admitted,
        "evidence": ext.evidence,
    }


# -- the result and its figure ------------------------------------------------------------------
@dataclass
class SeriesLoopResult(LoopResult):
    """The loop on a series: the report, and the declared and final models for the figure."""

    series: Series
    fit: slice
    declared: FittedModel
    final: FittedModel
    kind: ClassVar[str] = "series"

    def figure(self) -> Figure:
        """Residual on the fit part, declared model and with the effects."""
        return residual_figure(self.series, self.fit, self.declared, self.final)

    def residuals(self) -> Residuals:
        """Free-run residual of both models over the fit part and the test part after it."""
        start, stop = self.fit.start or 0, len(self.series.y)
        y = self.series.y[start:stop]
        return Residuals(
            x_label="time s",
            y_label="measured - simulated output",
            x=np.arange(start, stop) / self.series.fs_hz,
            before=y - self.declared.simulate(self.series, start, stop),
            after=y - self.final.simulate(self.series, start, stop),
            test=np.arange(start, stop) >= self.fit.stop,
        )


def residual_figure(
    series: Series, fit: slice, declared: FittedModel, final: FittedModel
) -> Figure:
    """Free-run residual on the fit part before and after the added effects.

    :param series: the series.
    :param fit: its fit part.
    :param declared: the declared model.
    :param final: the model with the added effects.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start, stop = fit.start or 0, fit.stop
    t = np.arange(start, stop) / series.fs_hz
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for axis, model, label in ((ax[0], declared, "declared model"), (ax[1], final, "with effects")):
        sim = model.simulate(series, start, stop)
        axis.plot(t, series.y[start:stop] - sim, lw=0.4)
        axis.set_ylabel(f"residual ({label})")
        axis.grid(alpha=0.3)
    ax[1].set_xlabel("time s (fit part)")
    fig.tight_layout()
    return fig


# -- the loop -----------------------------------------------------------------------------------
def split_fit(fit: slice) -> tuple[slice, slice]:
    """The fit part's estimation part (first 75 %) and validation part (last 25 %)."""
    start = fit.start or 0
    cut = start + int(round((1 - VALIDATION_FRACTION) * (fit.stop - start)))
    return slice(start, cut), slice(cut, fit.stop)


def inside_borders(n: int, *parts: slice) -> tuple[slice, ...]:
    """The parts of a series of ``n`` samples less :data:`INVERSE_BORDER` at each end."""
    return tuple(
        slice((p.start or 0) + INVERSE_BORDER, (n if p.stop is None else p.stop) - INVERSE_BORDER)
        for p in parts
    )


def search_order(
    context: SeriesContext, max_order: int, history: list[dict[str, Any]]
) -> SeriesContext:
    """The linear part's order, one more while the validation part supports it.

    :param context: the declared model's context.
    :param max_order: the highest order to try.
    :param history: the candidates' report rows, appended to.
    :return: the context of the model at the order chosen.
    """
    while context.model.structure.order < max_order:
        structure = context.model.structure
        step = context.weigh(
            structure.with_order(structure.order + 1), f"linear_order_{structure.order + 1}"
        )
        history.append(_candidate_row(step))
        step_err = context.fitter.errors(step.model, context.validation) if step.admitted else None
        if step_err is None:
            break
        context = replace(context, model=step.model, val_errors=step_err)
    return context


def round_candidates(
    context: SeriesContext, named: list[TermEffect]
) -> list[tuple[Structure, str, float]]:
    """A round's candidates: each named effect not yet added, and a generic search while the
    model has no generic terms.

    :return: (structure, name, BIC penalty) per candidate.
    """
    current = context.model
    candidates = [
        (current.structure.with_effect(e), e.name, 0.0)
        for e in named
        if all(x.name != e.name for x in current.effects)
    ]
    if not any(x.name.startswith("generic") for x in current.effects):
        resid = context.fitter.residual(current, context.estimation)
        found = generic_effect(context.fitter, current.structure, context.estimation, resid)
        if found is not None:
            candidates.append((current.structure.with_effect(found), found.name, found.penalty))
    return candidates


def effect_round(
    context: SeriesContext, named: list[TermEffect], history: list[dict[str, Any]]
) -> Extension[FittedModel] | None:
    """One round of effect selection: the first candidate, in BIC order, that the validation
    test admits (None when none is).

    :param history: the candidates' report rows, appended to.
    """
    # BIC ranks (cheap: equation error); the validation test runs in that order.
    ranked = sorted(round_candidates(context, named), key=lambda c: context.delta_bic(c[0], c[2]))
    for s, name, pen in ranked:
        ext = context.weigh(s, name, pen)
        history.append(_candidate_row(ext))
        if ext.admitted:
            return ext
    return None


def add_effects(
    context: SeriesContext, named: list[TermEffect], history: list[dict[str, Any]]
) -> tuple[SeriesContext, list[dict[str, Any]]]:
    """Rounds of :func:`effect_round` while the estimation part's residual shows structure.

    :return: the final model's context, and each added effect's name and evidence.
    """
    added: list[dict[str, Any]] = []
    for _ in range(MAX_EFFECTS):
        if not structure_left(diagnose(context.fitter, context.estimation, context.model, named)):
            break
        chosen = effect_round(context, named, history)
        if chosen is None:
            break
        new_err = context.fitter.errors(chosen.model, context.validation)
        assert new_err is not None  # admitted candidates were stable on the validation part
        context = replace(context, model=chosen.model, val_errors=new_err)
        added.append({"name": chosen.name, "evidence": chosen.evidence})
    return context, added


def effect_entries(added: list[dict[str, Any]], final: FittedModel) -> list[dict[str, Any]]:
    """The report entries of the added effects: final values and 95 % intervals."""
    entries = []
    for e, effect in zip(added, final.effects, strict=True):
        se = final.stderr if final.stderr is not None else np.zeros(len(final.theta))
        names = final.structure.names()
        params = {p: final.params[p] for p in effect.terms}
        ci = {
            p: [
                params[p] - 1.96 * float(se[names.index(p)]),
                params[p] + 1.96 * float(se[names.index(p)]),
            ]
            for p in effect.terms
        }
        entries.append(effect_entry(e["name"], e["evidence"], params, ci))
    return entries


def selection_rule(order_steps: int, n_candidates: int, alpha: float) -> str:
    """How candidates are admitted, as the report states it."""
    return (
        "BIC ranks; admitted when the validation error falls (block t-test of log MSE ratios), "
        f"Bonferroni over {order_steps} order steps and {n_candidates} candidates x "
        f"{MAX_EFFECTS} rounds: per-test level {alpha:.3g} (family-wise 0.05)"
    )


def declared_model_text(model: ModelKind, order: int) -> str:
    """The declared model as the report names it."""
    if model == "forward":
        return (
            f"linear mass-spring-damper, difference equation of order {order} "
            "(order 2 declared, higher orders only where the validation part supports them)"
        )
    return "inverse dynamic model F = M q'' + Fv q' + off (force from the measured motion)"


def inadequacy(
    fitter: SeriesFitter, est: slice, val: slice, declared: FittedModel, val_errors: np.ndarray
) -> list[str]:
    """The model-inadequacy finding: the declared model's validation RMSE (free-run, or the
    inverse model's prediction) against two plain baselines fitted on the estimation part: the
    output's mean, and a static least-squares line in the input and every covariate.

    :return: one line when the declared model does no better than the better baseline.
    """
    series, structure = fitter.series, declared.structure
    at_val = np.arange(val.stop - len(val_errors), val.stop)
    at_est = np.arange(est.start + structure.seed, est.stop)
    y_est = target(structure, series, at_est, fitter.signals)
    y_val = target(structure, series, at_val, fitter.signals)
    columns = [series.u, *series.covariates.values()]

    def line_inputs(idx: np.ndarray) -> np.ndarray:
        return np.column_stack([np.ones(len(idx)), *(np.asarray(c)[idx] for c in columns)])

    coef, *_ = np.linalg.lstsq(line_inputs(at_est), y_est, rcond=None)
    mean_rmse = float(np.sqrt(np.mean((y_val - y_est.mean()) ** 2)))
    line_rmse = float(np.sqrt(np.mean((y_val - line_inputs(at_val) @ coef) ** 2)))
    rmse = float(np.sqrt(np.mean(val_errors**2)))
    if rmse < min(mean_rmse, line_rmse):
        return []
    return [
        f"model inadequacy: the declared model predicts the validation part no better (RMSE "
        f"{rmse:.3g}) than a plain baseline fitted on the estimation part (the output's mean: "
        f"{mean_rmse:.3g}; a static line in the input and {len(columns) - 1} covariate(s): "
        f"{line_rmse:.3g}); candidates are weighed against a model that misses more than they "
        "may name"
    ]


def run_series_loop(
    series: Series,
    fit: slice,
    test: slice,
    model: ModelKind = "forward",
    windows: tuple[slice, ...] = (),
) -> SeriesLoopResult:
    """The whole loop on a series (see the module docstring).

    :param series: input, output and covariates.
    :param fit: the part every choice is made on (split into estimation and validation).
    :param test: the part the errors are reported on.
    :param model: ``"forward"`` (free-run simulation) or ``"inverse"`` (force from motion).
    :param windows: parts of the test part (sample indices from its start) whose errors are
        reported too, read from the run over the whole test part.
    :return: the report and the declared and final models.
    """
    if model == "inverse":  # the filters' and the differences' edges stay out of every part
        fit, test = inside_borders(len(series.y), fit, test)
    fitter = SeriesFitter(series, model)
    est, val = split_fit(fit)
    named = named_effects(series, est, model)
    order_steps = MAX_ORDER - DECLARED_ORDER if model == "forward" else 0
    alpha = per_test_alpha(order_steps + (len(named) + 1) * MAX_EFFECTS, 1)
    initial = fitter.fit(Structure(model, DECLARED_ORDER), est, None)
    val_err = fitter.errors(initial, val)
    if val_err is None:
        raise ValueError(
            "the declared linear model's free-run simulation diverges on the validation part; "
            "the fit part does not determine a stable linear model"
        )
    history: list[dict[str, Any]] = []
    context = SeriesContext(fitter, est, val, initial, val_err, alpha)
    context = search_order(context, DECLARED_ORDER + order_steps, history)
    declared = context.model  # the linear part at the order chosen: what the effects extend
    findings = inadequacy(fitter, est, val, declared, context.val_errors)
    before = errors(fitter, declared, test, windows)
    diagnostics = diagnose(fitter, est, declared, named)
    context, added = add_effects(context, named, history)
    final = context.model
    after = errors(fitter, final, test, windows)
    entries = effect_entries(added, final)
    final_diag = diagnose(fitter, fit, final, named)
    report = {
        "declared_model": declared_model_text(model, declared.structure.order),
        "model": model,
        "n_fit": int(fit.stop - (fit.start or 0)),
        "n_estimation": int(est.stop - est.start),
        "n_validation": int(val.stop - val.start),
        "n_test": int(test.stop - (test.start or 0)),
        "findings": findings,
        "selection": {
            "rule": selection_rule(order_steps, len(named) + 1, alpha),
            "candidates": history,
        },
        "linear_order": declared.structure.order,
        "before": {**before, "params": declared.params, "convergence": declared.convergence},
        "diagnostics": diagnostics,
        "effects_added": entries,
        "after": {**after, "params": final.params, "convergence": final.convergence},
        "diagnostics_after": final_diag,
        "residual_structure_left": structure_left(final_diag),
    }
    return SeriesLoopResult(report, series, fit, declared, final)
