"""`hislo loop --kind series` on data with (and without) an undeclared effect, and Silverbox."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from hislo.sims.loop.series import run_series_loop
from hislo.sims.loop.series_model import Series
from tests.conftest import SHARED, TABLE_5_1
from tests.test_cli import run

N = 4000
FIT, TEST = slice(0, 3000), slice(3000, N)
SEEDS = range(3)
"""Each synthetic series case runs on these seeds (not chosen to pass): the test asserts the
rate over them; ``benchmarks/bench_loop_rates.py`` measures it over 20 or more."""
SILVERBOX = SHARED / "measured" / "silverbox" / "SNLS80mV.csv"


def oscillator(
    rng: np.random.Generator,
    k3: float = 0.0,
    modulation: np.ndarray | None = None,
    noise: float = 0.002,
) -> tuple[np.ndarray, np.ndarray]:
    """A lightly damped discrete oscillator driven by filtered noise, optionally with an effect."""
    u = np.convolve(rng.normal(size=N), np.ones(5) / 5, mode="same")
    y = np.zeros(N)
    for n in range(2, N):
        extra = 0.0 if modulation is None else modulation[n - 1] * y[n - 1]
        y[n] = (
            1.6 * y[n - 1]
            - 0.8 * y[n - 2]
            + 0.05 * u[n - 1]
            + 0.02 * u[n - 2]
            - k3 * y[n - 1] ** 3
            + extra
        )
    return u, y + noise * rng.normal(size=N)


def loop(u, y, covariates=None):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_series_loop(Series(u, y, covariates or {}, 100.0), FIT, TEST).report


def _rate(case, seeds=SEEDS) -> list[dict]:  # type: ignore[no-untyped-def]
    return [loop(*case(np.random.default_rng(seed))) for seed in seeds]


def cubic_case(rng):  # type: ignore[no-untyped-def]
    return (*oscillator(rng, k3=2.0), None)


def temperature_case(rng):  # type: ignore[no-untyped-def]
    temp = 20 + 10 * np.sin(np.arange(N) / 500.0 + rng.uniform(0, 6.3))
    return (*oscillator(rng, modulation=-0.01 * (temp - 20)), {"temp_c": temp})


def unnamed_case(rng):  # type: ignore[no-untyped-def]
    zeta = np.sin(np.arange(N) / 300.0 + rng.uniform(0, 6.3))
    return (*oscillator(rng, modulation=0.1 * zeta), {"zeta": zeta})


def null_case(rng):  # type: ignore[no-untyped-def]
    return (*oscillator(rng), None)


def noise_case(rng):  # type: ignore[no-untyped-def]
    return rng.normal(size=N), rng.normal(size=N), None


def test_validation_gain_p_uses_an_explicit_block_count_as_given() -> None:
    """Ten validation runs with ``n_blocks=10`` are ten blocks (one run each), not paired into
    five; left to the default, ten samples make five blocks of two."""
    from scipy import stats

    from hislo.sims.loop.criteria import VALIDATION_BLOCKS, validation_gain_p

    rng = np.random.default_rng(0)
    cur = rng.normal(size=VALIDATION_BLOCKS)
    cand = 0.8 * cur + 0.3 * rng.normal(size=VALIDATION_BLOCKS)

    def expected(blocks: int) -> float:
        ratio = [
            np.log(np.mean(a**2) / np.mean(b**2))
            for a, b in zip(np.array_split(cur, blocks), np.array_split(cand, blocks), strict=True)
        ]
        return float(stats.ttest_1samp(ratio, 0.0, alternative="greater").pvalue)

    assert expected(10) != pytest.approx(expected(5))
    assert validation_gain_p(cur, cand, n_blocks=len(cur)) == pytest.approx(expected(10))
    assert validation_gain_p(cur, cand) == pytest.approx(expected(5))
    assert validation_gain_p(cur, cand, n_blocks=20) == pytest.approx(expected(10))


def test_finds_an_undeclared_cubic_spring() -> None:
    for report in _rate(cubic_case):
        assert report["effects_added"][0]["name"] == "cubic_stiffness"
        assert report["after"]["nrmse"] <= 0.5 * report["before"]["nrmse"]
        assert report["after"]["convergence"]["converged"]
        assert report["findings"] == []  # the linear model beats the plain baselines


def test_finds_temperature_dependent_stiffness() -> None:
    for report in _rate(temperature_case):
        assert report["effects_added"][0]["name"] == "temperature_stiffness[temp_c]"
        assert report["after"]["nrmse"] <= 0.5 * report["before"]["nrmse"]


def test_an_unnamed_covariate_is_found_by_the_generic_search() -> None:
    for report in _rate(unnamed_case):
        names = [e["name"] for e in report["effects_added"]]
        assert names and names[0].startswith("generic") and "zeta" in names[0]
        assert report["after"]["nrmse"] <= 0.5 * report["before"]["nrmse"]


@pytest.mark.parametrize("case", [null_case, noise_case])
def test_no_missing_effect_adds_nothing(case) -> None:
    for report in _rate(case):
        assert report["effects_added"] == []
        assert report["after"] == report["before"]
        assert report["before"]["convergence"]["converged"]
        # Pure noise: the declared model is no better than the output's mean, and says so.
        inadequate = any(f.startswith("model inadequacy") for f in report["findings"])
        assert inadequate == (case is noise_case)


def test_a_diverging_model_is_reported_unstable_not_infinite() -> None:
    from hislo.sims.loop.series import errors
    from hislo.sims.loop.series_model import FittedModel, SeriesFitter, Structure

    u, y = oscillator(np.random.default_rng(0))
    series = Series(u, y, {}, 100.0)
    # a1 = 2.5: the difference equation's pole lies outside the unit circle
    unstable = FittedModel(Structure("forward", 2), np.array([2.5, -0.5, 0, 0.05, 0.02, 0]))
    err = errors(SeriesFitter(series, "forward"), unstable, TEST, (slice(0, 100),))
    assert err["stable"] is False and err["nrmse"] is None
    assert err["windows"][0]["nrmse"] is None
    json.dumps(err, allow_nan=False)


def test_a_blank_in_an_unused_column_does_not_stop_the_loop(tmp_path) -> None:
    u, y = oscillator(np.random.default_rng(0))
    notes = np.array(["" if i % 7 else "ok" for i in range(N)], dtype=object)
    path = _csv(tmp_path, pd.DataFrame({"u": u, "y": y, "operator_note": notes}))
    out = tmp_path / "out"
    res = run(
        "loop",
        path,
        "--kind",
        "series",
        "--input",
        "u",
        "--output",
        "y",
        "--fs",
        "100",
        "--remove-mean",
        "--window",
        "0:500",
        "--out",
        str(out),
        "--json",
    )
    report = json.loads(res.stdout)
    assert any("operator_note left out" in n for n in report["notes"])
    assert report["before"]["windows"][0]["window"] == "0:500"
    assert (out / "report.json").exists()


@pytest.mark.slow
@pytest.mark.skipif(
    not SILVERBOX.exists(),
    reason=f"measured Silverbox data not found at "
    f"{SILVERBOX} (it is read from ../shared/measured, never copied)",
)
def test_silverbox_hardening_spring(tmp_path) -> None:
    out = tmp_path / "sb"
    report = json.loads(
        run(
            "loop",
            str(SILVERBOX),
            "--kind",
            "series",
            "--input",
            "V1",
            "--output",
            "V2",
            "--fs",
            "610.35",
            "--fit-slice",
            "40650:105712",
            "--test-slice",
            "0:40575",
            "--remove-mean",
            "--window",
            "100:32100",
            "--out",
            str(out),
            "--json",
        ).stdout
    )
    assert report["effects_added"][0]["name"] == "cubic_stiffness"
    assert report["before"]["nrmse"] > 0.15
    # the goals of issue #14: the whole arrow, and the window without extrapolation
    assert report["after"]["nrmse"] <= 0.015
    assert report["after"]["windows"][0]["nrmse"] <= 0.010
    assert report["after"]["convergence"]["converged"]
    assert (out / "report.md").exists() and (out / "residual.png").exists()


def _csv(tmp_path, frame: pd.DataFrame) -> str:
    path = tmp_path / "series.csv"
    frame.to_csv(path, index=False)
    return str(path)


@pytest.mark.parametrize(
    ("make", "args", "message"),
    [
        (
            lambda rng: pd.DataFrame({"u": rng.normal(size=300), "y": rng.normal(size=300)}),
            ("--input", "force"),
            "no column 'force'",
        ),
        (
            lambda rng: pd.DataFrame({"u": rng.normal(size=300), "y": rng.normal(size=300)}),
            ("--fit-slice", "0:200", "--test-slice", "150:300"),
            "overlap",
        ),
        (
            lambda rng: pd.DataFrame({"u": rng.normal(size=300), "y": rng.normal(size=300)}),
            ("--fit-slice", "0:200", "--test-slice", "200:400"),
            "START < END <= 300",
        ),
        (
            lambda rng: pd.DataFrame({"u": rng.normal(size=30), "y": rng.normal(size=30)}),
            (),
            "too few",
        ),
        (
            lambda rng: pd.DataFrame({"u": np.ones(300), "y": rng.normal(size=300)}),
            (),
            "is constant",
        ),
        (
            lambda rng: pd.DataFrame(
                {"u": [*rng.normal(size=299), np.nan], "y": rng.normal(size=300)}
            ),
            (),
            "line 301, column u",
        ),
    ],
)
def test_bad_input_exits_2_without_a_report(tmp_path, make, args, message) -> None:
    path = _csv(tmp_path, make(np.random.default_rng(0)))
    out = tmp_path / "out"
    base = ["loop", path, "--kind", "series", "--output", "y", "--fs", "100", "--out", str(out)]
    if "--input" not in args:
        base += ["--input", "u"]
    res = run(*base, *args, check=False)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr
    assert not out.exists()


def test_unknown_kind_exits_2(tmp_path) -> None:
    res = run("loop", "x.csv", "--kind", "spectrum", "--out", str(tmp_path), check=False)
    assert res.returncode == 2 and "invalid choice" in res.stderr


OTHER_TRUCK = np.log([0.8, 1.3, 1.2])
"""The truck that "measured" the synthetic runs: tyres 20 % softer, cab mounts 30 % and the seat
20 % more damped than the declared truck (the loop is not told)."""


def other_truck_runs(seed: int, n: int = 48, effect: str | None = "temperature") -> pd.DataFrame:
    """A runs table from another truck; with ``effect="temperature"`` its strut rates scale as
    T_ref/T with the table's ``gas_temp_k`` (else the column is there and does nothing)."""
    from hislo.sims.loop.runs import RunsPhysics
    from hislo.sims.struts.linear import NOMINAL_C_N_S_PER_M, NOMINAL_K_N_PER_M
    from hislo.sims.truck.config import TruckConfig
    from hislo.sims.truck.model import Truck

    rng = np.random.default_rng(seed)
    log_k = np.log(rng.uniform(0.85, 1.15, n))
    log_c = np.log(rng.uniform(0.85, 1.15, n))
    temp_k = rng.uniform(255.0, 335.0, n)
    shift = np.log(295.0 / temp_k) if effect == "temperature" else np.zeros(n)
    struts = np.column_stack([np.tile(log_k + shift, (4, 1)).T, np.tile(log_c, (4, 1)).T])
    physics = RunsPhysics(Truck(TruckConfig(strut_model="linear")))
    rms = physics.rms(np.tile(OTHER_TRUCK, (n, 1)), struts) * (1 + 0.002 * rng.normal(size=n))
    table = pd.DataFrame({"run_id": [f"r{i}" for i in range(n)], "age_y": 0})
    for j, s in enumerate(("fl", "fr", "rl", "rr")):
        table[f"k_{s}"] = NOMINAL_K_N_PER_M[j] * np.exp(log_k)
        table[f"c_{s}"] = NOMINAL_C_N_S_PER_M[j] * np.exp(log_c)
    table["rms_vertical"] = rms
    table["rms_fore_aft"] = 0.3
    table["gas_temp_k"] = temp_k
    return table


