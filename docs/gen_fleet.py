"""Write the tables of docs/fleet.md from the fleet reports committed in docs/reports/fleet/.

It reads the reports and computes nothing: a missing report is an error (exit 2, naming the
file), never a dropped row. ``python docs/fleet_reports.py`` runs the comparisons that write them.

    python docs/gen_fleet.py [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "fleet.md"
REPORTS = REPO / "docs" / "reports" / "fleet"
sys.path.insert(0, str(REPO))

from docs.fleet_reports import POLICIES, SCENARIOS, SHAPES  # noqa: E402
from docs.generated import replace_between, write_or_check  # noqa: E402

BEGIN, END = "<!-- gen_fleet: begin -->", "<!-- gen_fleet: end -->"


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        run = f"python docs/fleet_reports.py --only {path.stem}"
        raise FileNotFoundError(f"{path.relative_to(REPO)}: report missing (write it: {run})")
    return json.loads(path.read_text(encoding="utf-8"))


def _shape_text(report: dict[str, Any]) -> str:
    kw = report["env_kwargs"]
    return f"{kw['n_trucks']} trucks, {kw['n_bays']} bay{'s' if kw['n_bays'] > 1 else ''}"


def _cost_table(reports: dict[str, dict[str, Any]]) -> list[str]:
    head = "| shape | plan | " + " | ".join(POLICIES) + " | relaxation estimate |"
    lines = [head, "|" + "---|" * (len(POLICIES) + 3)]
    for r in reports.values():
        cells = []
        for name in POLICIES:
            c = r["policies"][name]["cost_per_truck_life"]["mean"]
            ratio = r["paired_vs_fixed_sm_40"].get(name, {}).get("total_cost")
            if ratio is None:
                cells.append(f"{c / 1e6:.2f}")
                continue
            lo, hi = ratio["ci95"]
            ref = r["policies"]["fixed-sm-40"]["total_cost"]["mean"]
            cells.append(
                f"{c / 1e6:.2f} ({ratio['ratio_of_means']:.3f}x [{(ref + lo) / ref:.3f}, "
                f"{(ref + hi) / ref:.3f}])"
            )
        est = r["relaxation_estimate"]["mean"]
        per_life = est / (r["env_kwargs"]["n_trucks"] * r["env_kwargs"].get("horizon_h", 4950))
        lines.append(
            f"| {_shape_text(r)} | {r['trucks_required']} | "
            + " | ".join(cells)
            + f" | {per_life * 34650 / 1e6:.2f} |"
        )
    return lines


def _gap_table(reports: dict[str, dict[str, Any]]) -> list[str]:
    head = "| shape | " + " | ".join(POLICIES) + " |"
    lines = [head, "|" + "---|" * (len(POLICIES) + 1)]
    for r in reports.values():
        gaps = r["gap_to_relaxation_estimate"]
        lines.append(
            f"| {_shape_text(r)} | "
            + " | ".join(f"{gaps[n]['relative']:+.1%}" for n in POLICIES)
            + " |"
        )
    return lines


def _workshop_table(reports: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "| shape | policy | bay utilisation | queue h per truck | lost h per truck | shortfall h |",
        "|---|---|---|---|---|---|",
    ]
    for r in reports.values():
        for name in POLICIES:
            s = r["policies"][name]
            lines.append(
                f"| {_shape_text(r)} | {name} | {s['utilisation']['mean']:.2f} | "
                f"{s['wait_bay_h_per_truck']['mean']:,.0f} | {s['lost_h_per_truck']['mean']:,.0f} "
                f"| {s['shortfall_h']['mean']:,.0f} |"
            )
    return lines


def tables() -> str:
    """Every table of docs/fleet.md, in order."""
    out: list[str] = []
    for scenario in SCENARIOS:
        reports = {s: _read(REPORTS / f"{scenario}-{s}.json") for s in SHAPES}
        first = next(iter(reports.values()))
        out += [
            f"### Scenario {scenario} ({first['episodes']} paired episodes from seed "
            f"{first['seed']})",
            "",
            "Cost per truck-life, $M (its ratio to fixed-sm-40 on the same episodes, paired "
            "95 % CI); the relaxation estimate's cost per truck-life beside them:",
            "",
            *_cost_table(reports),
            "",
            "Each policy's mean gap to the relaxation estimate (per episode, relative):",
            "",
            *_gap_table(reports),
            "",
            "The workshop under each policy:",
            "",
            *_workshop_table(reports),
            "",
        ]
    return "\n".join(out).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if docs/fleet.md is stale")
    args = p.parse_args(argv)
    try:
        generated = tables()
    except FileNotFoundError as e:
        print(f"gen_fleet.py: error: {e}", file=sys.stderr)
        return 2
    new = replace_between(DOC.read_text(encoding="utf-8"), BEGIN, END, generated)
    return write_or_check(DOC, new, args.check)


if __name__ == "__main__":
    sys.exit(main())
