"""Closed loop on a strut log: the source's ageing model against measured PI.

Declared model (the source's): power-law ageing and shock cycles with constant parameters
(a, b, c, d, CSM, CCM), shocks (CMs) as a homogeneous Poisson process, constant maintenance
quality. Fitted on the log up to 75 % of its time span (least squares, every measured point).

The held-out quarter is **forecast**: its scheduled SMs are known (a plan), its shocks are not.
The forecast replays the log through the test part with its SMs but without its CMs, and adds the
expected effect of the shocks the rate model predicts there (each shock-and-repair changes PI by
``CCM - c TC^d``, with TC the fit part's median time from the maintenance before a CM to the CM).
Test errors are those forecast errors at the test part's measured points.

Candidate effects:

- ``age_dependent_shock_rate``: shocks as a power-law non-homogeneous Poisson process,
  ``lambda(t) = alpha beta t^(beta - 1)`` (Crow-AMSAA), fitted to the fit part's CM times by
  maximum likelihood; evidence is the likelihood ratio against beta = 1;
- ``drifting_maintenance_quality``: the k-th SM gives back ``CSM (1 + drift k)``, fitted with the
  other parameters; evidence is BIC of the PI residual on the fit part;
- ``generic``: only when no named effect is added, a sparse regression (PySINDy STLSQ) of the
  PI residual on the covariate columns, added to the forecast.

Each is an object in :data:`LOG_EFFECTS` (named, each added when its evidence passes, in order)
or :data:`FALLBACK`; thresholds are in :mod:`.criteria`. Each candidate is fitted on the
estimation part (the fit part before its last quarter in time, :func:`split_times`) and admitted
only if the validation part (that last quarter) supports it at the Bonferroni level
(:func:`validation_alpha`): the shock rate by the predictive likelihood of the validation part's
CM times, which must rise (:func:`shock_rate_validation`), the others by the PI at the
validation points replayed through their logged maintenance (:func:`replay_validation`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np
from scipy import stats

from hislo.sims.ageing.config import SOLUTION_36
from hislo.sims.ageing.fit import (
    FIT_PARAMS,
    LOWER,
    UPPER,
    batched_least_squares,
    deterministic_pi,
    to_params,
    to_x,
)
from hislo.sims.ageing.strut_log import StrutLog
from hislo.sims.loop.common import additive_fit, diagnostic_row, generic_values, sparse_columns
from hislo.sims.loop.criteria import (
    FAMILY_ALPHA,
    LOG_BIC_MARGIN,
    LOG_SHOCK_RATE_SCREEN_P,
    bic,
    likelihood_ratio_delta_bic,
    per_test_alpha,
    validation_gain_p,
)
from hislo.sims.loop.effects import Effect, Extension, effect_entry
from hislo.sims.loop.report import LoopResult, Residuals
from hislo.sims.loop.series_model import CONVERGED_RTOL

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FIT_FRACTION = 0.75


def log_rows(log: StrutLog, rows: np.ndarray) -> StrutLog:
    """The log's rows ``rows`` (indices, in order) as a log of their own."""
    return StrutLog(
        t_h=log.t_h[rows],
        event=log.event[rows],
        pi=log.pi[rows],
        covariates={k: v[rows] for k, v in log.covariates.items()},
        source=log.source,
    )


@dataclass
class LogModel:
    """Fitted ageing parameters, the shock-rate model, the maintenance-quality drift."""

    params: dict[str, float]
    drift: float = 0.0
    beta: float = 1.0
    n_shocks: int = 0
    t_fit_h: float = 1.0
    shock_loss: float = 0.0
    """Mean c TC^d of the fit part's shock cycles (the loss a shock causes before its CM)."""
    sm_interval_h: float = 40.0
    correction: np.ndarray | None = None
    """PI added at every row of the log (the generic effect: a regression on covariates)."""

    def expected_shocks(self, t0: float, t1: np.ndarray) -> np.ndarray:
        """Expected number of shocks in (t0, t1] from the rate fitted on (0, t_fit]."""
        alpha = self.n_shocks / self.t_fit_h**self.beta
        return alpha * (np.asarray(t1) ** self.beta - t0**self.beta)

    def net_shock_effect(self) -> float:
        """PI change of one shock and its CM (positive: the repair gives back more)."""
        return self.params["ccm"] - self.shock_loss


