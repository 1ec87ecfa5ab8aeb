"""Plot the evaluation curves of train.py runs (``eval/evaluations.npz``) as cost per episode.

    python docs/plot_training.py --out docs/figures/interval-training.png \
        runs/exp-i1:"gamma 0.999 per step" runs/exp-i2:"gamma 1"

Each run's EvalCallback episodes are new trucks over the whole horizon; their returns are in
the env's reward units (VecMonitor sits inside any fixed reward scale), so the cost in dollars
is minus the return times the env's ``cost_scale``. A horizontal line marks a reference cost
(``--reference LABEL=DOLLARS``, e.g. fixed-sm-40's paired mean). ``--relative`` plots each
run against its own first evaluation instead (a warm-started run's clone), in percent, so
runs of different cost scenarios share one axis.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml


def cost_curve(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Steps and mean evaluation cost in dollars (including the exposure term's price)."""
    data = np.load(run_dir / "eval" / "evaluations.npz")
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text(encoding="utf-8"))
    scale = float((cfg.get("env_kwargs") or {}).get("cost_scale", 1000.0))
    return data["timesteps"], -data["results"].mean(axis=1) * scale


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="RUN_DIR:label")
    p.add_argument("--reference", action="append", default=[], metavar="LABEL=DOLLARS")
    p.add_argument(
        "--relative", action="store_true", help="percent change from each run's first evaluation"
    )
    p.add_argument("--title", default="")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    fig, ax = plt.subplots(figsize=(7, 4))
    for spec in args.runs:
        path, _, label = spec.partition(":")
        steps, cost = cost_curve(Path(path))
        y = 100 * (cost / cost[0] - 1) if args.relative else cost / 1e6
        ax.plot(steps / 1e6, y, marker="o", ms=3, label=label or Path(path).name)
    for ref in args.reference:
        label, _, dollars = ref.partition("=")
        ax.axhline(float(dollars) / 1e6, ls="--", lw=1, color="grey")
        ax.text(
            0.99,
            float(dollars) / 1e6,
            label,
            transform=ax.get_yaxis_transform(),
            ha="right",
            va="bottom",
            fontsize=8,
            color="grey",
        )
    ax.set_xlabel("training steps (millions)")
    if args.relative:
        ax.axhline(0.0, ls="--", lw=1, color="grey")
        ax.set_ylabel("evaluation cost against the first evaluation (%)")
    else:
        ax.set_ylabel("evaluation cost per truck life ($M)")
    ax.set_title(args.title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)


if __name__ == "__main__":
    main()
