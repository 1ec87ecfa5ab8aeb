"""Write the generated parts of docs/plan.md from the reports committed in docs/reports/plan/.

It reads the reports and computes nothing: a missing report is an error (exit 2, naming the
file and the command that writes it), never a dropped row.

- ``dp-effects.json``: ``python benchmarks/bench_dp_effects.py --out
  docs/reports/plan/dp-effects.json``
- ``example/plan.json``: ``hislo plan data/logs/temperature-ageing.csv --out
  docs/reports/plan/example``

    python docs/gen_plan.py [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from docs.generated import replace_between, write_or_check  # noqa: E402

DOC = REPO / "docs" / "plan.md"
REPORTS = REPO / "docs" / "reports" / "plan"
WRITERS = {
    "dp-effects.json": "python benchmarks/bench_dp_effects.py --out "
    "docs/reports/plan/dp-effects.json",
    "example/plan.json": "hislo plan data/logs/temperature-ageing.csv --out "
    "docs/reports/plan/example",
}
BLOCKS = ("effects", "example")


def _read(name: str) -> dict[str, Any]:
    path = REPORTS / name
    if not path.is_file():
        raise FileNotFoundError(
            f"{path.relative_to(REPO)}: report missing (write it: {WRITERS[name]})"
        )
    return json.loads(path.read_text(encoding="utf-8"))


def effects_table() -> str:
    """What each effect costs the per-shift DP (bench_dp_effects.py's report)."""
    report = _read("dp-effects.json")
    lines = [
        f"Default env, default grid; {report['machine']}. Peak memory is the process's so far "
        "(it only grows; the plain solve runs first).",
        "",
        "| process | solve s | vs plain | work operators built | vs plain | peak memory MB | "
        "DP value $ |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in report["cases"].items():
        lines.append(
            f"| {name} | {row['wall_s']:.0f} | {row['wall_ratio']:.2f}x | "
            f"{row['work_operators_built']} | {row['operators_ratio']:.2f}x | "
            f"{row['peak_memory_mb']:,.0f} | {row['value_start']:,.0f} |"
        )
    return "\n".join(lines) + "\n"


def example() -> str:
    """The worked example: what hislo plan printed, from its committed plan.json."""
    from hislo.agents.cli.plan import plan_markdown

    text = plan_markdown(_read("example/plan.json"))
    return text.replace("# Maintenance plan from", "#### Maintenance plan from", 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if docs/plan.md is stale")
    args = p.parse_args(argv)
    try:
        blocks = {"effects": effects_table(), "example": example()}
    except FileNotFoundError as e:
        print(f"gen_plan.py: error: {e}", file=sys.stderr)
        return 2
    new = DOC.read_text(encoding="utf-8")
    for name in BLOCKS:
        begin, end = f"<!-- gen_plan:{name} begin -->", f"<!-- gen_plan:{name} end -->"
        new = replace_between(new, begin, end, blocks[name])
    return write_or_check(DOC, new, args.check)


if __name__ == "__main__":
    sys.exit(main())
