"""Regenerate the measured tables of ``docs/closed-loop.md`` from the code.

Each table sits between ``<!-- gen:NAME -->`` and ``<!-- /gen:NAME -->`` in the markdown and is
rewritten whole, so the document cannot drift from what the code does:

- ``silverbox``: ``hislo loop`` on Silverbox (both test windows), when the file is present;
- ``emps``: ``hislo loop --model inverse --test-data`` on EMPS, when the files are present;
- ``runs_source``: ``hislo loop --kind runs`` on ``data/source/hislo-runs.csv`` (calibration,
  grouped and random-row splits, the response surface, the candidates);
- ``runs_synthetic``: the same on the 48 runs of ``tests/test_loop.py``'s ``other_truck_runs``
  (seed 7: another truck, strut rates scaled by T_ref/T);
- ``rates``: ``benchmarks/bench_loop_rates.py`` over ``--seeds`` seeds per series case (slow:
  about 7 s per run on one core), or the rows of a JSON file it wrote (``--rates-json``);
- ``rates_log``: the same for the strut-log cases (``--log-rates-json``; 5-15 s per run);
- ``rates_runs``: the same for the runs cases (``--runs-rates-json``; 10-30 s per run);
- ``rates_log_power``: ``benchmarks/bench_log_rate_power.py``, the shock-rate decision against
  the log's length over ``--power-seeds`` seeds (about 70 s for 1000);
- ``rates_independent``: the rates on logs from the generator written apart from the project,
  read from the committed report :data:`INDEPENDENT_RATES` only (a missing one is an error);
- ``verdict_independent``: the verdict lines of ``hislo loop`` on two of those logs, from the
  committed reports :data:`INDEPENDENT_VERDICTS` only.

    python docs/gen_closed_loop.py [--seeds 20] [--rates-json FILE] [--log-rates-json FILE]
        [--runs-rates-json FILE] [--power-seeds 1000]
        [--only silverbox,emps,runs_source,runs_synthetic,rates,rates_log,rates_runs,
                rates_log_power,rates_independent,verdict_independent]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # tests/ and benchmarks/ hold the synthetic cases
DOC = REPO / "docs" / "closed-loop.md"
MEASURED = REPO.parent / "shared" / "measured"
SILVERBOX = MEASURED / "silverbox" / "SNLS80mV.csv"
EMPS_FIT = MEASURED / "emps" / "DATA_EMPS.csv"
EMPS_TEST = MEASURED / "emps" / "DATA_EMPS_PULSES.csv"
SOURCE_RUNS = REPO / "data" / "source" / "hislo-runs.csv"
SYNTHETIC_RUNS_SEED = 7
INDEPENDENT_RATES = REPO / "docs" / "reports" / "loop" / "independent-log-rates.json"
INDEPENDENT_VERDICTS = {
    "a log whose ageing rate rises 0.03 per C (seed 0)": REPO
    / "docs/reports/loop/independent-temperature-s0.json",
    "a null log (seed 0)": REPO / "docs/reports/loop/independent-null-s0.json",
}
BLOCKS = (
    "silverbox",
    "emps",
    "runs_source",
    "runs_synthetic",
    "rates",
    "rates_log",
    "rates_runs",
    "rates_log_power",
    "rates_independent",
    "verdict_independent",
)


def _loop(*args: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "hislo.agents.cli",
                "loop",
                *args,
                "--out",
                f"{tmp}/o",
                "--json",
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    return json.loads(out)


def _pct(x: float | None) -> str:
    return "unstable" if x is None else f"{100 * x:.2f} %"


def _timed_loop(*args: str) -> tuple[dict[str, Any], float]:
    start = time.perf_counter()
    report = _loop(*args)
    return report, time.perf_counter() - start


def _runs_tables(r: dict[str, Any], seconds: float) -> list[str]:
    """Calibration, splits, surface and candidates of one runs report."""
    cal = r["calibration"]
    lines = [
        f"Split: {r['split']}, {r['n_fit']} fit rows, {r['n_test']} test rows. Wall time "
        f"{seconds:.0f} s (`nice -n 10` on the shared 2-core machine, beside PPO training).",
        "",
        "Calibration on the fit rows (factors on this truck's values):",
        "",
        "| parameter | fitted |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.3f} |" for k, v in cal["params"].items()]
    lines += [
        f"| fit error (declared, calibrated) | RMSE {cal['fit_rmse']:.3g} m/s², "
        f"NRMSE {_pct(cal['fit_nrmse'])} |",
        "",
        "Test error before and after (exact runs; the splits below are read from the surface):",
        "",
        "| split | test rows | effects added | test NRMSE before | after |",
        "|---|---|---|---|---|",
        f"| {r['split']} (reported) | {r['n_test']} | "
        f"{', '.join(e['name'] for e in r['effects_added']) or 'none'} | "
        f"{_pct(r['before']['nrmse'])} (RMSE {r['before']['rmse']:.3g}) | "
        f"{_pct(r['after']['nrmse'])} (RMSE {r['after']['rmse']:.3g}) |",
    ]
    lines += [
        f"| {s['split']} (surface) | {s['n_test']} | {', '.join(s['effects_added']) or 'none'} "
        f"| {_pct(s['before_nrmse'])} | {_pct(s['after_nrmse'])} |"
        for s in r["splits"].values()
    ]
    surf = r["surface"]
    n_rebuilds = len(surf["rebuilds"]) - 1
    lines += [
        "",
        f"The surface was rebuilt {n_rebuilds} time(s); the walk ended ({surf['stopped']}), "
        f"and build {surf['kept_build']} (the lowest fit RSS) is used.",
    ]
    if surf["at_box_edge"]:
        lines += [
            "",
            f"**Not converged:** the calibration ({', '.join(surf['at_box_edge'])}) lies at the "
            "edge of that surface's box.",
        ]
    if surf["at_limit"]:
        lines += [
            "",
            "**At the calibration limit** (1/4..4 of this truck's values): "
            f"{', '.join(surf['at_limit'])}. The data ask this truck for more than "
            "the limit allows: a structural mismatch, not an unconverged fit.",
        ]
    lines += [
        "",
        "Response surface (each built around the centre, one batch of exact runs):",
        "",
        "| build | centre: tyre, cab mount, seat | exact runs | held-out error rms / max | "
        "fit RSS |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {i} | {', '.join(f'{v:.3f}' for v in b['centre'].values())} | {b['exact_runs']} | "
        f"{_pct(b['held_out_rms_rel_error'])} / {_pct(b['held_out_max_rel_error'])} | "
        f"{b['fit_rss']:.4g} |"
        for i, b in enumerate(surf["rebuilds"])
    ]
    lines += [
        "",
        f"Exact runs in all: {surf['exact_runs']}; the surface's largest error against the exact "
        f"runs of the reported models: {_pct(surf['max_rel_error_vs_exact'])}.",
        "",
        "| candidate | ΔBIC (estimation rows) | admitted | evidence |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {c['name']} | {c['delta_bic']:+.1f} | {'yes' if c['admitted'] else 'no'} | "
        f"{c['evidence']} |"
        for c in r["selection"]["candidates"]
    ]
    added = r["effects_added"]
    if added:
        e = added[0]
        ci = e["ci95"].get("exponent_or_rate")
        lines += [
            "",
            f"Added: {e['name']}, g = {e['params']['exponent_or_rate']:.3f}"
            + (f" (95 % {ci[0]:.3f}-{ci[1]:.3f})" if ci else "")
            + ".",
        ]
    lines += ["", f"Rule: {r['selection']['rule']}."]
    return lines


def runs_source() -> str:
    """The source's HISLO runs through the runs kind."""
    r, seconds = _timed_loop(str(SOURCE_RUNS), "--kind", "runs")
    return "\n".join(_runs_tables(r, seconds))


