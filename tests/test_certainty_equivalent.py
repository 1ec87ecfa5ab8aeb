"""The observed trend (memory from the observations) and the certainty-equivalent policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hislo.agents.evaluate import ENV_ID, make_env, run_episodes
from hislo.agents.policies import baselines_for
from hislo.envs.observation import SM_SCALE_H, Obs, ObservedTrend, trend_index
from hislo.sims.ageing.process import Maintenance

SHIFT = "hislo.envs:hislo/StrutMaintenance-v0"
INTERVAL = "hislo.envs:hislo/StrutMaintenanceInterval-v0"


def test_observed_trend_counts_shock_ages_and_restarts_the_rms_mean() -> None:
    trend = ObservedTrend(1)
    rows = np.array([0])
    # (hours since SM, pending count, RMS reading) per decision; 8 h: serviced an epoch ago
    script = [(16, 0, 3.0), (24, 1, 3.2), (32, 1, 3.4), (40, 3, 3.6), (8, 0, 2.0)]
    seen = []
    for since_sm, pending, rms in script:
        trend.update(rows, np.array([since_sm]), np.array([pending]), np.array([rms]), 8)
        oldest_h, mean_rms = trend.columns(rows, 8)
        seen.append((int(trend.oldest[0]), int(trend.second[0]), float(oldest_h[0]), mean_rms[0]))
    assert [s[:3] for s in seen] == [
        (-1, -1, 0.0),  # nothing pending
        (0, -1, 0.0),  # a shock in the shift just worked
        (1, -1, 8.0),  # one shift older
        (2, 0, 16.0),  # two more shocks: the second-oldest is new
        (-1, -1, 0.0),  # repaired
    ]
    assert seen[3][3] == pytest.approx(np.mean([3.0, 3.2, 3.4, 3.6]))
    assert seen[4][3] == pytest.approx(2.0)  # the service started a new mean


def test_trend_observation_is_memory_of_the_default_one() -> None:
    """Same seed and actions: the first entries equal the default observation's; the shock age
    is within one shift of the true age; the hours since SM restart to one shift exactly after
    each maintenance action (the rule the trend reads services by), and the mean RMS is the
    mean of the readings since then, recomputed here by hand."""
    kwargs = {"horizon_h": 3000, "rms_noise_m_s2": 0.0}
    plain = gym.make(SHIFT, **kwargs)
    trended = gym.make(SHIFT, observe_trend=True, **kwargs)
    assert trended.observation_space.shape == (plain.observation_space.shape[0] + 2,)
    i_shock, i_rms = trend_index(observe_pi=False)
    o_plain, _ = plain.reset(seed=5)
    o, _ = trended.reset(seed=5)
    rng = np.random.default_rng(1)
    readings: list[float] = []
    pending_steps = 0
    a = int(Maintenance.OPERATE)
    for step in range(375):
        np.testing.assert_array_equal(o[: len(o_plain)], o_plain)
        since_sm_h = float(o[Obs.HOURS_SINCE_SM]) * SM_SCALE_H
        if step > 1:  # (a new truck's clock starts at 0 too)
            assert (since_sm_h == pytest.approx(8)) == (a != int(Maintenance.OPERATE))
        if since_sm_h <= 8:
            readings = []
        readings.append(float(o[Obs.MEASURED_RMS]) * 10)
        assert o[i_rms] * 10 == pytest.approx(np.mean(readings), rel=1e-5)
        state = trended.unwrapped.sim.state
        true_age_h = state.oldest_pending_shock_h[0]
        if true_age_h >= 0:
            pending_steps += 1
            seen_h = o[i_shock] * 100
            if seen_h < 100:
                assert seen_h <= true_age_h < seen_h + 8 + 1e-6
            else:  # seen up to 100 h
                assert true_age_h >= 100
        else:
            assert o[i_shock] == 0
        # operate mostly, sometimes a service; CM only with a shock (the mask)
        choices = [0] * 12 + [1, 1, 2 if true_age_h >= 0 else 0, 3]
        a = int(rng.choice(choices))
        o_plain = plain.step(a)[0]
        o, _, term, trunc, _ = trended.step(a)
        if term or trunc:
            break
    assert pending_steps > 10  # shocks were seen and aged


def test_trend_env_passes_the_checker_and_the_interval_env_refuses_it() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(SHIFT, observe_trend=True, horizon_h=200).unwrapped)
    with pytest.raises(ValueError, match="observe_trend"):
        gym.make(INTERVAL, observe_trend=True)


@pytest.fixture(scope="module")
def short_ce():  # type: ignore[no-untyped-def]
    from hislo.agents.dp import DPGrid, certainty_equivalent_policy

    kwargs = {"horizon_h": 2000}
    env = make_env(kwargs, ENV_ID)
    env.reset(seed=0)
    return kwargs, certainty_equivalent_policy(env, DPGrid(n_loss=21))


def test_loss_from_rms_inverts_the_seat_table(short_ce) -> None:  # type: ignore[no-untyped-def]
    _, ce = short_ce
    problem = ce.solution.problem
    rows = np.arange(0, 100, 7)  # losses below the failure floor, where the RMS rises
    for j in (0, 4, 8):
        rms = problem.table_rms[rows, j]
        shock = np.full(len(rows), problem.table_shock[j])
        np.testing.assert_allclose(ce.reader.loss(rms, shock), problem.table_loss[rows], atol=1e-9)
    # between shock nodes the curve is interpolated: a reading halfway reads the same loss
    mid = 0.5 * (problem.table_rms[rows, 4] + problem.table_rms[rows, 5])
    half = np.full(len(rows), 0.5 * (problem.table_shock[4] + problem.table_shock[5]))
    np.testing.assert_allclose(ce.reader.loss(mid, half), problem.table_loss[rows], atol=1e-9)


def test_row_interpolation_is_np_interp_on_every_row() -> None:
    # The seat reading inverts every truck's curve at once; it must give np.interp's numbers
    # exactly, on flat stretches (PI clipped to the scored range), at knots and beyond the ends.
    from hislo.agents.dp.policies import interp_rows

    rng = np.random.default_rng(0)
    steps = rng.uniform(0.0, 1.0, (300, 40)) * (rng.uniform(size=(300, 40)) > 0.2)
    xp = np.cumsum(steps, axis=1)
    fp = np.linspace(0.0, 0.5, 40)
    x = rng.uniform(-1.0, xp.max() + 1.0, 300)
    x[::5] = xp[np.arange(0, 300, 5), rng.integers(0, 40, 60)]
    expected = np.array([np.interp(a, b, fp) for a, b in zip(x, xp, strict=True)])
    # np.interp's arithmetic: equal here; a platform's fused multiply-add may move the last bit
    np.testing.assert_allclose(interp_rows(x, xp, fp), expected, rtol=0.0, atol=1e-15)


def test_certainty_equivalent_keeps_memory_and_beats_fixed_sm_40(short_ce) -> None:  # type: ignore[no-untyped-def]
    """On 8 paired 2,000-hour episodes the policy (observation only) costs less than
    fixed-sm-40 on average and never fails; it is stateful: a fresh belief at each start."""
    kwargs, ce = short_ce
    seeds = list(range(1000, 1008))
    ce_eps = run_episodes(ENV_ID, kwargs, ce, seeds)
    ref_eps = run_episodes(ENV_ID, kwargs, baselines_for(ENV_ID, kwargs)["fixed-sm-40"], seeds)
    assert not any(e.failed for e in ce_eps)
    assert np.mean([e.total_cost for e in ce_eps]) < np.mean([e.total_cost for e in ref_eps])
    # predict threads the memory: a one-truck belief passes back and restarts on request
    obs = np.zeros((1, 6), dtype=np.float32)
    obs[0, Obs.HOURS_SINCE_SM] = 24 / SM_SCALE_H  # not just serviced
    _, belief = ce.predict(obs)
    assert belief.readings[0] == 1
    _, belief = ce.predict(obs, state=belief, episode_start=np.array([False]))
    assert belief.readings[0] == 2
    _, belief = ce.predict(obs, state=belief, episode_start=np.array([True]))
    assert belief.readings[0] == 1


@pytest.fixture(scope="module")
def short_interval_ce():  # type: ignore[no-untyped-def]
    from hislo.agents.policies import load_policy

    kwargs = {"horizon_h": 4000}
    name, ce = load_policy("certainty-equivalent", kwargs, INTERVAL)
    assert name == "certainty-equivalent"
    return kwargs, ce


def test_interval_certainty_equivalent_reads_the_rules_that_closed_the_interval(
    short_interval_ce,
) -> None:  # type: ignore[no-untyped-def]
    """The loss after the closing SM, from one reading: less the mean CSM; after a CM in the
    last hour, the reading (with the repaired shock's full damage) plus that damage less the
    mean CCM, then the CSM; 0 after a rebuild in it; the reading itself at a start."""
    from hislo.sims.ageing.process import Maintenance

    _, ce = short_interval_ce
    problem = ce.solution.problem
    loss = problem.table_loss[[10, 30, 60]]
    obs = np.zeros((3, 6))
    obs[:, Obs.MEASURED_RMS] = problem.table_rms[[10, 30, 60], 0] / 10.0
    obs[:, Obs.HOURS_SINCE_SM] = 40 / SM_SCALE_H
    obs[:, Obs.HOURS_SINCE_REBUILD] = 0.5
    csm = problem.mean_restoration(Maintenance.SM)
    ccm = problem.mean_restoration(Maintenance.CM)
    np.testing.assert_allclose(ce.estimate(obs)[0], np.maximum(loss - csm, 0), atol=1e-9)
    # a CM in the last hour: its reading had the repaired shock at its full damage
    d_cm = float(problem.shock_damage(np.array(float(ce.solution.cm_delay_h))))
    j = np.searchsorted(problem.table_shock, d_cm) - 1  # d_cm lies between shock nodes j, j+1
    w = (d_cm - problem.table_shock[j]) / (problem.table_shock[j + 1] - problem.table_shock[j])
    rows = [10, 30, 60]
    cm_last = obs.copy()
    cm_last[:, Obs.HOURS_SINCE_SM] = 0.0
    cm_last[:, Obs.MEASURED_RMS] = (
        (1 - w) * problem.table_rms[rows, j] + w * problem.table_rms[rows, j + 1]
    ) / 10.0
    np.testing.assert_allclose(
        ce.estimate(cm_last)[0], np.maximum(loss + d_cm - ccm - csm, 0), atol=1e-6
    )
    rebuilt = obs.copy()
    rebuilt[:, Obs.HOURS_SINCE_SM] = 0.0
    rebuilt[:, Obs.HOURS_SINCE_REBUILD] = 0.0
    np.testing.assert_array_equal(ce.estimate(rebuilt)[0], 0.0)
    start = ce.estimate(rebuilt, episode_start=np.array([True, False, True]))[0]
    np.testing.assert_allclose(start, [loss[0], 0.0, loss[2]], atol=1e-9)
    # the action is the DP's best interval at that estimate (no shock pending)
    age = (obs[:, Obs.AGE] * ce.horizon_h).astype(int)
    best = ce.solution.expected_costs(age, ce.estimate(obs)[0])[:, :, 0].argmin(axis=1)
    np.testing.assert_array_equal(ce.predict(obs)[0], best)


def test_interval_certainty_equivalent_is_near_the_optimum(short_interval_ce) -> None:  # type: ignore[no-untyped-def]
    """On 8 paired 4,000-hour episodes it never fails, costs less than fixed-sm-40 and at
    most 1 % more than the DP policy on the true state."""
    from hislo.agents.dp import DPPolicy

    kwargs, ce = short_interval_ce
    seeds = list(range(1000, 1008))
    env = make_env(kwargs, INTERVAL)
    runs = {
        name: run_episodes(INTERVAL, kwargs, policy, seeds)
        for name, policy in {
            "ce": ce,
            "optimum": DPPolicy(ce.solution, env),
            "fixed": baselines_for(INTERVAL, kwargs)["fixed-sm-40"],
        }.items()
    }
    assert not any(e.failed for e in runs["ce"])
    costs = {name: np.array([e.total_cost for e in eps]) for name, eps in runs.items()}
    assert costs["ce"].mean() < costs["fixed"].mean()
    assert costs["ce"].mean() <= 1.01 * costs["optimum"].mean()


def test_the_per_shift_policy_refuses_the_interval_solution(short_interval_ce) -> None:  # type: ignore[no-untyped-def]
    from hislo.agents.dp import CertaintyEquivalentPolicy

    _, ce = short_interval_ce
    with pytest.raises(ValueError, match="IntervalCertaintyEquivalentPolicy"):
        CertaintyEquivalentPolicy(ce.solution, 3)  # type: ignore[arg-type]


def test_label_prices_every_action_at_the_belief(short_ce) -> None:  # type: ignore[no-untyped-def]
    """``label`` gives ``predict``'s actions on the same observations, and each action's
    regret by the DP's expected costs at the estimated state: the label's is (within float32
    rounding) the least, CM is masked (nan) with nothing pending."""
    from gymnasium.utils import seeding

    from hislo.agents.dp import DPGrid, certainty_equivalent_policy
    from hislo.envs.core import StrutMaintenanceCore

    kwargs, ce = short_ce
    with pytest.raises(ValueError, match="keep_action_costs"):
        ce.label(np.zeros((1, 6), dtype=np.float32))
    costed = certainty_equivalent_policy(
        make_env(kwargs, ENV_ID), DPGrid(n_loss=21), keep_action_costs=True
    )
    n = 4
    core = StrutMaintenanceCore.from_kwargs(n, **kwargs)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(s)[0] for s in range(n)])
    labelled = predicted = None
    start = np.ones(n, dtype=bool)
    seen_cm = 0
    for _ in range(200):
        actions, regret, labelled = costed.label(obs, labelled, start)
        expected, predicted = ce.predict(obs, predicted, start)
        start[:] = False
        np.testing.assert_array_equal(actions, expected)
        assert regret.shape == (n, 4)
        assert (np.nanmin(regret, axis=1) == 0).all()
        assert (regret[np.arange(n), actions] <= 1.0).all()  # dollars
        nothing = obs[:, Obs.PENDING_SHOCKS] == 0
        assert np.isnan(regret[nothing, int(Maintenance.CM)]).all()
        assert np.isfinite(regret[~nothing, int(Maintenance.CM)]).all()
        seen_cm += int((~nothing).sum())
        obs, _, term, trunc, _ = core.step(actions)
        assert not (term | trunc).any()
    assert seen_cm > 0  # some shocks were pending


def test_the_carried_estimate_is_closer_to_the_true_loss() -> None:
    """Carried across services, the estimate of L errs less than one restarted at every SM
    (same trucks, same observations, SM every 40 hours); with carry_over off the policy is the
    plain one, and the interval env refuses it."""
    from gymnasium.utils import seeding

    from hislo.agents.dp import CARRIED, DPGrid, certainty_equivalent_policy
    from hislo.agents.policies import load_policy
    from hislo.envs.core import StrutMaintenanceCore

    kwargs = {"horizon_h": 2000, "start_age_max_h": 1500}
    env = make_env(kwargs, ENV_ID)
    grid = DPGrid(n_loss=21)
    plain = certainty_equivalent_policy(env, grid)
    carried = certainty_equivalent_policy(env, grid, carry_over=True)
    assert not plain.carry_over and carried.carry_over  # type: ignore[union-attr]
    n = 16
    core = StrutMaintenanceCore.from_kwargs(n, framing="shift", **kwargs)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(s)[0] for s in range(n)])
    beliefs: list = [None, None]
    errors: list[list[np.ndarray]] = [[], []]
    start = np.ones(n, dtype=bool)
    for step in range(200):
        state = core.sim.state
        truth = (state.loss_ageing + state.loss_shock - state.cycle_loss_shock).max(axis=1)
        for i, policy in enumerate((plain, carried)):
            (_, loss, *_), beliefs[i] = policy.estimate(obs, beliefs[i], start)  # type: ignore[union-attr]
            errors[i].append(np.where(core.action_masks()[:, 2], np.nan, loss - truth))
        start[:] = False
        obs, *_ = core.step(np.full(n, 1 if step % 5 == 4 else 0))  # SM every fifth shift
    rms_plain, rms_carried = (np.sqrt(np.nanmean(np.square(e[40:]))) for e in errors)
    assert rms_carried < 0.9 * rms_plain, (rms_carried, rms_plain)  # measured: 0.80x
    name, loaded = load_policy(CARRIED, {"horizon_h": 2000}, ENV_ID)
    assert name == CARRIED and loaded.carry_over  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="per shift"):
        certainty_equivalent_policy(make_env({"horizon_h": 4000}, INTERVAL), carry_over=True)
