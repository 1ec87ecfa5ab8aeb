"""Write the summary tables of docs/results.md from the reports of the runs that made them.

    python docs/gen_results.py            # rewrites the part between the markers

Inputs (``runs/`` is output only, not committed; each is one command, listed in the doc):

- ``runs/scen-<scenario>-<framing>/report.json``: ``hislo evaluate --baseline fixed-sm-40
  tuned-fixed optimal --env-config configs/scenarios/<scenario>.yaml`` on seeds 1000-1029;
  ``runs/scen2-<scenario>-shift/report.json`` where present supersedes its tuned-fixed (the
  per-shift grid was refined after the first reports);
- PPO run directories (``train.py``), each with ``comparison/report.json`` on the same seeds.

Every figure in the tables comes from those files; nothing is typed in.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hislo.agents.seeds import seed_ratios, seed_summary  # noqa: E402

BEGIN = "<!-- gen_results: begin -->"
END = "<!-- gen_results: end -->"
SCENARIOS = ("default", "production-first", "health-first")
PPO_RUNS: dict[tuple[str, str], list[str]] = {
    # configs/ppo.yaml (seed 0 ran as runs/exp-s4 with the same config under another name)
    ("default", "shift"): ["runs/exp-s4", *(f"runs/ppo-shift-default-s{s}" for s in range(1, 5))],
    ("production-first", "shift"): ["runs/ppo-shift-production-first-s0"],
    ("health-first", "shift"): ["runs/ppo-shift-health-first-s0"],
    # configs/ppo-interval.yaml (seed 0 ran as runs/exp-i2, the same config under another name)
    ("default", "interval"): ["runs/exp-i2", "runs/ppo-default-s1"],
    ("production-first", "interval"): ["runs/ppo-interval-production-first-s0"],
    ("health-first", "interval"): ["runs/ppo-interval-health-first-s0"],
}


def _load(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def _money(stats: dict[str, Any]) -> str:
    lo, hi = stats["ci95"]
    return f"{stats['mean'] / 1e6:.3f} [{lo / 1e6:.3f}, {hi / 1e6:.3f}]"


def _baseline_rows(scenario: str, framing: str) -> dict[str, dict[str, Any]]:
    report = _load(REPO / "runs" / f"scen-{scenario}-{framing}" / "report.json")
    if report is None:
        return {}
    policies = dict(report["policies"])
    refined = _load(REPO / "runs" / f"scen2-{scenario}-{framing}" / "report.json")
    if refined is not None:
        policies = {k: v for k, v in policies.items() if not k.startswith("tuned-fixed")}
        policies |= {k: v for k, v in refined["policies"].items() if k.startswith("tuned-fixed")}
    return policies


def table() -> str:
    lines = [
        "| scenario | framing | fixed-sm-40 $M | tuned-fixed $M (ratio) | optimum $M (ratio) | "
        "PPO: IQM ratio [95 % CI] over seeds | PPO seeds cheaper than fixed-sm-40 (paired CI) "
        "| seat RMS m/s²: fixed / optimum / PPO |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scenario in SCENARIOS:
        for framing in ("interval", "shift"):
            base = _baseline_rows(scenario, framing)
            if not base:
                continue
            fixed = base["fixed-sm-40"]["total_cost"]["mean"]
            tuned_name = next(n for n in base if n.startswith("tuned-fixed"))
            tuned, opt = base[tuned_name], base["optimal"]
            runs = [
                REPO / r
                for r in PPO_RUNS.get((scenario, framing), [])
                if (REPO / r / "comparison" / "report.json").exists()
            ]
            ppo_cell, better_cell, ppo_rms = "not trained", "", "-"
            if len(runs) >= 2:
                s = seed_summary(runs)
                lo, hi = s["iqm_ci95"]
                ratios = ", ".join(f"{r:.4f}" for r in s["ratios"])
                ppo_cell = f"{s['iqm']:.4f} [{lo:.4f}, {hi:.4f}] ({s['seeds']} seeds: {ratios})"
                better_cell = f"{s['seeds_cheaper_with_ci']} of {s['seeds']}"
            elif runs:
                row = next(iter(seed_ratios(runs).values()))
                ppo_cell = f"{row['ratio'][row['ppo']]:.4f} (1 seed: no interval over seeds)"
                cheaper = row["ci_excludes_zero"] and row["paired_difference"] < 0
                better_cell = f"{int(cheaper)} of 1"
            if runs:
                rms = []
                for run in runs:
                    rep = _load(run / "comparison" / "report.json")
                    assert rep is not None
                    name = next(n for n in rep["policies"] if n.startswith("ppo:"))
                    rms.append(rep["policies"][name]["mean_rms"]["mean"])
                ppo_rms = f"{sum(rms) / len(rms):.3f}"
            tuned_cost, opt_cost = tuned["total_cost"]["mean"], opt["total_cost"]["mean"]
            schedule = tuned_name.removeprefix("tuned-fixed ").strip("()")
            lines.append(
                f"| {scenario} | {framing} | {_money(base['fixed-sm-40']['total_cost'])} | "
                f"{tuned_cost / 1e6:.3f} ({tuned_cost / fixed:.3f}, {schedule}) | "
                f"{opt_cost / 1e6:.3f} ({opt_cost / fixed:.3f})"
                f" | {ppo_cell} | {better_cell} | "
                f"{base['fixed-sm-40']['mean_rms']['mean']:.3f} / "
                f"{opt['mean_rms']['mean']:.3f} / {ppo_rms} |"
            )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--doc", type=Path, default=REPO / "docs" / "results.md")
    args = p.parse_args()
    text = args.doc.read_text(encoding="utf-8")
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    if not rest:
        raise SystemExit(f"{args.doc}: no {BEGIN} marker")
    new = f"{head}{BEGIN}\n{table()}\n{END}{tail}"
    tmp = args.doc.with_suffix(".md.tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(args.doc)


if __name__ == "__main__":
    main()