def runs_synthetic() -> str:
    """The 48 synthetic runs of the tests (another truck, temperature stiffness)."""
    from tests.test_loop import other_truck_runs

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "runs.csv"
        other_truck_runs(seed=SYNTHETIC_RUNS_SEED).to_csv(path, index=False)
        r, seconds = _timed_loop(str(path), "--kind", "runs")
    return "\n".join(_runs_tables(r, seconds))


def silverbox() -> str:
    """The Silverbox table: whole arrow and the window without extrapolation."""
    r = _loop(
        str(SILVERBOX), "--kind", "series", "--input", "V1", "--output", "V2", "--fs", "610.35",
        "--fit-slice", "40650:105712", "--test-slice", "0:40575", "--remove-mean",
        "--window", "100:32100",
    )  # fmt: skip
    b, a = r["before"], r["after"]
    names = " + ".join(e["name"] for e in r["effects_added"]) or "none"
    lines = [
        "| model | test NRMSE (whole arrow) | no-extrapolation window [100, 32100) |",
        "|---|---|---|",
        f"| declared: linear, order {r['linear_order']} (chosen on validation) | "
        f"{_pct(b['nrmse'])} | {_pct(b['windows'][0]['nrmse'])} |",
        f"| + {names} | **{_pct(a['nrmse'])}** | **{_pct(a['windows'][0]['nrmse'])}** |",
        "| published: best linear approximation | | about 18 % (13 % optimised) |",
        "| published: linear dynamics + cubic static nonlinearity | | about 1.1 % "
        "(0.44 % optimised) |",
        "",
        "Candidates in the order they were weighed:",
        "",
        "| candidate | admitted | evidence |",
        "|---|---|---|",
    ]
    lines += [
        f"| {c['name']} | {'yes' if c['admitted'] else 'no'} | {c['evidence']} |"
        for c in r["selection"]["candidates"]
    ]
    conv = a["convergence"]
    lines += [
        "",
        f"Final fit: {conv['starts']} starts, {conv['starts_agreeing']} agreeing, converged: "
        f"{conv['converged']}. Rule: {r['selection']['rule']}.",
    ]
    return "\n".join(lines)


