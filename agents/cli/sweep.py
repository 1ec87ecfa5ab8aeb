"""``hislo sweep``: PPO over seeds, cost scenarios and hyperparameters on Ray Tune.

The sweep folder is not staged like other reports: an interrupted sweep must leave its trials
for ``--resume``. It holds ``sweep.yaml`` and ``base-ppo.yaml`` (the sweep as run, written
before the first trial), ``tune/`` (Ray Tune's experiment), ``runs/<trial id>/`` (each trial's
``train.py`` run directory: TensorBoard events, checkpoints, ``comparison/``), and, once every
trial has ended, ``results.md``, ``results.json``, ``cost_ratio.png`` and ``best-ppo.yaml``
(each written whole).
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
from typing import Any

from hislo.agents.cli.common import positive_int, print_json, shown_out
from hislo.sims.errors import HisloInputError


def _save_sweep(sweep: Any, out: Path) -> Path:
    """Write the sweep as run into ``out`` (self-contained: its base beside it)."""
    import yaml

    from hislo.sims.io import write_text

    base = yaml.safe_dump(sweep.base.model_dump(mode="json"), sort_keys=False)  # paths as text
    write_text(out / "base-ppo.yaml", base)
    data = sweep.config.model_dump(mode="json", exclude_defaults=True)
    data["base"] = "base-ppo.yaml"
    write_text(out / "sweep.yaml", yaml.safe_dump(data, sort_keys=False))
    return out / "sweep.yaml"


def _same_sweep(a: Any, b: Any) -> bool:
    """Whether two loaded sweeps run the same trials (the base's path aside)."""
    keep = {"exclude": {"base"}}
    return bool(
        a.config.model_dump(**keep) == b.config.model_dump(**keep)
        and a.base.model_dump() == b.base.model_dump()
    )


def _cmd_sweep(args: argparse.Namespace) -> int:
    from hislo.agents.sweep import Sweep

    sweep = Sweep(args.config)
    if args.address is not None and args.num_cpus is not None:
        raise HisloInputError("--num-cpus sizes a local Ray; a cluster (--address) has its own")
    out = Path(args.out)
    saved = out / "sweep.yaml"
    if args.resume:
        if not (out / "tune").is_dir() or not saved.is_file():
            raise HisloInputError(f"--resume: {out} holds no sweep to continue")
        if not _same_sweep(sweep, Sweep(saved)):
            raise HisloInputError(
                f"--resume: {args.config} is not the sweep in {saved}; give that one, or "
                "another --out for a new sweep"
            )
    elif out.exists() and any(out.iterdir()):
        raise HisloInputError(
            f"--out {out} is not empty; add --resume to continue the sweep in it, or give a "
            "new folder"
        )
    if importlib.util.find_spec("ray") is None:
        raise HisloInputError("hislo sweep needs Ray Tune: pip install -e '.[scale]'")
    if not args.resume:
        out.mkdir(parents=True, exist_ok=True)
        saved = _save_sweep(sweep, out)
    return _run(args, Sweep(saved), saved, out)


def _run(args: argparse.Namespace, sweep: Any, saved: Path, out: Path) -> int:
    import sys

    from hislo.agents.sweep import METRIC, best_row, cost_ratio_figure, markdown_table, run_sweep
    from hislo.sims.io import save_figure, write_json, write_text

    if not args.json:
        print(f"sweep: {sweep.config.n_trials()} trials of {sweep.base_path}, one CPU each")
    import contextlib

    # With --json, stdout carries the one JSON object: Tune's tables go to stderr.
    quiet = contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext()
    with quiet:
        rows = run_sweep(
            sweep, saved, out, args.address, args.num_cpus, args.resume, verbose=not args.json
        )
    unfinished = [r for r in rows if r["status"] == "unfinished"]
    if unfinished:  # Tune stopped on Ctrl-C and saved its state: nothing to report yet
        print(
            f"hislo sweep: interrupted with {len(unfinished)} of {len(rows)} trials unfinished; "
            f"hislo sweep {args.config} --out {shown_out(args)} --resume continues",
            file=sys.stderr,
        )
        return 130
    best = best_row(rows)
    table = markdown_table(rows, sweep)
    report: dict[str, Any] = {
        "sweep": str(args.config),
        "metric": METRIC,
        "mode": "min",
        "trials": rows,
        "best": best,
    }
    write_json(out / "results.json", report)
    write_text(out / "results.md", table)
    save_figure(out / "cost_ratio.png", cost_ratio_figure(rows))
    if best is not None:
        import yaml

        from hislo.sims.io import write_text as write

        config = yaml.safe_load((Path(best["run_dir"]) / "config.yaml").read_text())
        header = (
            f"# Best trial {best['trial_id']} of the sweep {args.config}: PPO / fixed-sm-40 "
            f"cost {best[METRIC]:.3f}\n# (paired means over its comparison episodes). A ready "
            "train.py config:\n#   python train.py --config best-ppo.yaml\n"
        )
        write(out / "best-ppo.yaml", header + yaml.safe_dump(config, sort_keys=False))
    failed = [r for r in rows if r["status"] != "done"]
    if args.json:
        print_json(report)
    else:
        print()
        print(table)
        if best is not None:
            print(f"best: {best['trial_id']} ({METRIC} {best[METRIC]:.3f}), {best['run_dir']}")
        print(
            f"wrote {shown_out(args) / 'results.md'}, results.json, cost_ratio.png, best-ppo.yaml"
        )
    if failed:
        print(
            f"hislo sweep: {len(failed)} of {len(rows)} trials failed; hislo sweep "
            f"{args.config} --out {shown_out(args)} --resume runs them again",
            file=sys.stderr,
        )
        return 1
    return 0


def add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="PPO over seeds, cost scenarios and hyperparameters on Ray Tune",
        description="Run a sweep (configs/sweep-smoke.yaml shows the keys) on Ray Tune: one "
        "trial = train.py on the trial's PPO config, one CPU, then the paired comparison "
        "with fixed-sm-40 and tuned-fixed. Writes results.md, results.json, cost_ratio.png "
        "(PPO's mean total cost over fixed-sm-40's, per trial), best-ppo.yaml and every "
        "trial's run directory under runs/. Needs the scale extra and a source checkout.",
    )
    p.add_argument("config", type=Path, metavar="CONFIG.yaml", help="the sweep")
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="Ray cluster: auto (started with ray start) or ray://HOST:10001 (default: a "
        "local Ray)",
    )
    p.add_argument(
        "--num-cpus",
        type=positive_int,
        metavar="N",
        help="CPUs of the local Ray, one trial each (default: all of this machine's)",
    )
    p.add_argument("--resume", action="store_true", help="continue the interrupted sweep in --out")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the sweep folder")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    # Not staged: the trials of an interrupted sweep stay for --resume.
    p.set_defaults(handler=_cmd_sweep, staged_out=False)
