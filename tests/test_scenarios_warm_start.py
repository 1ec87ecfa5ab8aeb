"""Cost scenarios (configs/scenarios/) and the behaviour-cloning warm start."""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import pytest

import hislo.envs  # noqa: F401  (registers the environments)
from hislo.envs.config import EnvConfig
from hislo.sims.io import read_yaml_mapping
from tests.conftest import REPO

SCENARIOS = REPO / "configs" / "scenarios"
ENV_ID = "hislo.envs:hislo/StrutMaintenance-v0"


@pytest.mark.parametrize("name", ["default", "production-first", "health-first"])
def test_each_scenario_is_a_full_env_config(name) -> None:
    kwargs = read_yaml_mapping(SCENARIOS / f"{name}.yaml")
    for env_id in ("hislo/StrutMaintenance-v0", "hislo/StrutMaintenanceInterval-v0"):
        env = gym.make(f"hislo.envs:{env_id}", **kwargs)
        env.reset(seed=0)
        env.step(0)
    # Every money and time figure is written out, none left to a default.
    assert set(kwargs["costs"]) == set(inspect.signature(type(env.unwrapped.sim.costs)).parameters)


def test_default_scenario_is_the_env_defaults() -> None:
    kwargs = read_yaml_mapping(SCENARIOS / "default.yaml")
    defaults = {
        k: f.default for k, f in EnvConfig.model_fields.items() if k in kwargs and k != "costs"
    }
    assert {k: v for k, v in kwargs.items() if k != "costs"} == defaults
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0")
    assert kwargs["costs"] == env.unwrapped.sim.costs.__dict__


def test_health_first_prices_daily_vdv_and_default_does_not() -> None:
    """With the haul-road background the daily VDV crosses the EU action value, so the
    health-first scenario's exposure term is not zero; HISLO alone never crosses it."""

    def vdv_days(kwargs: dict) -> tuple[int, int, float]:
        env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", **kwargs)
        env.reset(seed=1)
        days = above = 0
        exposure = 0.0
        for _ in range(30):  # 240 working hours: 30 operator days
            *_, info = env.step(0)
            days += info["days"]
            above += info["days_vdv_above_action"]
            exposure += info["reward_exposure"]
        return days, above, exposure

    days, above, exposure = vdv_days(read_yaml_mapping(SCENARIOS / "health-first.yaml"))
    assert days == 30 and above == 30 and exposure < 0
    days, above, _ = vdv_days(read_yaml_mapping(SCENARIOS / "default.yaml"))
    assert days == 30 and above == 0


def test_behaviour_cloning_learns_the_teachers_schedule() -> None:
    """A student cloned from fixed-sm-40 (a function of hours since SM and pending shocks, both
    observed) takes the teacher's action almost everywhere, and its critic learns the returns."""
    from stable_baselines3 import PPO

    from hislo.agents.warm_start import behaviour_clone, collect_demonstrations

    kwargs = {"horizon_h": 1_500, "start_age_max_h": 1_000}
    demos = collect_demonstrations(
        "fixed-sm-40", "hislo.envs:hislo/StrutMaintenance-v0", kwargs, 6, 7, 1.0, 0.01
    )
    assert demos.failures == 0 and len(demos.actions) == len(demos.returns) > 300
    assert set(np.unique(demos.actions)) >= {0, 1}  # operate and SM at least
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", **kwargs)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    before = float(np.var(demos.returns))
    fit = behaviour_clone(model, demos, epochs=150, batch_size=256, learning_rate=3e-3)
    assert fit["agreement"] > 0.97, fit
    assert fit["value_mse"] < 0.2 * before, (fit, before)