def emps() -> str:
    """The EMPS table: relative force error on the estimation and the test record."""
    r = _loop(
        str(EMPS_FIT), "--test-data", str(EMPS_TEST), "--kind", "series", "--model", "inverse",
        "--input", "qm", "--output", "vir", "--fs", "1000", "--covariates", "",
    )  # fmt: skip
    b, a = r["before"], r["after"]
    gtau = 35.15  # N/V: the publishers' force per volt of vir
    p = a["params"]
    names = " + ".join(e["name"] for e in r["effects_added"]) or "none"
    return "\n".join(
        [
            "| model | test record: relative force error | NRMSE |",
            "|---|---|---|",
            f"| declared: M q'' + Fv q' + off | {_pct(b['relative_error'])} | {_pct(b['nrmse'])} |",
            f"| + {names} | **{_pct(a['relative_error'])}** | {_pct(a['nrmse'])} |",
            "| published IDIM-LS with Coulomb (test record) | 5.98 % | |",
            "",
            f"Fitted (vir scaled by gtau = {gtau} N/V): M = {gtau * p['M']:.2f} kg, "
            f"Fv = {gtau * p['Fv']:.1f} N s/m, Fc = {gtau * p.get('Fc', 0.0):.2f} N, "
            f"off = {gtau * p['off']:.2f} N (published 95.11, 203.5, 20.39, -3.16).",
        ]
    )


def _group(name: str) -> str:
    """A benchmark case's kind, from its name: ``independent`` (data from generators written
    apart from the project), ``series``, ``log`` or ``runs``."""
    if name.startswith("independent"):
        return "independent"
    return "runs" if "runs" in name else "log" if "log" in name else "series"


