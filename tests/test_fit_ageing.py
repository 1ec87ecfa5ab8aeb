"""Fitting the deterministic ageing model to strut logs (Table 5.1 and synthetic logs)."""

from __future__ import annotations

import numpy as np
import pytest

from hislo.sims.ageing.config import SOLUTION_36
from hislo.sims.ageing.fit import (
    FIT_PARAMS,
    LOWER,
    UPPER,
    deterministic_pi,
    fit_ageing,
    one_call_workers,
    pi_path,
    to_params,
)
from hislo.sims.ageing.strut_log import StrutLog, read_strut_log
from hislo.sims.errors import HisloInputError


def test_solution_36_recomputed_disagrees_with_table_5_4(table_5_1) -> None:
    """Table 5.4 prints 0.998974 at point 1; equation 5.5 with Table 5.3 gives 0.997622."""
    model = deterministic_pi(SOLUTION_36, read_strut_log(table_5_1))[0]
    a, b, csm = SOLUTION_36["a"], SOLUTION_36["b"], SOLUTION_36["csm"]
    assert model[2] == pytest.approx(1 - 3 * a * 40**b + 2 * csm, abs=1e-12)
    assert model[2] == pytest.approx(0.997622, abs=5e-7)
    assert abs(model[2] - 0.998974) > 1e-3


def test_least_squares_fits_three_points_and_reports_the_fourth(table_5_1) -> None:
    log = read_strut_log(table_5_1)
    fit = fit_ageing(log, method="least-squares", holdout_last=1)
    assert list(fit.fit_rows) == list(log.measured[:3])
    assert list(fit.holdout_rows) == [log.measured[3]]
    assert fit.rmse_fit < 1e-6
    assert fit.rmse_holdout is not None and fit.rmse_holdout > fit.rmse_fit
    assert any("underdetermined" in n for n in fit.notes)
    report = fit.to_json(log)
    assert [p["held_out"] for p in report["points"]] == [False, False, False, True]
    assert report["rmse_holdout"] == pytest.approx(abs(report["points"][3]["error"]))


def test_nsga2_returns_a_front_a_compromise_and_intervals(table_5_1) -> None:
    log = read_strut_log(table_5_1)
    fit = fit_ageing(log, method="nsga2", holdout_last=1, seed=1, repeats=3)
    assert fit.pareto_size > 1
    assert fit.rmse_fit < 1e-4  # well inside the 0.002 spread of the points
    assert set(fit.ci95) == set(FIT_PARAMS)
    for name, (lo, hi) in fit.ci95.items():
        assert 0 < lo < hi, name  # the repeats disagree: the problem is underdetermined
    # Admissible: SM does not more than undo a 40-hour cycle's ageing.
    assert fit.params["csm"] <= fit.params["a"] * 40 ** fit.params["b"]
    again = fit_ageing(log, method="nsga2", holdout_last=1, seed=1, repeats=3)
    assert again.params == fit.params


def test_fit_predicts_held_out_points_of_a_well_observed_log() -> None:
    """A log from known parameters, with a PI point at every event: the fit predicts the rest."""
    truth = {"a": 3e-7, "b": 2.3, "c": 5e-6, "d": 2.2, "csm": 0.0012, "ccm": 0.003}
    times, events = [], []
    t = 0.0
    for cycle in range(24):
        t += 40.0
        times.append(t)
        events.append("cm" if cycle % 5 == 4 else "sm")
    log = StrutLog(
        t_h=np.array(times), event=np.array(events), pi=np.zeros(len(times)), covariates={}
    )
    pi = deterministic_pi(truth, log)[0]
    log = StrutLog(t_h=log.t_h, event=log.event, pi=pi, covariates={})
    fit = fit_ageing(log, method="least-squares", holdout_last=6)
    assert fit.rmse_fit < 1e-6
    assert fit.rmse_holdout is not None and fit.rmse_holdout < 1e-5


def test_one_call_jacobian_is_scipys_fit_bit_for_bit() -> None:
    """The Jacobian's points in one vectorised call: the same steps, evaluations and optimum as
    scipy's point-by-point finite differences (with a drift, rebuild and inspection rows)."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(30.0, 45.0, 60))
    events = np.where(rng.uniform(size=60) < 0.2, "cm", "sm").astype("<U7")
    events[30], events[31] = "rebuild", "inspect"
    log = StrutLog(t, events, np.zeros(60), {})
    truth = {"a": 3e-7, "b": 2.3, "c": 5e-6, "d": 2.2, "csm": 0.0012, "ccm": 0.003}
    target = deterministic_pi(truth, log, virtual_age_factor=0.2)[0] + 1e-5 * rng.normal(size=60)

    def residuals(x: np.ndarray) -> np.ndarray:
        pi = deterministic_pi(to_params(x), log, virtual_age_factor=0.2)
        return (pi - target) * 1e3

    def fit(**workers):  # type: ignore[no-untyped-def]
        x0 = 0.5 * (LOWER + UPPER)
        return least_squares(lambda x: residuals(x[None])[0], x0, bounds=(LOWER, UPPER), **workers)

    plain, batched = fit(), fit(workers=one_call_workers(residuals))
    assert plain.nfev == batched.nfev and plain.njev == batched.njev > 1
    # Exact: one code path (deterministic_pi's elementwise numpy) on the same values, 1 row or
    # P rows; numpy's float64 pow is one kernel whatever the length (SVML on AVX-512 with a
    # masked tail, else the C library's), so each element gets the same bits either way.
    np.testing.assert_array_equal(plain.x, batched.x)
    np.testing.assert_array_equal(plain.jac, batched.jac)


def test_holdout_must_leave_a_point_to_fit(table_5_1) -> None:
    with pytest.raises(HisloInputError, match="hold out between 0 and 3"):
        fit_ageing(read_strut_log(table_5_1), holdout_last=4)


def test_pi_path_shows_the_saw_tooth(table_5_1) -> None:
    log = read_strut_log(table_5_1)
    t, pi = pi_path(SOLUTION_36, log)
    assert np.all(np.diff(t) >= 0)
    at_120 = pi[t == 120]
    assert at_120.max() - at_120.min() == pytest.approx(SOLUTION_36["csm"], rel=1e-9)