def test_seed_summary_iqm_and_interval(tmp_path) -> None:
    """IQM is the mean of the middle half (one failed seed does not move it), its interval
    covers it, and a run without its report is named."""
    import json

    from hislo.agents.seeds import iqm, seed_summary
    from hislo.sims.errors import HisloInputError

    assert iqm(np.array([0.95, 0.96, 0.97, 0.98, 3.0])) == pytest.approx(0.97)
    runs = []
    for i, ratio in enumerate([0.99, 0.98, 0.97, 1.01, 2.5]):
        run = tmp_path / f"r{i}"
        (run / "comparison").mkdir(parents=True)
        report = {
            "seed": 1000,
            "policies": {
                "fixed-sm-40": {"total_cost": {"mean": 100.0}},
                "ppo:r": {"total_cost": {"mean": 100.0 * ratio}},
            },
            "paired_vs_fixed_sm_40": {
                "ppo:r": {
                    "total_cost": {
                        "mean_difference": 100 * (ratio - 1),
                        "ci95": [100 * (ratio - 1) - 0.5, 100 * (ratio - 1) + 0.5],
                    }
                }
            },
        }
        (run / "comparison" / "report.json").write_text(json.dumps(report))
        runs.append(run)
    summary = seed_summary(runs, reps=2_000)
    assert summary["iqm"] == pytest.approx((0.98 + 0.99 + 1.01) / 3)
    lo, hi = summary["iqm_ci95"]
    assert lo <= summary["iqm"] <= hi and hi < 2.5
    assert summary["seeds_cheaper_with_ci"] == 3
    with pytest.raises(HisloInputError, match="r9"):
        seed_summary([*runs, tmp_path / "r9"])
    # Below five seeds: the mean and a t-interval over seeds, not an IQM that trims nothing.
    few = seed_summary(runs[:3], reps=2_000)
    assert few["statistic"] == "mean" and summary["statistic"] == "IQM"
    assert few["iqm"] == pytest.approx(np.mean([0.99, 0.98, 0.97]))
    assert few["iqm_ci95"][0] < 0.97 and few["iqm_ci95"][1] > 0.99  # t with 2 dof is wide


def test_batched_demonstrations_are_the_single_env_episodes() -> None:
    """An observation-only teacher runs all its episodes in one batched core: the same
    observations, actions and returns as each episode run alone in a gymnasium env."""
    from hislo.agents.baselines import fixed_sm_40
    from hislo.agents.warm_start import collect_demonstrations

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    kwargs = {"horizon_h": 1_200, "start_age_max_h": 800, "strut_model": "linear"}
    demos = collect_demonstrations("fixed-sm-40", env_id, kwargs, 3, 11, 0.99, 0.01)
    teacher = fixed_sm_40()
    env = gym.make(env_id, **kwargs)
    obs_all, act_all, ret_all = [], [], []
    for e in range(3):
        obs, _ = env.reset(seed=11 + e)
        rewards, done = [], False
        while not done:
            a = int(teacher.predict(obs)[0])
            obs_all.append(obs)
            act_all.append(a)
            obs, r, term, trunc, _ = env.step(a)
            rewards.append(r * 0.01)
            done = term or trunc
        running, returns = 0.0, []
        for r in reversed(rewards):
            running = r + 0.99 * running
            returns.append(running)
        ret_all += returns[::-1]
    np.testing.assert_array_equal(demos.observations, np.array(obs_all))
    np.testing.assert_array_equal(demos.actions, act_all)
    np.testing.assert_allclose(demos.returns, ret_all, rtol=1e-6)


def test_dagger_round_records_the_teachers_labels_on_the_students_states() -> None:
    from sb3_contrib import MaskablePPO

    from hislo.agents.baselines import fixed_sm_40
    from hislo.agents.warm_start import collect_demonstrations

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    kwargs = {"horizon_h": 1_200, "strut_model": "linear"}
    env = gym.make(env_id, **kwargs)
    student = MaskablePPO("MlpPolicy", env, seed=3, device="cpu")
    taught = collect_demonstrations("fixed-sm-40", env_id, kwargs, 4, 5, 1.0, 1.0)
    dagger = collect_demonstrations("fixed-sm-40", env_id, kwargs, 4, 5, 1.0, 1.0, student)
    labels = fixed_sm_40().predict(dagger.observations)[0]
    np.testing.assert_array_equal(dagger.actions, labels)  # the teacher labelled every state
    # the untrained student acted: its states are not the teacher's own episodes
    assert dagger.observations.shape != taught.observations.shape or not np.array_equal(
        dagger.observations, taught.observations
    )
    with pytest.raises(ValueError, match="true state"):
        collect_demonstrations("optimal", env_id, {"horizon_h": 200}, 1, 5, 1.0, 1.0, student)


