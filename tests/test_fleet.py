"""The fleet: a workshop shared by trucks (sims/workshop.py), its core and its two APIs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hislo.envs  # noqa: F401  (registers the environments)
from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FLEET_INFO_KEYS, FleetCore
from hislo.sims.workshop import IN_BAY, QUEUED, WORKING, bay_hours_per_shift, run_shift

FLEET_ID = "hislo.envs:hislo/FleetMaintenance-v0"
SMALL = {"n_trucks": 4, "n_bays": 1, "horizon_h": 400, "trucks_required": 3}


def test_gymnasium_and_sb3_checkers_pass() -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make(FLEET_ID, **SMALL).unwrapped)
    sb3_check_env(gym.make(FLEET_ID, **SMALL).unwrapped, warn=True)


def test_pettingzoo_parallel_api_test_passes_with_no_arguments() -> None:
    from pettingzoo.test import parallel_api_test

    from hislo.envs.fleet_parallel import FleetParallelEnv

    parallel_api_test(FleetParallelEnv(), num_cycles=30)
    parallel_api_test(FleetParallelEnv(**SMALL), num_cycles=60)


def _random_actions(rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
    choice = rng.choice(4, size=(steps, n), p=[0.8, 0.12, 0.05, 0.03])
    return np.stack([choice, rng.integers(0, 2, size=(steps, n))], axis=-1)


def test_the_same_seed_gives_the_same_numbers_through_both_apis_and_the_core() -> None:
    from hislo.envs.fleet_parallel import FleetParallelEnv

    actions = _random_actions(np.random.default_rng(5), SMALL["n_trucks"], 50)
    env = gym.make(FLEET_ID, **SMALL)
    obs, _ = env.reset(seed=11)
    gym_trace = [obs]
    for a in actions:
        obs, r, _, trunc, info = env.step(a.reshape(-1))
        gym_trace += [obs, np.array([r, info["cost_shortfall"], info["wait_bay_h"]])]
        if trunc:
            break
    par = FleetParallelEnv(**SMALL)
    par.reset(seed=11)
    par_trace = [par.state()]
    for a in actions[: len(gym_trace) // 2]:
        _, rewards, _, _, infos = par.step({f"truck_{i}": a[i] for i in range(len(a))})
        first = infos["truck_0"]
        par_trace += [
            par.state(),
            np.array([rewards["truck_0"], first["cost_shortfall"], first["wait_bay_h"]]),
        ]
    # Fleet 1 of a core of 3 seeded 10 is the fleet seeded 11.
    core = FleetCore(3, FleetConfig.from_kwargs(SMALL, "fleet"))
    obs_c, _ = core.reset(np.arange(3), seed=10)
    core_trace = [obs_c[1]]
    zeros = np.zeros_like(actions[0])
    for a in actions[: len(gym_trace) // 2]:
        obs_c, r, _, _, info = core.step(np.stack([zeros, a, zeros]))
        core_trace += [
            obs_c[1],
            np.array([r[1], info["cost_shortfall"][1], info["wait_bay_h"][1]]),
        ]
    for got in (par_trace, core_trace):
        assert len(got) == len(gym_trace)
        for x, y in zip(gym_trace, got, strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y, dtype=np.asarray(x).dtype).tobytes()
    other = gym.make(FLEET_ID, **SMALL)
    assert not np.array_equal(other.reset(seed=12)[0], gym_trace[0])


def test_the_workshop_never_serves_more_trucks_than_bays_and_keeps_its_order() -> None:
    """Random requests with random priorities: bays are never over-filled, a job holds its bay
    for its hours, and among the queued, a truck is only ever served before one of higher
    priority or earlier arrival when that one is not yet queued."""
    rng = np.random.default_rng(2)
    n_fleets, n_trucks, n_bays, hours = 3, 6, 2, 8
    status = np.zeros(n_fleets * n_trucks, dtype=np.int64)
    left = np.zeros(n_fleets * n_trucks)
    key = np.zeros(n_fleets * n_trucks, dtype=np.int64)
    bay = np.full((n_fleets, n_bays), -1, dtype=np.int64)
    seq = 0
    shift_h = bay_hours_per_shift(np.full(n_fleets, hours), 16.0).astype(np.float64)
    for _ in range(300):
        sent = (status == WORKING) & (rng.uniform(size=status.shape) < 0.3)
        for t in np.flatnonzero(sent):
            seq += 1
            status[t], left[t] = QUEUED, rng.choice([2.0, 12.0, 48.0])
            key[t] = (1 - rng.integers(0, 2)) * 2**40 + seq
        queued_before = status == QUEUED
        worked = np.zeros(len(status), dtype=np.int64)
        started = np.zeros(len(status), dtype=bool)
        wait = np.zeros(len(status))
        busy = np.zeros(n_fleets)
        per_fleet = np.full(n_fleets, hours)
        run_shift(status, left, key, bay, n_trucks, shift_h, per_fleet, worked, started, wait, busy)
        in_bay = (status == IN_BAY).reshape(n_fleets, -1).sum(axis=1)
        assert (in_bay <= n_bays).all() and (in_bay == (bay >= 0).sum(axis=1)).all()
        assert (busy <= n_bays * shift_h + 1e-9).all()
        for f in range(n_fleets):
            rows = slice(f * n_trucks, (f + 1) * n_trucks)
            served = np.flatnonzero(started[rows])
            left_waiting = np.flatnonzero((status[rows] == QUEUED) & queued_before[rows])
            for s in served:  # nobody still waiting was ahead of a truck served
                assert all(key[rows][w] > key[rows][s] for w in left_waiting)
        assert ((worked >= 0) & (worked <= hours)).all()
        assert (worked[status == QUEUED] == 0).all()


def test_a_failed_truck_is_rebuilt_and_the_episode_goes_on() -> None:
    cfg = FleetConfig.from_kwargs(
        {**SMALL, "pi_floor": 0.97, "horizon_h": 2000, "start_age_max_h": 20000}, "fleet"
    )
    core = FleetCore(1, cfg)
    core.reset([0], seed=4)
    failures = rebuilds = 0
    truncated = np.zeros(1, dtype=bool)
    while not truncated[0]:
        *_, terminated, truncated, info = core.step(np.zeros((1, 4, 2), dtype=np.int64))
        assert not terminated[0]
        failures += int(info["failures"][0])
        rebuilds += int(info["n_rebuild"][0])
        assert info["cost_failure"][0] == 250_000.0 * info["failures"][0]
    assert failures > 0 and rebuilds > 0
    assert set(info) == set(FLEET_INFO_KEYS)


def test_downtime_is_physical_and_the_plan_prices_its_shortfall() -> None:
    """A truck sent to the workshop hauls fewer hours (and does not age), and the hours below
    the plan cost the shortfall price."""
    core = FleetCore(1, FleetConfig.from_kwargs({**SMALL, "trucks_required": 4}, "fleet"))
    core.reset([0], seed=1)
    age_before = core.trucks.age_h.copy()
    actions = np.zeros((1, 4, 2), dtype=np.int64)
    actions[0, :, 0] = 1  # every truck asks for an SM: one bay serves them in turn
    *_, info = core.step(actions)
    worked = core.trucks.age_h - age_before
    assert worked.tolist() == sorted(worked.tolist(), reverse=True) and worked[-1] < worked[0]
    assert info["n_sm"][0] >= 1 and info["wait_bay_h"][0] > 0
    lost = 4 * 8 - worked.sum()
    assert info["lost_h"][0] == lost and info["cost_downtime"][0] == pytest.approx(600.0 * lost)
    assert info["shortfall_h"][0] > 0
    assert info["cost_shortfall"][0] == pytest.approx(1000.0 * info["shortfall_h"][0])


def test_bad_fleet_arguments_name_themselves() -> None:
    for kwargs, needle in (
        ({"n_bays": 0}, "`n_bays` must be a whole number >= 1"),
        ({"n_trucks": 3, "trucks_required": 5}, "`trucks_required` must lie in [0, n_trucks"),
        ({"costs": {"failure_cost_per_remaining_h": 500.0}}, "failure_cost_per_remaining_h"),
        ({"workshop_hours_per_day": 30}, "`workshop_hours_per_day` must lie in (0, 24]"),
        ({"sm_intervals_h": (40,)}, "unknown argument(s) sm_intervals_h"),
    ):
        with pytest.raises(ValueError) as err:
            gym.make(FLEET_ID, **kwargs)
        assert needle in str(err.value)
    env = gym.make(FLEET_ID, **SMALL).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"priority must be 0\.\.1"):
        env.step(np.array([0, 2] * 4))