LOG_FIT_RESTARTS = 4
"""A least-squares run is restarted from its own result until its cost stops falling (by more
than :data:`~hislo.sims.loop.series_model.CONVERGED_RTOL`) or this many times: a run can stop on its
evaluation budget far from the optimum."""


@dataclass
class ParamFit:
    """A least-squares fit of the ageing parameters (and the drift) from several starts."""

    params: dict[str, float]
    drift: float
    rss: float
    convergence: dict[str, Any]


def _fit_params(
    log: StrutLog,
    rows: np.ndarray,
    with_drift: bool,
    starts: list[dict[str, float]] | None = None,
) -> ParamFit:
    """Least squares of (a, b, c, d, CSM, CCM[, drift]) on the measured points ``rows``, to
    convergence from several starts.

    Each start is restarted from its own result until the cost stops falling; the best is kept,
    and the fit counts as converged when at least two starts end within the relative tolerance
    of it. Starts: ``starts`` (default: the source's solution No. 36), then the middle of the
    parameter bounds. The drift is fitted from the declared fit's own optimum as well, so an
    extended model is compared with a declared fit that has itself converged.
    """
    target = log.pi[rows]
    lower, upper = LOWER, UPPER
    if with_drift:
        lower, upper = np.append(lower, -0.02), np.append(upper, 0.02)

    def residuals(x: np.ndarray) -> np.ndarray:  # (P, 6 or 7) -> (P, rows), in per mille
        drift = x[:, 6] if with_drift else 0.0
        pi = deterministic_pi(to_params(x[:, :6]), log, sm_quality_drift=drift)
        return (pi[:, rows] - target) * 1e3

    x_starts = [np.clip(to_x(st), LOWER, UPPER) for st in (starts or [SOLUTION_36])]
    x_starts.append(0.5 * (LOWER + UPPER))
    runs = []
    for x0 in x_starts:
        x = np.append(x0, 0.0) if with_drift else x0
        cost, nfev = np.inf, 0
        for _ in range(LOG_FIT_RESTARTS + 1):
            sol = batched_least_squares(residuals, x, bounds=(lower, upper), max_nfev=3000)
            nfev += int(sol.nfev)
            improved = sol.cost < cost * (1 - CONVERGED_RTOL)
            x, cost = sol.x, min(cost, float(sol.cost))
            if not improved:
                break
        runs.append((cost, x, nfev))
    best_cost, best_x, _ = min(runs, key=lambda r: r[0])
    agree = sum(abs(c - best_cost) <= CONVERGED_RTOL * max(best_cost, 1e-300) for c, _, _ in runs)
    params = {n: float(v[0]) for n, v in to_params(best_x[:6]).items()}
    rss = float(np.sum((residuals(best_x[None])[0] / 1e3) ** 2))
    convergence = {
        "method": "least squares, each start restarted until its cost stops falling",
        "starts": len(runs),
        "starts_agreeing": int(agree),
        "costs": [float(c) for c, _, _ in runs],
        "evaluations": [n for _, _, n in runs],
        "converged": bool(agree >= 2),
    }
    return ParamFit(params, float(best_x[6]) if with_drift else 0.0, rss, convergence)


def shock_times(log: StrutLog) -> np.ndarray:
    """The hours of the log's CMs: each repairs one shock, so they stand for its shocks."""
    return log.t_h[log.event == "cm"]


def _cycle_stats(log: StrutLog, params: dict[str, float]) -> tuple[float, float]:
    """Mean shock loss ``c TC^d`` over the log's CM cycles, and the median SM interval."""
    losses, gaps = [], []
    last = 0.0
    for t, ev in zip(log.t_h, log.event, strict=True):
        if ev == "cm":
            losses.append(params["c"] * (t - last) ** params["d"])
        if ev == "sm":
            gaps.append(t - last)
        if ev in ("sm", "cm", "rebuild"):
            last = float(t)
    return (float(np.mean(losses)) if losses else 0.0, float(np.median(gaps)) if gaps else 40.0)


