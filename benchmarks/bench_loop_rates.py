"""Detection and false-discovery rates of ``hislo loop`` over many seeds per synthetic case.

Each case generates its data from a seed (the generators of ``tests/test_loop.py``: the loop is
not told what was put in) and runs the loop. Per case it prints the detection rate (the planted
effect is the first one added), the false-discovery rate (runs that add an effect that was not
planted: any effect for a null case), both with Wilson 95 % intervals, and the median relative
cut of the test error. ``--json FILE`` writes the table for ``docs/gen_closed_loop.py``, with
each seed's added effects and weighed candidates (``per_seed``: name, BIC change, admitted,
evidence) for checking a threshold.

    python benchmarks/bench_loop_rates.py [--seeds 20] [--cases cubic,null] [--json FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests import test_loop as cases


@dataclass(frozen=True)
class Case:
    """A synthetic case: how its report is made from a seed, and what it should find.

    :param name: the case's name in the table.
    :param run: seed -> the loop's report.
    :param planted: the expected first effect's name prefix, or None for a null case.
    """

    name: str
    run: Callable[[int], dict[str, Any]]
    planted: str | None
    min_seeds: int = 0
    """At least this many seeds, whatever ``--seeds`` says (a rate that needs them)."""


def _series(make: Callable[[np.random.Generator], tuple[Any, ...]]) -> Callable[[int], dict]:
    return lambda seed: cases.loop(*make(np.random.default_rng(seed)))


def _log(beta: float, drift: float = 0.0) -> Callable[[int], dict[str, Any]]:
    def run(seed: int) -> dict[str, Any]:
        from hislo.sims.loop.log import run_log_loop

        return run_log_loop(cases.synthetic_log(beta=beta, seed=seed, drift=drift)).report

    return run


def _independent_log(**planted: float) -> Callable[[int], dict[str, Any]]:
    """A log from the generator written apart from the project (``tests/independent_strut_log``),
    read back from its CSV as a user's file would be."""

    def run(seed: int) -> dict[str, Any]:
        import tempfile
        from dataclasses import replace

        from hislo.sims.ageing.strut_log import read_strut_log
        from hislo.sims.loop.log import run_log_loop
        from tests.independent_strut_log import Truth, simulate, write_csv

        truth = replace(Truth(), **planted)
        with tempfile.TemporaryDirectory() as tmp:
            log = read_strut_log(write_csv(simulate(truth, seed), Path(tmp) / "log.csv"))
        return run_log_loop(log).report

    return run


def _runs(effect: str | None) -> Callable[[int], dict[str, Any]]:
    return lambda seed: cases.runs_loop(cases.other_truck_runs(seed, effect=effect))


CASES = [
    Case("cubic spring (series)", _series(cases.cubic_case), "cubic_stiffness"),
    Case("temperature stiffness (series)", _series(cases.temperature_case), "temperature"),
    Case("unnamed covariate (series)", _series(cases.unnamed_case), "generic"),
    Case("null series", _series(cases.null_case), None),
    Case("pure noise", _series(cases.noise_case), None),
    Case("NHPP shocks, beta = 2 (log)", _log(2.0), "age_dependent_shock_rate"),
    Case("drifting SM quality, drift -1e-3 per SM (log)", _log(1.0, -1e-3), "drifting"),
    Case("null log, beta = 1", _log(1.0), None),
    Case(
        "temperature stiffness, another truck (runs)", _runs("temperature"), "temperature_stiffness"
    ),
    Case("null runs, another truck", _runs(None), None),
    Case("independent null log, 15,000 h", _independent_log(), None, min_seeds=80),
    Case(
        "independent log, 15,000 h, ageing rate x exp(0.03 per C of ambient_temp_c)",
        _independent_log(temperature_ageing_per_c=0.03),
        "covariate_ageing_rate: ambient_temp_c",
        min_seeds=20,
    ),
    Case(
        "independent log, 15,000 h, SM gives back x exp(0.02 per C of ambient_temp_c)",
        _independent_log(temperature_sm_quality_per_c=0.02),
        "covariate_sm_quality: ambient_temp_c",
        min_seeds=20,
    ),
    Case(
        "independent log, 15,000 h, shock rate x exp(0.05 per C of ambient_temp_c)",
        _independent_log(temperature_shock_rate_per_c=0.05),
        "covariate_shock_rate: ambient_temp_c",
        min_seeds=20,
    ),
]


def wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson 95 % interval of a proportion k / n."""
    from statsmodels.stats.proportion import proportion_confint

    lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
    return float(lo), float(hi)


def measure(case: Case, seeds: range) -> dict[str, Any]:
    """Rates of one case over the seeds."""
    detected = false = 0
    cuts = []
    per_seed = []
    start = time.perf_counter()
    for seed in seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            report = case.run(seed)
        names = [e["name"] for e in report["effects_added"]]
        per_seed.append(
            {
                "seed": seed,
                "added": names,
                "candidates": [
                    {k: c.get(k) for k in ("name", "delta_bic", "admitted", "evidence")}
                    for c in report.get("selection", {}).get("candidates", [])
                ],
            }
        )
        if case.planted is None:
            false += bool(names)
        else:
            detected += bool(names) and names[0].startswith(case.planted)
            false += any(not n.startswith(case.planted) for n in names)
        b, a = report["before"]["nrmse"], report["after"]["nrmse"]
        if b and a is not None:
            cuts.append((b - a) / b)
    n = len(seeds)
    return {
        "case": case.name,
        "seeds": f"{seeds.start}..{seeds.stop - 1}",
        "n": n,
        "detection": None if case.planted is None else detected / n,
        "detection_ci95": None if case.planted is None else wilson(detected, n),
        "false_discovery": false / n,
        "false_discovery_ci95": wilson(false, n),
        "median_error_cut": float(np.median(cuts)) if cuts else None,
        "seconds_per_run": (time.perf_counter() - start) / n,
        "per_seed": per_seed,
    }


def _pct(x: float | None) -> str:
    return "" if x is None else f"{100 * x:.0f} %"


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rates as a markdown table."""
    lines = [
        "| case | seeds | detection (95 % CI) | false discoveries (95 % CI) | median error cut |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        det = (
            "n/a (null)"
            if r["detection"] is None
            else f"{_pct(r['detection'])} ({_pct(r['detection_ci95'][0])}-"
            f"{_pct(r['detection_ci95'][1])})"
        )
        fd = r["false_discovery_ci95"]
        lines.append(
            f"| {r['case']} | {r['seeds']} | {det} | {_pct(r['false_discovery'])} "
            f"({_pct(fd[0])}-{_pct(fd[1])}) | {_pct(r['median_error_cut'])} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per case")
    parser.add_argument("--cases", help="comma-separated substrings of case names (default all)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args()
    chosen = [c for c in CASES if not args.cases or any(k in c.name for k in args.cases.split(","))]
    rows = []
    for case in chosen:
        rows.append(measure(case, range(max(args.seeds, case.min_seeds))))
        print(f"{case.name}: {rows[-1]['seconds_per_run']:.1f} s per run", file=sys.stderr)
    print(markdown(rows))
    if args.json:
        from hislo.sims.io import write_json

        write_json(args.json, {"rows": rows})


if __name__ == "__main__":
    main()
