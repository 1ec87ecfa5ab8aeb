"""Closed loop on a table of HISLO runs: seat RMS measured against strut settings.

Declared model: the MuJoCo truck with ``linear`` struts; each run's seat RMS is the truck's
unweighted vertical RMS for its four struts, times one level factor fitted on the fit rows (the
truck is calibrated to a new truck, not to any one data set).

Candidate effects, each re-simulating the truck with one extra parameter fitted on the fit rows:

- ``temperature_stiffness[col]``: strut rates scale as ``(T_ref / T)^g`` for a temperature column
  (P0 V0 = m R T: warm gas is soft; the gas law says g = 1); Celsius is taken as such below 150;
- ``payload_stiffness[col]``: strut rates scale as ``(W / W_ref)^g`` for a load column (eq 3.19);
- ``other_component_ageing[col]``: the cab-mount and seat damping fall as ``exp(-g * age)`` for an
  age column: something in the truck other than the struts ageing;
- ``generic``: when nothing named explains the residual, a sparse regression (PySINDy STLSQ) of the
  residual on the numeric columns and their squares, naming the terms.

The best named candidate is added when it lowers BIC on the fit rows by more than
``RUNS_BIC_MARGIN`` (:mod:`.criteria`); the generic search is tried only when none is. The error
is reported on the held-out rows (a seeded 25 % unless rows are given).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from scipy import optimize, stats

from hislo.sims.loop.common import additive_fit, diagnostic_row, generic_values, sparse_columns
from hislo.sims.loop.criteria import RUNS_BIC_MARGIN, bic
from hislo.sims.loop.effects import (
    AGE_COLUMN,
    PAYLOAD_COLUMN,
    TEMPERATURE_COLUMN,
    Effect,
    Extension,
    effect_entry,
)
from hislo.sims.loop.report import LoopResult
from hislo.sims.struts.linear import StrutParameters
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.hislo_runs import REQUIRED, HisloRuns
from hislo.sims.truck.model import Truck

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Simulator = Callable[[np.ndarray, float], np.ndarray]
"""(row indices, effect parameter) -> simulated seat RMS of those rows."""


@dataclass
class RunsContext:
    """What a runs effect is fitted against: the measured seat RMS, the fit rows, the declared
    model's prediction and BIC."""

    runs: HisloRuns
    measured: np.ndarray
    fit: np.ndarray
    pred: np.ndarray
    """The declared model's seat RMS, every run."""
    bic: float
    """BIC of the declared model on the fit rows."""


@dataclass
class ResimulatedTruck:
    """The truck re-simulated by an effect at its fitted parameter, times a refitted level."""

    effect: RunsEffect
    parameter: float
    level: float
    n_runs: int

    def predict(self) -> np.ndarray:
        """Seat RMS of every run: ``level * simulate(all rows, parameter)``."""
        return self.level * self.effect.simulate(np.arange(self.n_runs), self.parameter)


@dataclass
class AdditiveCorrection:
    """The declared prediction plus a least-squares combination of extra columns."""

    base: np.ndarray
    design: np.ndarray
    coef: np.ndarray

    def predict(self) -> np.ndarray:
        """Seat RMS of every run: the declared one plus the columns' fitted combination."""
        return self.base + self.design @ self.coef


@dataclass
class RunsEffect:
    """A named effect: how the truck is re-simulated for a value of its one parameter.

    :param name: the effect's name in the report.
    :param simulate: (rows, parameter) -> seat RMS of those rows.
    :param bounds: the parameter's search interval.
    """

    name: str
    simulate: Simulator
    bounds: tuple[float, float]
    parameters: tuple[str, ...] = ("exponent_or_rate",)

    def extend(self, context: RunsContext) -> Extension[ResimulatedTruck]:
        """The parameter (bounded scalar search) and the level that fit the fit rows best.

        :param context: the measured seat RMS, the fit rows and the declared BIC.
        """
        measured, fit = context.measured, context.fit

        def loss(g: float) -> float:
            sim = self.simulate(fit, g)
            return float(np.sum((measured[fit] - _level(sim, measured[fit]) * sim) ** 2))

        sol = optimize.minimize_scalar(
            loss, bounds=self.bounds, method="bounded", options={"xatol": 1e-3, "maxiter": 25}
        )
        g = float(sol.x)
        sim_fit = self.simulate(fit, g)
        lvl = _level(sim_fit, measured[fit])
        delta_bic = _residual_bic(measured[fit] - lvl * sim_fit, 2) - context.bic
        return Extension(
            name=self.name,
            parameters=self.parameters,
            model=ResimulatedTruck(self, g, lvl, len(measured)),
            delta_bic=delta_bic,
            admitted=delta_bic < -RUNS_BIC_MARGIN,
            evidence=f"BIC {delta_bic:+.1f} on the fit rows",
            values={"exponent_or_rate": g, "level": lvl},
        )