def forecast(log: StrutLog, cut_h: float, model: LogModel) -> np.ndarray:
    """PI at every row: the replay up to ``cut_h``, the forecast after it (see the module).

    After ``cut_h`` the forecast knows the SM plan (every ``model.sm_interval_h`` from the last
    maintenance before the cut), not the log's later events (a CM restarts the SM clock, so the
    logged SM times carry the unknown shocks).
    """
    early = log.t_h <= cut_h
    last = float(
        log.t_h[early][np.isin(log.event[early], ("sm", "cm", "rebuild"))].max(initial=0.0)
    )
    plan = np.arange(
        last + model.sm_interval_h, float(log.t_h[-1]) + model.sm_interval_h, model.sm_interval_h
    )
    later_t = log.t_h[~early]
    t = np.concatenate([log.t_h[early], plan, later_t])
    ev = np.concatenate(
        [log.event[early], np.full(len(plan), "sm"), np.full(len(later_t), "inspect")]
    )
    # Measurements sort before a planned SM at the same time (PI is read before the action).
    kind = np.concatenate([np.zeros(early.sum()), np.ones(len(plan)), np.zeros(len(later_t))])
    order = np.lexsort((kind, t))
    replay = StrutLog(t_h=t[order], event=ev[order], pi=np.full(len(t), np.nan), covariates={})
    pi_all = deterministic_pi(model.params, replay, sm_quality_drift=model.drift)[0]
    # Map back: rows of the original log are the early rows and the "inspect" rows.
    position = np.empty(len(t), dtype=int)
    position[order] = np.arange(len(t))
    pi = np.empty(len(log.t_h))
    pi[early] = pi_all[position[: early.sum()]]
    pi[~early] = pi_all[position[early.sum() + len(plan) :]]
    pi[~early] += model.expected_shocks(cut_h, later_t) * model.net_shock_effect()
    return pi if model.correction is None else pi + model.correction


def _errors(pred: np.ndarray, measured: np.ndarray) -> dict[str, float | None]:
    """RMSE and NRMSE (None when the test part has no spread, e.g. a single point)."""
    rmse = float(np.sqrt(np.mean((pred - measured) ** 2)))
    std = float(np.std(measured))
    return {"rmse": rmse, "nrmse": rmse / std if std > 0 else None}


def power_law_lr(times: np.ndarray, t_end: float) -> tuple[float, float]:
    """MLE beta of a power-law NHPP on (0, t_end] and the likelihood-ratio statistic vs 1."""
    n = len(times)
    if n < 3:
        return 1.0, 0.0
    beta = n / float(np.sum(np.log(t_end / times)))

    def loglik(b: float) -> float:
        return (
            n * np.log(n)
            - n * b * np.log(t_end)
            + n * np.log(b)
            + (b - 1) * float(np.sum(np.log(times)))
            - n
        )

    return beta, 2 * (loglik(beta) - loglik(1.0))


def shock_rate_screen(times: np.ndarray, t_end: float) -> tuple[float, float, float, bool]:
    """The shock rate's screen on the CM times in (0, t_end]: the MLE beta, the
    likelihood-ratio statistic against a constant rate, its p (chi-squared, one degree of
    freedom), and whether it passes :data:`LOG_SHOCK_RATE_SCREEN_P` (never with fewer than
    three CM times)."""
    beta, lr = power_law_lr(times, t_end)
    p = float(stats.chi2.sf(lr, 1))
    return beta, lr, p, len(times) >= 3 and p < LOG_SHOCK_RATE_SCREEN_P


_row = diagnostic_row


def diagnose(
    log: StrutLog, fit_rows: np.ndarray, resid: np.ndarray, cut_h: float
) -> list[dict[str, Any]]:
    """Shock-rate trend (Laplace test), residual against time, SM count and covariates."""
    out = []
    times = shock_times(log_rows(log, np.flatnonzero(log.t_h <= cut_h)))
    if len(times) >= 3:
        u = (np.mean(times) - cut_h / 2) / (cut_h * np.sqrt(1.0 / (12 * len(times))))
        out.append(_row("laplace_trend_of_cm_times", float(u), float(2 * stats.norm.sf(abs(u)))))
    features = {"t_h": log.t_h[fit_rows]}
    n_sm = np.cumsum(log.event == "sm")
    features["sm_count"] = n_sm[fit_rows].astype(float)
    features |= {k: v[fit_rows] for k, v in log.covariates.items()}
    for name, x in features.items():
        if len(resid) >= 4 and np.ptp(x) > 0:
            r, p = stats.pearsonr(x, resid)
            out.append(_row(f"corr_residual_{name}", float(r), float(p)))
    return out


