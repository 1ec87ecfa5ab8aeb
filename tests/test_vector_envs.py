"""Native vector environments: N batched trucks are N single environments, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hislo.envs import TRUCK_ENV_IDS, make_sb3_vec_env
from hislo.envs.sb3_vec_env import StrutMaintenanceSB3VecEnv
from hislo.envs.vector import StrutMaintenanceVectorEnv

SHORT = {"horizon_h": 600}  # several episodes per truck in a few hundred steps: resets are tested
# Trucks that fail within an episode and start at different ages, so that episodes end by
# failure as well as by the horizon, and on different steps for different trucks (partial
# resets). The interval framing's rule rebuilds a little above its floor, so both happen.
FAILING = SHORT | {"start_age_max_h": 400, "pi_floor": 0.95}
REBUILDING = {"pi_floor": 0.97, "rebuild_pi": 0.975}


# The observed trend (per-shift env only) is memory per truck: it must survive batching and
# resets too.
VARIANTS = [(e, m) for e in TRUCK_ENV_IDS for m in ("hydropneumatic", "linear")]
VARIANTS.append(("hislo/StrutMaintenance-v0", "hydropneumatic+trend"))


@pytest.mark.parametrize(("env_id", "variant"), VARIANTS)
def test_gymnasium_vector_env_equals_single_envs_bit_for_bit(env_id, variant) -> None:
    strut_model, _, trend = variant.partition("+")
    kwargs: dict[str, object] = {"strut_model": strut_model} | FAILING
    if trend:
        kwargs["observe_trend"] = True
    interval = "Interval" in env_id
    if interval:
        kwargs |= REBUILDING
    n, seed, steps = 4, 21, 750  # 3,000 truck-steps with random actions
    venv = gym.make_vec(
        f"hislo.envs:{env_id}", num_envs=n, vectorization_mode="vector_entry_point", **kwargs
    )
    assert isinstance(venv.unwrapped, StrutMaintenanceVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    singles = [gym.make(f"hislo.envs:{env_id}", **kwargs) for _ in range(n)]
    obs, info = venv.reset(seed=seed)
    single_obs = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack([o for o, _ in single_obs]))
    assert np.array_equal(info["pi"], [i["pi"] for _, i in single_obs])
    rng = np.random.default_rng(0)
    n_actions = venv.single_action_space.n
    # Per shift mostly operate (uniform actions rebuild so often that no truck fails).
    p = None if interval else [0.85, *([0.15 / (n_actions - 1)] * (n_actions - 1))]
    failures = horizons = rebuilds = 0
    end_steps = set()
    for step in range(steps):
        actions = rng.choice(n_actions, n, p=p)
        obs, reward, term, trunc, info = venv.step(actions)
        failures += int(term.sum())
        horizons += int(trunc.sum())
        rebuilds += int(info["n_rebuild"].sum())
        if (term | trunc).any():
            end_steps.add(step)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(int(actions[i]))
            assert (reward[i], term[i], trunc[i]) == (r, te, tr)
            if te or tr:
                np.testing.assert_array_equal(info["final_obs"][i], o)
                assert {k: info["final_info"][k][i] for k in inf} == inf
                assert {k for k in info["final_info"] if not k.startswith("_")} == set(inf)
                assert not info["_rms"][i]  # the step's info belongs to the ended episode
                o, reset_info = env.reset()
                assert info["pi"][i] == reset_info["pi"]
            else:
                assert {k: info[k][i] for k in inf} == inf
            np.testing.assert_array_equal(obs[i], o)
    assert {k for k in info if not k.startswith(("_", "final_"))} == set(inf)
    # Both ends were compared, and trucks ended on different steps (not all at once).
    assert failures >= n and horizons >= n
    assert len(end_steps) > (failures + horizons) / 2
    assert rebuilds > 0


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_sb3_vec_env_equals_dummy_vec_env_bit_for_bit(env_id) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    n, seed = 3, 5
    kwargs = SHORT | {"start_age_max_h": 400}  # random start ages at every auto-reset as well
    batched = make_sb3_vec_env(env_id, n, seed=seed, **kwargs)
    assert isinstance(batched, StrutMaintenanceSB3VecEnv)
    dummy = DummyVecEnv([lambda: gym.make(f"hislo.envs:{env_id}", **kwargs) for _ in range(n)])
    dummy.seed(seed)
    np.testing.assert_array_equal(batched.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(500):
        actions = rng.integers(0, batched.action_space.n, n)
        ob, rb, db, ib = batched.step(actions)
        od, rd, dd, idd = dummy.step(actions)
        np.testing.assert_array_equal(ob, od)
        np.testing.assert_array_equal(rb, rd)
        np.testing.assert_array_equal(db, dd)
        for x, y in zip(ib, idd, strict=True):
            if "terminal_observation" in y:
                ended += 1
                np.testing.assert_array_equal(
                    x.pop("terminal_observation"), y.pop("terminal_observation")
                )
            y.pop("episode", None)
            assert x == y
            assert x.get("TimeLimit.truncated") == y.get("TimeLimit.truncated")
    assert ended >= n


def test_sb3_vec_env_trains_ppo_a_few_steps() -> None:
    from stable_baselines3 import PPO

    env = make_sb3_vec_env("hislo/StrutMaintenance-v0", 8, seed=0, **SHORT)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps >= 256


def test_vector_env_bad_arguments_name_them() -> None:
    with pytest.raises(ValueError, match="unknown argument"):
        StrutMaintenanceVectorEnv(2, decision_hour=8)
    with pytest.raises(ValueError, match="num_envs"):
        StrutMaintenanceVectorEnv(0)
    env = StrutMaintenanceVectorEnv(2, **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown maintenance action"):
        env.step(np.array([0, 7]))
    with pytest.raises(ValueError, match="unknown environment id"):
        make_sb3_vec_env("CartPole-v1", 2)


def test_vector_reset_seeds_each_truck_and_age_option() -> None:
    env = StrutMaintenanceVectorEnv(3, **SHORT)
    obs_a, _ = env.reset(seed=[4, 5, 6])
    obs_b, _ = env.reset(seed=4)
    np.testing.assert_array_equal(obs_a, obs_b)
    _, info = env.reset(seed=0, options={"age_h": 200})
    assert np.all(info["age_h"] == 200)


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_batched_evaluation_equals_episode_by_episode(env_id) -> None:
    from hislo.agents.evaluate import make_env, run_episode, run_episodes
    from hislo.agents.policies import baselines_for

    policy = baselines_for(env_id, SHORT)["fixed-sm-40"]
    seeds = [1000, 1001, 1002]
    batched = run_episodes(f"hislo.envs:{env_id}", SHORT, policy, seeds, keep_trace=True)
    env = make_env(SHORT, f"hislo.envs:{env_id}")
    single = [run_episode(env, policy, s, keep_trace=(i == 0)) for i, s in enumerate(seeds)]
    assert batched == single


class _EveryKth:
    """A policy with a memory (steps since its last SM, per truck), as SB3's recurrent API
    threads it: SM every ``k``-th step."""

    def __init__(self, k: int) -> None:
        self.k = k

    def predict(self, obs, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
        steps = np.zeros(len(np.atleast_2d(obs)), dtype=int) if state is None else state
        steps = np.where(episode_start, 0, steps) + 1
        return np.where(steps % self.k == 0, 1, 0), steps


def test_policies_in_one_core_check_their_actions() -> None:
    """A policy's actions reach the core as given, so a fractional one is refused, not cut."""
    from hislo.agents.evaluate import run_policies

    class Fractional:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
            return np.full(len(obs), 1.5), None

    with pytest.raises(ValueError, match="whole-number"):
        run_policies("hislo.envs:hislo/StrutMaintenance-v0", SHORT, {"f": Fractional()}, [1, 2])


