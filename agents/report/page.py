"""One self-contained HTML page per output: plotly.js inlined once, every figure a ``div``.

The page opens from a ``file://`` URL with no server and no network (a mine's office often has
neither): nothing is fetched, no font, no script. :func:`build_page` draws a
:class:`~hislo.agents.report.sources.Source`; :func:`write_report_html` writes it (a temporary
file renamed, as every output).
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

import hislo.agents.report.figures as figures
from hislo.agents.paired import COST_PARTS, FLEET_COST_PARTS, REFERENCE, ci95
from hislo.agents.report.palette import Palette
from hislo.agents.report.sources import Source, read_source
from hislo.sims.errors import HisloInputError
from hislo.sims.loop.report import verdict

FIGURE_CONFIG = {"displaylogo": False, "responsive": True, "toImageButtonOptions": {"scale": 2}}
CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0; color: #222;
       background: #fafafa; }
header { background: #1f3b57; color: #fff; padding: 18px 32px; }
header h1 { margin: 0 0 4px 0; font-size: 22px; }
header p { margin: 2px 0; font-size: 13px; opacity: 0.9; }
nav { padding: 8px 32px; background: #e8edf2; font-size: 14px; }
nav a { margin-right: 18px; color: #1f3b57; }
main { padding: 8px 32px 40px 32px; max-width: 1300px; }
section { background: #fff; border: 1px solid #dde3ea; border-radius: 6px; margin: 18px 0;
          padding: 8px 20px 16px 20px; }
h2 { font-size: 18px; color: #1f3b57; }
table { border-collapse: collapse; font-size: 13px; margin: 8px 0 12px 0; }
th, td { border-bottom: 1px solid #e3e7ec; padding: 4px 10px; text-align: right; }
th { background: #f1f4f7; }
td:first-child, th:first-child { text-align: left; }
.note { font-size: 13px; color: #444; max-width: 1000px; }
.swatch { display: inline-block; width: 12px; height: 12px; border-radius: 2px;
          margin-right: 6px; vertical-align: -1px; }
"""


@dataclass
class Section:
    """A part of the page: a title, some HTML (tables, notes) and figures (id, figure)."""

    id: str
    title: str
    html: str = ""
    figures: list[tuple[str, Any]] = field(default_factory=list)


@dataclass
class Page:
    """A whole page before it is rendered."""

    title: str
    subtitle: str
    sections: list[Section]


def _hislo_version() -> str:
    try:
        return version("hislo-gym")
    except PackageNotFoundError:
        return "unknown"


def _e(text: Any) -> str:
    return html.escape(str(text))


def _money(x: float) -> str:
    return f"${x:,.0f}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    cells = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>"


# -- an evaluation ------------------------------------------------------------------------------
def _headline_table(report: dict[str, Any], palette: Palette, extra: list[list[str]]) -> str:
    costs = figures.per_truck_life(report)
    ref = costs.get(REFERENCE)
    rows = []
    for name, c in costs.items():
        lo, hi = ci95(c)
        if ref is None or name == REFERENCE:
            rel = "1 (the reference)" if name == REFERENCE else "n/a (no fixed-sm-40)"
        else:
            d_lo, d_hi = ci95(c - ref)
            m = ref.mean()
            rel = f"{c.mean() / m:.3f}x [{1 + d_lo / m:.3f}, {1 + d_hi / m:.3f}]"
        swatch = f'<span class="swatch" style="background:{palette.colour(name)}"></span>'
        rows.append([swatch + _e(name), f"{_money(c.mean())} [{_money(lo)}, {_money(hi)}]", rel])
    head = [
        "policy",
        "cost per truck-life (mean [95 % CI])",
        "vs fixed-sm-40 (ratio of means [paired 95 % CI])",
    ]
    return _table(head, rows + extra)


def _bound_note(report: dict[str, Any]) -> tuple[str, list[list[str]]]:
    """What the report can say about a bound, and rows for the headline table."""
    rows: list[list[str]] = []
    notes = []
    if "dp_value_estimate" in report:
        scale = figures.STRUT_LIFE_H / report["horizon_h"]
        rows.append(
            [
                "DP value estimate (the discretised model's, not a bound)",
                _money(report["dp_value_estimate"] * scale),
                "",
            ]
        )
    rel = report.get("relaxation_estimate")
    if rel is not None:
        per_life = figures.STRUT_LIFE_H / (report["n_trucks"] * report["horizon_h"])
        rows.append(
            [
                "relaxation estimate (per-truck DP values: an estimate, not a bound)",
                _money(rel["mean"] * per_life),
                "",
            ]
        )
    notes.append(
        "No lower bound on this environment's cost is certified, so no policy's gap to the best "
        "possible is shown: the DP-based policies are policies, and their DP values estimates."
    )
    return " ".join(notes), rows


def _episode_set(report: dict[str, Any]) -> str:
    return "untouched test " if report.get("episode_set") == "test" else ""


def evaluation_sections(report: dict[str, Any], palette: Palette) -> list[Section]:
    """The headline, the costs, the episodes and one paired episode of an evaluation."""
    fleet = report.get("framing") == "fleet"
    note, rows = _bound_note(report)
    n, seed = report["episodes"], report["seed"]
    kwargs = report["env_kwargs"] or "the defaults"
    intro = (
        f'<p class="note">{n} paired {_episode_set(report)}episodes of {_e(report["env_id"])} '
        f"from seed {seed} "
        f"(episode i of every policy on seed {seed} + i: the same trucks and shocks), env "
        f"arguments {_e(kwargs)}. A truck-life is {figures.STRUT_LIFE_H:,} working hours"
        + (
            "."
            if fleet or report["horizon_h"] == figures.STRUT_LIFE_H
            else f"; these episodes are {report['horizon_h']:,} h, their costs scaled to one."
        )
        + "</p>"
    )
    out = [
        Section(
            "headline",
            "Headline",
            intro + _headline_table(report, palette, rows) + f'<p class="note">{_e(note)}</p>',
            [("fig-headline", figures.headline(report, palette))],
        )
    ]
    parts = FLEET_COST_PARTS if fleet else COST_PARTS
    out.append(
        Section(
            "costs",
            "Where the money goes",
            '<p class="note">The exposure part is the price the reward puts on the seat\'s '
            "whole-body vibration; the others are money.</p>",
            [("fig-cost-breakdown", figures.cost_breakdown(report, parts, palette))],
        )
    )
    episode_figs = [("fig-cost-distribution", figures.cost_distribution(report, palette))]
    diff = figures.paired_differences(report, palette)
    if diff is not None:
        episode_figs.append(("fig-paired-differences", diff))
    out.append(Section("episodes", "Every episode", "", episode_figs))
    if fleet:
        out.append(
            Section(
                "workshop",
                "The workshop over one paired episode",
                f'<p class="note">Seed {seed}, {report["n_trucks"]} trucks, '
                f"{report['n_bays']} bays, plan {report['trucks_required']} trucks hauling. "
                "A job's bay is the lowest free one when it starts, as the workshop fills "
                "them.</p>",
                [
                    ("fig-bays", figures.bays_gantt(report, palette, report["n_bays"])),
                    (
                        "fig-fleet-time",
                        figures.fleet_over_time(report, palette, report["trucks_required"]),
                    ),
                    ("fig-fleet-pi", figures.fleet_pi_heatmap(report)),
                ],
            )
        )
    elif "traces" in report:  # a plan keeps no traces (they would be most of its file)
        out.append(
            Section(
                "life",
                "One truck's life under each policy",
                '<p class="note">The same random numbers for every policy: the shocks arrive '
                "at the same hours whatever is done (the ageing process draws them from a "
                "stream of their own).</p>",
                [("fig-life", figures.truck_life(report, palette))],
            )
        )
    if "policy_maps" in report:
        out.append(
            Section(
                "policy",
                "The DP policy",
                '<p class="note">The action the DP policy takes with no shock pending, by PI '
                "and the map's second state, at three truck ages. It reads the env's true "
                "state, not the observation.</p>",
                [("fig-policy-maps", figures.policy_maps(report["policy_maps"]))],
            )
        )
    return out


# -- a training run -----------------------------------------------------------------------------
def _eval_curve(source: Source) -> tuple[np.ndarray, np.ndarray] | str:
    """(steps, $ per episode) of SB3's evaluations in the run's TensorBoard events, or why not."""
    if not source.run["events"]:
        return f"no TensorBoard events under {source.directory} (the run logged none)"
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:
        return "tensorboard is not installed (pip install hislo-gym[rl]) to read the events"
    from hislo.envs.config import EnvConfig
    from hislo.envs.ids import framing_of

    cfg = source.run["config"]
    env_id = cfg.get("env_id", "hislo.envs:hislo/StrutMaintenance-v0")
    cost_scale = EnvConfig.from_kwargs(cfg.get("env_kwargs"), framing_of(env_id), env_id).cost_scale
    # SB3's evaluation reads the episode returns its Monitor saw: the env's own rewards, below
    # the run's reward_scale (train.py scales outside the monitor), so -return x cost_scale.
    steps, values = [], []
    for folder in source.run["events"]:
        acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
        acc.Reload()
        if "eval/mean_reward" in acc.Tags()["scalars"]:
            for e in acc.Scalars("eval/mean_reward"):
                steps.append(e.step)
                values.append(-e.value * cost_scale)
    if not steps:
        return "the run's TensorBoard events hold no eval/mean_reward"
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps)[order], np.asarray(values)[order]


def training_sections(source: Source, palette: Palette) -> list[Section]:
    """The training curve with the teacher's, the clone's and fixed-sm-40's levels."""
    report = source.report
    curve = _eval_curve(source)
    levels = {}
    cfg = source.run["config"]
    teacher = (cfg.get("warm_start") or {}).get("teacher")
    for name in (REFERENCE, teacher, "behaviour clone (before PPO)"):
        if name in report["policies"]:
            levels[name] = float(report["policies"][name]["total_cost"]["mean"])
    note = (
        f'<p class="note">Run {_e(source.directory.name)}: {report.get("timesteps", "?")} '
        "steps. The curve is SB3's evaluation (its own episodes, seed "
        f"{_e(cfg.get('eval_seed', 'from the config'))}); the levels are the comparison's "
        "means on the comparison's episodes (seed "
        f"{report['seed']}), a different set: read them as levels, not pairs.</p>"
    )
    if isinstance(curve, str):
        return [Section("training", "Training", note + f'<p class="note">{_e(curve)}</p>')]
    ws = source.run.get("warm_start")
    if ws:
        rows = [
            [str(r["round"]), _e(r["acted"]), f"{r['agreement']:.3f}", _money(r["mean_cost"])]
            for r in ws.get("rounds", [])
        ]
        note += "<p>Warm start (behaviour cloning, then DAgger rounds):</p>" + _table(
            [
                "round",
                "acted",
                "agreement with the teacher",
                "mean cost of its episodes (training env)",
            ],
            rows,
        )
    fig = figures.training_curve(curve[0], curve[1], levels, palette)
    return [Section("training", "Training", note, [("fig-training", fig)])]


# -- the loop ------------------------------------------------------------------------------------
def _num(x: float | None, pct: bool = False) -> str:
    if x is None:
        return "n/a"
    return f"{x:.2%}" if pct else f"{x:.4g}"


