"""The per-shift DP on a process with the effects a fitted log can add (approximation 8 of
``agents/dp/problem.py``): the same DP where the effects are neutral, the SM row it swaps in,
a value that follows the effects, and the solvers that refuse them by name.

The env uses the ``linear`` strut model (a 25-run seat table), as tests/test_dp_policy.py.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hislo.agents.dp import DPGrid, DPPolicy, solve
from hislo.agents.dp.problem import StrutProblem
from hislo.agents.dp.shift import (
    ShiftSolution,
    ShiftStates,
    decision_stage,
    shock_transitions,
    sm_row,
)
from hislo.agents.evaluate import ENV_ID, INTERVAL_ENV_ID, make_env, run_episode
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import Maintenance

SMALL = DPGrid(n_loss=21)


def env_with(horizon_h: int, env_id: str = ENV_ID, **effects: object):
    ageing = AgeingConfig(**effects).model_dump()  # type: ignore[arg-type]
    return make_env({"horizon_h": horizon_h, "strut_model": "linear", "ageing": ageing}, env_id)


def deterministic_env(horizon_h: int, **effects: object):
    """An env whose ageing has no chance in it: draws at their centres, no shocks."""
    ageing = AgeingConfig().deterministic().model_dump() | {"shock_rate_per_h": 0.0} | effects
    return make_env({"horizon_h": horizon_h, "strut_model": "linear", "ageing": ageing}, ENV_ID)


def test_neutral_effects_take_the_effect_path_and_give_the_same_dp() -> None:
    """A season of zero amplitude at its centre scales everything by exp(0) = 1: the DP
    built step by step through the effect path (its lazily built, shared operators) gives the
    plain DP's policy and value, bit for bit."""
    plain = solve(env_with(400), SMALL)
    neutral = env_with(
        400, covariate={"amplitude": 0.0, "ageing_rate_per_sd": 0.5, "sm_quality_per_sd": 0.3}
    )
    assert neutral.unwrapped.config.ageing.effects  # on the effect path
    effect = solve(neutral, SMALL)
    assert isinstance(plain, ShiftSolution) and isinstance(effect, ShiftSolution)
    assert effect.work_operators_built < effect.policy.shape[0]  # steps alike share one
    np.testing.assert_array_equal(effect.policy, plain.policy)
    assert effect.value_start == plain.value_start


def test_the_sm_row_it_swaps_in_is_the_decision_stages_own() -> None:
    problem = StrutProblem.from_env(env_with(400))
    states = ShiftStates(problem, 8, SMALL)
    decision = decision_stage(problem, states, shock_transitions(problem, states), 1)
    csm = problem.mean_restoration(Maintenance.SM)
    index, weight = sm_row(states.L, states.il, states.ip, states.n_tau, states.n_p, csm)
    np.testing.assert_array_equal(index, decision.index[1, :, :2])
    np.testing.assert_array_equal(weight, decision.weight[1, :, :2])


def test_a_dp_that_holds_the_season_plans_for_it() -> None:
    """A season driving the ageing rate (1.5 sd swings, 0.8 per sd, 1,000 h a year) in an env
    with no shocks and fixed draws, so that an episode's cost is one number: the DP solved
    with the season expects its policy's cost to within 1 %, and that policy costs at least
    2 % less there than the policy of the DP that does not know the season."""
    season = {"amplitude": 1.5, "period_h": 1000.0, "ageing_rate_per_sd": 0.8}
    no_shocks = DPGrid(max_pending_shifts=0)  # no shock is ever pending: the axis is moot
    truth = deterministic_env(2000, covariate=season)
    aware = solve(truth, no_shocks)
    declared = solve(deterministic_env(2000), no_shocks)
    cost = run_episode(truth, DPPolicy(aware, truth), 1000).total_cost
    assert run_episode(truth, DPPolicy(aware, truth), 1001).total_cost == cost  # no chance
    assert abs(aware.value_start / cost - 1) < 0.01, (aware.value_start, cost)
    declared_cost = run_episode(truth, DPPolicy(declared, truth), 1000).total_cost
    assert declared_cost > 1.02 * cost, (declared_cost, cost)


