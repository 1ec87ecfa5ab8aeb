"""Write the summary tables of docs/results.md from the reports of the runs that made them.

    python docs/gen_results.py            # rewrites the part between the markers

Inputs (``runs/`` is output only, not committed; each is one command, listed in the doc):

- ``runs/scen-<scenario>-<framing>/report.json``: ``hislo evaluate --baseline fixed-sm-40
  tuned-fixed dp-policy --env-config configs/scenarios/<scenario>.yaml`` on seeds 1000-1029;
  ``runs/scen2-<scenario>-shift/report.json`` where present supersedes its tuned-fixed (the
  per-shift grid was refined after the first reports);
- ``runs/ce-<scenario>-<framing>/report.json``: ``hislo evaluate --baseline fixed-sm-40
  certainty-equivalent`` on the same seeds;
- PPO run directories (``train.py``), each with ``comparison/report.json`` on the same seeds.

Every figure in the tables comes from those files; nothing is typed in.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hislo.agents.seeds import iqm, seed_ratios, seed_summary  # noqa: E402

CLONE = "behaviour clone (before PPO)"

BEGIN = "<!-- gen_results: begin -->"
END = "<!-- gen_results: end -->"
VOI_BEGIN = "<!-- gen_results: value of information begin -->"
VOI_END = "<!-- gen_results: value of information end -->"
SCENARIOS = ("default", "production-first", "health-first")
# (scenario, row): the PPO runs of the row; each row's framing is the row name's first word.


def _seeds(prefix: str, scenario: str, n: int, first: int = 0) -> list[str]:
    """``runs/<prefix>-<scenario>-s<seed>`` for seeds ``first`` .. ``n - 1``."""
    return [f"runs/{prefix}-{scenario}-s{s}" for s in range(first, n)]


def _row(
    name: str, prefix: str, seeds: tuple[int, int, int] = (5, 2, 2), seed0: dict | None = None
) -> dict[tuple[str, str], list[str]]:
    """One row's runs per scenario: ``seeds`` training seeds each (default, production-first,
    health-first) named by :func:`_seeds`; ``seed0`` names the run of a scenario whose seed 0
    ran under another name (the same config)."""
    seed0 = seed0 or {}
    return {
        (sc, name): [seed0[sc], *_seeds(prefix, sc, n, first=1)]
        if sc in seed0
        else _seeds(prefix, sc, n)
        for sc, n in zip(SCENARIOS, seeds, strict=True)
    }


D, PF, HF = SCENARIOS
PPO_RUNS: dict[tuple[str, str], list[str]] = {
    # configs/ppo.yaml: the teacher's belief in the observation, cost-sensitive DAgger clone
    # (6 rounds, regret scale $1,000 capped at $10,000), critic warm-up, lr 3e-5, lambda 0.99,
    # paired evaluation, 2M steps (production-first's two seeds ran from an identical copy of
    # the config before it was committed: their config.yaml is the record)
    **_row("shift", "ppo8"),
    # the same without the belief entries (the previous main config)
    **_row("shift, without belief entries", "ppo7"),
    # configs/ppo-production-first.yaml: the main config taught by the carried estimate
    (PF, "shift, carried-estimate teacher"): _seeds("ppo9", PF, 2),
    # the previous main config, the same without the regret term (runs/ppo3-*, whose
    # comparisons were copied to runs/ppo3at2m-* before the runs were resumed)
    **_row("shift, cross-entropy clone", "ppo3at2m"),
    # its clones trained by PPO with lr 1e-4 instead of 3e-5
    **_row("shift, lr 1e-4", "ppo5", seed0={D: "runs/e-lr1e4-default-s0"}),
    # its seeds resumed from 2M to 3M steps (train.py --resume --total-timesteps 3000000)
    **_row("shift, resumed to 3M steps", "ppo3"),
    # the previous main config: 3 DAgger rounds, lr 1e-4, lambda 0.95, best of 2 new episodes
    **_row("shift, 3 DAgger rounds", "ppo2", seed0={D: "runs/exp-ce-s1"}),
    # the earlier per-shift config: cloned from fixed-sm-40, no trend, no DAgger
    **_row("shift, fixed-sm-40 clone", "ppo-shift", (5, 1, 1), seed0={D: "runs/exp-s4"}),
    # configs/ppo-interval.yaml: DAgger from the interval certainty-equivalent policy, then PPO
    **_row("interval", "ppo6i", (2, 2, 2), seed0={HF: "runs/e-ifix-health-first-s0"}),
    # the same, cloned from the interval CE before its CM-in-the-last-hour fix
    **_row(
        "interval, CE before its CM fix", "ppo4i", (2, 2, 2), {HF: "runs/e-i256-health-first-s0"}
    ),
    # configs/ppo-interval-scratch.yaml, PPO from scratch (default: two differently named runs)
    **_row("interval, from scratch", "ppo-interval", (2, 2, 2)),
    (D, "interval, from scratch"): ["runs/exp-i2", "runs/ppo-default-s1"],
}
ROWS = (
    "interval",
    "interval, CE before its CM fix",
    "interval, from scratch",
    "shift",
    "shift, without belief entries",
    "shift, carried-estimate teacher",
    "shift, cross-entropy clone",
    "shift, lr 1e-4",
    "shift, resumed to 3M steps",
    "shift, 3 DAgger rounds",
    "shift, fixed-sm-40 clone",
)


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


CARRIED_ROWS = {"shift, carried-estimate teacher"}
"""Rows taught by the certainty-equivalent policy with its estimate carried across services:
their teacher's cell is that policy's (``runs/cec-*``)."""


def _certainty_equivalent(scenario: str, framing: str, carried: bool = False) -> str:
    """The certainty-equivalent cell (the row's teacher): cost and ratio on the same seeds."""
    prefix, name = ("cec", "certainty-equivalent-carried") if carried else ("ce", None)
    report = _load(REPO / "runs" / f"{prefix}-{scenario}-{framing}" / "report.json")
    if report is None:
        return "-"
    ce = report["policies"][name or "certainty-equivalent"]["total_cost"]["mean"]
    fixed = report["policies"]["fixed-sm-40"]["total_cost"]["mean"]
    return f"{ce / 1e6:.3f} ({ce / fixed:.3f})"


def table() -> str:
    lines = [
        "| scenario | framing | fixed-sm-40 $M | tuned-fixed $M (ratio) | DP policy $M (ratio) | "
        "certainty-equivalent (the row's teacher) $M (ratio) | "
        "PPO: IQM ratio [95 % CI] over seeds | PPO seeds cheaper than fixed-sm-40 (paired CI) "
        "| PPO IQM above the DP policy | its clone before PPO: IQM ratio "
        "| seat RMS m/s²: fixed / DP policy / PPO |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scenario in SCENARIOS:
        for row_name in ROWS:
            framing = row_name.split(",")[0]
            base = _baseline_rows(scenario, framing)
            if not base:
                continue
            fixed = base["fixed-sm-40"]["total_cost"]["mean"]
            tuned_name = next(n for n in base if n.startswith("tuned-fixed"))
            tuned = base[tuned_name]
            opt = base["dp-policy"] if "dp-policy" in base else base["optimal"]
            runs = [
                REPO / r
                for r in PPO_RUNS.get((scenario, row_name), [])
                if (REPO / r / "comparison" / "report.json").exists()
            ]
            ppo_cell, better_cell, ppo_rms, above_cell = "not trained", "", "-", "-"
            tuned_cost, opt_cost = tuned["total_cost"]["mean"], opt["total_cost"]["mean"]
            if len(runs) >= 2:
                s = seed_summary(runs)
                lo, hi = s["iqm_ci95"]
                ratios = ", ".join(f"{r:.4f}" for r in s["ratios"])
                ppo_cell = f"{s['iqm']:.4f} [{lo:.4f}, {hi:.4f}] ({s['seeds']} seeds: {ratios})"
                better_cell = f"{s['seeds_cheaper_with_ci']} of {s['seeds']}"
                iqm_ratio = s["iqm"]
            per_run = list(seed_ratios(runs).values()) if runs else []
            if len(runs) == 1:
                row = per_run[0]
                iqm_ratio = row["ratio"][row["ppo"]]
                ppo_cell = f"{iqm_ratio:.4f} (1 seed: no interval over seeds)"
                cheaper = row["ci_excludes_zero"] and row["paired_difference"] < 0
                better_cell = f"{int(cheaper)} of 1"
            clone_cell = "-"
            if runs:
                above_cell = f"{100 * (iqm_ratio * fixed / opt_cost - 1):+.1f} %"
                clones = [r["ratio"][CLONE] for r in per_run if CLONE in r["ratio"]]
                if clones:
                    seeds = f"{len(clones)} seed" + ("s" if len(clones) > 1 else "")
                    clone_cell = f"{iqm(np.array(clones)):.4f} ({seeds})"
                rms = []
                for run in runs:
                    rep = _load(run / "comparison" / "report.json")
                    assert rep is not None
                    name = next(n for n in rep["policies"] if n.startswith("ppo:"))
                    rms.append(rep["policies"][name]["mean_rms"]["mean"])
                ppo_rms = f"{sum(rms) / len(rms):.3f}"
            schedule = tuned_name.removeprefix("tuned-fixed ").strip("()")
            lines.append(
                f"| {scenario} | {row_name} | {_money(base['fixed-sm-40']['total_cost'])} | "
                f"{tuned_cost / 1e6:.3f} ({tuned_cost / fixed:.3f}, {schedule}) | "
                f"{opt_cost / 1e6:.3f} ({opt_cost / fixed:.3f}) | "
                f"{_certainty_equivalent(scenario, framing, row_name in CARRIED_ROWS)}"
                f" | {ppo_cell} | {better_cell} | {above_cell} | {clone_cell} | "
                f"{base['fixed-sm-40']['mean_rms']['mean']:.3f} / "
                f"{opt['mean_rms']['mean']:.3f} / {ppo_rms} |"
            )
    return "\n".join(lines)


def value_of_information_table() -> str:
    """Certainty-equivalent (observation only) against the DP policy (true state), paired by
    episode: both reports ran seeds 1000-1029, the same shocks."""
    from hislo.agents.evaluate import ci95

    lines = [
        "| scenario | framing | DP policy (true state) $M | certainty-equivalent (observation) $M "
        "| CE - DP policy, paired $ [95 % CI] | CE cheaper in | what the true state is worth to "
        "the DP |",
        "|---|---|---|---|---|---|---|",
    ]
    for framing in ("shift", "interval"):
        for scenario in SCENARIOS:
            base = _load(REPO / "runs" / f"scen-{scenario}-{framing}" / "report.json")
            ce = _load(REPO / "runs" / f"ce-{scenario}-{framing}" / "report.json")
            if base is None or ce is None:
                continue
            keys = ("env_id", "env_kwargs", "seed", "episodes")
            if any(base[k] != ce[k] for k in keys):
                raise SystemExit(f"{scenario} {framing}: the two reports ran other episodes")
            dp_name = "dp-policy" if "dp-policy" in base["per_episode"] else "optimal"
            opt = np.array([e["total_cost"] for e in base["per_episode"][dp_name]])
            cep = np.array([e["total_cost"] for e in ce["per_episode"]["certainty-equivalent"]])
            fixed = np.mean([e["total_cost"] for e in ce["per_episode"]["fixed-sm-40"]])
            d = cep - opt
            lo, hi = ci95(d)
            share = 100 * d.mean() / opt.mean()
            if hi < 0:
                verdict = "none measurable (the CE is cheaper)"
            elif lo <= 0:
                verdict = f"none measurable ({share:+.1f} %, interval spans 0)"
            else:
                # Neither policy is proven optimal: a difference of two policies, not a bound on
                # the value of information.
                verdict = f"${d.mean() / 1e3:,.0f}k a life ({share:.1f} %)"
            lines.append(
                f"| {scenario} | {framing} | {opt.mean() / 1e6:.3f} | {cep.mean() / 1e6:.3f} "
                f"({cep.mean() / fixed:.3f}x fixed-sm-40) | {d.mean():+,.0f} [{lo:+,.0f}, "
                f"{hi:+,.0f}] | {int((d < 0).sum())} of {len(d)} | {verdict} |"
            )
    return "\n".join(lines)


def _replace_block(text: str, begin: str, end: str, body: str, doc: Path) -> str:
    head, _, rest = text.partition(begin)
    _, _, tail = rest.partition(end)
    if not rest:
        raise SystemExit(f"{doc}: no {begin} marker")
    return f"{head}{begin}\n{body}\n{end}{tail}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--doc", type=Path, default=REPO / "docs" / "results.md")
    args = p.parse_args()
    text = args.doc.read_text(encoding="utf-8")
    new = _replace_block(text, BEGIN, END, table(), args.doc)
    new = _replace_block(new, VOI_BEGIN, VOI_END, value_of_information_table(), args.doc)
    tmp = args.doc.with_suffix(".md.tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(args.doc)


if __name__ == "__main__":
    main()