@dataclass
class GenericColumns:
    """The generic search: a sparse regression of the declared residual on the numeric columns
    and their squares (:func:`.common.sparse_columns`), added to the declared prediction."""

    name: str = "generic"
    parameters: tuple[str, ...] = ()

    def extend(self, context: RunsContext) -> Extension[AdditiveCorrection] | None:
        """The search on the declared residual, then least squares of the terms it keeps.

        :param context: the runs, the fit rows and the declared prediction and BIC.
        :return: the extension, or None when the search keeps no term.
        """
        fit, table = context.fit, context.runs.table
        resid = context.measured[fit] - context.pred[fit]
        cols = [c for c in table.columns if (c not in REQUIRED or c == "age_y") and c != "run_id"]
        found = sparse_columns({c: table[c].to_numpy(dtype=np.float64) for c in cols}, fit, resid)
        if found is None:
            return None
        name, design_all = found
        coef, rss_g = additive_fit(design_all, fit, resid)
        delta_bic = bic(rss_g, len(fit), 1 + design_all.shape[1]) - context.bic
        values = generic_values(coef)
        return Extension(
            name=name,
            parameters=tuple(values),
            model=AdditiveCorrection(context.pred, design_all, coef),
            delta_bic=delta_bic,
            admitted=delta_bic < -RUNS_BIC_MARGIN,
            evidence=f"BIC {delta_bic:+.1f} on the fit rows",
            values=values,
        )


FALLBACK: Effect[RunsContext, AdditiveCorrection] = GenericColumns()
"""Tried only when no named effect is admitted (its terms are candidates to read, not a law)."""


def _simulate_rms(truck: Truck, struts: list[StrutParameters]) -> np.ndarray:
    response = truck.simulate(struts)
    return response.all_metrics(truck.config.load.window_s)["rms_vertical"]


def candidate_effects(
    runs: HisloRuns, truck: Truck, base_struts: list[StrutParameters], fit: np.ndarray
) -> list[RunsEffect]:
    """The effect library for the columns this table has; reference values (``T_ref``,
    ``W_ref``) are means over the fit rows alone."""
    table = runs.table
    effects: list[RunsEffect] = []
    for col in [*runs.covariates, "age_y"]:
        values = table[col].to_numpy(dtype=np.float64)
        if np.ptp(values) == 0:
            continue
        if TEMPERATURE_COLUMN.search(col):
            kelvin = values + 273.15 if values.max() < 150 else values
            t_ref = float(np.mean(kelvin[fit]))

            def sim_t(rows: np.ndarray, g: float, k=kelvin, tr=t_ref) -> np.ndarray:
                return _simulate_rms(
                    truck,
                    [
                        StrutParameters(
                            base_struts[i].k_n_per_m * (tr / k[i]) ** g, base_struts[i].c_n_s_per_m
                        )
                        for i in rows
                    ],
                )

            effects.append(RunsEffect(f"temperature_stiffness[{col}]", sim_t, (-1.0, 4.0)))
        if PAYLOAD_COLUMN.search(col) and values.min() > 0:
            w_ref = float(np.mean(values[fit]))

            def sim_w(rows: np.ndarray, g: float, w=values, wr=w_ref) -> np.ndarray:
                return _simulate_rms(
                    truck,
                    [
                        StrutParameters(
                            base_struts[i].k_n_per_m * (w[i] / wr) ** g, base_struts[i].c_n_s_per_m
                        )
                        for i in rows
                    ],
                )

            effects.append(RunsEffect(f"payload_stiffness[{col}]", sim_w, (-1.0, 4.0)))
        if AGE_COLUMN.search(col):
            effects.append(
                RunsEffect(
                    f"other_component_ageing[{col}]",
                    _component_ageing(truck.config, base_struts, values),
                    (0.0, 1.0),
                )
            )
    return effects


