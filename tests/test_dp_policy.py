"""The DP policy: backward induction against brute force, the policy against fixed-sm-40, the CLI.

The env here uses the ``linear`` strut model: its seat table is 25 MuJoCo runs (the default
hydropneumatic table is 385, half a minute in a fresh cache), and the DP is the same code.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

from hislo.agents.dp import (
    DPGrid,
    DPPolicy,
    ShiftSolution,
    StageOperator,
    backward_induction,
    forget_action_costs,
    solve,
)
from hislo.agents.evaluate import ENV_ID, INTERVAL_ENV_ID, make_env, run_episode
from hislo.agents.policies import baselines_for

HISLO = [sys.executable, "-m", "hislo.agents.cli"]
TINY = DPGrid(n_loss=3, max_hours_since_sm_h=8, max_pending_shifts=0, n_ccm_nodes=1)


def _policy_cost(
    steps: list[tuple[StageOperator, StageOperator]], actions: np.ndarray, start: int
) -> float:
    """Expected total cost of a (step, state) -> action table, by pushing the state
    distribution forward step by step (no backward induction involved)."""
    n_states = steps[0][1].cost.shape[0]
    dist = np.zeros(n_states)
    dist[start] = 1.0
    total = 0.0
    for (decision, work), step_actions in zip(steps, actions, strict=True):
        post = np.zeros(n_states)
        for s in np.flatnonzero(dist):
            a = step_actions[s]
            total += dist[s] * decision.cost[a, s]
            np.add.at(post, decision.index[a, s], dist[s] * decision.weight[a, s])
        nxt = np.zeros(n_states)
        for y in np.flatnonzero(post):
            total += post[y] * work.cost[y]
            np.add.at(nxt, work.index[y], post[y] * work.weight[y])
        dist = nxt
    return total


def _random_instance(rng: np.random.Generator, n_states: int, n_actions: int, k: int):
    idx = rng.integers(0, n_states, size=(n_actions, n_states, k))
    w = rng.random((n_actions, n_states, k))
    w /= w.sum(axis=-1, keepdims=True)
    decision = StageOperator(rng.random((n_actions, n_states)) * 5, w, idx)
    widx = rng.integers(0, n_states, size=(n_states, k))
    ww = rng.random((n_states, k))
    ww *= 0.9 / ww.sum(axis=-1, keepdims=True)  # 10 % absorbing (a failure)
    work = StageOperator(rng.random(n_states) * 3, ww, widx)
    return decision, work


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_backward_induction_equals_brute_force_over_all_policies(seed) -> None:
    """3 states, 2 actions, 3 steps: all 2**9 deterministic Markov policies enumerated."""
    rng = np.random.default_rng(seed)
    n_states, n_actions, n_steps = 3, 2, 3
    decision, work = _random_instance(rng, n_states, n_actions, 2)
    value, policy = backward_induction(
        n_steps, [decision], [work], np.zeros(n_steps, dtype=np.int64)
    )
    for start in range(n_states):
        steps = [(decision, work)] * n_steps
        best = min(
            _policy_cost(steps, np.array(p).reshape(n_steps, n_states), start)
            for p in itertools.product(range(n_actions), repeat=n_steps * n_states)
        )
        assert value[start] == pytest.approx(best, rel=1e-12)
        assert _policy_cost(steps, policy, start) == pytest.approx(best, rel=1e-12)


def test_shift_dp_on_the_env_model_equals_brute_force() -> None:
    """The real env's model on a tiny grid (3 x 2 x 3 states, 4 actions, 2 shifts): the DP's
    value from the start state is the minimum over every policy."""
    import hislo.agents.dp.shift as opt
    import hislo.agents.dp.solver as dp_solve

    env = make_env({"horizon_h": 16, "strut_model": "linear"}, ENV_ID)
    env.reset(seed=0)
    captured: dict[str, object] = {}
    original = opt.backward_induction

    def spy(n_steps, decision, work, block_of_step, work_cost_of_step=None, **kwargs):
        captured.update(n=n_steps, d=decision, w=work, b=block_of_step, c=work_cost_of_step)
        return original(n_steps, decision, work, block_of_step, work_cost_of_step, **kwargs)

    opt.backward_induction = spy
    dp_solve.clear_solutions()  # an earlier test's solution of this model would skip the spy
    try:
        sol = dp_solve.solve(env, TINY)
    finally:
        opt.backward_induction = original
    n_steps, n_states = int(captured["n"]), sol.n_states  # type: ignore[call-overload]
    assert n_steps == 2 and n_states == 18
    blocks = captured["b"]
    cost_of = captured["c"]

    steps = []
    for t in range(n_steps):
        b = int(blocks[t])  # type: ignore[index]
        dec, wk = captured["d"][b], captured["w"][b]  # type: ignore[index]
        steps.append((dec, StageOperator(cost_of(t, b), wk.weight, wk.index)))  # type: ignore[operator]

    # Every policy on the states reachable from the start: the start's action, then one
    # action per state reachable at step 1.
    reach = set()
    dec0 = captured["d"][int(blocks[0])]  # type: ignore[index]
    wk0 = captured["w"][int(blocks[0])]  # type: ignore[index]
    for a in range(4):
        for y, wy in zip(dec0.index[a, 0], dec0.weight[a, 0], strict=True):
            if wy > 0:
                reach |= {
                    int(s) for s, ws in zip(wk0.index[y], wk0.weight[y], strict=True) if ws > 0
                }
    reach_l = sorted(reach)
    best = np.inf
    for a0 in range(4):
        for combo in itertools.product(range(4), repeat=len(reach_l)):
            actions = np.zeros((n_steps, n_states), dtype=np.int64)
            actions[0, 0] = a0
            actions[1, reach_l] = combo
            best = min(best, _policy_cost(steps, actions, 0))
    assert sol.value_start == pytest.approx(best, rel=1e-9)


@pytest.mark.parametrize("env_id", [ENV_ID, INTERVAL_ENV_ID])
def test_dp_policy_not_worse_than_fixed_sm_40_on_paired_episodes(env_id) -> None:
    """Short horizon (2,000 h), 6 paired seeds: the DP policy's cost is at most fixed-sm-40's in
    at least 5 of 6 episodes and on average."""
    kwargs = {"horizon_h": 2000, "strut_model": "linear"}
    env = make_env(kwargs, env_id)
    env.reset(seed=0)
    sol = solve(env, DPGrid(n_loss=21))
    optimum = DPPolicy(sol, env)
    reference = baselines_for(env_id, kwargs)["fixed-sm-40"]
    seeds = range(1000, 1006)
    opt_cost = np.array([run_episode(env, optimum, s).total_cost for s in seeds])
    ref_cost = np.array([run_episode(env, reference, s).total_cost for s in seeds])
    rate = float(np.mean(opt_cost <= ref_cost * (1 + 1e-9)))
    assert rate >= 5 / 6, (rate, opt_cost, ref_cost)
    assert opt_cost.mean() <= ref_cost.mean()


def test_cli_dp_smoke(tmp_path) -> None:
    out = tmp_path / "opt"
    res = subprocess.run(
        [
            *HISLO,
            "dp",
            "--env-id",
            "hislo/StrutMaintenanceInterval-v0",
            "--episodes",
            "2",
            "--grid",
            "n_loss=11",
            "--env-kwargs",
            '{"horizon_h": 400, "strut_model": "linear"}',
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    report = json.loads(res.stdout)
    assert report["episodes"] == 2 and np.isfinite(report["dp_value_estimate"])
    assert {"dp-policy", "fixed-sm-40"} <= set(report["policies"])
    for name in ("dp.json", "dp.md", "policy.png", "report.html"):
        assert (out / name).stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--grid", "n_loss=1"], "--grid"),
        (["--grid", "bogus=3"], "--grid"),
        (["--env-kwargs", '{"horizon_h": -5}'], "--env-kwargs"),
        (["--env-kwargs", "not json"], "--env-kwargs"),
        (["--episodes", "1"], "--episodes"),
    ],
)
def test_cli_dp_bad_input_exits_2(tmp_path, args, named) -> None:
    res = subprocess.run(
        [*HISLO, "optimum", *args, "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2
    assert named in res.stderr
    assert not (tmp_path / "x").exists()


def test_evaluate_takes_the_dp_policy_by_its_name_and_its_old_alias() -> None:
    from hislo.agents.baselines import fixed_sm_40
    from hislo.agents.evaluate import evaluate
    from hislo.agents.policies import load_policy

    kwargs = {"horizon_h": 400, "strut_model": "linear"}
    name, dp_policy = load_policy("optimal", kwargs, "hislo.envs:hislo/StrutMaintenance-v0")
    assert name == "dp-policy"  # the alias reads as the registry's name
    report, _ = evaluate({"fixed-sm-40": fixed_sm_40(), name: dp_policy}, 3, 1000, kwargs)
    paired = report["paired_vs_fixed_sm_40"]["dp-policy"]["total_cost"]
    assert paired["mean_difference"] <= 0  # the DP policy is never worse on average here


@pytest.mark.parametrize("env_id", [ENV_ID, INTERVAL_ENV_ID])
def test_solve_gives_an_equal_model_its_earlier_solution(env_id) -> None:
    # A training run solves its teacher's DP for the warm start and again for the comparison,
    # from envs made apart: the second must be the first's solution, not a new solve; a model
    # that differs in anything the DP reads (one price) must be solved afresh.
    kwargs = {"horizon_h": 400, "strut_model": "linear"}
    first = solve(make_env(kwargs, env_id), TINY)
    assert solve(make_env({**kwargs, "start_age_max_h": 200}, env_id), TINY) is first
    dearer = solve(make_env({**kwargs, "costs": {"cost_sm": 3000.0}}, env_id), TINY)
    assert dearer is not first
    assert dearer.problem.fingerprint() != first.problem.fingerprint()
    assert solve(make_env(kwargs, env_id), DPGrid(n_loss=4)) is not first


def test_a_problems_digest_is_its_numbers_not_its_arrays_dtype_objects() -> None:
    # Arrays made by a compiled loop loaded from numba's cache carry an equal dtype that is
    # another object (an unpickled one); pickle refers back to a dtype only when it is the
    # same object, so a digest of pickled arrays differed between a process that compiled the
    # loops and one that loaded them, and a trained model's belief entries were refused.
    import dataclasses
    import pickle

    from hislo.agents.dp import StrutProblem

    problem = StrutProblem.from_env(make_env({"horizon_h": 400, "strut_model": "linear"}))
    float64 = np.dtype(np.float64)
    other_float64 = pickle.loads(pickle.dumps(float64))
    assert other_float64 is not float64 and other_float64 == float64

    def with_tables_of(dtype: np.dtype) -> StrutProblem:
        tables = ("table_exposure", "table_rms")  # the seat table's, as a loop made them
        return dataclasses.replace(
            problem, **{name: getattr(problem, name).copy().view(dtype) for name in tables}
        )

    plain, loaded = with_tables_of(float64), with_tables_of(other_float64)
    assert plain.table_rms.dtype is float64 and loaded.table_rms.dtype is other_float64
    assert loaded.fingerprint() == plain.fingerprint()


def test_shift_action_costs_rebuild_the_policy_and_the_value() -> None:
    # The post-decision values kept by the solve give every action's expected cost: their
    # argmin is the policy table at every node, and at the start state their minimum is
    # the DP's value.
    env = make_env({"horizon_h": 96, "strut_model": "linear"}, ENV_ID)
    grid = DPGrid(n_loss=5, max_hours_since_sm_h=24, max_pending_shifts=2)
    plain = solve(env, grid)
    with pytest.raises(ValueError, match="keep_action_costs"):
        plain.action_costs(*(np.zeros(1, dtype=np.int64),) * 5)
    sol = solve(env, grid, keep_action_costs=True)
    assert isinstance(sol, ShiftSolution) and sol.post_value is not None
    assert solve(env, grid) is sol  # the kept solution now serves both requests
    n_steps, n_loss, n_tau, _ = sol.policy.shape
    h = sol.decision_hours
    for step, li, ti, (k1, k2) in itertools.product(
        range(n_steps), range(n_loss), range(n_tau), sol.pending
    ):
        args = (
            np.array([step * h]),
            np.array([sol.loss_nodes[li]]),
            np.array([ti * h]),
            np.array([k1]),
            np.array([k2]),
        )
        costs = sol.action_costs(*args)[0]
        assert costs.shape == (4,)
        # float32 post values: a tie within a dollar may break either way
        assert costs[sol.actions(*args)[0]] <= costs.min() + 1.0
    start = sol.action_costs(*(np.array([v]) for v in (0, 0.0, 0, -1, -1)))[0]
    assert start.min() == pytest.approx(sol.value_start, rel=1e-6)
    # a shock as old as the pending axis: the DP may not operate or service on it
    capped = sol.action_costs(*(np.array([v]) for v in (0, 0.0, 0, 2, -1)))[0]
    assert np.isinf(capped[:2]).all() and np.isfinite(capped[2:]).all()
    # after a warm start the costs are dropped, the policy kept
    forget_action_costs()
    light = solve(env, grid)
    assert light.post_value is None and light.policy is sol.policy