def loop_sections(report: dict[str, Any]) -> list[Section]:
    """The errors before and after, the effects and their evidence, the residuals."""
    b, a = report["before"], report["after"]
    # The verdict first, as report.md prints it (reports written before it existed: rebuilt).
    lines = report.get("verdict") or verdict(report)
    summary = (
        '<ul class="verdict">' + "".join(f"<li><b>{_e(v)}</b></li>" for v in lines) + "</ul>"
        f'<p class="note">Data {_e(report.get("data", ""))} ({_e(report["kind"])}); declared '
        f"model: {_e(report['declared_model'])}; fit part {report['n_fit']}, test part "
        f"{report['n_test']}.</p>"
        + _table(
            ["", "RMSE (test part)", "NRMSE (test part)"],
            [
                ["before (declared model)", _num(b["rmse"]), _num(b["nrmse"], True)],
                ["after (with the effects)", _num(a["rmse"]), _num(a["nrmse"], True)],
            ],
        )
    )
    effects = report["effects_added"]
    if effects:
        rows = []
        for e in effects:
            params = ", ".join(
                f"{k} = {v:.4g}"
                + (f" [{e['ci95'][k][0]:.3g}, {e['ci95'][k][1]:.3g}]" if k in e["ci95"] else "")
                for k, v in e["params"].items()
            )
            rows.append([f"<b>{_e(e['name'])}</b>", _e(e["evidence"]), _e(params)])
        found = _table(["effect added", "evidence", "parameters (95 % CI)"], rows)
    else:
        found = (
            '<p class="note">No effect added: no candidate passed its evidence and the '
            "validation part.</p>"
        )
    diag = (
        _table(
            ["test on the declared model's residual", "statistic", "p-value", "verdict"],
            [
                [_e(d["test"]), f"{d['statistic']:.4g}", f"{d['p_value']:.3g}", _e(d["verdict"])]
                for d in report["diagnostics"]
            ],
        )
        if report["diagnostics"]
        else '<p class="note">No test of the residual: too few points in the fit part.</p>'
    )
    notes = "".join(f'<p class="note">Note: {_e(n)}.</p>' for n in report.get("notes", []))
    return [
        Section("loop", "The closed loop", summary + found + notes),
        Section(
            "residuals",
            "The residual before and after",
            diag,
            [("fig-residuals", figures.residuals(report["residuals"]))],
        ),
    ]