def test_a_power_law_shift_by_shift_adds_up_to_its_expected_count() -> None:
    """The DP's shock probability per shift under beta = 2.5 gives, over the horizon, the
    power law's expected count ``rate T (H / T)**beta`` (its hazards add exactly)."""
    env = env_with(1200, shock_rate_age_exponent=2.5, shock_rate_reference_h=1000.0)
    problem = StrutProblem.from_env(env)
    p = np.array([problem.shock_probability(t, 8) for t in range(0, 1200, 8)])
    rate = problem.ageing.shock_rate_per_h
    assert -np.log1p(-p).sum() == pytest.approx(rate * 1000 * 1.2**2.5, rel=1e-12)


def test_a_drifting_sm_quality_is_solved_at_its_policys_own_sm_counts() -> None:
    """The counts the DP is solved with come from its own policy (not the age over 40 h):
    below the 40-hour schedule's, rising, and its final policy's counts within 2 SMs of them;
    the action costs rebuild the policy there too."""
    env = env_with(800, sm_quality_drift_per_sm=-0.01)
    sol = solve(env, DPGrid(n_loss=11, max_pending_shifts=2), keep_action_costs=True)
    assert isinstance(sol, ShiftSolution) and sol.sm_counts is not None
    counts, h = sol.sm_counts, sol.decision_hours
    assert np.all(np.diff(counts) >= 0) and counts[-1] < (len(counts) - 1) * h / 40
    assert sol.sm_count_change is not None and sol.sm_count_change < 2
    assert sol.sm_factor_of_step is not None and sol.sm_factor_of_step[-1] < 1
    rng = np.random.default_rng(0)
    n = 64
    args = (
        rng.integers(0, len(counts), n) * h,
        rng.choice(sol.loss_nodes, n),
        rng.integers(0, 4, n) * h,
        np.full(n, -1),
        np.full(n, -1),
    )
    costs = sol.action_costs(*args)
    chosen = costs[np.arange(n), sol.actions(*args)]
    assert np.all(chosen <= costs.min(axis=1) + 1.0)  # float32 post values: ties within $1


def test_solvers_without_the_effects_refuse_them_by_name() -> None:
    """The interval DP and the certainty-equivalent policy (whose estimate follows the
    source's ageing path) do not model the effects: each says so, naming them."""
    from hislo.agents.dp.policies import CertaintyEquivalentPolicy

    drift = {"sm_quality_drift_per_sm": -1e-3}
    with pytest.raises(ValueError, match=r"(?s)interval DP.*sm_quality_drift_per_sm"):
        solve(env_with(400, INTERVAL_ENV_ID, **drift), SMALL)
    solution = solve(env_with(400, **drift), SMALL)
    assert isinstance(solution, ShiftSolution)
    with pytest.raises(ValueError, match=r"(?s)certainty-equivalent.*sm_quality_drift_per_sm"):
        CertaintyEquivalentPolicy(solution, 8)


def test_a_power_law_that_does_not_rise_gives_every_life_the_new_trucks_dp() -> None:
    """Lives (approximation 9) wired right: under a rate that does not move with age (beta
    a hair above 1, on the power-law path), every life is the new truck's DP, so the value is
    the single life's bit for bit and each later life's table is the new truck's there."""
    env = env_with(1200, shock_rate_age_exponent=1.0 + 1e-12)
    one = solve(env, replace(SMALL, rebuild_block_h=10**6))
    lives = solve(env, SMALL)
    assert isinstance(one, ShiftSolution) and isinstance(lives, ShiftSolution)
    assert one.lives is not None and len(one.lives.starts) == 1
    assert lives.lives is not None and len(lives.lives.starts) == 2
    assert lives.value_start == one.value_start
    flat = one.policy.reshape(len(one.policy), -1)
    for i, first in enumerate(lives.lives.first):
        np.testing.assert_array_equal(lives.lives.table(i), flat[first:])


