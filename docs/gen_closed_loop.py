"""Regenerate the measured tables of ``docs/closed-loop.md`` from the code.

Each table sits between ``<!-- gen:NAME -->`` and ``<!-- /gen:NAME -->`` in the markdown and is
rewritten whole, so the document cannot drift from what the code does:

- ``silverbox``: ``hislo loop`` on Silverbox (both test windows), when the file is present;
- ``emps``: ``hislo loop --model inverse --test-data`` on EMPS, when the files are present;
- ``rates``: ``benchmarks/bench_loop_rates.py`` over ``--seeds`` seeds per case (slow: about
  7 s per run on one core), or the rows of a JSON file it wrote (``--rates-json``).

    python docs/gen_closed_loop.py [--seeds 20] [--rates-json FILE] [--only silverbox,emps]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "closed-loop.md"
MEASURED = REPO.parent / "shared" / "measured"
SILVERBOX = MEASURED / "silverbox" / "SNLS80mV.csv"
EMPS_FIT = MEASURED / "emps" / "DATA_EMPS.csv"
EMPS_TEST = MEASURED / "emps" / "DATA_EMPS_PULSES.csv"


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


def rates(seeds: int, rates_json: Path | None) -> str:
    """The rates table of the benchmark."""
    sys.path.insert(0, str(REPO))
    from benchmarks import bench_loop_rates as bench

    if rates_json is not None:
        rows = json.loads(rates_json.read_text())["rows"]
    else:
        rows = [bench.measure(c, range(seeds)) for c in bench.CASES]
    return bench.markdown(rows)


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
    parser.add_argument("--only", help="comma-separated blocks (silverbox, emps, rates)")
    args = parser.parse_args()
    only = set(args.only.split(",")) if args.only else {"silverbox", "emps", "rates"}
    text = DOC.read_text()
    if "silverbox" in only and SILVERBOX.exists():
        text = replace_block(text, "silverbox", silverbox())
    if "emps" in only and EMPS_FIT.exists() and EMPS_TEST.exists():
        text = replace_block(text, "emps", emps())
    if "rates" in only:
        text = replace_block(text, "rates", rates(args.seeds, args.rates_json))
    from hislo.sims.io import write_text

    write_text(DOC, text)


if __name__ == "__main__":
    main()
