"""The log loop on strut logs from a generator written apart from ``hislo.sims``
(:mod:`tests.independent_strut_log`), and what its report says of a fit the log cannot pin.

Rates over many seeds are measured by ``benchmarks/bench_loop_rates.py`` (the independent
cases) and reported in ``docs/closed-loop.md``; here one seed of each case, and the parts
that need no loop run at all."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hislo.sims.ageing.fit import deterministic_pi
from hislo.sims.ageing.strut_log import StrutLog, read_strut_log
from hislo.sims.loop.log import candidate_effects, identifiability, run_log_loop
from hislo.sims.loop.report import loop_markdown, verdict
from tests.independent_strut_log import Truth, simulate, write_csv

TRUTH = Truth()
PARAMS = {n: getattr(TRUTH, n) for n in ("a", "b", "c", "d", "csm", "ccm")}


def _log(tmp_path: Path, truth: Truth, seed: int) -> StrutLog:
    return read_strut_log(write_csv(simulate(truth, seed), tmp_path / f"log-{seed}.csv"))


def test_the_independent_generator_and_the_declared_replay_agree(tmp_path) -> None:
    """Noise-free logs stepped hour by hour match the closed-form replay to the CSV's 1e-8
    rounding (the first version did not: its CM gave back only its own cycle's shock loss,
    where the project's gives back unrepaired shock damage of earlier cycles first)."""
    for seed in range(3):
        log = _log(tmp_path, replace(TRUTH, noise=0.0), seed)
        assert {"sm", "cm", "inspect"} <= set(log.event.tolist())
        gap = np.abs(deterministic_pi(PARAMS, log)[0] - log.pi)
        assert gap.max() < 1e-8, (seed, gap.max())


def test_a_zero_covariate_rate_is_the_closed_form_and_a_constant_one_scales_a(tmp_path) -> None:
    log = _log(tmp_path, TRUTH, 0)
    closed = deterministic_pi(PARAMS, log)[0]
    zero = deterministic_pi(PARAMS, log, ageing_log_rate=np.zeros(len(log.t_h)))[0]
    np.testing.assert_allclose(zero, closed, rtol=0, atol=1e-12)
    doubled = deterministic_pi(PARAMS, log, ageing_log_rate=np.full(len(log.t_h), np.log(2)))
    np.testing.assert_allclose(
        doubled[0], deterministic_pi({**PARAMS, "a": 2 * PARAMS["a"]}, log)[0], atol=1e-12
    )


def test_covariates_are_tried_before_the_drift_they_could_explain(tmp_path) -> None:
    names = [e.name for e in candidate_effects(_log(tmp_path, TRUTH, 0))]
    assert names == [
        "age_dependent_shock_rate",
        "covariate_ageing_rate: ambient_temp_c",
        "covariate_sm_quality: ambient_temp_c",
        "covariate_shock_rate: ambient_temp_c",
        "drifting_maintenance_quality",
    ]


@pytest.mark.parametrize(
    ("planted", "per_c", "name"),
    [
        ("temperature_ageing_per_c", 0.03, "ageing_rate"),
        ("temperature_sm_quality_per_c", 0.02, "sm_quality"),
        ("temperature_shock_rate_per_c", 0.08, "shock_rate"),
    ],
)
def test_a_temperature_effect_is_named_with_its_rate(tmp_path, planted, per_c, name) -> None:
    """Temperature planted on the ageing rate, on what an SM gives back or on the shock rate:
    that one is named first (not another, which can mimic it), its per-degree rate within a
    quarter of the truth, inside its own interval, and the test error does not rise (seed 0;
    the benchmark gives the rates over seeds)."""
    report = run_log_loop(_log(tmp_path, replace(TRUTH, **{planted: per_c}), 0)).report
    added = report["effects_added"]
    assert [e["name"] for e in added][:1] == [f"covariate_{name}: ambient_temp_c"], added
    assert added[0]["params"][f"{name}_per_unit_of_ambient_temp_c"] == pytest.approx(
        per_c, rel=0.25
    )
    lo, hi = added[0]["ci95"][f"{name}_per_sd"]
    assert lo < added[0]["params"][f"{name}_per_sd"] < hi
    assert report["after"]["rmse"] <= report["before"]["rmse"]
    assert verdict(report)[0].startswith(f"added covariate_{name}")


def test_a_null_independent_log_adds_nothing_and_says_so_plainly(tmp_path) -> None:
    report = run_log_loop(_log(tmp_path, TRUTH, 0)).report
    assert report["effects_added"] == [], report["selection"]["candidates"]
    text = loop_markdown({**report, "kind": "log", "data": "null.csv"})
    assert "no false discovery" not in text
    assert any(line.startswith("nothing was added") for line in verdict(report))


def test_a_log_whose_repairs_all_take_the_same_hours_cannot_separate_c_from_d() -> None:
    """Every CM 12 h after an SM: the shock loss c TC^d is seen at one TC only, so the
    report names the c-d combination as not determined (and the fit does not claim it)."""
    rng = np.random.default_rng(0)
    t, ev, now = [], [], 0.0
    for k in range(300):
        if k % 6 == 5:
            now += 12.0
            t.append(now), ev.append("cm")
        else:
            now += 40.0
            t.append(now), ev.append("sm")
    log0 = StrutLog(np.array(t), np.array(ev), np.zeros(len(t)), {})
    pi = deterministic_pi(PARAMS, log0)[0] + 1e-4 * rng.standard_normal(len(t))
    report = run_log_loop(StrutLog(log0.t_h, log0.event, pi, {}, "same-tc")).report
    weak = report["before"]["identifiability"]["not_determined"]
    assert any({"c", "d"} <= set(w["loadings"]) for w in weak), weak
    assert any("does not determine" in line and " c " in line for line in verdict(report))


def test_identifiability_names_bounds_and_collinear_columns() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_normal((50, 1))
    jac = np.hstack([x, 2 * x, rng.standard_normal((50, 1))])  # columns 0 and 1 collinear
    out = identifiability(["p", "q", "r"], np.zeros(3), jac, 50.0, 50, np.array([0, 1, 0]))
    assert out["on_bound"] == {"q": "upper"}
    assert {"p", "q"} == set(out["not_determined"][0]["loadings"])
    assert out["se"]["r"] < 1  # the determined column keeps its interval
    assert out["se"]["p"] is None or out["se"]["p"] > 1e6


def test_a_test_error_that_rises_after_an_effect_leads_the_verdict() -> None:
    report = {
        "before": {"rmse": 1.0, "nrmse": 0.5},
        "after": {"rmse": 2.0, "nrmse": 1.0},
        "effects_added": [{"name": "drifting_maintenance_quality"}],
        "diagnostics_after": [],
    }
    lines = verdict(report)
    assert lines[0].startswith("added drifting_maintenance_quality")
    assert "ROSE" in lines[1]


def test_the_independent_rates_table_is_generated_from_its_committed_report(
    monkeypatch, tmp_path
) -> None:
    """docs/closed-loop.md's block is the committed report's table, byte for byte; without
    the report the generator exits 2 naming it (never a dropped row)."""
    import importlib.util
    import json
    import re

    from tests.conftest import REPO

    spec = importlib.util.spec_from_file_location("gen", REPO / "docs" / "gen_closed_loop.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)

    doc = gen.DOC.read_text(encoding="utf-8")
    block = re.search(
        r"<!-- gen:rates_independent -->\n(.*?)\n<!-- /gen:rates_independent -->", doc, re.DOTALL
    )
    assert block is not None
    assert block.group(1) == gen.independent_rates()
    rows = json.loads(gen.INDEPENDENT_RATES.read_text(encoding="utf-8"))["rows"]
    assert sorted(r["n"] for r in rows) == [20, 20, 20, 80]
    verdicts = re.search(
        r"<!-- gen:verdict_independent -->\n(.*?)\n<!-- /gen:verdict_independent -->",
        doc,
        re.DOTALL,
    )
    assert verdicts is not None and verdicts.group(1) == gen.independent_verdicts()
    monkeypatch.setattr(gen, "INDEPENDENT_RATES", tmp_path / "missing.json")
    with pytest.raises(SystemExit) as exit_:
        gen.independent_rates()
    assert exit_.value.code == 2
    monkeypatch.setitem(gen.INDEPENDENT_VERDICTS, "a null log (seed 0)", tmp_path / "gone.json")
    with pytest.raises(SystemExit) as exit_:
        gen.independent_verdicts()
    assert exit_.value.code == 2


def test_no_admitted_effect_raised_its_validation_error_in_the_committed_rates() -> None:
    """Chosen on validation: in every seed of the committed independent-log rates, each
    admitted candidate lowered the validation part's PI error (or, for a shock rate, raised
    the likelihood of its CM times), as its evidence states it."""
    import json
    import re

    from tests.conftest import REPO

    report = REPO / "docs" / "reports" / "loop" / "independent-log-rates.json"
    admitted = 0
    for row in json.loads(report.read_text(encoding="utf-8"))["rows"]:
        for seed in row["per_seed"]:
            for c in (c for c in seed["candidates"] if c["admitted"]):
                admitted += 1
                rmse = re.search(r"PI RMSE ([0-9.e-]+) -> ([0-9.e-]+)", c["evidence"])
                gain = re.search(r"log-likelihood gain ([+-][0-9.]+)", c["evidence"])
                assert rmse or gain, c["evidence"]
                if rmse:
                    assert float(rmse.group(2)) < float(rmse.group(1)), c["evidence"]
                else:
                    assert gain is not None and float(gain.group(1)) > 0, c["evidence"]
    assert admitted >= 46  # 20 + 20 + 6 planted effects found, and the extras