def test_a_rebuilt_truck_reads_the_table_of_its_life() -> None:
    """A truck rebuilt at step r reads life ``round(r / life_steps)``'s table at its own step
    and state; a truck never rebuilt reads the new truck's; without the hours since the
    rebuild the lookup refuses, as does a request for action costs."""
    env = env_with(2400, shock_rate_age_exponent=2.0, shock_rate_reference_h=2400.0)
    grid = DPGrid(n_loss=11, max_pending_shifts=2, rebuild_block_h=400)
    sol = solve(env, grid)
    assert isinstance(sol, ShiftSolution) and sol.lives is not None
    lives, h = sol.lives, sol.decision_hours
    assert lives.life_steps == 50 and list(lives.starts) == [0, 50, 100, 150, 200, 250, 300]
    assert list(lives.life_of_step(np.array([0, 24, 25, 74, 75, 299]))) == [0, 0, 1, 1, 2, 6]
    rng = np.random.default_rng(1)
    n = 200
    rebuilt_step = rng.integers(0, 300, n)
    step = rebuilt_step + rng.integers(0, 300 - rebuilt_step)
    state = (
        step * h,
        rng.choice(sol.loss_nodes, n),
        rng.integers(0, 4, n) * h,
        rng.integers(-1, 2, n),
        np.full(n, -1),
        (step - rebuilt_step) * h,
    )
    chosen = sol.actions(*state)
    _, node = sol._nodes(*state)
    life = np.where(rebuilt_step > 0, lives.life_of_step(rebuilt_step), 0)
    flat = sol.policy.reshape(len(sol.policy), -1)
    tables = [flat, *(lives.table(i) for i in range(1, len(lives.starts)))]
    for k in range(n):
        assert chosen[k] == tables[life[k]][step[k] - lives.first[life[k]], node[k]]
    assert len(set(life)) > 3
    with pytest.raises(ValueError, match="hours since the rebuild"):
        sol.actions(*state[:5])
    with pytest.raises(ValueError, match="keep_action_costs=False"):
        solve(env, grid, keep_action_costs=True)


def test_lives_tables_pack_four_actions_to_a_byte_and_read_back_whole() -> None:
    """The lives' tables are kept at two bits an action: any table of actions 0..3 (a state
    count that is no multiple of four too) reads back whole and action by action."""
    from hislo.agents.dp.shift import RebuildLives, pack_actions

    rng = np.random.default_rng(3)
    table = rng.integers(0, 4, (7, 4 * 9 + 3)).astype(np.int8)
    lives = RebuildLives(5, np.array([0, 5]), np.array([0, 3]), table.shape[1], [])
    lives.packed.extend(
        [pack_actions(np.zeros((10, table.shape[1]), np.int8)), pack_actions(table)]
    )
    assert lives.packed[1].nbytes == 7 * 10
    np.testing.assert_array_equal(lives.table(1), table)
    step, node = rng.integers(3, 10, 50), rng.integers(0, table.shape[1], 50)
    np.testing.assert_array_equal(lives.actions(1, step, node), table[step - 3, node])


def test_hislo_plan_says_how_many_lives_a_power_law_will_take() -> None:
    """The plan's DP stage line names the lives (and how to have fewer) under a power law,
    and says nothing of them otherwise."""
    from hislo.agents.plan import _lives_note

    power_law = env_with(2400, shock_rate_age_exponent=2.0)
    assert "7 lives of 400 h" in _lives_note(power_law, DPGrid(rebuild_block_h=400))
    assert "4 lives of 800 h" in _lives_note(power_law, None)
    assert "rebuild_block_h" in _lives_note(power_law, None)
    assert _lives_note(env_with(2400), None) == ""
