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


def _plain_fleet_run(config: FleetConfig, seed: int, actions: np.ndarray) -> list[tuple]:
    """The fleet written plainly: one single-truck core per truck, the workshop a Python list,
    to hold the batched core to (rewards and the workshop's numbers per step)."""
    from gymnasium.utils import seeding

    from hislo.envs.core import StrutMaintenanceCore
    from hislo.sims.maintenance import StepTotals

    g = seeding.np_random(seed)[0]
    n, w = config.n_trucks, config.decision_hours
    ages = g.integers(0, config.start_age_max_h, size=n, endpoint=True)
    trucks = []
    for rng, age in zip(g.spawn(n), ages, strict=True):
        core = StrutMaintenanceCore(1, config.truck_config())
        core.reset([0], [rng], int(age))
        trucks.append(core)
    job_h = [
        0.0,
        config.costs.downtime_h_sm,
        config.costs.downtime_h_cm,
        config.costs.downtime_h_rebuild,
    ]
    queue: list[tuple[int, int, int]] = []  # (key, truck, action) waiting
    bays: list[list[float]] = []  # [truck, action, hours left] in a bay
    seq, t_h, out = 0, 0, []
    plan = FleetCore(1, config).trucks_required
    for a in actions:
        hours = min(w, config.horizon_h - t_h)
        cap = hours * config.workshop_hours_per_day / 15
        busy_now = {int(b[0]) for b in bays} | {q[1] for q in queue}
        for i in range(n):
            if i not in busy_now and a[i, 0] != 0:
                seq += 1
                queue.append(((config.n_priorities - 1 - a[i, 1]) * 2**40 + seq, i, int(a[i, 0])))
        totals = [StepTotals(1) for _ in range(n)]
        worked = [hours if i not in busy_now and a[i, 0] == 0 else 0 for i in range(n)]
        now, busy = 0.0, 0.0
        while True:
            while len(bays) < config.n_bays and queue:
                queue.sort()
                _, i, act = queue.pop(0)
                trucks[i].sim.maintain(np.array([act]), totals[i])
                bays.append([i, act, job_h[act]])
            step = min([cap - now] + [b[2] for b in bays])
            for b in bays:
                b[2] -= step
                busy += step
            now += step
            for b in [b for b in bays if b[2] <= 1e-9]:
                bays.remove(b)
                worked[int(b[0])] = int(np.floor((cap - now) / cap * hours + 1e-9))
            if now >= cap - 1e-9:
                break
        reward, hauling = 0.0, np.zeros(hours, dtype=int)
        for i, core in enumerate(trucks):
            core.sim.work(np.array([worked[i]]), totals[i], core.config.exposure_metric)
            totals[i].downtime_h[:] = hours - worked[i]
            cost = core.sim.epoch_cost(totals[i], core.config.horizon_h)
            reward -= config.w_wbv * cost.exposure[0] + cost.money[:, 0].sum() / config.cost_scale
            hauling[hours - worked[i] :] += 1
            if totals[i].failed[0]:
                queue.append((-(2**62) + i, i, 3))
        shortfall = float(np.maximum(plan - hauling, 0).sum())
        reward -= config.shortfall_cost_per_h * shortfall / config.cost_scale
        out.append((reward, shortfall, busy))
        t_h += hours
    return out


def test_the_batched_core_is_the_plain_per_truck_loop() -> None:
    cfg = FleetConfig.from_kwargs(
        {**SMALL, "n_trucks": 5, "n_bays": 2, "pi_floor": 0.9, "start_age_max_h": 30000}, "fleet"
    )
    actions = _random_actions(np.random.default_rng(8), 5, 40)
    core = FleetCore(1, cfg)
    core.reset([0], seed=21)
    got, failures = [], 0
    for a in actions:
        _, r, _, _, info = core.step(a[None])
        got.append((r[0], info["shortfall_h"][0], info["busy_bay_h"][0]))
        failures += int(info["failures"][0])
    want = _plain_fleet_run(cfg, 21, actions)
    assert np.allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-9)
    assert sum(w[1] for w in want) > 0 and sum(w[2] for w in want) > 0 and failures > 0