@dataclass
class LogContext:
    """What a log effect is fitted against: the log, its fit part, the declared fit and forecast,
    and the current model (the declared one extended by the effects added so far)."""

    log: StrutLog
    cut_h: float
    fit_rows: np.ndarray
    """Measured rows up to the cut."""
    fit_log: StrutLog
    """Every row up to the cut."""
    shock_times: np.ndarray
    """CM times up to the cut."""
    declared: LogModel
    declared_rss: float
    """Residual sum of squares of the declared fit at ``fit_rows``."""
    declared_pred: np.ndarray
    """The declared model's replay and forecast, every row."""
    model: LogModel
    convergence: dict[str, Any] = field(default_factory=dict)
    """How the declared fit converged."""

    @property
    def n_fit(self) -> int:
        """Number of measured points in the fit part."""
        return len(self.fit_rows)

    def declared_bic(self) -> float:
        """BIC of the declared fit (its six parameters) on the fit points."""
        return bic(self.declared_rss, self.n_fit, len(FIT_PARAMS))


@dataclass
class ValidationPart:
    """The fit part's last quarter in time: its measured rows and CM times."""

    rows: np.ndarray
    shock_times: np.ndarray
    start_h: float
    end_h: float


def replay_validation(
    context: LogContext, candidate: LogModel, val: ValidationPart
) -> tuple[float, str]:
    """The candidate's PI at the validation part's measured points against the current
    model's, both fitted on the estimation part and replayed through the part's logged SMs
    and CMs (what changes PI is asked, not when shocks come: the shock rate has its own test):
    p of the block t-test of log MSE ratios."""
    pi = context.log.pi[val.rows]
    err_now = forecast(context.log, val.end_h, context.model)[val.rows] - pi
    err_new = forecast(context.log, val.end_h, candidate)[val.rows] - pi
    p = validation_gain_p(err_now, err_new)
    rmse = [float(np.sqrt(np.mean(e**2))) if len(e) else float("nan") for e in (err_now, err_new)]
    return p, f"PI RMSE {rmse[0]:.3g} -> {rmse[1]:.3g}"


LOG_RATE_MONTE_CARLO = 2000
"""Simulated validation windows for the shock rate's validation p-value."""


def shock_rate_validation(
    beta: float, n_shocks: int, t_fit_h: float, times: np.ndarray, start_h: float, end_h: float
) -> tuple[float, float]:
    """How much better a power-law rate fitted on (0, t_fit_h] predicts the CM times of the
    validation window (start_h, end_h] than the constant rate fitted there does.

    Both rates pass through ``n_shocks`` expected shocks at ``t_fit_h``. The gain is the
    difference of their log-likelihoods of ``times``; p is the share of windows drawn from the
    constant rate whose gain is as large (Monte Carlo, :data:`LOG_RATE_MONTE_CARLO` windows),
    and 1 when the gain is not positive: a window can be unlikely under the constant rate and
    still be predicted worse by the fitted one, and admission needs the validation part's
    likelihood to rise.

    :return: (log-likelihood gain, p).
    """
    rate_flat = n_shocks / t_fit_h
    alpha = n_shocks / t_fit_h**beta
    # The log-intensity ratio at each time, less the difference of expected counts.
    missing = alpha * (end_h**beta - start_h**beta) - rate_flat * (end_h - start_h)

    def gains(t: np.ndarray, counts: np.ndarray) -> np.ndarray:
        per_time = np.log(alpha * beta / rate_flat) + (beta - 1) * np.log(t)
        at = np.concatenate([[0], np.cumsum(counts)])
        return np.add.reduceat(np.append(per_time, 0.0), at[:-1]) * (counts > 0) - missing

    gain = float(gains(np.asarray(times, dtype=float), np.array([len(times)]))[0])
    if gain <= 0:
        return gain, 1.0
    rng = np.random.default_rng(0)
    counts = rng.poisson(rate_flat * (end_h - start_h), LOG_RATE_MONTE_CARLO)
    as_good = int(np.sum(gains(rng.uniform(start_h, end_h, counts.sum()), counts) >= gain))
    return gain, (1 + as_good) / (1 + LOG_RATE_MONTE_CARLO)


