"""Reports of ``hislo loop``: the markdown summary and the residual figure."""

from __future__ import annotations

from typing import Any

import numpy as np


def loop_markdown(report: dict[str, Any]) -> str:
    """A readable summary of a loop report."""
    b, a = report["before"], report["after"]
    lines = [
        f"# Closed loop: {report.get('data', '')} ({report['kind']})",
        "",
        f"Declared model: {report['declared_model']}.",
        f"Fit part {report['n_fit']} samples, test part {report['n_test']} samples (free-run "
        "simulation errors on the test part).",
        "",
        "| | RMSE | NRMSE |",
        "|---|---|---|",
        f"| before | {b['rmse']:.4g} | {b['nrmse']:.2%} |",
        f"| after | {a['rmse']:.4g} | {a['nrmse']:.2%} |",
        "",
        "## Residual of the declared model (fit part)",
        "",
        "| test | statistic | p-value | verdict |",
        "|---|---|---|---|",
    ]
    for d in report["diagnostics"]:
        lines.append(
            f"| {d['test']} | {d['statistic']:.4g} | {d['p_value']:.3g} | {d['verdict']} |"
        )
    lines += ["", "## Effects added", ""]
    if not report["effects_added"]:
        lines.append("None: no candidate effect is supported by the fit part (no false discovery).")
    for e in report["effects_added"]:
        params = ", ".join(
            f"{k} = {v:.4g} (95 % {lo:.3g}..{hi:.3g})"
            for (k, v), (lo, hi) in zip(e["params"].items(), e["ci95"].values(), strict=True)
        )
        lines.append(f"- **{e['name']}**: {e['evidence']}; {params}")
    lines += [
        "",
        f"Residual structure left: {'yes' if report['residual_structure_left'] else 'no'}.",
        "",
    ]
    return "\n".join(lines)


def residual_figure(series: Any, fit: slice, declared: Any, final: Any) -> Any:
    """Free-run residual on the fit part before and after the added effects."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start, stop = fit.start or 0, fit.stop
    t = np.arange(start, stop) / series.fs_hz
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for axis, model, label in ((ax[0], declared, "declared model"), (ax[1], final, "with effects")):
        sim = model.simulate(series, start, stop)
        axis.plot(t, series.y[start:stop] - sim, lw=0.4)
        axis.set_ylabel(f"residual ({label})")
        axis.grid(alpha=0.3)
    ax[1].set_xlabel("time s (fit part)")
    fig.tight_layout()
    return fig