def runs_loop(table: pd.DataFrame, seed: int = 0) -> dict:
    from hislo.sims.loop.runs import run_runs_loop
    from hislo.sims.truck.hislo_runs import HisloRuns

    return run_runs_loop(HisloRuns(table), seed=seed).report


@pytest.mark.slow
def test_runs_from_another_truck_calibrate_then_find_temperature_stiffness(tmp_path) -> None:
    """Seat RMS from another truck with gas rates scaled by T_ref/T; the table has T. The
    declared truck is calibrated first (its fit error reported), then the effect is found."""
    path = tmp_path / "runs.csv"
    other_truck_runs(seed=7).to_csv(path, index=False)
    report = json.loads(
        run("loop", str(path), "--kind", "runs", "--out", str(tmp_path / "out"), "--json").stdout
    )
    assert report["effects_added"][0]["name"] == "temperature_stiffness[gas_temp_k]"
    assert report["effects_added"][0]["params"]["exponent_or_rate"] == pytest.approx(1.0, abs=0.3)
    assert report["after"]["nrmse"] <= 0.5 * report["before"]["nrmse"]
    assert report["after"]["nrmse"] <= 0.2
    assert report["surface"]["max_rel_error_vs_exact"] < 0.02
    assert set(report["calibration"]["params"]) == {
        "tyre_stiffness",
        "cab_mount_damping",
        "seat_damping",
        "level",
    }
    assert any("no grouping column" in n for n in report["notes"])