def test_the_relaxation_lies_below_the_joint_dp_of_a_fleet_small_enough_to_solve_whole() -> None:
    """Two trucks, one bay, six shifts, a tiny grid: the joint DP over both trucks' states (the
    second of two requests waits for the bay and hauls an hour less) is at or above the
    relaxation (each truck's priced DP, less the bays' priced capacity) at every bay price."""
    from hislo.agents.dp import DPGrid
    from hislo.agents.dp.fleet import Prices, fleet_truck_problem, job_of, solve_fleet_truck
    from hislo.agents.dp.problem import FORBIDDEN
    from hislo.agents.dp.shift import ShiftStates, decision_stage, shock_transitions, work_stage

    short = {"downtime_h_sm": 2.0, "downtime_h_cm": 2.0, "downtime_h_rebuild": 2.0}
    cfg = FleetConfig.from_kwargs(
        {"n_trucks": 2, "n_bays": 1, "workshop_hours_per_day": 24, "horizon_h": 48,
         "start_age_max_h": 0, "trucks_required": 0, "pi_floor": 0.05, "costs": short},
        "fleet",
    )  # fmt: skip
    grid = DPGrid(n_loss=3, max_hours_since_sm_h=16, max_pending_shifts=1, n_ccm_nodes=1)
    problem = fleet_truck_problem(FleetCore(1, cfg))
    states = ShiftStates(problem, 8, grid)
    shocks = shock_transitions(problem, states)
    dec = decision_stage(problem, states, shocks, 1)
    m = states.n_states
    assert job_of(2.0, 8, 24.0).worked == 6  # first served; the second waits 2 h: 5 hours

    fresh = int(states.flat(np.array(0), np.array(0), np.array(states.pidx[(-1, -1)])))

    def dense(weight: np.ndarray, index: np.ndarray, rows: int, cols: int) -> np.ndarray:
        out = np.zeros((rows, cols))
        np.add.at(
            out,
            (np.repeat(np.arange(len(weight)), weight.shape[1]), index.reshape(-1)),
            weight.reshape(-1),
        )
        return out

    # A truck's states and one more, "failed": it must rebuild at the next decision (the
    # failure cost charged as it fails), as the per-truck model prices a failure.
    work = {}
    for h in (8, 6, 5):
        op, p_fail = work_stage(problem, states, shocks, 24.0, h, shock_hours=h)
        to_next = dense(op.weight, op.index, m, m + 1)
        to_next[:, m] = p_fail
        work[h] = (op.cost + p_fail * cfg.costs.failure_cost, to_next)
    decide = []
    for a in range(4):
        d = np.zeros((m + 1, m))
        d[:m] = dense(dec.weight[a], dec.index[a], m, m)
        d[m, fresh] = 1.0 if a == 3 else 0.0
        decide.append(d)
    allowed = [np.append(dec.cost[a] < FORBIDDEN, a == 3) for a in range(4)]
    money = np.array([0.0, 1500.0, 15000.0, 120000.0])
    v = np.zeros((m + 1, m + 1))
    for _ in range(states.n_steps):
        best = np.full((m + 1, m + 1), np.inf)
        for a1 in range(4):
            for a2 in range(4):
                orders = [(8 if a1 == 0 else 6, 8 if a2 == 0 else 6)]
                if a1 and a2:
                    orders = [(6, 5), (5, 6)]  # either served first (freer than the queue)
                for h1, h2 in orders:
                    (e1, t1), (e2, t2) = work[h1], work[h2]
                    w = e1[:, None] + e2[None, :] + t1 @ v @ t2.T
                    q = (
                        money[a1]
                        + money[a2]
                        + 600.0 * (16 - h1 - h2)
                        + decide[a1] @ w @ decide[a2].T
                    )
                    q[~allowed[a1], :] = np.inf
                    q[:, ~allowed[a2]] = np.inf
                    best = np.minimum(best, q)
        v = best
    joint = v[fresh, fresh]
    capacity = 48 * 24 / 15  # one bay's bay-hours in the episode
    for price in (0.0, 30.0, 150.0, 1000.0):
        sol = solve_fleet_truck(problem, 8, grid, Prices(bay_per_h=price), 0.0, 24.0)
        relaxed = 2 * float(sol.value[0][fresh]) - price * capacity
        assert relaxed <= joint + 1e-6, (price, relaxed, joint)
    assert (
        2 * float(solve_fleet_truck(problem, 8, grid, Prices(), 0.0, 24.0).value[0][fresh])
        > 0.5 * joint
    )