@dataclass
class AgeDependentShockRate:
    """Shocks as a power-law NHPP (Crow-AMSAA); the CM times themselves are the evidence."""

    name: str = "age_dependent_shock_rate"
    parameters: tuple[str, ...] = ("beta",)

    def extend(self, context: LogContext) -> Extension[LogModel] | None:
        """Maximum-likelihood shape of the rate on the fit part's CM times.

        :param context: the log's fit part and the current model.
        :return: the model with that shape, or None with fewer than three CM times.
        """
        times = context.shock_times
        if len(times) < 3:
            return None
        beta, lr, p, passed = shock_rate_screen(times, context.cut_h)
        delta_bic = likelihood_ratio_delta_bic(lr, len(times))
        return Extension(
            name=self.name,
            parameters=self.parameters,
            model=replace(context.model, beta=beta),
            delta_bic=delta_bic,
            admitted=passed,
            evidence=f"likelihood ratio {lr:.1f} on {len(times)} CM times "
            f"(p = {p:.2g}), BIC {delta_bic:+.1f}",
            values={"beta": beta},
        )

    def validate(
        self, context: LogContext, candidate: LogModel, val: ValidationPart
    ) -> tuple[float, str]:
        """How much better the fitted rate predicts the validation part's CM times than the
        constant rate does (log-likelihood gain), and the share of validation windows drawn
        from the constant rate that do as well (the p-value)."""
        gain, p = shock_rate_validation(
            candidate.beta,
            candidate.n_shocks,
            candidate.t_fit_h,
            val.shock_times,
            val.start_h,
            val.end_h,
        )
        return p, f"{len(val.shock_times)} CM times, log-likelihood gain {gain:+.2f}"

    def ci95(self, extension: Extension[LogModel]) -> dict[str, list[float]]:
        """Asymptotic 95 % interval of beta (its MLE's standard error is beta / sqrt(n))."""
        beta = extension.values["beta"]
        se = beta / np.sqrt(extension.model.n_shocks)
        return {"beta": [beta - 1.96 * se, beta + 1.96 * se]}


@dataclass
class DriftingMaintenanceQuality:
    """The k-th SM gives back ``CSM (1 + drift k)``; the PI points are the evidence."""

    name: str = "drifting_maintenance_quality"
    parameters: tuple[str, ...] = ("drift_per_sm",)

    def extend(self, context: LogContext) -> Extension[LogModel] | None:
        """The six parameters and the drift refitted together, from the declared fit.

        :param context: the log's fit part and the current model.
        :return: the model with the drift, or None with too few points for seven parameters
            and a residual.
        """
        n_fit = context.n_fit
        if n_fit <= len(FIT_PARAMS) + 2:
            return None
        fit_d = _fit_params(
            context.fit_log,
            context.fit_rows,
            with_drift=True,
            starts=[context.declared.params, SOLUTION_36],
        )
        params_d, drift, rss_d = fit_d.params, fit_d.drift, fit_d.rss
        # The drift fit's starts may find a better optimum of the six parameters too: refit
        # them without the drift from there, and keep it as the model the drift must beat
        # (else its gain would be the optimiser's, not the drift's).
        again = _fit_params(context.fit_log, context.fit_rows, with_drift=False, starts=[params_d])
        if again.rss < context.declared_rss:
            loss, _ = _cycle_stats(context.fit_log, again.params)
            context.declared = replace(context.declared, params=again.params, shock_loss=loss)
            context.model = replace(context.model, params=again.params, shock_loss=loss)
            context.declared_rss = again.rss
        delta_bic = bic(rss_d, n_fit, len(FIT_PARAMS) + 1) - context.declared_bic()
        loss_d, _ = _cycle_stats(context.fit_log, params_d)
        return Extension(
            name=self.name,
            parameters=self.parameters,
            model=replace(context.model, params=params_d, drift=drift, shock_loss=loss_d),
            delta_bic=delta_bic,
            admitted=delta_bic < -LOG_BIC_MARGIN,
            evidence=f"BIC {delta_bic:+.1f} on {n_fit} fit points",
            values={"drift_per_sm": drift},
        )

    validate = staticmethod(replay_validation)

    def ci95(self, extension: Extension[LogModel]) -> dict[str, list[float]]:
        """No interval is computed for the drift (it is refitted jointly with the six)."""
        return {}