@pytest.mark.parametrize("env_id", TRUCK_ENV_IDS)
def test_policies_in_one_core_equal_each_policy_alone(env_id) -> None:
    """run_policies (every policy a block of one core) gives each policy's run_episodes, for
    the baselines (do-nothing's trucks fail early and idle along) and a policy with a memory."""
    from hislo.agents.evaluate import make_env, run_episode, run_policies
    from hislo.agents.policies import baselines_for

    full_id = f"hislo.envs:{env_id}"
    policies = dict(baselines_for(env_id, SHORT))
    if env_id == "hislo/StrutMaintenance-v0":
        policies |= {"every-3rd": _EveryKth(3), "every-7th": _EveryKth(7)}
    seeds = [7, 8, 9]
    together = run_policies(full_id, SHORT, policies, seeds, keep_trace=True)
    assert list(together) == list(policies)
    env = make_env(SHORT, full_id)
    for name, policy in policies.items():  # against each episode alone in a gymnasium env
        alone = [run_episode(env, policy, s, keep_trace=(i == 0)) for i, s in enumerate(seeds)]
        assert together[name] == alone, name
    lengths = {len(eps[0].trace["age_h"]) for eps in together.values()}
    assert len(lengths) > 1  # the blocks ended at different steps


def test_action_masks_mark_cm_only_with_a_pending_shock_and_match_the_observation() -> None:
    from hislo.envs.observation import maintenance_action_masks

    env = StrutMaintenanceVectorEnv(8, **SHORT)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_pending = seen_none = False
    for _ in range(200):
        masks = env.core.action_masks()
        pending = env.core.sim.state.pending_shocks.max(axis=1) > 0
        np.testing.assert_array_equal(masks[:, 2], pending)
        assert masks[:, [0, 1, 3]].all()
        np.testing.assert_array_equal(maintenance_action_masks(obs), masks)
        seen_pending |= bool(pending.any())
        seen_none |= bool((~pending).any())
        obs, *_ = env.step(rng.choice([0, 0, 0, 1], 8))
    assert seen_pending and seen_none  # both cases were exercised


def test_maskable_ppo_trains_on_the_batched_sb3_env() -> None:
    from sb3_contrib import MaskablePPO

    env = make_sb3_vec_env("hislo/StrutMaintenance-v0", 8, seed=0, **SHORT)
    model = MaskablePPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, seed=0)
    model.learn(256)
    assert model.num_timesteps >= 256


def test_gymnasiums_vector_api_loads_neither_sb3_nor_torch() -> None:
    """A Gymnasium user's vector env pays for Gymnasium alone (torch takes seconds to import)."""
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make_vec('hislo.envs:hislo/StrutMaintenance-v0', num_envs=2,"
        " vectorization_mode='vector_entry_point')\n"
        "env.reset(seed=0); env.step(env.action_space.sample())\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-800:]
    assert res.stdout.strip().splitlines()[-1] == "[]"