def test_hislo_evaluate_and_dp_run_on_a_small_fleet(tmp_path) -> None:
    import json
    import subprocess
    import sys

    kwargs = json.dumps({"n_trucks": 3, "n_bays": 1, "horizon_h": 120, "trucks_required": 2})
    config = tmp_path / "fleet.yaml"
    config.write_text("n_trucks: 3\nn_bays: 1\nhorizon_h: 120\ntrucks_required: 2\n")
    hislo = [sys.executable, "-m", "hislo.agents.cli"]
    fleet = ["--env-id", "hislo/FleetMaintenance-v0"]
    evaluate = [*hislo, "evaluate", *fleet, "--env-config", str(config), "--episodes", "2"]
    baselines = ["--baseline", "staggered-fixed", "certainty-equivalent"]
    run = subprocess.run(
        [*evaluate, *baselines, "--out", str(tmp_path / "e")],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-1500:]
    report = json.loads((tmp_path / "e" / "report.json").read_text())
    assert set(report["policies"]) == {"fixed-sm-40", "staggered-fixed", "certainty-equivalent"}
    assert "cost per truck-life" in (tmp_path / "e" / "report.md").read_text()
    optimum = [*hislo, "dp", *fleet, "--env-kwargs", kwargs, "--episodes", "4"]
    run = subprocess.run(
        [*optimum, "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-1500:]
    out = json.loads((tmp_path / "o" / "dp.json").read_text())
    estimate = out["relaxation_estimate"]
    assert "not a bound" in estimate["what"] and len(estimate["per_episode"]) == 4
    # Every simulated policy's mean lies above the estimate's (an expected cost: a lucky episode
    # may cost less than it).
    for name, eps in out["per_episode"].items():
        assert np.mean([e["total_cost"] for e in eps]) > estimate["mean"], name


def test_docs_fleet_md_regenerates_from_the_committed_reports_and_refuses_a_missing_one(
    tmp_path,
) -> None:
    import shutil
    import subprocess
    import sys

    from tests.conftest import REPO

    check = subprocess.run(
        [sys.executable, str(REPO / "docs" / "gen_fleet.py"), "--check"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert check.returncode == 0, "docs/fleet.md is stale: python docs/gen_fleet.py"
    copy = tmp_path / "repo"
    shutil.copytree(REPO / "docs", copy / "docs")
    (copy / "docs" / "reports" / "fleet" / "default-16x1.json").unlink()
    missing = subprocess.run(
        [sys.executable, str(copy / "docs" / "gen_fleet.py")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert missing.returncode == 2 and "default-16x1.json" in missing.stderr


def test_the_relaxation_estimate_lies_below_every_simulated_policy_in_every_report() -> None:
    """The estimate is not a bound, but on every committed shape and scenario it lies below
    every policy's simulated cost, episode by episode on average and by the paired interval."""
    import json

    from tests.conftest import REPO

    reports = sorted((REPO / "docs" / "reports" / "fleet").glob("*.json"))
    assert len(reports) == 8
    for path in reports:
        report = json.loads(path.read_text())
        for name, gap in report["gap_to_relaxation_estimate"].items():
            assert gap["ci95"][0] > 0, (path.name, name, gap)
