"""The `hislo` command end to end, in a subprocess as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import TABLE_5_1

HISLO = [sys.executable, "-m", "hislo.agents.cli"]
SUBCOMMANDS = [
    "fit-ageing", "fleet", "wbv", "simulate", "life", "evaluate", "loop", "dp", "report"
]  # fmt: skip


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*HISLO, *args], capture_output=True, text=True, check=check, timeout=300)


def test_help_lists_every_subcommand() -> None:
    out = run("--help").stdout
    for name in SUBCOMMANDS:
        assert name in out


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_subcommand_help(name, capsys) -> None:
    # In this process: the parser is what --help prints (the console path is the test above).
    from hislo.agents.cli import main

    with pytest.raises(SystemExit) as done:
        main([name, "--help"])
    assert done.value.code == 0
    assert "usage: hislo " + name in capsys.readouterr().out


def test_fit_ageing_end_to_end(tmp_path) -> None:
    out_dir = tmp_path / "fit"
    res = run(
        "fit-ageing",
        str(TABLE_5_1),
        "--holdout-last",
        "1",
        "--repeats",
        "2",
        "--out",
        str(out_dir),
        "--json",
    )
    report = json.loads(res.stdout)
    assert set(report) >= {"params", "points", "rmse_fit", "rmse_holdout"}
    assert len(report["points"]) == 4 and report["points"][-1]["held_out"] is True
    assert json.loads((out_dir / "fit.json").read_text())["params"] == report["params"]
    assert (out_dir / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = run("fit-ageing", str(TABLE_5_1), "--method", "least-squares").stdout
    assert "measured" in table and "0.998590" in table


@pytest.mark.parametrize(
    ("content", "message"),
    [("t_h,event,pi\n40,sm,2\n", "line 2, column pi"), ("x,y\n1,2\n", "missing column")],
)
def test_fit_ageing_bad_log_exits_2_and_writes_nothing(tmp_path, content, message) -> None:
    log = tmp_path / "bad.csv"
    log.write_text(content)
    out_dir = tmp_path / "out"
    res = run("fit-ageing", str(log), "--out", str(out_dir), check=False)
    assert res.returncode == 2
    assert message in res.stderr and str(log) in res.stderr
    assert not out_dir.exists()


def test_bad_arguments_exit_2() -> None:
    assert run("fit-ageing", str(TABLE_5_1), "--holdout-last", "-1", check=False).returncode == 2
    res = run("fit-ageing", str(TABLE_5_1), "--holdout-last", "9", check=False)
    assert res.returncode == 2 and "hold out between 0 and 3" in res.stderr
    assert run("fleet", "--trucks", "0", check=False).returncode == 2


def test_fleet_json_and_bad_config(tmp_path) -> None:
    report = json.loads(run("fleet", "--trucks", "20", "--years", "1", "--json").stdout)
    assert report["years"][0]["pi_mean"] == 1.0 and 0.9 < report["years"][1]["pi_mean"] < 1.0
    bad = tmp_path / "ageing.yaml"
    bad.write_text("shock_rat: 1\n")
    res = run("fleet", "--config", str(bad), "--years", "1", check=False)
    assert res.returncode == 2 and "`shock_rat`" in res.stderr


def test_ageing_commands_run_without_gymnasium_torch_or_mujoco(tmp_path) -> None:
    """The extras stay optional: with gymnasium, torch and MuJoCo made unimportable, the whole
    parser builds and ``fit-ageing`` runs end to end."""
    code = (
        "import sys\n"
        "for name in ('gymnasium', 'torch', 'stable_baselines3', 'mujoco', 'dm_control'):\n"
        "    sys.modules[name] = None  # import fails\n"
        "from hislo.agents.cli import build_parser, main\n"
        "build_parser()\n"
        f"sys.exit(main(['fit-ageing', {str(TABLE_5_1)!r}, '--method', 'least-squares',"
        f" '--out', {str(tmp_path / 'fit')!r}]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-800:]
    assert (tmp_path / "fit").is_dir()