def test_runs_admission_needs_the_bic_margin_as_well_as_validation() -> None:
    """A candidate whose validation error falls clearly is still not admitted when BIC on the
    estimation rows does not fall by more than ``RUNS_BIC_MARGIN``."""
    from types import SimpleNamespace

    from hislo.sims.loop.criteria import RUNS_BIC_MARGIN
    from hislo.sims.loop.runs import weigh_candidate

    rng = np.random.default_rng(0)
    measured = 1 + 0.1 * rng.normal(size=12)
    val = np.arange(12)
    err0 = 0.05 * rng.normal(size=12)
    fitter = SimpleNamespace(measured=measured, predict=lambda model, rows: measured[rows] - model)
    better = 0.1 * err0  # the validation error falls tenfold in every run
    cases = ((-RUNS_BIC_MARGIN - 1, True), (-RUNS_BIC_MARGIN + 1, False), (3.0, False))
    for delta, admitted in cases:
        row = weigh_candidate(fitter, val, err0, better, "x", delta, 0.01)
        assert row["admitted"] is admitted, row
        assert ("does not fall" in row["evidence"]) is not admitted


def test_runs_calibration_settles_inside_the_box_or_at_the_limit() -> None:
    """A calibration at the box's edge asks for another build, unless that edge is the
    calibration limit, where no build can move it (reported as at the limit)."""
    from hislo.sims.loop.runs import CALIBRATION_LIMIT, TRUST_RADIUS, Surface

    def surface(centre: list[float]) -> Surface:
        return Surface(np.array(centre), np.zeros((8, 0)), np.zeros(0), 0.0, 0.0, 0)

    box = surface([0.0, 0.0, 0.0])
    assert box.inside(np.array([0.1, -0.2, 0.0]))
    assert not box.inside(np.array([TRUST_RADIUS, 0.0, 0.0]))
    assert box.at_edge(np.array([0.0, -TRUST_RADIUS, 0.0])).tolist() == [False, True, False]
    top = CALIBRATION_LIMIT - 0.1
    near_limit = surface([top, 0.0, 0.0])
    pinned = np.array([CALIBRATION_LIMIT, 0.0, 0.0])  # the box is clipped at the limit
    assert near_limit.at_limit(pinned).tolist() == [True, False, False]
    assert near_limit.inside(pinned)
    assert not near_limit.inside(np.array([top - TRUST_RADIUS, 0.0, 0.0]))