def _component_ageing(
    config: TruckConfig, struts: list[StrutParameters], age: np.ndarray
) -> Simulator:
    def sim(rows: np.ndarray, g: float) -> np.ndarray:
        out = np.empty(len(rows))
        for a in np.unique(age[rows]):
            pick = rows[age[rows] == a]
            f = float(np.exp(-g * a))
            cab = config.cab.model_copy(
                update={
                    "c_heave_n_s_per_m": config.cab.c_heave_n_s_per_m * f,
                    "c_pitch_n_m_s_per_rad": config.cab.c_pitch_n_m_s_per_rad * f,
                    "c_roll_n_m_s_per_rad": config.cab.c_roll_n_m_s_per_rad * f,
                    "c_seat_n_s_per_m": config.cab.c_seat_n_s_per_m * f,
                }
            )
            truck = Truck(config.model_copy(update={"cab": cab}))
            out[np.searchsorted(rows, pick)] = _simulate_rms(truck, [struts[i] for i in pick])
        return out

    return sim


def _residual_bic(resid: np.ndarray, p: int) -> float:
    """:func:`.criteria.bic` of a residual vector."""
    return bic(float(resid @ resid), len(resid), p)


def _level(sim: np.ndarray, measured: np.ndarray) -> float:
    return float(sim @ measured / (sim @ sim))


def _errors(pred: np.ndarray, measured: np.ndarray) -> dict[str, float]:
    rmse = float(np.sqrt(np.mean((pred - measured) ** 2)))
    std = float(np.std(measured))
    return {"rmse": rmse, "nrmse": rmse / std if std > 0 else float("inf")}


def diagnose(
    runs: HisloRuns, rows: np.ndarray, resid: np.ndarray, pred: np.ndarray
) -> list[dict[str, Any]]:
    """Residual against every numeric column, a RESET test, group differences."""
    table = runs.table.iloc[rows]
    out = []
    for col in [c for c in table.columns if c not in ("run_id", "rms_vertical", "rms_fore_aft")]:
        x = table[col].to_numpy(dtype=np.float64)
        if np.ptp(x) == 0:
            continue
        r, p = stats.pearsonr(x, resid)
        out.append(_row(f"corr_residual_{col}", float(r), float(p)))
        groups = [resid[x == v] for v in np.unique(x)]
        if 2 <= len(groups) <= 10 and all(len(g) >= 2 for g in groups):
            f, p = stats.f_oneway(*groups)
            out.append(_row(f"anova_residual_by_{col}", float(f), float(p)))
    aug = np.column_stack([np.ones_like(pred), pred, pred**2, pred**3])
    coef, *_ = np.linalg.lstsq(aug, resid, rcond=None)
    rss1 = float(np.sum((resid - aug @ coef) ** 2))
    rss0 = float(np.sum((resid - resid.mean()) ** 2))
    df2 = max(len(resid) - 4, 1)
    f_stat = ((rss0 - rss1) / 3) / (rss1 / df2) if rss1 > 0 else 0.0
    out.append(_row("reset_f", float(f_stat), float(stats.f.sf(f_stat, 3, df2))))
    return out


_row = diagnostic_row


