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
- ``generic``: a sparse regression (PySINDy STLSQ) of the PI residual on the covariate columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize, stats

from hislo.sims.ageing.config import SOLUTION_36
from hislo.sims.ageing.fit import (
    _LOWER,
    _UPPER,
    FIT_PARAMS,
    _to_params,
    _to_x,
    deterministic_pi,
)
from hislo.sims.ageing.strut_log import StrutLog
from hislo.sims.loop.common import additive_fit, diagnostic_row, generic_entry, sparse_columns

BIC_MARGIN = 6.0
FIT_FRACTION = 0.75


def _sub(log: StrutLog, rows: np.ndarray) -> StrutLog:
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

    def expected_shocks(self, t0: float, t1: np.ndarray) -> np.ndarray:
        """Expected number of shocks in (t0, t1] from the rate fitted on (0, t_fit]."""
        alpha = self.n_shocks / self.t_fit_h**self.beta
        return alpha * (np.asarray(t1) ** self.beta - t0**self.beta)

    def net_shock_effect(self) -> float:
        """PI change of one shock and its CM (positive: the repair gives back more)."""
        return self.params["ccm"] - self.shock_loss


def _fit_params(
    log: StrutLog, rows: np.ndarray, with_drift: bool, start: dict[str, float] | None = None
) -> tuple[dict[str, float], float, float]:
    """Least squares of (a, b, c, d, CSM, CCM[, drift]) on the measured points ``rows``.

    ``start`` (the declared fit) seeds the drift fit, so a lower residual is the drift's doing,
    not a better optimum found from elsewhere.
    """
    target = log.pi[rows]
    x0 = np.clip(_to_x(start or SOLUTION_36), _LOWER, _UPPER)
    lower, upper = _LOWER, _UPPER
    if with_drift:
        x0 = np.append(x0, 0.0)
        lower, upper = np.append(lower, -0.02), np.append(upper, 0.02)

    def residual(x: np.ndarray) -> np.ndarray:
        drift = x[6] if with_drift else 0.0
        return (
            deterministic_pi(_to_params(x[:6]), log, sm_quality_drift=drift)[0, rows] - target
        ) * 1e3

    sol = optimize.least_squares(residual, x0, bounds=(lower, upper), max_nfev=3000)
    params = {n: float(v[0]) for n, v in _to_params(sol.x[:6]).items()}
    rss = float(np.sum((residual(sol.x) / 1e3) ** 2))
    return params, float(sol.x[6]) if with_drift else 0.0, rss


def _shock_times(log: StrutLog) -> np.ndarray:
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
    return pi


def _errors(pred: np.ndarray, measured: np.ndarray) -> dict[str, float | None]:
    """RMSE and NRMSE (None when the test part has no spread, e.g. a single point)."""
    rmse = float(np.sqrt(np.mean((pred - measured) ** 2)))
    std = float(np.std(measured))
    return {"rmse": rmse, "nrmse": rmse / std if std > 0 else None}


def _power_law_lr(times: np.ndarray, t_end: float) -> tuple[float, float]:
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


_row = diagnostic_row


def diagnose(
    log: StrutLog, fit_rows: np.ndarray, resid: np.ndarray, cut_h: float
) -> list[dict[str, Any]]:
    """Shock-rate trend (Laplace test), residual against time, SM count and covariates."""
    out = []
    times = _shock_times(_sub(log, np.flatnonzero(log.t_h <= cut_h)))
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


def _generic(
    log: StrutLog, fit_rows: np.ndarray, resid: np.ndarray
) -> tuple[str, np.ndarray] | None:
    """Sparse regression of the PI residual on the covariates (:func:`sparse_columns`)."""
    return sparse_columns(dict(log.covariates), fit_rows, resid)


def _bic(rss: float, n: int, p: int) -> float:
    return n * np.log(max(rss, 1e-300) / n) + p * np.log(n)