def test_runs_bad_table_exits_2(tmp_path) -> None:
    path = tmp_path / "runs.csv"
    path.write_text("run_id,age_y\nr1,3\n")
    res = run("loop", str(path), "--kind", "runs", "--out", str(tmp_path / "o"), check=False)
    assert res.returncode == 2 and "missing column(s)" in res.stderr


def synthetic_log(
    beta: float, seed: int, hours: float = 20_000.0, n_shocks: int = 150, drift: float = 0.0
):
    """A strut log from the declared model's own replay, shocks a power-law NHPP of shape beta.

    SM every 40 h (the clock restarting at each CM), CM 12 h after each shock, PI measured at
    every SM with 2e-5 noise; ``drift``: the k-th SM gives back ``CSM (1 + drift k)``.
    """
    from hislo.sims.ageing.fit import deterministic_pi
    from hislo.sims.ageing.strut_log import StrutLog

    truth = {"a": 2.2e-7, "b": 2.4, "c": 5e-6, "d": 2.2, "csm": 0.0016, "ccm": 0.0002}
    rng = np.random.default_rng(seed)
    eta = hours / n_shocks ** (1 / beta)
    shocks = eta * np.cumsum(rng.exponential(size=4 * n_shocks)) ** (1 / beta)
    shocks = shocks[shocks < hours]
    t, ev, last = [], [], 0.0
    while True:
        future = shocks[shocks > last]
        cm_t = future[0] + 12.0 if len(future) else np.inf
        if min(last + 40.0, cm_t) > hours:
            break
        if cm_t < last + 40.0:
            t.append(cm_t), ev.append("cm")
            shocks = shocks[shocks > future[0]]
        else:
            t.append(last + 40.0), ev.append("sm")
        last = t[-1]
    t_arr, ev_arr = np.array(t), np.array(ev)
    log0 = StrutLog(t_arr, ev_arr, np.zeros(len(t)), {})
    pi = deterministic_pi(truth, log0, sm_quality_drift=drift)[0]
    pi = np.where(ev_arr == "sm", pi + 2e-5 * rng.standard_normal(len(t)), np.nan)
    return StrutLog(t_arr, ev_arr, pi, {}, "synthetic")


