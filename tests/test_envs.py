"""The Gymnasium environments: API checks, seeding, vector envs, properties, bad arguments."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hislo.envs
from hislo.envs import TRUCK_ENV_IDS

SHORT = {"horizon_h": 400}


def make(env_id: str, **kwargs):  # type: ignore[no-untyped-def]
    return gym.make(f"hislo.envs:{env_id}", **(SHORT | kwargs))


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(make(env_id).unwrapped)
    sb3_check_env(make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_observations_finite_and_inside_the_space(env_id) -> None:
    env = make(env_id)
    obs, _ = env.reset(seed=3)
    for _ in range(60):
        obs, reward, term, trunc, _info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        if term or trunc:
            obs, _ = env.reset()


def rollout(env_id: str, seed: int, actions: list[int], **kwargs) -> tuple[np.ndarray, list]:  # type: ignore[no-untyped-def]
    env = make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    trace, infos = [obs], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        trace.append(np.append(obs, r))
        infos.append(info)
        if term or trunc:
            break
    return np.concatenate(trace), infos


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_same_seed_same_trajectory_different_seeds_differ(env_id) -> None:
    actions = [0, 1, 0, 0, 2, 0, 1, 0, 0, 0] * 5
    if env_id.endswith("Interval-v0"):
        actions = [a % 5 for a in actions]
    a, _ = rollout(env_id, 7, actions)
    b, _ = rollout(env_id, 7, actions)
    c, _ = rollout(env_id, 8, actions)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_common_random_numbers_give_policies_the_same_shocks() -> None:
    kw = {"ageing": {"shock_rate_per_h": 0.05}}
    _, lazy = rollout("hislo/StrutMaintenance-v0", 11, [0] * 40, **kw)
    _, busy = rollout("hislo/StrutMaintenance-v0", 11, [1, 0, 2, 0] * 10, **kw)
    n = min(len(lazy), len(busy))  # the lazy truck may fail first
    assert n >= 10
    assert [i["shocks"] for i in lazy[:n]] == [i["shocks"] for i in busy[:n]]
    assert sum(i["shocks"] for i in busy) > 0


def test_truncation_at_the_horizon_reaches_sb3_as_a_time_limit() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: make("hislo/StrutMaintenance-v0", horizon_h=40)])
    venv.reset()
    for _ in range(5):
        _, _, dones, infos = venv.step(np.array([0]))
    assert dones[0] and infos[0]["TimeLimit.truncated"] is True
    assert "terminal_observation" in infos[0]


def test_failure_terminates_with_its_cost() -> None:
    env = make("hislo/StrutMaintenance-v0", pi_floor=0.999, horizon_h=2000)
    env.reset(seed=0)
    for _ in range(250):
        _, _, term, trunc, info = env.step(0)
        if term or trunc:
            break
    assert term and not trunc and info["cost_failure"] > 0


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode) -> None:
    venv = gym.make_vec(
        "hislo.envs:hislo/StrutMaintenance-v0", num_envs=2, vectorization_mode=mode, **SHORT
    )
    obs, _ = venv.reset(seed=0)
    obs, rewards, _term, _trunc, _infos = venv.step(np.array([1, 0]))
    assert obs.shape == (2, 6) and np.all(np.isfinite(rewards))
    venv.close()


def test_sb3_subprocess_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env(
        "hislo.envs:hislo/StrutMaintenance-v0",
        n_envs=2,
        vec_env_cls=SubprocVecEnv,
        env_kwargs=SHORT,
    )
    venv.reset()
    obs, _rewards, _dones, infos = venv.step(np.array([0, 1]))
    assert obs.shape == (2, 6) and "rms" in infos[0]
    venv.close()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(actions=st.lists(st.integers(0, 3), min_size=1, max_size=80), seed=st.integers(0, 10**6))
def test_random_actions_keep_everything_finite_and_hours_add_up(actions, seed) -> None:
    env = make("hislo/StrutMaintenance-v0", horizon_h=300, ageing={"shock_rate_per_h": 0.02})
    obs, _ = env.reset(seed=seed)
    hours = 0
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        assert np.isfinite(r) and env.observation_space.contains(obs)
        for key in (
            "cost_sm",
            "cost_cm",
            "cost_rebuild",
            "cost_downtime",
            "cost_failure",
            "downtime_h",
            "exposure",
        ):
            assert info[key] >= 0, key
        hours += info["hours"]
        assert hours == info["age_h"]
        if term or trunc:
            break


def test_interval_env_runs_the_chosen_interval_then_an_sm() -> None:
    env = make("hislo/StrutMaintenanceInterval-v0", ageing={"shock_rate_per_h": 0.0})
    env.reset(seed=0)
    _, _, _, _, info = env.step(3)  # 60 h
    assert info["hours"] == 60 and info["n_sm"] == 1 and info["n_cm"] == 0


def test_reset_options_and_render() -> None:
    env = make("hislo/StrutMaintenance-v0", horizon_h=5000, render_mode="rgb_array")
    _, info = env.reset(seed=1, options={"age_h": 1000})
    assert info["age_h"] == 1000 and info["pi"] < 1.0
    env.step(1)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="age_h"):
        env.reset(options={"age_h": 9999})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"age": 3})


def test_surrogate_envs_build_the_mujoco_truck_only_when_needed(monkeypatch) -> None:
    """Once its table is in memory, a surrogate env steps without building the MuJoCo truck
    (0.1-0.2 s each, and a baseline comparison makes dozens of envs); rendering builds it."""
    from hislo.sims.truck.model import Truck

    make("hislo/StrutMaintenance-v0").reset(seed=0)  # the table, in memory from here on
    built = []
    build = Truck.__init__

    def counting_init(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        built.append(1)  # whoever builds it (the sim, the surrogate's cache, the renderer)
        build(self, *args, **kwargs)

    monkeypatch.setattr(Truck, "__init__", counting_init)
    env = make("hislo/StrutMaintenance-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(1)
    assert built == []
    assert env.render().ndim == 3 and built == [1]


def test_observe_pi_adds_the_true_pi() -> None:
    env = make("hislo/StrutMaintenance-v0", observe_pi=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (7,) and obs[-1] == pytest.approx(info["pi"])


@pytest.mark.parametrize(
    ("env_id", "kwargs", "message"),
    [
        ("hislo/StrutMaintenance-v0", {"decision_hour": 8}, "unknown argument(s) decision_hour"),
        ("hislo/StrutMaintenance-v0", {"decision_hours": 0}, "`decision_hours` must be a positive"),
        ("hislo/StrutMaintenance-v0", {"decision_hours": 2.5}, "`decision_hours`"),
        ("hislo/StrutMaintenance-v0", {"w_wbv": -1.0}, "`w_wbv`"),
        ("hislo/StrutMaintenance-v0", {"costs": {"cost_sm": -5}}, "`cost_sm`"),
        ("hislo/StrutMaintenance-v0", {"costs": {"cost_smm": 5}}, "`costs`"),
        ("hislo/StrutMaintenance-v0", {"strut_model": "leaf"}, "`strut_model`"),
        ("hislo/StrutMaintenanceInterval-v0", {"sm_intervals_h": ()}, "`sm_intervals_h` is empty"),
        ("hislo/StrutMaintenanceInterval-v0", {"sm_intervals_h": (40, -2)}, "`sm_intervals_h`"),
    ],
)
def test_bad_arguments_fail_at_make_naming_them(env_id, kwargs, message) -> None:
    with pytest.raises(ValueError) as err:
        gym.make(f"hislo.envs:{env_id}", **kwargs)
    assert message in str(err.value)


def test_registered_on_import() -> None:
    assert all(i in gym.registry for i in hislo.envs.ENV_IDS)


def test_configs_env_yaml_holds_the_defaults() -> None:
    import yaml

    from hislo.envs.config import INTERVAL_ONLY, EnvConfig, defaults_yaml
    from hislo.sims.maintenance import Costs
    from tests.conftest import REPO

    text = (REPO / "configs" / "env.yaml").read_text()
    assert text == defaults_yaml(), "regenerate: python -m hislo.envs.config > configs/env.yaml"
    shipped = yaml.safe_load(text)
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", **shipped)  # loads as kwargs
    assert env.unwrapped.config.decision_hours == 8
    defaults = {
        k: f.default
        for k, f in EnvConfig.model_fields.items()
        if k not in ("framing", "costs", "ageing", "truck", *INTERVAL_ONLY)
    }
    assert {k: shipped[k] for k in defaults} == defaults
    assert shipped["costs"] == Costs().__dict__


def test_docstring_observation_table_is_the_public_layout() -> None:
    from hislo.envs.observation import markdown_table
    from hislo.envs.strut_maintenance import StrutMaintenanceEnv

    doc = StrutMaintenanceEnv.__doc__ or ""
    for row in markdown_table().splitlines():
        assert row in doc, row


def test_pre_age_in_jumps_equals_the_hourly_schedule() -> None:
    """Pre-ageing jumps to the next hour the schedule can act; the hourly loop is the reference:
    every counter equal, every loss equal to rounding."""
    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.ageing.process import AgeingProcess, FixedSchedule
    from hislo.sims.maintenance import pre_age

    cfg = AgeingConfig()
    ages = np.array([0, 1, 39, 40, 700, 2_500])
    hourly = AgeingProcess(cfg, [np.random.default_rng(s) for s in range(len(ages))])
    ref = hourly.new_state(len(ages))
    rule = FixedSchedule()
    for hour in range(int(ages.max())):
        acting = ages > hour
        hourly.advance(ref, acting.astype(np.int64))
        actions = rule(ref)
        actions[~acting] = 0
        hourly.apply(ref, actions)
    jumps = AgeingProcess(cfg, [np.random.default_rng(s) for s in range(len(ages))])
    state = jumps.new_state(len(ages))
    pre_age(jumps, state, ages)
    assert state.n_cm.sum() > 0 and state.n_sm.sum() > 0  # both rules acted
    for name, ref_value in vars(ref).items():
        value = getattr(state, name)
        if isinstance(ref_value, np.ndarray) and ref_value.dtype.kind == "f":
            np.testing.assert_allclose(value, ref_value, rtol=1e-12, atol=1e-15, err_msg=name)
        elif isinstance(ref_value, np.ndarray):
            np.testing.assert_array_equal(value, ref_value, err_msg=name)


def test_random_start_ages_lie_in_range_and_vary() -> None:
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", start_age_max_h=5_000)
    ages = [env.reset(seed=s)[1]["age_h"] for s in range(12)]
    assert all(0 <= a <= 5_000 for a in ages) and len(set(ages)) > 6
    assert env.reset(seed=0, options={"age_h": 77})[1]["age_h"] == 77  # the option wins
    with pytest.raises(ValueError, match="start_age_max_h"):
        gym.make("hislo.envs:hislo/StrutMaintenance-v0", start_age_max_h=-1)


def test_interval_env_observes_the_interval_it_worked() -> None:
    """Every interval step ends with an SM, so hours since SM would always be 0: the entry holds
    the hours from the last SM or CM to that SM: the chosen interval, or the hours since a CM
    within it (never more than the interval)."""
    from hislo.envs.observation import SM_SCALE_H, Obs

    env = gym.make("hislo.envs:hislo/StrutMaintenanceInterval-v0")
    env.reset(seed=3)
    intervals = env.unwrapped.config.sm_intervals_h
    full = cut = 0
    for step in range(200):
        a = step % len(intervals)
        obs, _, _, _, info = env.step(a)
        seen = round(float(obs[Obs.HOURS_SINCE_SM]) * SM_SCALE_H)
        assert 0 <= seen <= intervals[a]
        if info["n_cm"] == 0:
            assert seen == intervals[a]  # no CM in the interval: exactly the one chosen
            full += 1
        else:
            cut += 1
    assert full > 100 and cut > 0  # both cases were seen