@dataclass
class GenericCovariates:
    """A sparse regression of the declared PI residual on the covariates
    (:func:`.common.sparse_columns`), added to the forecast as a correction."""

    name: str = "generic"
    parameters: tuple[str, ...] = ()

    def extend(self, context: LogContext) -> Extension[LogModel] | None:
        """The search on the declared residual, then least squares of the terms it keeps.

        :param context: the log's fit part and the current model.
        :return: the model with the correction, or None without covariates or when the search
            keeps no term.
        """
        log, rows, n_fit = context.log, context.fit_rows, context.n_fit
        if not log.covariates:
            return None
        resid = log.pi[rows] - context.declared_pred[rows]
        found = sparse_columns(dict(log.covariates), rows, resid)
        if found is None:
            return None
        name, design = found
        coef, rss_g = additive_fit(design, rows, resid)
        delta_bic = bic(rss_g, n_fit, len(FIT_PARAMS) + design.shape[1]) - context.declared_bic()
        values = generic_values(coef)
        return Extension(
            name=name,
            parameters=tuple(values),
            model=replace(context.model, correction=design @ coef),
            delta_bic=delta_bic,
            admitted=delta_bic < -LOG_BIC_MARGIN,
            evidence=f"BIC {delta_bic:+.1f} on {n_fit} fit points",
            values=values,
        )

    validate = staticmethod(replay_validation)

    def ci95(self, extension: Extension[LogModel]) -> dict[str, list[float]]:
        """No intervals for a search's coefficients."""
        return {}


class LogEffect(Effect[LogContext, LogModel], Protocol):
    """A log effect also says what the validation part makes of it, and states the 95 %
    intervals of what it adds."""

    def validate(
        self, context: LogContext, candidate: LogModel, val: ValidationPart
    ) -> tuple[float, str]:
        """p-value that ``candidate`` (fitted on the estimation part) predicts the validation
        part better than ``context.model``, and the evidence as the report states it."""
        ...

    def ci95(self, extension: Extension[LogModel]) -> dict[str, list[float]]:
        """95 % intervals of the added parameters that have one."""
        ...


LOG_EFFECTS: tuple[LogEffect, ...] = (AgeDependentShockRate(), DriftingMaintenanceQuality())
"""The named effects, tried in this order on the model extended by those admitted before."""
FALLBACK: LogEffect = GenericCovariates()
"""Tried only when no named effect is admitted, on the declared model."""


@dataclass
class LogLoopResult(LoopResult):
    """The loop on a strut log: the report, and the declared and final PI of every row."""

    log: StrutLog
    before: np.ndarray
    after: np.ndarray
    fit_rows: np.ndarray
    test_rows: np.ndarray
    kind: ClassVar[str] = "log"

    def figure(self) -> Figure:
        """Measured PI with the declared and the extended model."""
        return log_figure(self.log, self.before, self.after, self.fit_rows, self.test_rows)

    def residuals(self) -> Residuals:
        """PI residual of the measured rows (fit: replay; test: forecast) over working hours."""
        rows = np.concatenate([self.fit_rows, self.test_rows])
        return Residuals(
            x_label="working hours",
            y_label="measured - modelled PI",
            x=self.log.t_h[rows],
            before=self.log.pi[rows] - self.before[rows],
            after=self.log.pi[rows] - self.after[rows],
            test=np.arange(len(rows)) >= len(self.fit_rows),
        )