def split_rows(
    n: int, seed: int, test_rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Fit and test rows: the given test rows, or a seeded 25 % of the rows."""
    if test_rows is None:
        rng = np.random.default_rng(seed)
        test_rows = np.sort(rng.choice(n, size=max(1, round(0.25 * n)), replace=False))
    fit_rows = np.setdiff1d(np.arange(n), test_rows)
    return fit_rows, np.asarray(test_rows)


@dataclass
class RunsLoopResult(LoopResult):
    """The loop on a runs table: the report, and the declared and final seat RMS of every run."""

    runs: HisloRuns
    test_rows: np.ndarray
    before: np.ndarray
    after: np.ndarray
    kind: ClassVar[str] = "runs"

    def figure(self) -> Figure:
        """Residual of every run against its age, declared model and with the effects."""
        from hislo.sims.loop.report import runs_figure

        return runs_figure(self.runs, self.test_rows, self.before, self.after)


def run_runs_loop(runs: HisloRuns, seed: int = 0, truck: Truck | None = None) -> RunsLoopResult:
    """The loop on a runs table (see the module docstring).

    :param runs: the runs table.
    :param seed: seed of the held-out 25 %.
    :param truck: the declared truck (default: linear struts).
    :return: the report and the declared and final predictions.
    """
    truck = truck or Truck(TruckConfig(strut_model="linear"))
    measured = runs.table["rms_vertical"].to_numpy(dtype=np.float64)
    n = len(measured)
    if n < 8:
        raise ValueError(f"{runs.source}: {n} runs; at least 8 are needed to fit and hold out")
    fit, test = split_rows(n, seed)
    struts = runs.struts()
    base = _simulate_rms(truck, struts)
    level = _level(base[fit], measured[fit])
    pred = level * base
    before = _errors(pred[test], measured[test])
    diagnostics = diagnose(runs, fit, measured[fit] - pred[fit], pred[fit])
    context = RunsContext(runs, measured, fit, pred, _residual_bic(measured[fit] - pred[fit], 1))
    added: list[dict[str, Any]] = []
    best_pred = pred
    scored = [effect.extend(context) for effect in candidate_effects(runs, truck, struts, fit)]
    supported = [x for x in scored if x.admitted]
    if supported:
        best = min(supported, key=lambda x: x.delta_bic)
        best_pred = best.model.predict()
        ci95 = _profile_ci(best.model.effect, fit, measured, best.model.parameter)
        added.append(effect_entry(best.name, best.evidence, best.values, ci95))
    else:
        generic = FALLBACK.extend(context)
        if generic is not None and generic.admitted:
            best_pred = generic.model.predict()
            added.append(effect_entry(generic.name, generic.evidence, generic.values, {}))
    after = _errors(best_pred[test], measured[test])
    diag_after = diagnose(runs, fit, measured[fit] - best_pred[fit], best_pred[fit])
    report = {
        "declared_model": "MuJoCo truck with linear struts (k, c per strut), one level factor",
        "n_fit": len(fit),
        "n_test": len(test),
        "test_rows": test.tolist(),
        "before": {**before, "params": {"level": level}},
        "diagnostics": diagnostics,
        "candidates": [
            {"name": x.name, "delta_bic": x.delta_bic, "parameter": x.model.parameter}
            for x in scored
        ],
        "effects_added": added,
        "after": {**after, "params": added[0]["params"] if added else {"level": level}},
        "diagnostics_after": diag_after,
        "residual_structure_left": any(d["verdict"] == "structure" for d in diag_after),
    }
    return RunsLoopResult(report, runs, test, pred, best_pred)


def _profile_ci(
    effect: RunsEffect, fit: np.ndarray, measured: np.ndarray, g: float
) -> dict[str, list[float]]:
    """95 % interval of the effect parameter by profiling the residual sum of squares:
    where it rises by the F(1, n-2) quantile (root finding on each side of the optimum)."""

    def rss(x: float) -> float:
        sim = effect.simulate(fit, x)
        return float(np.sum((measured[fit] - _level(sim, measured[fit]) * sim) ** 2))

    n = len(fit)
    limit = rss(g) * (1 + stats.f.ppf(0.95, 1, max(n - 2, 1)) / max(n - 2, 1))
    lo, hi = effect.bounds
    ends = []
    for edge in (lo, hi):
        if rss(edge) <= limit:
            ends.append(edge)  # the data do not bound it on this side
        else:
            ends.append(
                float(
                    optimize.brentq(
                        lambda x: rss(x) - limit, *sorted((g, edge)), xtol=1e-3 * (hi - lo)
                    )
                )
            )
    return {"exponent_or_rate": [min(ends), max(ends)]}