def run_log_loop(log: StrutLog) -> dict[str, Any]:
    """The loop on a strut log; returns the report (see the module docstring)."""
    t0, t1 = float(log.t_h[0]), float(log.t_h[-1])
    cut = t0 + FIT_FRACTION * (t1 - t0)
    measured = log.measured
    fit_rows = measured[log.t_h[measured] <= cut]
    test_rows = measured[log.t_h[measured] > cut]
    if len(fit_rows) < 2 or len(test_rows) < 1:
        raise ValueError(
            f"{log.source}: {len(fit_rows)} measured point(s) in the first 75 % of "
            f"the log's time and {len(test_rows)} after it; need at least 2 and 1"
        )
    fit_log_rows = np.flatnonzero(log.t_h <= cut)
    fit_log = _sub(log, fit_log_rows)
    times = _shock_times(fit_log)
    params, _, rss = _fit_params(log, fit_rows, with_drift=False)
    loss, ts = _cycle_stats(fit_log, params)
    declared = LogModel(params, n_shocks=len(times), t_fit_h=cut, shock_loss=loss, sm_interval_h=ts)
    pred = forecast(log, cut, declared)
    before = _errors(pred[test_rows], log.pi[test_rows])
    diagnostics = diagnose(log, fit_rows, log.pi[fit_rows] - pred[fit_rows], cut)
    notes = []
    if len(fit_rows) < len(FIT_PARAMS):
        notes.append(
            f"{len(fit_rows)} fit point(s) for {len(FIT_PARAMS)} parameters: the fit is "
            "underdetermined; no effect can be supported by so few points"
        )
    model = declared
    added: list[dict[str, Any]] = []
    n_fit = len(fit_rows)
    # Shock rate: the CM times themselves are the evidence.
    beta, lr = _power_law_lr(times, cut)
    if len(times) >= 3:
        d_bic = -lr + np.log(len(times))
        if d_bic < -BIC_MARGIN and stats.chi2.sf(lr, 1) < 0.01:
            model = LogModel(
                params,
                beta=beta,
                n_shocks=len(times),
                t_fit_h=cut,
                shock_loss=loss,
                sm_interval_h=ts,
            )
            se = beta / np.sqrt(len(times))
            added.append(
                {
                    "name": "age_dependent_shock_rate",
                    "evidence": f"likelihood ratio {lr:.1f} on {len(times)} CM times "
                    f"(p = {stats.chi2.sf(lr, 1):.2g}), BIC {d_bic:+.1f}",
                    "params": {"beta": beta},
                    "ci95": {"beta": [beta - 1.96 * se, beta + 1.96 * se]},
                }
            )
    # Maintenance quality drift: the PI points are the evidence.
    if n_fit > len(FIT_PARAMS) + 2:
        params_d, drift, rss_d = _fit_params(log, fit_rows, with_drift=True, start=params)
        d_bic = _bic(rss_d, n_fit, 7) - _bic(rss, n_fit, 6)
        if d_bic < -BIC_MARGIN:
            loss_d, _ = _cycle_stats(fit_log, params_d)
            model = LogModel(
                params_d,
                drift=drift,
                beta=model.beta,
                n_shocks=len(times),
                t_fit_h=cut,
                shock_loss=loss_d,
                sm_interval_h=ts,
            )
            added.append(
                {
                    "name": "drifting_maintenance_quality",
                    "evidence": f"BIC {d_bic:+.1f} on {n_fit} fit points",
                    "params": {"drift_per_sm": drift},
                    "ci95": {},
                }
            )
    after_pred = forecast(log, cut, model)
    if not added and log.covariates:
        generic = _generic(log, fit_rows, log.pi[fit_rows] - pred[fit_rows])
        if generic is not None:
            name, design = generic
            coef, rss_g = additive_fit(design, fit_rows, log.pi[fit_rows] - pred[fit_rows])
            d_bic = _bic(rss_g, n_fit, 6 + design.shape[1]) - _bic(rss, n_fit, 6)
            if d_bic < -BIC_MARGIN:
                after_pred = pred + design @ coef
                added.append(generic_entry(name, coef, f"BIC {d_bic:+.1f} on {n_fit} fit points"))
    after = _errors(after_pred[test_rows], log.pi[test_rows])
    diag_after = diagnose(log, fit_rows, log.pi[fit_rows] - after_pred[fit_rows], cut)
    return {
        "declared_model": "source's ageing model: power-law ageing and shock cycles, homogeneous "
        "Poisson shocks, constant maintenance quality",
        "n_fit": int(n_fit),
        "n_test": int(len(test_rows)),
        "cut_h": cut,
        "before": {**before, "params": {**declared.params, "shock_rate_per_h": len(times) / cut}},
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
        "_predictions": (pred, after_pred, fit_rows, test_rows),
    }
