"""Reports of ``hislo loop``: one render path from any kind's result to JSON, markdown, figure."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hislo.sims.ageing.strut_log import StrutLog
    from hislo.sims.loop.series import FittedModel, Series
    from hislo.sims.truck.hislo_runs import HisloRuns


@dataclass
class LoopResult(ABC):
    """What one run of the loop gives: the JSON-able report and what its figure is drawn from.

    Each kind subclasses it with typed fields for its models or predictions
    (:class:`.series.SeriesLoopResult`, :class:`.runs.RunsLoopResult`, :class:`.log.LogLoopResult`).

    :param report: the report without ``kind`` and ``data`` (which :func:`render_loop` adds).
    """

    report: dict[str, Any]
    kind: ClassVar[str]

    @abstractmethod
    def figure(self) -> Figure:
        """The kind's residual figure."""


@dataclass
class RenderedLoop:
    """A loop result rendered: ``report.json``, ``report.md`` and ``residual.png`` contents."""

    report: dict[str, Any]
    markdown: str
    figure: Figure


def render_loop(result: LoopResult, data: str) -> RenderedLoop:
    """Everything the loop writes, built before anything is written.

    :param result: any kind's result.
    :param data: the data file as the report names it.
    """
    report = {"kind": result.kind, "data": data, **result.report}
    return RenderedLoop(report, loop_markdown(report), result.figure())


def _pct(x: float | None) -> str:
    return "n/a (no spread in the test part, or unstable)" if x is None else f"{x:.2%}"


def _num(x: float | None) -> str:
    return "unstable (the free-run simulation diverges)" if x is None else f"{x:.4g}"


def loop_markdown(report: dict[str, Any]) -> str:
    """A readable summary of a loop report.

    :param report: the report with its ``kind`` (and ``data``).
    """
    b, a = report["before"], report["after"]
    lines = [
        f"# Closed loop: {report.get('data', '')} ({report['kind']})",
        "",
        f"Declared model: {report['declared_model']}.",
        f"Fit part {report['n_fit']}, test part {report['n_test']} "
        + (
            "samples (free-run simulation errors)."
            if report["kind"] == "series"
            else f"runs (held out: {report.get('split', 'a seeded 25 % of rows')})."
            if report["kind"] == "runs"
            else "measured points (the last quarter of the log's time, forecast)."
        ),
        "",
        "| | RMSE | NRMSE |",
        "|---|---|---|",
        f"| before | {_num(b['rmse'])} | {_pct(b['nrmse'])} |",
        f"| after | {_num(a['rmse'])} | {_pct(a['nrmse'])} |",
        "",
    ]
    for wb, wa in zip(b.get("windows", []), a.get("windows", []), strict=True):
        lines.append(
            f"Test window {wb['window']}: NRMSE {_pct(wb['nrmse'])} before, "
            f"{_pct(wa['nrmse'])} after."
        )
    selection = report.get("selection")
    if selection:
        lines += ["", f"Selection: {selection['rule']}.", "", "| candidate | admitted | evidence |"]
        lines.append("|---|---|---|")
        lines += [
            f"| {c['name']} | {'yes' if c['admitted'] else 'no'} | {c['evidence']} |"
            for c in selection["candidates"]
        ]
    lines += [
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


def residual_figure(
    series: Series, fit: slice, declared: FittedModel, final: FittedModel
) -> Figure:
    """Free-run residual on the fit part before and after the added effects.

    :param series: the series.
    :param fit: its fit part.
    :param declared: the declared model.
    :param final: the model with the added effects.
    """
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


def runs_figure(
    runs: HisloRuns, test_rows: np.ndarray, before: np.ndarray, after: np.ndarray
) -> Figure:
    """Residual of every run against its age (or row), before and after.

    :param runs: the runs table.
    :param test_rows: the held-out rows.
    :param before: the declared model's seat RMS, every run.
    :param after: the extended model's seat RMS, every run.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = runs.table["rms_vertical"].to_numpy()
    x = runs.table["age_y"].to_numpy() if "age_y" in runs.table else np.arange(len(measured))
    test = np.zeros(len(measured), dtype=bool)
    test[test_rows] = True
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
    log: StrutLog,
    before: np.ndarray,
    after: np.ndarray,
    fit_rows: np.ndarray,
    test_rows: np.ndarray,
) -> Figure:
    """Measured PI with the declared and the extended model (fit: replay; test: forecast).

    :param log: the strut log.
    :param before: the declared model's PI, every row.
    :param after: the extended model's PI, every row.
    :param fit_rows: the measured rows of the fit part.
    :param test_rows: the measured rows of the test part.
    """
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
