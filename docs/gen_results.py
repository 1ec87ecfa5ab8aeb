"""Write the tables of docs/results.md from the reports committed in docs/reports/results/.

    python docs/gen_results.py            # rewrites the blocks between the markers

It reads only those files (``python docs/results_reports.py`` writes them from runs) and
computes nothing but statistics of their per-episode costs. Every row it prints is listed
here (:data:`CELLS`, :data:`PPO_CELLS`); a missing report is an error naming the file (exit
2), never a dropped row. Policies are paired only on the same episodes: two files' episodes
pair when their fixed-sm-40 costs agree episode by episode (the same seeds, the same env).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hislo.agents.paired import REFERENCE, ci95  # noqa: E402
from hislo.agents.seeds import over_seeds  # noqa: E402

REPORTS = REPO / "docs" / "reports" / "results"
SCENARIOS = ("default", "production-first", "health-first")
CELLS = tuple(f"{s}-{f}" for f in ("shift", "interval") for s in SCENARIOS)
PPO_CELLS: dict[str, dict[str, Any]] = {
    "default-shift": {
        "seeds": (0, 1, 2, 3, 4),
        "teacher": "certainty-equivalent",
        "config": "configs/ppo.yaml",
    },
}
"""The cells with trained policies in the record, their training seeds and their teacher."""
CLONE = "behaviour clone (before PPO)"
NON_INFERIORITY = 0.01
"""The margin of "within 1 % of": the upper one-sided 95 % limit of the paired difference,
relative to the other policy's mean cost, below it."""
BLOCKS = ("summary", "test", "seeds", "value of information")


class MissingReport(SystemExit):
    """A report the tables need is not committed: exit 2, naming it."""

    def __init__(self, path: Path, why: str = "missing") -> None:
        super().__init__(2)
        self.message = f"gen_results: {path.relative_to(REPO)}: {why}"


def _load(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise MissingReport(path, "missing (python docs/results_reports.py writes it)")
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


def baseline(cell: str) -> dict[str, Any]:
    return _load(REPORTS / "baselines" / f"{cell}.json")


def ppo_runs(cell: str) -> list[dict[str, Any]]:
    return [_load(REPORTS / "ppo" / cell / f"s{s}.json") for s in PPO_CELLS[cell]["seeds"]]


def costs(part: dict[str, Any], name: str) -> np.ndarray:
    return np.asarray(part["per_episode"][name]["total_cost"], dtype=np.float64)


def _named(part: dict[str, Any], prefix: str) -> str:
    return next(n for n in part["per_episode"] if n.startswith(prefix))


def check_paired(a: dict[str, Any], b: dict[str, Any], what: str) -> None:
    """Refuse to pair two parts whose fixed-sm-40 episodes differ (to 1e-12: the same seeds
    in the same env give the same costs to the last bit)."""
    x, y = costs(a, REFERENCE), costs(b, REFERENCE)
    if a["seed"] != b["seed"] or x.shape != y.shape or not np.allclose(x, y, rtol=1e-12, atol=0):
        raise SystemExit(f"gen_results: {what}: the two reports ran other episodes")


def paired_pct(x: np.ndarray, y: np.ndarray) -> str:
    """Mean of x - y relative to y's mean, with its paired 95 % interval, in %."""
    d = x - y
    lo, hi = ci95(d)
    m = y.mean()
    return f"{100 * d.mean() / m:+.2f} % [{100 * lo / m:+.2f}, {100 * hi / m:+.2f}]"


def within(x: np.ndarray, y: np.ndarray, margin: float = NON_INFERIORITY) -> str:
    """The paired non-inferiority test of x against y: x within ``margin`` of y when the upper
    one-sided 95 % limit of the mean difference is below ``margin`` times y's mean."""
    d = x - y
    upper = d.mean() + stats.t.ppf(0.95, len(d) - 1) * stats.sem(d) if d.std() > 0 else d.mean()
    verdict = "yes" if upper < margin * y.mean() else "no"
    return f"{verdict} ({100 * upper / y.mean():+.2f} %)"


def _ratio(x: np.ndarray, ref: np.ndarray) -> str:
    return f"{x.mean() / 1e6:.3f} ({x.mean() / ref.mean():.3f})"


def _seed_cell(values: list[float]) -> str:
    s = over_seeds(np.array(values))
    lo, hi = s["ci95"]
    return f"{s['statistic']} {s['value']:.4f} [{lo:.4f}, {hi:.4f}] ({s['seeds']} seeds)"


def summary_table(part: str) -> str:
    """Per cell on ``part`` (development or test): the baselines, the DP policy, the teacher,
    and the trained policies over their seeds (ratios to fixed-sm-40 on the same episodes)."""
    lines = [
        "| scenario | framing | fixed-sm-40 $M [95 % CI] | tuned-fixed $M (ratio) | DP policy $M "
        "(ratio) | certainty-equivalent $M (ratio) | CE, estimate carried $M (ratio) | PPO: "
        "ratio over seeds [95 % CI] | its clone: ratio over seeds | certified gap to a bound |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in CELLS:
        scenario, framing = cell.rsplit("-", 1)
        b = baseline(cell)[part]
        ref = costs(b, REFERENCE)
        lo, hi = ci95(ref)
        tuned_name = _named(b, "tuned-fixed")
        tuned = f"{_ratio(costs(b, tuned_name), ref)}, {tuned_name.removeprefix('tuned-fixed ')}"
        carried = (
            _ratio(costs(b, "certainty-equivalent-carried"), ref)
            if "certainty-equivalent-carried" in b["per_episode"]
            else "-"
        )
        ppo_cell = clone_cell = "not trained in this record"
        if cell in PPO_CELLS:
            runs = [r[part] for r in ppo_runs(cell)]
            for r in runs:
                check_paired(r, b, f"{cell} {part}")
            ratios = [costs(r, _named(r, "ppo:")).mean() / ref.mean() for r in runs]
            clones = [costs(r, CLONE).mean() / ref.mean() for r in runs]
            ppo_cell, clone_cell = _seed_cell(ratios), _seed_cell(clones)
        lines.append(
            f"| {scenario} | {framing} | {ref.mean() / 1e6:.3f} [{lo / 1e6:.3f}, {hi / 1e6:.3f}]"
            f" | {tuned} | {_ratio(costs(b, 'dp-policy'), ref)} | "
            f"{_ratio(costs(b, 'certainty-equivalent'), ref)} | {carried} | {ppo_cell} | "
            f"{clone_cell} | none certified (no bound built) |"
        )
    return "\n".join(lines)


def seeds_table() -> str:
    """Each trained seed on both episode sets: what PPO adds over its clone and its teacher,
    and how it stands to the DP policy, paired episode by episode."""
    lines = [
        "| cell | seed | episodes | PPO / fixed-sm-40 | PPO - DP policy | within 1 % of the DP "
        "policy (upper one-sided 95 %) | PPO - teacher | PPO - its clone | failures |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cell, spec in PPO_CELLS.items():
        for run in ppo_runs(cell):
            for part in ("development", "test"):
                r, b = run[part], baseline(cell)[part]
                check_paired(r, b, f"{cell} s{run['training_seed']} {part}")
                name = _named(r, "ppo:")
                x, ref = costs(r, name), costs(r, REFERENCE)
                dp = costs(b, "dp-policy")
                teacher = costs(b, spec["teacher"])
                failures = int(np.sum(r["per_episode"][name]["failed"]))
                lines.append(
                    f"| {cell} | {run['training_seed']} | {part} ({r['episodes']}, seeds "
                    f"{r['seed']}-{r['seed'] + r['episodes'] - 1}) | "
                    f"{x.mean() / ref.mean():.4f} | {paired_pct(x, dp)} | {within(x, dp)} | "
                    f"{paired_pct(x, teacher)} | {paired_pct(x, costs(r, CLONE))} | {failures} |"
                )
    return "\n".join(lines)


def value_of_information_table() -> str:
    """The certainty-equivalent policy (observation only) against the DP policy (true state),
    paired, on both episode sets."""
    lines = [
        "| scenario | framing | episodes | DP policy (true state) $M | certainty-equivalent "
        "(observation) $M | CE - DP policy, paired [95 % CI] | CE cheaper in |",
        "|---|---|---|---|---|---|---|",
    ]
    for cell in CELLS:
        scenario, framing = cell.rsplit("-", 1)
        for part in ("development", "test"):
            b = baseline(cell)[part]
            dp, ce = costs(b, "dp-policy"), costs(b, "certainty-equivalent")
            lines.append(
                f"| {scenario} | {framing} | {part} ({b['episodes']}) | {dp.mean() / 1e6:.3f} | "
                f"{ce.mean() / 1e6:.3f} | {paired_pct(ce, dp)} | {int((ce < dp).sum())} of "
                f"{len(dp)} |"
            )
    return "\n".join(lines)


def blocks() -> dict[str, str]:
    return {
        "summary": summary_table("development"),
        "test": summary_table("test"),
        "seeds": seeds_table(),
        "value of information": value_of_information_table(),
    }


def render(text: str, doc: Path) -> str:
    """``text`` with every generated block replaced."""
    for name, body in blocks().items():
        begin, end = f"<!-- gen_results: {name} begin -->", f"<!-- gen_results: {name} end -->"
        head, found, rest = text.partition(begin)
        _, found_end, tail = rest.partition(end)
        if not found or not found_end:
            raise SystemExit(f"gen_results: {doc}: no {begin} ... {end} markers")
        text = f"{head}{begin}\n{body}\n{end}{tail}"
    return text


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--doc", type=Path, default=REPO / "docs" / "results.md")
    p.add_argument("--check", action="store_true", help="exit 1 if the doc is not regenerated")
    args = p.parse_args()
    text = args.doc.read_text(encoding="utf-8")
    try:
        new = render(text, args.doc)
    except MissingReport as e:
        print(e.message, file=sys.stderr)
        return 2
    if args.check:
        return 0 if new == text else 1
    tmp = args.doc.with_suffix(".md.tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(args.doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
