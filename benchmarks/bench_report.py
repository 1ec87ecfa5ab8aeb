"""report.html's size and build time for 30 paired episodes x 6 policies (the goals: at most
8 MB, built in at most 5 s).

(a) One truck: the committed run record ``docs/reports/report-example/`` (the default config's
run: 30 episodes x 7 policies, the training curve from its events) when present, else a fresh
evaluation of 6 baselines. (b) A fleet of 16 trucks and 2 bays: a fresh evaluation of the 6
fleet policies over 30 episodes (the DP-based ones solve their per-truck DPs first: minutes).
Each page is built ``--rounds`` times from its JSON (read, checked, drawn, rendered, written);
the median and the size are printed, with plotly.js's share of the size.

    python benchmarks/bench_report.py [--rounds 5] [--skip-fleet]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RECORD = REPO / "docs" / "reports" / "report-example"
TRUCK_BASELINES = [
    "fixed-sm-40",
    "do-nothing",
    "condition-based",
    "certainty-equivalent",
    "certainty-equivalent-carried",
    "dp-policy",
]
FLEET_KWARGS = {"n_trucks": 16, "n_bays": 2}


def evaluation(env_id: str, names: list[str], kwargs: dict[str, object], out: Path) -> Path:
    """A fresh paired evaluation of ``names`` (30 episodes from seed 1000) written to ``out``."""
    from hislo.agents.evaluate import evaluate
    from hislo.agents.policies import load_policy
    from hislo.sims.io import write_json

    policies = dict(load_policy(n, kwargs, env_id) for n in names)
    report, _ = evaluate(policies, 30, 1000, kwargs, env_id)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "report.json", report)
    return out


def timed(directory: Path, page: Path, rounds: int) -> tuple[float, int, int]:
    """Median build time (s), the page's bytes, and the JSON's bytes behind it."""
    from hislo.agents.report import write_report_html

    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        write_report_html(directory, page)
        times.append(time.perf_counter() - t0)
    source = sorted(directory.rglob("*.json"))
    return statistics.median(times), page.stat().st_size, sum(p.stat().st_size for p in source)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--skip-fleet", action="store_true")
    args = parser.parse_args()
    import plotly.offline

    bundle = len(plotly.offline.get_plotlyjs().encode())
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if (RECORD / "comparison" / "report.json").is_file():
            truck, what = RECORD, "one truck: the run record (30 episodes x 7 policies)"
        else:
            truck = evaluation(
                "hislo.envs:hislo/StrutMaintenance-v0", TRUCK_BASELINES, {}, work / "truck"
            )
            what = "one truck: a fresh evaluation (30 episodes x 6 policies)"
        cases.append((what, truck))
        if not args.skip_fleet:
            from hislo.agents.policies import policy_names

            fleet_id = "hislo.envs:hislo/FleetMaintenance-v0"
            # Every fleet policy of the registry: the six of docs/fleet.md's tables.
            fleet = evaluation(fleet_id, policy_names(fleet_id), FLEET_KWARGS, work / "f")
            cases.append(("fleet 16 x 2 bays (30 episodes x 6 policies)", fleet))
        print(f"plotly.js inlined: {bundle / 1e6:.2f} MB\n")
        print(f"{'case':52s} {'build s (median)':>17s} {'page MB':>8s} {'JSON MB':>8s}")
        results = {}
        for what, directory in cases:
            seconds, size, source = timed(directory, work / "page.html", args.rounds)
            results[what] = {"build_s": seconds, "page_mb": size / 1e6}
            print(f"{what:52s} {seconds:17.2f} {size / 1e6:8.2f} {source / 1e6:8.2f}")
    print("\ngoals: page <= 8 MB, built in <= 5 s")
    print(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