def log_figure(
    log: StrutLog,
    before: np.ndarray,
    after: np.ndarray,
    fit_rows: np.ndarray,
    test_rows: np.ndarray,
) -> Figure:
    """Measured PI with the declared and the extended model (fit: replay; test: forecast).

    :param log: the strut log.
    :param before: the declared model's PI, every row.
    :param after: the extended model's PI, every row.
    :param fit_rows: the measured rows of the fit part.
    :param test_rows: the measured rows of the test part.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = np.concatenate([fit_rows, test_rows])
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].plot(log.t_h[rows], log.pi[rows], "k.", ms=3, label="measured")
    ax[0].plot(log.t_h[rows], before[rows], lw=0.8, label="declared")
    ax[0].plot(log.t_h[rows], after[rows], lw=0.8, label="with effects")
    ax[0].axvline(log.t_h[test_rows].min(), color="0.5", ls="--", lw=0.8)
    ax[0].set_ylabel("PI")
    ax[0].legend(fontsize=8)
    ax[1].plot(log.t_h[rows], log.pi[rows] - before[rows], ".", ms=3, label="declared")
    ax[1].plot(log.t_h[rows], log.pi[rows] - after[rows], ".", ms=3, label="with effects")
    ax[1].axhline(0, color="0.5", lw=0.8)
    ax[1].set_ylabel("residual")
    ax[1].set_xlabel("working hours (dashed: start of the forecast)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _context(log: StrutLog, cut: float) -> LogContext:
    """The declared model fitted (to convergence) on the log's measured points up to ``cut``."""
    measured = log.measured
    rows = measured[log.t_h[measured] <= cut]
    fit_log = log_rows(log, np.flatnonzero(log.t_h <= cut))
    times = shock_times(fit_log)
    # The fit sees the log only up to the cut: replaying the whole log would date a fit point's
    # shock cycle from a CM after the cut (the replay fills a cycle's onset back from its CM).
    fit = _fit_params(fit_log, rows, with_drift=False)
    loss, ts = _cycle_stats(fit_log, fit.params)
    declared = LogModel(
        fit.params, n_shocks=len(times), t_fit_h=cut, shock_loss=loss, sm_interval_h=ts
    )
    pred = forecast(log, cut, declared)
    return LogContext(
        log, cut, rows, fit_log, times, declared, fit.rss, pred, declared, fit.convergence
    )


def split_times(log: StrutLog) -> tuple[float, float]:
    """The fit part's end (the first 75 % of the log's time; the test part follows) and the
    validation part's start (the fit part's last quarter in time): candidates are fitted on
    the estimation part before it and judged by what they predict of it.

    :return: (cut_h, validation_from_h).
    """
    t0, t1 = float(log.t_h[0]), float(log.t_h[-1])
    cut = t0 + FIT_FRACTION * (t1 - t0)
    return cut, t0 + FIT_FRACTION * (cut - t0)


def validation_alpha() -> float:
    """Per-test level of the validation tests: Bonferroni over the log kind's candidates."""
    return per_test_alpha(len(LOG_EFFECTS) + 1, 1)


def measured_parts(log: StrutLog, cut: float) -> tuple[np.ndarray, np.ndarray]:
    """The measured rows up to ``cut`` (fit) and after it (test).

    :raises ValueError: with fewer than 2 fit or 1 test point.
    """
    measured = log.measured
    fit_rows = measured[log.t_h[measured] <= cut]
    test_rows = measured[log.t_h[measured] > cut]
    if len(fit_rows) < 2 or len(test_rows) < 1:
        raise ValueError(
            f"{log.source}: {len(fit_rows)} measured point(s) in the first 75 % of "
            f"the log's time and {len(test_rows)} after it; need at least 2 and 1"
        )
    return fit_rows, test_rows


