"""Configs validate at load: the shipped YAML equals the defaults, bad keys are named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hislo.sims.ageing.config import AgeingConfig, load_ageing_config
from hislo.sims.errors import HisloInputError
from tests.conftest import REPO


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_shipped_ageing_yaml_is_the_default_calibration() -> None:
    shipped = _flatten(load_ageing_config(REPO / "configs" / "ageing.yaml").model_dump())
    default = _flatten(AgeingConfig().model_dump())
    assert shipped.keys() == default.keys()
    for key, value in default.items():
        if isinstance(value, float):
            assert shipped[key] == pytest.approx(value, rel=2e-4), key
        else:
            assert shipped[key] == value, key


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("shock_rate: 0.01\n", "`shock_rate`: Extra inputs are not permitted"),
        ("shock_rate_per_h: fast\n", "`shock_rate_per_h`: Input should be a valid number"),
        ("shock_rate_per_h: -1\n", "`shock_rate_per_h`"),
        ("b: {value: 0.9}\n", "`b.value` must exceed 1"),
        ("a: {value: 1e-7, dist: gamma}\n", "`a.dist`"),
        ("preset: magic\n", "unknown maintenance-quality preset 'magic'"),
        ("preset: as_bad_as_old\nsm: {mode: renew}\n", "either `preset` or `sm`"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("a: [1\n", "not valid YAML"),
    ],
)
def test_bad_ageing_config_names_the_key(tmp_path, yaml_text, message) -> None:
    f = tmp_path / "ageing.yaml"
    f.write_text(yaml_text)
    with pytest.raises(HisloInputError) as err:
        load_ageing_config(f)
    assert str(f) in str(err.value)
    assert message in str(err.value)


def test_preset_expands_to_restorations() -> None:
    cfg = AgeingConfig.model_validate({"preset": "better_than_new"})
    assert cfg.sm.mode == "relative" and cfg.sm.amount.value == 1.5 and cfg.pi_max == 1.05


def test_shipped_truck_yaml_is_the_default_truck() -> None:
    from hislo.sims.truck.config import TruckConfig, load_truck_config

    shipped = _flatten(load_truck_config(REPO / "configs" / "truck.yaml").model_dump())
    default = _flatten(TruckConfig().model_dump())
    assert shipped == default


def test_ppo_config_reward_scale_and_training_only_env_kwargs() -> None:
    """A fixed reward scale refuses VecNormalize's reward scaling (which would undo it); the
    training-only kwargs reach the training envs, not the env the policy is judged on."""
    import numpy as np
    from pydantic import ValidationError
    from stable_baselines3.common.vec_env import DummyVecEnv

    import hislo.envs  # noqa: F401
    from hislo.agents.ppo_config import PPOConfig
    from hislo.agents.reward_scale import ScaleReward

    with pytest.raises(ValidationError, match="norm_reward: false"):
        PPOConfig(reward_scale=0.01)
    cfg = PPOConfig(
        reward_scale=0.01,
        normalize={"norm_reward": False},
        env_kwargs={"horizon_h": 800},
        train_env_kwargs={"start_age_max_h": 400},
    )
    assert cfg.training_env_kwargs() == {"horizon_h": 800, "start_age_max_h": 400}
    import gymnasium as gym

    def make() -> gym.Env:
        return gym.make("hislo.envs:hislo/StrutMaintenance-v0", horizon_h=800)

    raw, scaled = DummyVecEnv([make]), ScaleReward(DummyVecEnv([make]), 0.01)
    raw.seed(3)
    scaled.seed(3)
    raw.reset()
    scaled.reset()
    for action in (0, 1, 0, 3):
        _, r_raw, _, _ = raw.step(np.array([action]))
        _, r_scaled, _, _ = scaled.step(np.array([action]))
        np.testing.assert_allclose(r_scaled, 0.01 * r_raw, rtol=1e-12)


def _train_py(config: Path, run_dir: Path) -> subprocess.CompletedProcess[str]:
    """``train.py --config CONFIG --run-dir RUN_DIR`` in a subprocess, output captured."""
    cmd = [sys.executable, str(REPO / "train.py"), "--config", str(config)]
    cmd += ["--run-dir", str(run_dir)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)


def test_train_py_names_a_bad_training_only_kwarg(tmp_path) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("train_env_kwargs: {start_age_hours: 100}\n")
    proc = _train_py(cfg, tmp_path / "r")
    assert proc.returncode != 0
    assert "train_env_kwargs" in proc.stderr and "start_age_hours" in proc.stderr
    assert not (tmp_path / "r").exists()


def test_scenario_with_one_cost_changed_keeps_the_others() -> None:
    from hislo.agents.ppo_config import PPOConfig

    cfg = PPOConfig(
        env_config=REPO / "configs" / "scenarios" / "production-first.yaml",
        env_kwargs={"costs": {"cost_sm": 3000.0}},
    )
    costs = cfg.env_kwargs["costs"]
    assert costs["cost_sm"] == 3000.0
    assert costs["downtime_cost_per_h"] == 2000.0  # the scenario's, not the default 600
    assert cfg.env_config is not None and cfg.env_config.is_absolute()


def test_warm_start_needs_raw_rewards_and_a_known_teacher(tmp_path) -> None:
    from pydantic import ValidationError

    from hislo.agents.ppo_config import PPOConfig

    with pytest.raises(ValidationError, match="normalize: false"):
        PPOConfig(warm_start={}, normalize={"norm_obs": False, "norm_reward": True})
    cfg = tmp_path / "ws.yaml"
    cfg.write_text("normalize: false\nreward_scale: 0.01\nwarm_start: {teacher: fixed-sm-41}\n")
    proc = _train_py(cfg, tmp_path / "r")
    assert (
        proc.returncode == 2
        and "warm_start.teacher" in proc.stderr
        and "fixed-sm-40" in proc.stderr
    )
    assert not (tmp_path / "r").exists()
    # cost-sensitive cloning needs a teacher that prices its actions
    cfg.write_text(
        "normalize: false\nreward_scale: 0.01\n"
        "warm_start: {teacher: fixed-sm-40, regret_scale: 1000}\n"
    )
    proc = _train_py(cfg, tmp_path / "r")
    assert proc.returncode == 2 and "warm_start.regret_scale" in proc.stderr, proc.stderr
    assert "certainty-equivalent" in proc.stderr and not (tmp_path / "r").exists()
    cfg.write_text(  # plain PPO would take the CM the regret term leaves out as masked
        "normalize: false\nreward_scale: 0.01\nalgo: ppo\n"
        "warm_start: {teacher: certainty-equivalent, regret_scale: 1000}\n"
    )
    proc = _train_py(cfg, tmp_path / "r")
    assert proc.returncode == 2 and "maskable_ppo" in proc.stderr, proc.stderr
    for bad in ({"regret_scale": 0}, {"regret_scale": 1e3, "regret_cap": float("inf")}):
        with pytest.raises(ValidationError, match="regret_"):
            PPOConfig(warm_start=bad, normalize=False)


def test_target_kl_reaches_ppo_and_must_be_positive() -> None:
    from pydantic import ValidationError

    from hislo.agents.ppo_config import PPOConfig

    assert PPOConfig(target_kl=0.02).ppo_kwargs()["target_kl"] == 0.02
    assert PPOConfig().ppo_kwargs()["target_kl"] is None
    with pytest.raises(ValidationError, match="target_kl"):
        PPOConfig(target_kl=0)


@pytest.mark.parametrize("path", sorted((REPO / "configs").glob("ppo*.yaml")), ids=lambda p: p.name)
def test_every_shipped_ppo_config_loads_and_builds_its_env(path: Path) -> None:
    """Each training config in configs/ validates, is named after its file (so its runs are
    found by name), and its training env builds (the scenarios: test_scenarios_warm_start)."""
    from hislo.agents.ppo_config import load_ppo_config
    from hislo.envs.core import StrutMaintenanceCore
    from hislo.envs.ids import framing_of

    cfg = load_ppo_config(path)
    assert cfg.name == path.stem
    StrutMaintenanceCore.from_kwargs(1, framing=framing_of(cfg.env_id), **cfg.training_env_kwargs())


def test_a_ppo_config_starts_from_its_base(tmp_path) -> None:
    """``base:`` takes the other file's keys, this file's on top, mappings key by key; a base
    that leads back to itself or is missing is an error naming it."""
    from hislo.agents.ppo_config import load_ppo_config

    (tmp_path / "main.yaml").write_text(
        "n_envs: 8\nwarm_start: {teacher: certainty-equivalent, episodes: 4}\nnormalize: false\n"
    )
    (tmp_path / "child.yaml").write_text(
        "base: main.yaml\nwarm_start: {teacher: certainty-equivalent-carried}\n"
    )
    cfg = load_ppo_config(tmp_path / "child.yaml")
    assert cfg.n_envs == 8 and cfg.warm_start is not None
    assert (cfg.warm_start.teacher, cfg.warm_start.episodes) == ("certainty-equivalent-carried", 4)
    (tmp_path / "loop.yaml").write_text("base: loop.yaml\nn_envs: 2\n")
    with pytest.raises(HisloInputError, match="leads back to itself"):
        load_ppo_config(tmp_path / "loop.yaml")
    (tmp_path / "orphan.yaml").write_text("base: nowhere.yaml\n")
    with pytest.raises(HisloInputError, match=r"nowhere\.yaml"):
        load_ppo_config(tmp_path / "orphan.yaml")
    (tmp_path / "typo.yaml").write_text("base: main.yaml\nn_env: 2\n")
    with pytest.raises(HisloInputError, match="n_env"):
        load_ppo_config(tmp_path / "typo.yaml")


ENV_YAMLS = sorted(
    [
        REPO / "configs" / "env.yaml",
        REPO / "configs" / "fleet.yaml",
        *(REPO / "configs" / "scenarios").glob("*.yaml"),
    ]
)


@pytest.mark.parametrize("path", ENV_YAMLS, ids=lambda p: p.name)
def test_every_shipped_env_config_validates_as_its_env_takes_it(path: Path) -> None:
    """Each env-kwargs YAML in configs/ (the defaults, the fleet, every cost scenario) is a
    valid config of the envs it is for: a fleet file of the fleet, the others of both
    single-truck framings."""
    from hislo.envs.config import EnvConfig, FleetConfig
    from hislo.sims.io import read_yaml_mapping

    kwargs = read_yaml_mapping(path)
    if path.name.startswith("fleet"):
        FleetConfig.from_kwargs(kwargs, "fleet", path.name)
    else:
        framings = ("shift",) if "decision_hours" in kwargs else ("shift", "interval")
        for framing in framings:
            EnvConfig.from_kwargs(kwargs, framing, path.name)


@pytest.mark.parametrize("path", sorted((REPO / "configs").glob("ppo*.yaml")), ids=lambda p: p.name)
def test_a_runs_seed_sets_are_disjoint(path: Path) -> None:
    """Training, best-model evaluation, the final comparison, the warm start's teacher
    episodes and tuned-fixed's grid use seeds no other of them uses."""
    import inspect

    from hislo.agents.baselines import tune_fixed
    from hislo.agents.ppo_config import load_ppo_config

    sets = load_ppo_config(path).seed_sets()
    grid = inspect.signature(tune_fixed).parameters
    assert sets["tuned-fixed's grid"] == range(
        grid["seed"].default, grid["seed"].default + grid["episodes"].default
    )
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert not set(sets[a]) & set(sets[b]), (a, b)
