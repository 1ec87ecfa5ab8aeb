"""Reports of ``hislo loop``: the markdown summary and the residual figure."""

from __future__ import annotations

from typing import Any

import numpy as np


def _pct(x: float | None) -> str:
    return "n/a (no spread in the test part)" if x is None else f"{x:.2%}"


def loop_markdown(report: dict[str, Any]) -> str:
    """A readable summary of a loop report."""
    b, a = report["before"], report["after"]
    lines = [
        f"# Closed loop: {report.get('data', '')} ({report['kind']})",
        "",
        f"Declared model: {report['declared_model']}.",
        f"Fit part {report['n_fit']}, test part {report['n_test']} "
        + (
            "samples (free-run simulation errors)."
            if report["kind"] == "series"
            else "runs (a seeded 25 % held out)."
            if report["kind"] == "runs"
            else "measured points (the last quarter of the log's time, forecast)."
        ),
        "",
        "| | RMSE | NRMSE |",
        "|---|---|---|",
        f"| before | {b['rmse']:.4g} | {_pct(b['nrmse'])} |",
        f"| after | {a['rmse']:.4g} | {_pct(a['nrmse'])} |",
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
        parts = []
        for k, v in e["params"].items():
            ci = e["ci95"].get(k)
            parts.append(f"{k} = {v:.4g}" + (f" (95 % {ci[0]:.3g}..{ci[1]:.3g})" if ci else ""))
        params = ", ".join(parts)
        lines.append(f"- **{e['name']}**: {e['evidence']}; {params}")
    for note in report.get("notes", []):
        lines += ["", f"Note: {note}."]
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


def runs_figure(runs: Any, report: dict[str, Any], before: np.ndarray, after: np.ndarray) -> Any:
    """Residual of every run against its age (or row), before and after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = runs.table["rms_vertical"].to_numpy()
    x = runs.table["age_y"].to_numpy() if "age_y" in runs.table else np.arange(len(measured))
    test = np.zeros(len(measured), dtype=bool)
    test[report["test_rows"]] = True
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for axis, pred, label in ((ax[0], before, "declared model"), (ax[1], after, "with effects")):
        axis.plot(x[~test], (measured - pred)[~test], "o", ms=4, label="fit rows")
        axis.plot(x[test], (measured - pred)[test], "s", ms=5, mfc="none", label="test rows")
        axis.axhline(0, color="0.5", lw=0.8)
        axis.set_xlabel("age_y")
        axis.set_title(label)
        axis.grid(alpha=0.3)
    ax[0].set_ylabel("seat RMS residual m/s²")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def log_figure(
    log: Any, before: np.ndarray, after: np.ndarray, fit_rows: np.ndarray, test_rows: np.ndarray
) -> Any:
    """Measured PI with the declared and the extended model (fit: replay; test: forecast)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = np.concatenate([fit_rows, test_rows])
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].plot(log.t_h[rows], log.pi[rows], "k.", ms=3, label="measured")
    ax[0].plot(log.t_h[rows], before[rows], lw=0.8, label="declared")
    ax[0].plot(log.t_h[rows], after[rows], lw=0.8, label="with effects")
    ax[0].axvline(log.t_h[test_rows].min(), color="0.5", ls="--", lw=0.8)
    ax[0].set_ylabel("PI")
    ax[0].legend(fontsize=8)
    ax[1].plot(log.t_h[rows], log.pi[rows] - before[rows], ".", ms=3, label="declared")
    ax[1].plot(log.t_h[rows], log.pi[rows] - after[rows], ".", ms=3, label="with effects")
    ax[1].axhline(0, color="0.5", lw=0.8)
    ax[1].set_ylabel("residual")
    ax[1].set_xlabel("working hours (dashed: start of the forecast)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig
