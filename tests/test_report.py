"""report.html: what the page's JSON holds, hislo report's refusals, and the page as headless
Chromium draws it (file:// URL, console, one trace per policy read from plotly's objects, a
screenshot that is not blank)."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.test_cli import TABLE_5_1, run

EVAL_POLICIES = ["fixed-sm-40", "do-nothing", "condition-based"]
PLAN_EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "reports" / "plan" / "example"
FLEET_KWARGS = {"n_trucks": 4, "n_bays": 1, "horizon_h": 600}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, Path]:
    """One output of each kind the page reads: an evaluation, a fleet evaluation, the loop,
    the DP (hislo dp) and a train.py run directory (its events written here)."""
    from hislo.agents.cli import main

    def hislo(*args: str) -> None:  # in this process: one interpreter's imports for all four
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(list(args)) == 0, args

    root = tmp_path_factory.mktemp("report")
    env = root / "env.yaml"
    env.write_text("horizon_h: 3000\n")
    hislo(
        "evaluate", "--baseline", *EVAL_POLICIES, "--episodes", "3", "--seed", "100",
        "--env-config", str(env), "--out", str(root / "eval"), "--json",
    )  # fmt: skip
    fleet = root / "fleet.yaml"
    fleet.write_text("\n".join(f"{k}: {v}" for k, v in FLEET_KWARGS.items()) + "\n")
    hislo(
        "evaluate", "--env-id", "hislo/FleetMaintenance-v0", "--baseline", "fixed-sm-40",
        "staggered-fixed", "--episodes", "2", "--env-config", str(fleet),
        "--out", str(root / "fleet"), "--json",
    )  # fmt: skip
    hislo("loop", str(TABLE_5_1), "--kind", "log", "--out", str(root / "loop"), "--json")
    hislo(
        "dp", "--env-id", "hislo/StrutMaintenance-v0", "--episodes", "2", "--grid",
        "n_loss=11", "--env-kwargs", '{"horizon_h": 400, "strut_model": "linear"}',
        "--out", str(root / "dp"), "--json",
    )  # fmt: skip
    # A plan: the committed example (hislo plan's output, docs/plan.md), its page not kept.
    plan = root / "plan"
    shutil.copytree(PLAN_EXAMPLE, plan, ignore=shutil.ignore_patterns("report.html", ".hislo*"))
    return {
        "evaluation": root / "eval",
        "fleet": root / "fleet",
        "loop": root / "loop",
        "dp": root / "dp",
        "run": fake_run(root / "run", root / "eval"),
        "plan": plan,
    }


def fake_run(run_dir: Path, evaluation: Path) -> Path:
    """A train.py run directory: config.yaml (its reward_scale 0.01), TensorBoard events with
    SB3's eval/mean_reward (the monitor's returns: the env's rewards, not scaled) and a
    comparison (the evaluation's report)."""
    from torch.utils.tensorboard import SummaryWriter

    (run_dir / "comparison").mkdir(parents=True)
    shutil.copy(evaluation / "report.json", run_dir / "comparison" / "report.json")
    (run_dir / "config.yaml").write_text(
        "name: ppo\nenv_id: hislo.envs:hislo/StrutMaintenance-v0\nenv_kwargs:\n"
        "  horizon_h: 3000\nreward_scale: 0.01\nwarm_start:\n  teacher: condition-based\n"
    )
    writer = SummaryWriter(str(run_dir / "ppo_1"))
    for step, reward in ((0, -900.0), (2048, -800.0), (4096, -750.0)):
        writer.add_scalar("eval/mean_reward", reward, step)
    writer.close()
    return run_dir


# -- the JSON behind the page --------------------------------------------------------------------
def test_cost_parts_sum_to_each_episodes_total(outputs) -> None:
    from hislo.agents.paired import COST_PARTS, FLEET_COST_PARTS

    for kind, parts in (("evaluation", COST_PARTS), ("fleet", FLEET_COST_PARTS)):
        report = json.loads((outputs[kind] / "report.json").read_text())
        for name, episodes in report["per_episode"].items():
            for e in episodes:
                total = sum(e[k] for k in parts)
                assert total == pytest.approx(e["total_cost"], rel=1e-9), (kind, name)
                assert all(e[k] >= -1e-6 for k in parts), (kind, name, e)
        if kind == "fleet":  # a part of the downtime was spent queueing
            assert any(e["cost_queueing"] > 0 for eps in report["per_episode"].values()
                       for e in eps)  # fmt: skip


def test_traces_are_each_policys_first_episode(outputs) -> None:
    """The saved trace is episode 0 (seed ``seed``): its action counts are the episode's."""
    report = json.loads((outputs["evaluation"] / "report.json").read_text())
    assert report["schema"] == "hislo-evaluation" and report["schema_version"] == 2
    for name, trace in report["traces"].items():
        first = report["per_episode"][name][0]
        actions = np.asarray(trace["action"])
        assert int((actions == 1).sum()) == first["n_sm"], name
        assert int((actions == 2).sum()) == first["n_cm"], name
        assert trace["age_h"][-1] == report["horizon_h"] or first["failed"], name
    # The same random numbers, the same arrivals by working hour: the shocks arrived by an
    # age agree wherever two policies' shifts end at the same age (downtime moves the ends).
    arrived = [
        dict(zip(t["age_h"], np.cumsum(t["shocks"]).tolist(), strict=True))
        for t in report["traces"].values()
    ]
    common = set.intersection(*(set(a) for a in arrived))
    assert len(common) > 20 and max(arrived[0][h] for h in common) > 0
    assert all(a[h] == arrived[0][h] for a in arrived for h in common)


def test_fleet_jobs_never_need_more_bays_than_there_are(outputs) -> None:
    from hislo.agents.report.figures import _lanes

    report = json.loads((outputs["fleet"] / "report.json").read_text())
    for name, trace in report["traces"].items():
        jobs = sorted(trace["jobs"], key=lambda j: (j[2], j[0]))
        assert jobs, name
        events = sorted([(j[2], 1) for j in jobs] + [(j[3], -1) for j in jobs])
        assert max(np.cumsum([d for _, d in events])) <= report["n_bays"], name
        lanes = _lanes(jobs, report["n_bays"])
        for b in set(lanes):  # a bay's jobs follow one another
            mine = [j for j, lane in zip(jobs, lanes, strict=True) if lane == b]
            assert all(a[3] <= c[2] + 1e-6 for a, c in itertools.pairwise(mine)), name
        n_sm = report["per_episode"][name][0]["n_sm"]
        assert sum(1 for j in jobs if j[1] == 1) == n_sm, name


def test_training_curve_reads_the_events_in_dollars(outputs) -> None:
    from hislo.agents.report.page import _eval_curve
    from hislo.agents.report.sources import read_source

    steps, cost = _eval_curve(read_source(outputs["run"]))  # type: ignore[misc]
    # -return x cost_scale (the env's default, 1000 $ a unit); reward_scale does not enter.
    np.testing.assert_allclose(steps, [0, 2048, 4096])
    np.testing.assert_allclose(cost, [9.0e5, 8.0e5, 7.5e5], rtol=1e-6)


# -- hislo report --------------------------------------------------------------------------------
def report_command(capsys, *args: str) -> tuple[int, str]:  # type: ignore[no-untyped-def]
    """``hislo report ...`` in this process (the command's own code path, without a new
    interpreter's imports): its exit code and stderr."""
    from hislo.agents.cli import main

    capsys.readouterr()
    code = main(["report", *args])
    return code, capsys.readouterr().err


def test_report_rebuilds_the_page_evaluate_wrote(outputs, tmp_path, capsys) -> None:
    copy = tmp_path / outputs["evaluation"].name
    shutil.copytree(outputs["evaluation"], copy)
    written = (copy / "report.html").read_bytes()
    (copy / "report.html").unlink()
    assert report_command(capsys, str(copy))[0] == 0
    assert (copy / "report.html").read_bytes() == written


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (lambda r: r.pop("schema_version"), "older hislo-gym"),
        (lambda r: r.update(schema_version=99), "update hislo-gym"),
        (lambda r: r.update(schema_version=1), "version 1"),
        (lambda r: r.pop("traces"), "'traces'"),
    ],
)
def test_report_refuses_json_of_another_version_by_name(  # type: ignore[no-untyped-def]
    outputs, tmp_path, capsys, change, named
) -> None:
    d = tmp_path / "old"
    shutil.copytree(outputs["evaluation"], d)
    (d / "report.html").unlink()
    report = json.loads((d / "report.json").read_text())
    change(report)
    (d / "report.json").write_text(json.dumps(report))
    code, err = report_command(capsys, str(d))
    assert code == 2, err
    assert named in err and "report.json" in err
    assert not (d / "report.html").exists() and not list(d.glob(".*tmp*"))


def test_a_plans_page_says_what_the_loop_admitted_and_what_the_declared_model_costs(
    outputs, tmp_path, capsys
) -> None:
    """hislo report on a plan folder: the loop's effects and the plan's model first, the price
    of the declared model with its interval, the evaluation; a plan.json of version 1 (before
    ``schema_version``) is refused, naming the command that rebuilds it."""
    d = tmp_path / "plan"
    shutil.copytree(outputs["plan"], d)
    assert report_command(capsys, str(d))[0] == 0
    page = (d / "report.html").read_text()
    plan = json.loads((d / "plan.json").read_text())
    for effect in plan["loop"]["effects_added"]:
        assert effect["name"] in page
    low, high = plan["cost_of_the_declared_model"]["ci95"]
    assert f"${low:,.0f}, ${high:,.0f}" in page and 'href="loop/report.html"' in page
    assert page.index('id="plan"') < page.index('id="headline"') < page.index('id="policy"')
    plan["version"] = plan.pop("schema_version")
    (d / "plan.json").write_text(json.dumps(plan))
    (d / "report.html").unlink()
    code, err = report_command(capsys, str(d))
    assert code == 2 and "older hislo-gym" in err and "hislo plan LOG --out DIR" in err
    assert not (d / "report.html").exists()


def test_report_refuses_an_old_loop_report_and_a_folder_of_nothing(  # type: ignore[no-untyped-def]
    outputs, tmp_path, capsys
) -> None:
    d = tmp_path / "loop"
    shutil.copytree(outputs["loop"], d)
    report = json.loads((d / "report.json").read_text())
    for key in ("schema", "schema_version", "residuals"):
        report.pop(key)
    (d / "report.json").write_text(json.dumps(report))
    code, err = report_command(capsys, str(d))
    assert code == 2 and "hislo loop" in err and "older" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("nothing here\n")
    code, err = report_command(capsys, str(empty))
    assert code == 2
    for known in ("report.json", "dp.json", "plan.json", "comparison/report.json"):
        assert known in err
    assert sorted(p.name for p in empty.iterdir()) == ["notes.txt"]
    code, err = report_command(capsys, str(tmp_path / "missing"))
    assert code == 2 and "not a directory" in err


@pytest.mark.parametrize("kind", ["loop", "plan"])
def test_report_of_the_loop_or_a_plan_runs_without_gymnasium_or_torch(
    outputs, tmp_path, kind
) -> None:
    """A planner reading the loop's or a plan's output needs neither the environments nor
    torch."""
    d = tmp_path / kind
    shutil.copytree(outputs[kind], d)
    # Not installed: a finder that refuses them (sys.modules[name] = None would leave a None
    # that scipy's array-API check trips over, which an uninstalled torch never does).
    code = (
        "import sys\n"
        "class NotInstalled:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('gymnasium', 'torch', 'stable_baselines3', 'mujoco',"
        " 'dm_control'):\n"
        "            raise ImportError(f'No module named {name!r}')\n"
        "sys.meta_path.insert(0, NotInstalled())\n"
        "from hislo.agents.cli import main\n"
        f"sys.exit(main(['report', {str(d)!r}, '--out', {str(tmp_path / 'page.html')!r}]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-800:]
    assert (tmp_path / "page.html").stat().st_size > 1_000_000  # plotly.js is inlined


def test_evaluate_dp_and_loop_write_their_page(outputs) -> None:
    """Each command's page, self-contained: no script, style or image fetched from anywhere."""
    for kind in ("evaluation", "fleet", "loop", "dp"):
        page = (outputs[kind] / "report.html").read_text()
        assert page.startswith("<!DOCTYPE html>"), kind
        for fetch in ("<script src", "<link", "<img", "@import", "url(http"):
            assert fetch not in page, (kind, fetch)


# -- in a real browser ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def chromium():  # type: ignore[no-untyped-def]
    from hislo.agents.report.browser import chromium_missing, open_chromium

    why = chromium_missing()
    if why is not None:
        pytest.skip(why)
    driver = open_chromium()
    yield driver
    driver.quit()


EXPECTED = {
    "evaluation": {
        "fig-headline", "fig-cost-breakdown", "fig-cost-distribution", "fig-paired-differences",
        "fig-life",
    },
    "fleet": {
        "fig-headline", "fig-cost-breakdown", "fig-cost-distribution", "fig-paired-differences",
        "fig-bays", "fig-fleet-time", "fig-fleet-pi",
    },
    "dp": {
        "fig-headline", "fig-cost-breakdown", "fig-cost-distribution", "fig-paired-differences",
        "fig-life", "fig-policy-maps",
    },
    "run": {"fig-training", "fig-headline", "fig-cost-breakdown", "fig-life"},
    "loop": {"fig-residuals"},
    "plan": {
        "fig-headline", "fig-cost-breakdown", "fig-cost-distribution", "fig-paired-differences",
        "fig-policy-maps",
    },
}  # fmt: skip
PER_POLICY = {"fig-headline", "fig-cost-distribution", "fig-life", "fig-bays", "fig-fleet-time",
              "fig-fleet-pi"}  # fmt: skip
"""Figures that draw every policy: one trace each (not counting action markers)."""


def not_blank(png: Path) -> bool:
    import matplotlib.image

    pixels = matplotlib.image.imread(str(png))[..., :3]
    ink = (pixels < 0.9).any(axis=-1).mean()  # share of pixels that are not near white
    return bool(ink > 0.02 and pixels.std() > 0.05)


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_page_draws_in_headless_chromium(chromium, outputs, kind, tmp_path) -> None:
    from hislo.agents.report.browser import console_errors, read_page, screenshot

    d = outputs[kind]
    page = d / "report.html"
    if kind in ("run", "plan"):
        run("report", str(d))  # the command a user runs on the folder, end to end
    console_errors(chromium)  # a clean log before this page
    figures = {f["id"]: f for f in read_page(chromium, page)}
    assert console_errors(chromium) == []
    assert EXPECTED[kind] <= set(figures), sorted(figures)
    assert all(f["drawn"] for f in figures.values())
    report_json = d / ("dp.json" if kind == "dp" else "report.json")
    if kind == "run":
        report_json = d / "comparison" / "report.json"
    if kind != "loop":
        evaluation = json.loads((d / "plan.json" if kind == "plan" else report_json).read_text())
        policies = list(evaluation.get("evaluation", evaluation)["per_episode"])
        for fid in EXPECTED[kind] & PER_POLICY:
            lines = [
                t["meta"]["policy"]
                for t in figures[fid]["traces"]
                if t["meta"] and "policy" in t["meta"] and t["meta"].get("role") is None
            ]
            per = len(lines) // len(policies)
            assert per >= 1 and sorted(lines) == sorted(policies * per), (fid, lines)
        diffs = [t["meta"]["policy"] for t in figures["fig-paired-differences"]["traces"]]
        assert sorted(diffs) == sorted(p for p in policies if p != "fixed-sm-40")
    else:
        roles = {(t["meta"]["role"], t["meta"]["part"]) for t in figures["fig-residuals"]["traces"]}
        assert {("before", "fit"), ("after", "fit"), ("before", "test"), ("after", "test")} <= roles
    if kind == "run":
        roles = [t["meta"].get("role") for t in figures["fig-training"]["traces"]]
        assert roles.count("training") == 1 and roles.count("level") >= 2
        assert figures["fig-training"]["traces"][0]["points"] == 3
    shot = screenshot(chromium, tmp_path / f"{kind}.png")
    assert shot.stat().st_size > 10_000 and not_blank(shot)