def weigh_log_effect(
    effect: LogEffect, est: LogContext, full: LogContext, val: ValidationPart, alpha: float
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """Fit on the estimation part, admit on its evidence there and on the validation part,
    then refit on the whole fit part. An admitted effect extends ``est.model`` and
    ``full.model``.

    :return: the candidate's report row (None when the effect does not apply) and, when
        admitted, its report entry.
    """
    on_est = effect.extend(est)
    if on_est is None:
        return None, None
    p, held_out = effect.validate(est, on_est.model, val)
    evidence = (
        f"{on_est.evidence} on the estimation part; validation: {held_out}, "
        f"p = {p:.2g} (level {alpha:.2g})"
    )
    admitted = on_est.admitted and p < alpha
    row = {"name": on_est.name, "admitted": bool(admitted), "evidence": evidence}
    if not admitted:
        return row, None
    est.model = on_est.model
    on_full = effect.extend(full)
    assert on_full is not None  # it was fitted on fewer points already
    full.model = on_full.model
    return row, _entry(effect, replace(on_full, evidence=evidence))


def select_log_effects(
    est: LogContext | None, full: LogContext, val: ValidationPart, alpha: float
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Each of :data:`LOG_EFFECTS` in turn, then :data:`FALLBACK` when none was admitted.

    :param est: the estimation part's context (None: no candidate can be judged).
    :return: the candidates' report rows and the added effects' entries.
    """
    if est is None:
        return [], []
    outcomes = [weigh_log_effect(effect, est, full, val, alpha) for effect in LOG_EFFECTS]
    if not any(entry is not None for _, entry in outcomes):
        outcomes.append(weigh_log_effect(FALLBACK, est, full, val, alpha))
    tried = [row for row, _ in outcomes if row is not None]
    added = [entry for _, entry in outcomes if entry is not None]
    return tried, added


def selection_rule(alpha: float) -> str:
    """How log candidates are admitted, as the report states it."""
    return (
        "each candidate fitted on the estimation part (the fit part before its last "
        "quarter in time) and admitted when its evidence there passes (drift, covariates: "
        f"BIC below -{LOG_BIC_MARGIN:g}; the shock rate: its likelihood-ratio p below "
        f"{LOG_SHOCK_RATE_SCREEN_P:g}, a screen) and the validation part supports it (the "
        "shock rate: the predictive likelihood of its CM times against the constant rate, "
        "by Monte Carlo; the others: PI replayed through the logged maintenance, block "
        f"t-test of log MSE ratios), Bonferroni over {len(LOG_EFFECTS) + 1} candidates: "
        f"per-test level {alpha:.3g} (family-wise {FAMILY_ALPHA:g}); an admitted effect is "
        "refitted on the whole fit part"
    )


def run_log_loop(log: StrutLog) -> LogLoopResult:
    """The loop on a strut log (see the module docstring).

    :param log: the strut log.
    :return: the report and the declared and final PI.
    """
    cut, est_cut = split_times(log)
    fit_rows, test_rows = measured_parts(log, cut)
    fit_log = log_rows(log, np.flatnonzero(log.t_h <= cut))
    full = _context(log, cut)
    val = ValidationPart(
        rows=fit_rows[log.t_h[fit_rows] > est_cut],
        shock_times=full.shock_times[full.shock_times > est_cut],
        start_h=est_cut,
        end_h=cut,
    )
    n_est = len(fit_rows) - len(val.rows)
    # Without points on both sides of the validation cut no candidate can be judged.
    est = _context(fit_log, est_cut) if n_est >= 2 and len(val.rows) >= 1 else None
    declared, pred = full.declared, full.declared_pred  # before any effect refits the declared
    before = _errors(pred[test_rows], log.pi[test_rows])
    diagnostics = diagnose(log, fit_rows, log.pi[fit_rows] - pred[fit_rows], cut)
    notes = []
    if len(fit_rows) < len(FIT_PARAMS):
        notes.append(
            f"{len(fit_rows)} fit point(s) for {len(FIT_PARAMS)} parameters: the fit is "
            "underdetermined; no effect can be supported by so few points"
        )
    if est is None:
        notes.append(
            f"{n_est} measured point(s) before the validation part and {len(val.rows)} in it: "
            "no candidate effect can be judged"
        )
    alpha = validation_alpha()
    tried, added = select_log_effects(est, full, val, alpha)
    model = full.model
    after_pred = forecast(log, cut, model)
    after = _errors(after_pred[test_rows], log.pi[test_rows])
    diag_after = diagnose(log, fit_rows, log.pi[fit_rows] - after_pred[fit_rows], cut)
    report = {
        "declared_model": "source's ageing model: power-law ageing and shock cycles, homogeneous "
        "Poisson shocks, constant maintenance quality",
        "n_fit": int(len(fit_rows)),
        "n_validation": int(len(val.rows)),
        "n_test": int(len(test_rows)),
        "cut_h": cut,
        "validation_from_h": est_cut,
        "selection": {"rule": selection_rule(alpha), "candidates": tried},
        "before": {
            **before,
            "params": {**declared.params, "shock_rate_per_h": len(full.shock_times) / cut},
            "convergence": full.convergence,
        },
        "diagnostics": diagnostics,
        "effects_added": added,
        "after": {
            **after,
            "params": {**model.params, "beta": model.beta, "drift_per_sm": model.drift},
        },
        "diagnostics_after": diag_after,
        "residual_structure_left": any(
            d["verdict"] == "structure"
            for d in diag_after
            if not d["test"].startswith("laplace") or not added
        ),
        "notes": notes,
    }
    return LogLoopResult(report, log, pred, after_pred, fit_rows, test_rows)


def _entry(effect: LogEffect, extension: Extension[LogModel]) -> dict[str, Any]:
    """The report entry of an admitted log effect."""
    return effect_entry(
        extension.name, extension.evidence, extension.values, effect.ci95(extension)
    )
