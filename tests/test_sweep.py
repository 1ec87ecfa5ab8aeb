"""``hislo sweep``: the sweep YAML validated like the PPO config, and the smoke sweep end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hislo.agents.cli import main
from hislo.agents.ppo_config import load_ppo_config
from hislo.agents.sweep import Sweep
from tests.conftest import REPO

SMOKE = REPO / "configs" / "sweep-smoke.yaml"


def _sweep_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {REPO / 'configs' / 'ppo.yaml'}\n" + body)
    return path


def test_smoke_config_has_four_trials() -> None:
    sweep = Sweep(SMOKE)
    assert sweep.config.n_trials() == 4
    trial = sweep.trial_config({"seed": 1, "scenario": "dear-service"})
    assert trial.seed == 1 and trial.n_timesteps == 512
    # Scenario env_kwargs go on top of the overrides', and those on the base's, key by key.
    assert trial.env_kwargs == {
        "observe_trend": True,
        "horizon_h": 2000,
        "costs": {"cost_sm": 3000.0},
    }


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("grid: {seed: [0]}\nsearchalg: optuna\n", "searchalg"),
        ("grid: {sede: [0, 1]}\n", "unknown PPO config key(s) sede"),
        ("grid: {env_kwargs: [{}]}\n", "env_kwargs vary through `scenarios`"),
        ("grid: {n_epochs: [5, 0]}\n", "n_epochs"),
        ("grid: {seed: []}\n", "grid.seed"),
        ("search: {learning_rate: {uniform: [1e-3, 1e-4]}}\n", "low must be below high"),
        ("search: {ent_coef: {uniform: [0, 1], choice: [0]}}\n", "exactly one of"),
        ("search: {gamma: {uniform: [0.9, 1.5]}}\n", "gamma"),
        ("grid: {seed: [0, 1]}\nsearch_alg: optuna\n", "does not go with search_alg: optuna"),
        ("search_alg: optuna\n", "needs a `search` space"),
        ("scenarios: {odd: {costs: {cost_sn: 1.0}}}\n", "cost_sn"),
        ("overrides: {n_envz: 2}\n", "n_envz"),
    ],
)
def test_bad_sweep_config_fails_by_name(tmp_path, capsys, body, message) -> None:
    out = tmp_path / "out"
    code = main(["sweep", str(_sweep_file(tmp_path, body)), "--out", str(out)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_sweep_refuses_a_used_folder_and_an_empty_resume(tmp_path, capsys) -> None:
    used = tmp_path / "used"
    used.mkdir()
    (used / "something").write_text("x")
    assert main(["sweep", str(SMOKE), "--out", str(used)]) == 2
    assert "add --resume" in capsys.readouterr().err
    assert main(["sweep", str(SMOKE), "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "holds no sweep" in capsys.readouterr().err


@pytest.mark.slow
def test_smoke_sweep_end_to_end_and_resume(tmp_path) -> None:
    """The shipped smoke sweep with one seed (its two scenarios: two trials; the shipped four
    are counted above), end to end on Ray, then resumed."""
    pytest.importorskip("ray")
    text = SMOKE.read_text().replace("base: ppo.yaml", f"base: {REPO / 'configs' / 'ppo.yaml'}")
    assert "  seed: [0, 1]\n" in text
    smoke = tmp_path / "smoke.yaml"
    smoke.write_text(text.replace("  seed: [0, 1]\n", "  seed: [0]\n"))
    out = tmp_path / "sweep"
    argv = ["sweep", str(smoke), "--num-cpus", "2", "--out", str(out), "--json"]
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    rows = results["trials"]
    assert len(rows) == 2 and all(r["status"] == "done" for r in rows)
    assert {(r["params"]["seed"], r["params"]["scenario"]) for r in rows} == {
        (0, c) for c in ("default", "dear-service")
    }
    for r in rows:
        run = Path(r["run_dir"])
        assert (run / "comparison" / "report.json").is_file()
        assert list((run / "ppo_1").glob("events.out.tfevents.*"))
        assert r["cost_ratio"] > 0
    assert results["best"]["cost_ratio"] == min(r["cost_ratio"] for r in rows)
    best = load_ppo_config(out / "best-ppo.yaml")  # a ready train.py config
    assert best.n_timesteps == 512
    assert (out / "cost_ratio.png").read_bytes()[:4] == b"\x89PNG"
    assert "| trial |" in (out / "results.md").read_text()
    # --resume of a finished sweep re-runs nothing and reports the same trials.
    assert main([*argv, "--resume"]) == 0
    again = json.loads((out / "results.json").read_text())
    assert again["trials"] == rows
    assert all(
        len((Path(r["run_dir"]) / "command.txt").read_text().splitlines()) == 1 for r in rows
    )


def test_sweep_help(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["sweep", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "usage: hislo sweep" in text and "--resume" in text and "--num-cpus" in text