# -- a plan --------------------------------------------------------------------------------------
def _effect_value(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(
            f"{k} {_effect_value(v)}" for k, v in value.items() if v not in (None, 0.0)
        )
    return f"{value:.4g}" if isinstance(value, float) else _e(value)


def plan_sections(plan: dict[str, Any]) -> list[Section]:
    """What the loop found in the log, the model the plan is solved on, the DP, the price of
    planning on the declared model; then the evaluation's sections (no life: a plan keeps no
    traces)."""
    loop, model, dp = plan["loop"], plan["model"], plan["dp"]
    found = (
        _table(
            ["effect admitted", "evidence"],
            [[f"<b>{_e(e['name'])}</b>", _e(e["evidence"])] for e in loop["effects_added"]],
        )
        if loop["effects_added"]
        else '<p class="note">The loop admitted no effect: the plan is the declared model\'s.</p>'
    )
    before, after = loop["test_error_before"], loop["test_error_after"]
    rows = [[_e(k), _effect_value(v)] for k, v in model["effects"].items()]
    fitted = model["fitted_from"]
    rows += [
        [f"95 % CI of {_e(k)}", f"[{v[0]:.4g}, {v[1]:.4g}]"] for k, v in fitted["ci95"].items()
    ]
    carried = _table(["in the plan's model", "value"], rows) if rows else ""
    left = "".join(f'<p class="note">Not carried: {_e(n)}.</p>' for n in fitted["not_carried"])
    notes = "".join(
        f'<p class="note">Note: {_e(n)}.</p>' for n in [*loop["findings"], *plan.get("notes", [])]
    )
    # hislo plan writes the loop's own page beside this one (relative: the folder may move).
    link = (
        '<p class="note">The loop\'s own page: <a href="loop/report.html">loop/report.html</a>.</p>'
    )
    summary = (
        f'<p class="note">Log {_e(plan["log"])}. PI test error (the loop\'s test part): NRMSE '
        f"{_num(before['nrmse'], True)} with the declared model, {_num(after['nrmse'], True)} "
        f"with the effects. The model is {_e(model['env_config'])} beside this page "
        "(gym.make(..., **yaml), hislo evaluate --env-config).</p>" + found + carried + left + link
    )
    sol = (
        f'<p class="note">The per-shift DP on the plan\'s model: value estimate '
        f"{_money(dp['value_estimate'])} from a new truck (an estimate on its grid, not a bound), "
        f"solved in {dp['wall_s']:,.0f} s, {dp['memory_mb']:,.0f} MB.</p>"
    )
    error = plan.get("cost_of_the_declared_model")
    if error is not None:
        low, high = error["ci95"]
        sol += (
            f'<p class="note"><b>Planning on the declared model</b> costs '
            f"{_money(error['mean_difference'])} [{_money(low)}, {_money(high)}] an episode "
            f"more ({error['relative']:+.1%}; paired, 95 % t): {_e(error['what'])}.</p>"
        )
    # Its env's ageing is the model above (env.yaml): not again as a mapping in the headline.
    env_kwargs = {k: v for k, v in plan["evaluation"]["env_kwargs"].items() if k != "ageing"}
    env_kwargs["ageing"] = f"the plan's model ({model['env_config']})"
    evaluation = plan["evaluation"] | {"policy_maps": plan["policy_maps"], "env_kwargs": env_kwargs}
    palette = Palette(list(evaluation["per_episode"]))
    return [
        Section("plan", "What the log says", summary + notes),
        Section("dp", "The plan", sol),
        *evaluation_sections(evaluation, palette),
    ]


# -- the page -----------------------------------------------------------------------------------
def build_page(source: Source) -> Page:
    """Every section of ``source``'s page, its figures drawn."""
    if source.kind == "plan":
        return Page(
            f"Maintenance plan from {source.report['log']}",
            f"hislo plan in {source.directory.name}, hislo-gym {_hislo_version()}",
            plan_sections(source.report),
        )
    if source.kind == "loop":
        r = source.report
        return Page(
            f"Closed loop: {r.get('data', '')}",
            f"hislo loop ({r['kind']}), hislo-gym {_hislo_version()}",
            loop_sections(r),
        )
    report = source.report
    palette = Palette(list(report["per_episode"]))
    sections = evaluation_sections(report, palette)
    what = {
        "evaluation": "hislo evaluate",
        "dp": "hislo dp",
        "training run": "train.py run, its comparison",
    }[source.kind]
    if source.kind == "training run":
        sections = training_sections(source, palette) + sections
    return Page(
        f"{report['env_id'].split(':')[-1]}: {len(report['per_episode'])} policies compared",
        f"{what} in {source.directory.name}, hislo-gym {_hislo_version()}",
        sections,
    )


def render(page: Page) -> str:
    """The page as one HTML document, plotly.js inlined once."""
    import plotly.offline

    nav = "".join(f'<a href="#{s.id}">{_e(s.title)}</a>' for s in page.sections)
    body = []
    for s in page.sections:
        figs = "".join(
            fig.to_html(
                full_html=False,
                include_plotlyjs=False,
                div_id=fid,
                config=FIGURE_CONFIG,
                default_height=f"{fig.layout.height or 450}px",
            )
            for fid, fig in s.figures
        )
        body.append(f'<section id="{s.id}"><h2>{_e(s.title)}</h2>{s.html}{figs}</section>')
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e(page.title)}</title><style>{CSS}</style>"
        f'<script type="text/javascript">{plotly.offline.get_plotlyjs()}</script></head><body>'
        f"<header><h1>{_e(page.title)}</h1><p>{_e(page.subtitle)}</p></header>"
        f"<nav>{nav}</nav><main>{''.join(body)}</main></body></html>\n"
    )


def write_page(source: Source, path: str | Path) -> Path:
    """Draw ``source``'s page and write it to ``path``: every figure drawn before the file is
    written, then a temporary file renamed (nothing half-written is left)."""
    from hislo.sims.io import write_text

    try:
        text = render(build_page(source))
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise HisloInputError(
            f"{source.directory}: its {source.kind} JSON does not hold what the page draws "
            f"({type(e).__name__}: {e})"
        ) from e
    return write_text(path, text)


def write_report_html(directory: str | Path, out: str | Path | None = None) -> Path:
    """Read ``directory``'s output and write its page (``directory/report.html`` unless
    ``out``).

    :raises HisloInputError: a directory with none of the known outputs, or JSON of another
        schema or version (naming it and what to run).
    """
    source = read_source(directory)
    return write_page(source, Path(out) if out is not None else Path(directory) / "report.html")


__all__ = ["Page", "Section", "build_page", "render", "write_page", "write_report_html"]
