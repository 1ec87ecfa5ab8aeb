"""Reports of ``hislo loop``: one render path from any kind's result to JSON, markdown, figure
(each kind's result draws its own figure)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

SCHEMA = "hislo-loop"
SCHEMA_VERSION = 2
"""Version of the loop's ``report.json``: 2 added the residuals before and after and this field
(:mod:`hislo.agents.report` draws them, and refuses an older report by name)."""
MAX_RESIDUAL_POINTS = 5000
"""A saved residual keeps at most this many points (every k-th sample of a long series)."""


@dataclass
class Residuals:
    """The measured minus the modelled, before (declared model) and after (with the effects),
    at the same points, and which points are the held-out test part.

    :param x: where each point is (``x_label`` names it and its unit).
    :param y_label: what the residual is, with its unit.
    """

    x_label: str
    y_label: str
    x: np.ndarray
    before: np.ndarray
    after: np.ndarray
    test: np.ndarray

    def to_json(self, max_points: int = MAX_RESIDUAL_POINTS) -> dict[str, Any]:
        """The residuals as JSON lists, every ``k``-th point kept past ``max_points``; a
        diverged simulation's NaN as null."""
        step = max(1, -(-len(self.x) // max_points))

        def values(a: np.ndarray) -> list[Any]:
            return [None if not np.isfinite(v) else float(f"{v:.6g}") for v in a[::step]]

        return {
            "x_label": self.x_label,
            "y_label": self.y_label,
            "every": step,
            "x": values(np.asarray(self.x, dtype=np.float64)),
            "before": values(np.asarray(self.before, dtype=np.float64)),
            "after": values(np.asarray(self.after, dtype=np.float64)),
            "test": [bool(b) for b in np.asarray(self.test)[::step]],
        }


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

    @abstractmethod
    def residuals(self) -> Residuals:
        """The residuals before and after the effects, for the report."""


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
    report = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "kind": result.kind,
        "data": data,
        "verdict": verdict(result.report),
        **result.report,
        "residuals": result.residuals().to_json(),
    }
    return RenderedLoop(report, loop_markdown(report), result.figure())


def _structure_tests(report: dict[str, Any]) -> list[str]:
    return [d["test"] for d in report.get("diagnostics_after", []) if d["verdict"] == "structure"]


def verdict(report: dict[str, Any]) -> list[str]:
    """The report's first lines: what was added and what it did to the test error, whether
    that error rose, what the kind found wrong with the declared fit itself (``findings``),
    and whether structure is left when nothing was added (never "no false discovery": a
    loop cannot know that of data it did not make)."""
    b, a = report["before"], report["after"]
    added = [e["name"] for e in report["effects_added"]]
    lines = []
    rose = a["rmse"] is not None and b["rmse"] is not None and a["rmse"] > b["rmse"]
    if added:
        change = f"test RMSE {_num(b['rmse'])} -> {_num(a['rmse'])}"
        lines.append(f"added {', '.join(added)}; {change}")
        if rose:
            lines.append(
                "the test error ROSE after the added effects: chosen on the validation part, "
                "they do not carry to the test part; read them as unconfirmed"
            )
    lines += list(report.get("findings", []))
    left = _structure_tests(report)
    if not added:
        if left:
            lines.append(
                "nothing was added, yet the declared model's residual has structure "
                f"({', '.join(left)}): something is missing that no candidate names"
            )
        else:
            lines.append("nothing was added, and the residual tests find no structure")
    elif left:
        lines.append(f"structure is left in the residual after the effects ({', '.join(left)})")
    return lines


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
        *(f"- **{line}**" for line in report.get("verdict", verdict(report))),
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
        lines.append("None: no candidate effect passed its evidence and the validation part.")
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