def test_log_with_an_age_dependent_shock_rate_is_found_at_its_rate() -> None:
    """beta = 2 logs, seeds 0 and 1 (both detected in the benchmark): the shock rate is the
    first effect added, with beta near 2, and the power benchmark's replay of the decision
    agrees with the loop's."""
    from benchmarks.bench_log_rate_power import decide
    from hislo.sims.loop.log import run_log_loop

    for seed in range(2):
        r = run_log_loop(synthetic_log(beta=2.0, seed=seed)).report
        added = [e["name"] for e in r["effects_added"]]
        assert added[:1] == ["age_dependent_shock_rate"], r["selection"]["candidates"]
        assert r["effects_added"][0]["params"]["beta"] == pytest.approx(2.0, abs=0.6)
        assert r["after"]["nrmse"] < r["before"]["nrmse"]
        assert decide(2.0, 150, seed)[0]


def test_log_shock_rate_decision_rates_over_200_seeds() -> None:
    """The loop's shock-rate decision (replayed without the PI fits) over seeds 0..199:
    detection on beta = 2 logs between 75 % and 93 % (84.6 % over 1000 seeds; 200 seeds fall
    outside this band with probability below 0.1 %), admitted only where the validation
    likelihood rises, and at most 2 % false on null logs."""
    from benchmarks.bench_log_rate_power import decide

    alt = np.array([decide(2.0, 150, s)[:2] for s in range(200)])
    null = np.array([decide(1.0, 150, s)[0] for s in range(200)])
    assert 0.75 <= alt[:, 0].mean() <= 0.93
    assert np.all(alt[:, 1] >= alt[:, 0])  # admitted only where the validation gain is positive
    assert null.mean() <= 0.02