def rates(seeds: int, rates_json: Path | None, group: str) -> str:
    """The rates table of the benchmark's cases of one ``group`` (:func:`_group`)."""
    from benchmarks import bench_loop_rates as bench

    if rates_json is not None:
        rows = [r for r in json.loads(rates_json.read_text())["rows"] if _group(r["case"]) == group]
    else:
        rows = [
            bench.measure(c, range(max(seeds, c.min_seeds)))
            for c in bench.CASES
            if _group(c.name) == group
        ]
    return bench.markdown(rows)


def _committed(path: Path, how: str) -> Any:
    """A committed report, or exit 2 naming it and how it is written."""
    if not path.is_file():
        print(f"gen_closed_loop: {path} is missing ({how} writes it)", file=sys.stderr)
        raise SystemExit(2)
    return json.loads(path.read_text(encoding="utf-8"))


def independent_rates() -> str:
    """The independent-generator rows, from the committed report only."""
    from benchmarks import bench_loop_rates as bench

    how = "python benchmarks/bench_loop_rates.py --cases independent --seeds 0 --json FILE"
    return bench.markdown(_committed(INDEPENDENT_RATES, how)["rows"])


def independent_verdicts() -> str:
    """The verdict lines ``hislo loop`` printed on the committed independent logs."""
    how = "hislo loop independent-*-s0.csv --kind log --out DIR, its report.json"
    out = []
    for what, path in INDEPENDENT_VERDICTS.items():
        report = _committed(path, how)
        out += [f"On {what} (`{report['data']}`):", ""]
        out += [f"- **{line}**" for line in report["verdict"]]
        out.append("")
    return "\n".join(out).rstrip()


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the block ``name`` rewritten."""
    pattern = re.compile(rf"(<!-- gen:{name} -->).*?(<!-- /gen:{name} -->)", re.DOTALL)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no <!-- gen:{name} --> block")
    return pattern.sub(lambda m: f"{m.group(1)}\n{body}\n{m.group(2)}", text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--rates-json", type=Path, help="rows written by bench_loop_rates --json")
    parser.add_argument(
        "--log-rates-json", type=Path, help="log-case rows written by bench_loop_rates --json"
    )
    parser.add_argument(
        "--runs-rates-json", type=Path, help="runs-case rows written by bench_loop_rates --json"
    )
    parser.add_argument("--power-seeds", type=int, default=1000, help="seeds per power row")
    parser.add_argument("--only", help="comma-separated blocks: " + ", ".join(BLOCKS))
    args = parser.parse_args()
    only = set(args.only.split(",")) if args.only else set(BLOCKS)
    if unknown := only - set(BLOCKS):
        raise SystemExit(f"--only: unknown block(s) {sorted(unknown)}; expected {BLOCKS}")
    text = DOC.read_text()
    if "silverbox" in only and SILVERBOX.exists():
        text = replace_block(text, "silverbox", silverbox())
    if "emps" in only and EMPS_FIT.exists() and EMPS_TEST.exists():
        text = replace_block(text, "emps", emps())
    if "runs_source" in only:
        text = replace_block(text, "runs_source", runs_source())
    if "runs_synthetic" in only:
        text = replace_block(text, "runs_synthetic", runs_synthetic())
    if "rates" in only:
        text = replace_block(text, "rates", rates(args.seeds, args.rates_json, "series"))
    if "rates_log" in only:
        text = replace_block(text, "rates_log", rates(args.seeds, args.log_rates_json, "log"))
    if "rates_runs" in only:
        text = replace_block(text, "rates_runs", rates(args.seeds, args.runs_rates_json, "runs"))
    if "rates_log_power" in only:
        from benchmarks.bench_log_rate_power import POWER_SHOCKS, power_table

        text = replace_block(text, "rates_log_power", power_table(args.power_seeds, POWER_SHOCKS))
    if "rates_independent" in only:
        text = replace_block(text, "rates_independent", independent_rates())
    if "verdict_independent" in only:
        text = replace_block(text, "verdict_independent", independent_verdicts())
    from hislo.sims.io import write_text

    write_text(DOC, text)


if __name__ == "__main__":
    main()