def test_the_interval_certainty_equivalent_teaches_a_student_by_dagger() -> None:
    """The interval env's teacher reads one observation (no memory), so its labels of the
    states a student visited are its actions on those observations (the episodes start new,
    where the start's reading and the estimate after an SM agree), all valid intervals."""
    from stable_baselines3 import PPO

    from hislo.agents.policies import load_policy
    from hislo.agents.warm_start import collect_demonstrations

    env_id = "hislo.envs:hislo/StrutMaintenanceInterval-v0"
    kwargs = {"horizon_h": 2_000}
    student = PPO("MlpPolicy", gym.make(env_id, **kwargs), seed=3, device="cpu")
    dagger = collect_demonstrations("certainty-equivalent", env_id, kwargs, 4, 5, 1.0, 1.0, student)
    _, teacher = load_policy("certainty-equivalent", kwargs, env_id)
    np.testing.assert_array_equal(dagger.actions, teacher.predict(dagger.observations)[0])
    # the loaded teacher (train.py loads it once for all rounds) says the same
    again = collect_demonstrations(teacher, env_id, kwargs, 4, 5, 1.0, 1.0, student)
    np.testing.assert_array_equal(again.observations, dagger.observations)
    np.testing.assert_array_equal(again.actions, dagger.actions)
    assert set(np.unique(dagger.actions)) <= set(range(5))


def test_cost_sensitive_cloning_avoids_the_costly_mistake() -> None:
    """Where the student cannot tell two states apart (the same observation), cross-entropy
    takes the teacher's majority action; with regrets it takes the action whose mistakes cost
    less: 99 % of labels say operate (wrong by $5 elsewhere), 1 % say SM (operate there
    costs $50,000)."""
    from stable_baselines3 import PPO

    from hislo.agents.warm_start import Demonstrations, behaviour_clone

    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", horizon_h=400)
    n = 2_000
    actions = np.zeros(n, dtype=np.int64)
    actions[::100] = 1  # SM
    regrets = np.full((n, 4), 1e5, dtype=np.float32)  # CM and rebuild: far dearer
    # operate where SM is due: not priced by the teacher's DP (inf), so at the cap
    regrets[:, :2] = np.where(actions[:, None] == 1, [np.inf, 0.0], [0.0, 5.0])
    regrets[:, 2] = np.nan  # masked: nothing pending
    demos = Demonstrations(
        np.full((n, 6), 0.3, dtype=np.float32), actions, np.zeros(n, np.float32), 1, 0
    )
    costed = Demonstrations(**{**demos.__dict__, "regrets": regrets})

    def clone(d: Demonstrations, regret_scale: float | None) -> tuple[int, dict[str, float]]:
        model = PPO("MlpPolicy", env, seed=0, device="cpu")
        fit = behaviour_clone(
            model,
            d,
            40,
            batch_size=500,
            learning_rate=3e-3,
            regret_scale=regret_scale,
            regret_cap=5e4,
        )
        return int(model.predict(d.observations[:1], deterministic=True)[0][0]), fit

    # Per nat of cross-entropy $100: the loss is -0.99 log p0 - 0.01 log p1 + 5 p0 +
    # 0.0495 p1, least at p1 = 0.8.
    assert clone(demos, None)[0] == 0
    action, fit = clone(costed, 100.0)
    assert action == 1
    assert fit["regret_of_choice"] == pytest.approx(0.99 * 5.0, rel=1e-6)
    with pytest.raises(ValueError, match="regrets=True"):
        behaviour_clone(PPO("MlpPolicy", env, device="cpu"), demos, 1, regret_scale=1.0)
    with pytest.raises(ValueError, match="finite"):
        behaviour_clone(PPO("MlpPolicy", env), costed, 1, regret_scale=1.0, regret_cap=np.inf)
    with pytest.raises(ValueError, match="with regrets and without"):
        demos.merged(costed)
    from hislo.agents.warm_start import collect_demonstrations

    with pytest.raises(ValueError, match="does not price"):
        collect_demonstrations("fixed-sm-40", ENV_ID, {"horizon_h": 80}, 1, 0, 1, 1, regrets=True)