def test_log_drifting_maintenance_quality_is_found_on_the_validation_part() -> None:
    from hislo.sims.loop.log import run_log_loop

    # 20 of 20 seeds in the benchmark; one here (the drift fits take about 10 s)
    report = run_log_loop(synthetic_log(beta=1.0, seed=0, drift=-1e-3)).report
    names = [e["name"] for e in report["effects_added"]]
    assert names == ["drifting_maintenance_quality"], report["selection"]["candidates"]
    assert report["before"]["convergence"]["starts"] == 2


def test_log_without_a_missing_effect_adds_nothing() -> None:
    """Null logs, seeds 0..1: nothing added (the benchmark measures 0 of 20)."""
    from hislo.sims.loop.log import run_log_loop

    for seed in range(2):
        report = run_log_loop(synthetic_log(beta=1.0, seed=seed)).report
        assert report["effects_added"] == [], (seed, report["selection"]["candidates"])


def test_table_5_1_log_is_too_short_to_conclude(tmp_path) -> None:
    out = tmp_path / "t51"
    report = json.loads(
        run("loop", str(TABLE_5_1), "--kind", "log", "--out", str(out), "--json").stdout
    )
    assert report["n_fit"] == 3 and report["n_test"] == 1
    assert report["effects_added"] == [] and report["after"]["nrmse"] is None
    assert any("underdetermined" in n for n in report["notes"])
    assert (out / "report.md").exists()
    # The fit as an env config, read back as the env reads it (tests/test_fitted_config.py
    # replays a richer log through one).
    import yaml

    from hislo.sims.ageing.config import AgeingConfig

    ageing = AgeingConfig.model_validate(yaml.safe_load((out / "env.yaml").read_text())["ageing"])
    assert ageing.fitted_from is not None and ageing.fitted_from.by == "hislo loop --kind log"
    assert ageing.a.value == report["after"]["params"]["a"] and ageing.effects == {}


def test_log_covariate_without_a_name_is_found_by_the_generic_search() -> None:
    from hislo.sims.ageing.strut_log import StrutLog
    from hislo.sims.loop.log import run_log_loop

    log = synthetic_log(beta=1.0, seed=0)
    dust = np.random.default_rng(9).uniform(0, 1, len(log.t_h))
    shifted = StrutLog(log.t_h, log.event, log.pi - 0.004 * dust, {"dust": dust}, "synthetic")
    report = run_log_loop(shifted).report
    assert [e["name"] for e in report["effects_added"]] == ["generic: dust"]


def test_test_data_file_is_the_test_part(tmp_path) -> None:
    """--test-data: a separately recorded file is the test part (here one with a planted cubic
    spring in both records), and a column only one record has is left out with a note."""
    rng = np.random.default_rng(11)
    fit_u, fit_y = oscillator(rng, k3=2.0)
    test_u, test_y = oscillator(rng, k3=2.0)
    fit_path = tmp_path / "fit.csv"
    test_path = tmp_path / "test.csv"
    pd.DataFrame({"u": fit_u, "y": fit_y}).to_csv(fit_path, index=False)
    pd.DataFrame({"u": test_u, "y": test_y, "pulse_n": 0.0}).to_csv(test_path, index=False)
    res = run(
        "loop",
        str(fit_path),
        "--test-data",
        str(test_path),
        "--kind",
        "series",
        "--input",
        "u",
        "--output",
        "y",
        "--fs",
        "100",
        "--out",
        str(tmp_path / "o"),
        "--json",
    )
    report = json.loads(res.stdout)
    assert report["n_fit"] == N and report["n_test"] == N
    assert report["effects_added"][0]["name"] == "cubic_stiffness"
    assert any("pulse_n" in n for n in report["notes"])


def _axis(rng: np.random.Generator, n: int = 12_000, fs: float = 1000.0) -> tuple:
    """A positioning axis under a smooth back-and-forth motion: the force of a mass with
    viscous and dry friction and an offset, plus measurement noise."""
    t = np.arange(n) / fs
    q = 0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.03 * np.sin(2 * np.pi * 1.7 * t + 1.0)
    v = np.gradient(q, 1 / fs)
    a = np.gradient(v, 1 / fs)
    force = 95.0 * a + 200.0 * v + 20.0 * np.sign(v) - 3.0
    return q + 2e-6 * rng.standard_normal(n), force + 2.0 * rng.standard_normal(n)


def test_inverse_model_names_dry_friction_and_keeps_out_the_edges() -> None:
    """--model inverse on a simulated axis: Coulomb friction first, its force near the truth,
    and the parts shrink by the border the filters need."""
    from hislo.sims.loop.series import INVERSE_BORDER

    rng = np.random.default_rng(3)
    q, force = _axis(rng)
    series = Series(q, force, {}, 1000.0, "q", "F")
    n = len(q)
    result = run_series_loop(series, slice(0, 9_000), slice(9_000, n), model="inverse")
    report = result.report
    assert report["effects_added"][0]["name"] == "coulomb_friction"
    assert report["after"]["params"]["Fc"] == pytest.approx(20.0, rel=0.05)
    assert report["after"]["relative_error"] < 0.5 * report["before"]["relative_error"]
    assert report["n_fit"] == 9_000 - 2 * INVERSE_BORDER


EMPS = SHARED / "measured" / "emps"


@pytest.mark.skipif(
    not (EMPS / "DATA_EMPS.csv").exists(), reason="EMPS data not in ../shared/measured/emps"
)
def test_emps_coulomb_friction_within_six_percent_on_the_test_record(tmp_path) -> None:
    report = json.loads(
        run(
            "loop",
            str(EMPS / "DATA_EMPS.csv"),
            "--test-data",
            str(EMPS / "DATA_EMPS_PULSES.csv"),
            "--kind",
            "series",
            "--model",
            "inverse",
            "--input",
            "qm",
            "--output",
            "vir",
            "--fs",
            "1000",
            "--covariates",
            "",
            "--out",
            str(tmp_path / "emps"),
            "--json",
        ).stdout
    )
    assert report["effects_added"][0]["name"] == "coulomb_friction"
    assert report["after"]["relative_error"] <= 0.06
    assert report["after"]["params"]["M"] * 35.15 == pytest.approx(95.11, rel=0.02)


def test_runs_inadequacy_is_stated_when_a_plain_line_predicts_better() -> None:
    """The runs kind's model-inadequacy finding: a declared truck whose validation RMSE is not
    below both plain baselines (the estimation rows' mean, a line in the input columns) is said
    to be inadequate; one that beats them is not."""
    from hislo.sims.loop.runs import inadequacy
    from hislo.sims.truck.hislo_runs import REQUIRED, HisloRuns

    rng = np.random.default_rng(0)
    n = 40
    table = pd.DataFrame({c: rng.uniform(1, 2, n) for c in REQUIRED if c != "run_id"})
    table.insert(0, "run_id", [f"r{i}" for i in range(n)])
    y = 3.0 + 0.5 * table["k_fl"].to_numpy() + 0.01 * rng.standard_normal(n)
    est, val = np.arange(30), np.arange(30, n)
    lines = inadequacy(HisloRuns(table), y, est, val, declared_rmse=0.2)
    assert len(lines) == 1 and lines[0].startswith("model inadequacy")
    assert inadequacy(HisloRuns(table), y, est, val, declared_rmse=0.001) == []
