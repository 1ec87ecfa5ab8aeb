"""The stochastic ageing process: hand-computed paths, invariants, Poisson shocks, seeding."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from hislo.sims.ageing.config import SOLUTION_36, AgeingConfig, ParamDist, Restoration
from hislo.sims.ageing.fit import deterministic_pi
from hislo.sims.ageing.process import (
    BASELINE_POLICY,
    HOURS_PER_YEAR,
    STRUT_LIFE_H,
    AgeingProcess,
    AgeingState,
    FixedSchedule,
    Maintenance,
    simulate_fleet,
)
from hislo.sims.ageing.streams import TruckStreams
from hislo.sims.ageing.strut_log import read_strut_log
from tests.conftest import numpy_is_the_c_librarys

A, B, C, D, CSM, CCM = (SOLUTION_36[k] for k in ("a", "b", "c", "d", "csm", "ccm"))


def solution_36_config(**update: object) -> AgeingConfig:
    """Solution No. 36, deterministic, no random shocks, no virtual age."""
    cfg = AgeingConfig(
        sm=Restoration(amount=ParamDist(value=CSM)),
        virtual_age_factor=0.0,
        shock_rate_per_h=0.0,
    ).deterministic()
    return cfg.model_copy(update=update)


def run_script(
    cfg: AgeingConfig, hours: int, actions: dict[int, Maintenance], shocks_at: tuple[int, ...] = ()
) -> dict[int, float]:
    """Step one truck hour by hour; returns PI just before the action at every hour."""
    process = AgeingProcess(cfg, np.random.default_rng(0))
    state = process.new_state(1)
    before = {}
    for h in range(1, hours + 1):
        process.advance_hour(state)
        before[h] = float(state.pi[0, 0])
        process.apply(state, np.array([actions.get(h, Maintenance.OPERATE)]))
        if h in shocks_at:
            process.inject_shock(state, np.array([0]))
    return before


def test_hand_computed_path_matches_equations_5_5_and_5_7() -> None:
    sm = {h: Maintenance.SM for h in (40, 80, 120, 160, 200)}
    before = run_script(solution_36_config(), 212, {**sm, 212: Maintenance.CM}, shocks_at=(200,))
    # eq 5.5 with n = 3: PI before the 3rd SM.
    assert before[120] == pytest.approx(1 - 3 * A * 40**B + 2 * CSM, abs=1e-13)
    # Before the CM at 212 h: five ageing cycles and five SMs, 12 h of the sixth cycle, and a
    # shock cycle of TC = 12 h (eq 5.7 plus the 12 h of type I ageing that eq 5.7 leaves out).
    expected = 1 - 5 * A * 40**B + 5 * CSM - A * 12**B - C * 12**D
    assert before[212] == pytest.approx(expected, abs=1e-13)


def test_cm_gives_back_shock_damage_first_then_type_i_loss() -> None:
    sm = {h: Maintenance.SM for h in range(40, 361, 40)}
    cfg = solution_36_config()
    process = AgeingProcess(cfg, np.random.default_rng(0))
    state = process.new_state(1)
    for h in range(1, 401):
        process.advance_hour(state)
        process.apply(state, np.array([sm.get(h, Maintenance.OPERATE)]))
        if h == 390:
            process.inject_shock(state, np.array([0]))
    shock = state.loss_shock[0, 0]
    ageing = state.loss_ageing[0, 0]
    assert shock == pytest.approx(C * 10**D, rel=1e-12)
    assert shock < CCM < shock + ageing  # CCM covers the shock, the rest goes to type I loss
    process.apply(state, np.array([Maintenance.CM]))
    assert state.loss_shock[0, 0] == 0.0
    assert state.loss_ageing[0, 0] == pytest.approx(ageing - (CCM - shock), rel=1e-12)
    assert state.hours_since_sm[0] == 0 and state.pending_shocks[0, 0] == 0


def test_hourly_process_matches_closed_form_replay_on_table_5_1(table_5_1) -> None:
    """Two algorithms for one model: hourly stepping and the closed form used for fitting."""
    log = read_strut_log(table_5_1)
    q = 0.05
    cfg = solution_36_config(virtual_age_factor=q)
    event_action = {"sm": Maintenance.SM, "cm": Maintenance.CM, "inspect": Maintenance.OPERATE}
    actions = {int(t): event_action[e] for t, e in zip(log.t_h, log.event, strict=True)}
    # A shock opens right after the maintenance before each CM (the replay's convention).
    onsets = (200, 332)
    before = run_script(cfg, int(log.t_h[-1]), actions, shocks_at=onsets)
    replay = deterministic_pi(SOLUTION_36 | {"csm": CSM}, log, virtual_age_factor=q)[0]
    hourly = np.array([before[int(t)] for t in log.t_h])
    np.testing.assert_allclose(hourly, replay, rtol=0, atol=1e-13)


def test_same_seed_same_path_bit_for_bit_and_different_seeds_differ() -> None:
    cfg = AgeingConfig(shock_rate_per_h=0.01, independent_struts=True)
    one = simulate_fleet(5, 2000, rng=np.random.default_rng(7), config=cfg)
    two = simulate_fleet(5, 2000, rng=np.random.default_rng(7), config=cfg)
    other = simulate_fleet(5, 2000, rng=np.random.default_rng(8), config=cfg)
    assert np.array_equal(one.pi, two.pi)
    assert np.array_equal(one.final.n_shocks, two.final.n_shocks)
    assert not np.array_equal(one.pi, other.pi)


def test_shock_sequence_is_common_to_policies_with_one_seed() -> None:
    cfg = AgeingConfig(shock_rate_per_h=0.02)
    base = simulate_fleet(20, 3000, BASELINE_POLICY, rng=3, config=cfg)
    lazy = simulate_fleet(
        20, 3000, FixedSchedule(sm_interval_h=80, cm_delay_h=48), rng=3, config=cfg
    )
    assert np.array_equal(base.final.n_shocks, lazy.final.n_shocks)
    assert not np.array_equal(base.pi, lazy.pi)


def test_shock_counts_follow_the_poisson_rate() -> None:
    rate, hours, trucks = 0.005, 2000, 3000
    cfg = AgeingConfig(shock_rate_per_h=rate)
    history = simulate_fleet(
        trucks,
        hours,
        FixedSchedule(sm_interval_h=40, cm_delay_h=0),
        rng=11,
        config=cfg,
        record_every_h=hours,
    )
    counts = history.final.n_shocks[:, 0]
    # Total count: exact two-sided Poisson test of the rate.
    total, expected = counts.sum(), rate * hours * trucks
    p_total = 2 * min(stats.poisson.cdf(total, expected), stats.poisson.sf(total - 1, expected))
    assert p_total > 1e-3, (total, expected)
    # Dispersion: variance/mean = 1 for Poisson (index-of-dispersion chi-square test).
    dispersion = ((counts - counts.mean()) ** 2).sum() / counts.mean()
    p_disp = 2 * min(stats.chi2.cdf(dispersion, trucks - 1), stats.chi2.sf(dispersion, trucks - 1))
    assert p_disp > 1e-3, counts.var() / counts.mean()


def test_default_calibration_follows_table_6_4() -> None:
    history = simulate_fleet(300, STRUT_LIFE_H, rng=2024, record_every_h=HOURS_PER_YEAR)
    mean = history.mean_pi()
    table_6_4 = {3: 17_794_303 / 19_270_000, 5: 15_751_876 / 19_270_000, 7: 13_140_924 / 19_270_000}
    for year, target in table_6_4.items():
        assert mean[year] == pytest.approx(target, abs=0.015), (year, mean[year], target)


def test_solution_36_alone_ages_linearly_and_misses_table_6_4() -> None:
    """The claim in docs/ageing.md: without virtual age, 40-h SM gives a straight line."""
    cfg = AgeingConfig(sm=Restoration(amount=ParamDist(value=CSM)), virtual_age_factor=0.0)
    mean = simulate_fleet(
        200, STRUT_LIFE_H, rng=5, config=cfg, record_every_h=HOURS_PER_YEAR
    ).mean_pi()
    drops = 1 - mean[1:]
    per_year = np.diff(np.concatenate([[0.0], drops]))
    assert per_year.max() / per_year.min() < 1.15  # linear: equal loss every year
    assert mean[7] > 0.78  # Table 6.4 says 0.68


@pytest.mark.parametrize(
    ("preset", "check"),
    [
        ("as_good_as_new", lambda post: np.allclose(post, 1.0)),
        ("as_bad_as_old", lambda post: np.allclose(post, post[0])),
        ("better_than_old", lambda post: np.allclose(post, 1.0)),
        ("worse_than_old", lambda post: np.all(np.diff(post) < 0)),
        ("better_than_new", lambda post: post[-1] > 1.0 and np.all(post <= 1.05 + 1e-12)),
    ],
)
def test_quality_presets_behave_as_their_names_say(preset, check) -> None:
    cfg = AgeingConfig.model_validate(
        {"preset": preset, "shock_rate_per_h": 0.0, "virtual_age_factor": 0.0}
    ).deterministic()
    process = AgeingProcess(cfg, np.random.default_rng(0))
    state = process.new_state(1)
    post_sm = []
    for h in range(1, 40 * 12 + 1):
        process.advance_hour(state)
        if h % 40 == 0:
            process.apply(state, np.array([Maintenance.SM]))
            post_sm.append(float(state.pi[0, 0]))
    assert check(np.array(post_sm)), post_sm


actions_strategy = st.lists(st.sampled_from([0, 0, 0, 0, 1, 2, 3]), min_size=1, max_size=300)


@settings(max_examples=40, deadline=None)
@given(
    actions=actions_strategy,
    seed=st.integers(0, 2**32 - 1),
    independent=st.booleans(),
    preset=st.sampled_from([None, "better_than_new", "worse_than_old", "as_good_as_new"]),
)
def test_process_invariants_under_random_actions(actions, seed, independent, preset) -> None:
    raw: dict[str, object] = {"shock_rate_per_h": 0.05, "independent_struts": independent}
    if preset:
        raw["preset"] = preset
    cfg = AgeingConfig.model_validate(raw)
    process = AgeingProcess(cfg, np.random.default_rng(seed))
    state = process.new_state(3)
    counts = {1: 0, 2: 0, 3: 0}
    for step, a in enumerate(actions, start=1):
        process.advance_hour(state)
        acts = np.array([a, 0, (a + 1) % 4])
        process.apply(state, acts)
        for kind in counts:
            counts[kind] += int(acts[0] == kind)
        pi = state.pi
        assert np.all(np.isfinite(pi)) and np.all(pi >= 0) and np.all(pi <= cfg.pi_max + 1e-12)
        assert state.age_h[0] == step
        assert np.all(state.hours_since_sm <= state.hours_since_rebuild)
        assert np.all(state.hours_since_rebuild <= state.age_h)
        if acts[0] == Maintenance.REBUILD:
            assert np.all(state.pi[0] == 1.0) and state.pending_shocks[0].sum() == 0
        if acts[0] == Maintenance.CM:
            assert state.pending_shocks[0].sum() == 0
        if preset == "as_good_as_new" and acts[0] == Maintenance.SM:
            assert np.all(state.loss_ageing[0] == 0.0)
    assert (state.n_sm[0], state.n_cm[0], state.n_rebuild[0]) == (counts[1], counts[2], counts[3])
    assert np.all(state.n_shocks >= state.pending_shocks)


def test_state_copy_does_not_share_arrays() -> None:
    process = AgeingProcess(AgeingConfig(), np.random.default_rng(0))
    state = process.new_state(2)
    twin = state.copy()
    process.advance_hour(state)
    assert twin.age_h[0] == 0 and state.age_h[0] == 1


def test_bad_policy_and_process_arguments_are_rejected() -> None:
    with pytest.raises(ValueError, match="sm_interval_h"):
        FixedSchedule(sm_interval_h=0)
    with pytest.raises(ValueError, match="rebuild_pi"):
        FixedSchedule(rebuild_pi=1.2)
    process = AgeingProcess(AgeingConfig(), np.random.default_rng(0))
    state = process.new_state(2)
    with pytest.raises(ValueError, match="one action per truck"):
        process.apply(state, np.array([0]))
    with pytest.raises(ValueError, match=r"0\.\.3"):
        process.apply(state, np.array([0, 7]))


# -- per-truck streams read ahead ---------------------------------------------------------------
def test_truck_streams_give_each_truck_its_generators_draws_in_order() -> None:
    """Blocks read ahead, refilled, widened and adopted: truck i still gets exactly the values
    its generator gives one call at a time (standard normal and standard exponential)."""
    for kind, direct in (("normal", "standard_normal"), ("exponential", "standard_exponential")):
        streams = TruckStreams([np.random.default_rng(s) for s in range(3)], kind)
        twins = [np.random.default_rng(s) for s in range(3)]
        rng = np.random.default_rng(99)
        for _ in range(400):  # up to 70 a truck at once: past a block of 64, so it widens
            trucks = np.sort(rng.choice(3, size=int(rng.integers(0, 6)) ** 2 * 2))
            got = streams.take(trucks)
            want = np.concatenate(
                [getattr(twins[i], direct)(int((trucks == i).sum())) for i in range(3)]
            )
            np.testing.assert_array_equal(got, want)
        # A truck built alone joins the batch: it continues with the other's read-ahead draws.
        alone = TruckStreams([np.random.default_rng(7)], kind)
        alone.take(np.zeros(5, dtype=int))
        streams.adopt(1, alone, 0)
        twin = np.random.default_rng(7)
        getattr(twin, direct)(5)
        np.testing.assert_array_equal(
            streams.take(np.ones(100, dtype=int)), getattr(twin, direct)(100)
        )


def test_param_dist_draws_are_numpys_normal_and_lognormal() -> None:
    """``sample`` transforms its own standard normal draws (the arithmetic the read-ahead
    streams share): numpy's ``normal`` to within an ulp (where it fuses ``loc + scale * z`` into
    one FMA, as on aarch64) and the same draws as ``from_standard_normal``."""
    normal = ParamDist(value=2.3, dist="normal", spread=0.05)
    lognormal = ParamDist(value=0.4, dist="lognormal", spread=0.7)
    z = np.random.default_rng(3).standard_normal(1000)
    np.testing.assert_array_max_ulp(
        normal.sample(np.random.default_rng(3), (1000,)),
        np.random.default_rng(3).normal(2.3, 0.05, size=1000),
        maxulp=1,
    )
    np.testing.assert_array_max_ulp(
        lognormal.sample(np.random.default_rng(3), (1000,)),
        0.4 * np.exp(np.random.default_rng(3).normal(0.0, 0.7, size=1000)),
        maxulp=1,
    )
    for dist in (normal, lognormal, ParamDist(value=1.0)):
        np.testing.assert_array_equal(
            dist.from_standard_normal(z), dist.sample(np.random.default_rng(3), (1000,))
        )
    with pytest.raises(ValueError, match="uniform"):
        ParamDist(value=1.0, dist="uniform", spread=0.1).from_standard_normal(np.zeros(2))


def test_read_ahead_draws_follow_the_direct_draws() -> None:
    """A per-truck process with its parameter draws read ahead follows the one drawing each
    value directly (the path a uniform parameter takes), under SM, CM and rebuilds: the same
    losses, parameters and shock arrivals, bit for bit where numpy's ``**`` and ``exp`` are
    the C library's (else to 1e-12); and two processes that draw differently cannot swap
    trucks."""
    cfg = AgeingConfig.model_validate({"shock_rate_per_h": 0.02})
    ahead = AgeingProcess(cfg, [np.random.default_rng(s) for s in range(6)])
    direct = AgeingProcess(cfg, [np.random.default_rng(s) for s in range(6)])
    assert ahead._draws is not None
    # The direct path on draw streams nothing has read ahead (the same spawns as in __init__).
    direct._draws = None
    direct._draw_rngs = [np.random.default_rng(s).spawn(2)[1] for s in range(6)]
    states = [p.new_state(6) for p in (ahead, direct)]
    rng = np.random.default_rng(0)
    for _ in range(300):
        hours = rng.integers(0, 9, size=6)
        actions = rng.choice(4, size=6, p=[0.6, 0.2, 0.15, 0.05])
        for process, state in zip((ahead, direct), states, strict=True):
            process.advance(state, hours)
            process.apply(state, actions)
    # Two code paths: read ahead, the process runs in the compiled loops (compiled_process), whose
    # `**` and `exp` are the C library's pow and exp; drawing directly, it runs in numpy, whose
    # float64 `**` and `exp` are its own SIMD kernels on AVX-512 (SVML pow, numpy's exp), a
    # last-bit difference for some values (loss_shock by 6.9e-18 in one report). Exact where
    # the conftest helper finds numpy's the C library's (AVX2); else rtol 1e-12: one-ulp
    # differences in pow/exp carried through these runs stay below 2e-15 relative (measured
    # with one value in twenty nudged by an ulp), and atol 1e-15 covers losses near 0 after a
    # CM (the losses here are below 0.05, whose ulp is 7e-18).
    exact = numpy_is_the_c_librarys()
    for f in ("loss_ageing", "loss_shock", "a", "b", "shock_c", "shock_d", "next_shock_h"):
        x, y = getattr(states[0], f), getattr(states[1], f)
        if exact:
            np.testing.assert_array_equal(x, y, err_msg=f)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-15, err_msg=f)
    assert states[0].n_shocks.sum() > 20 and states[0].n_cm.sum() > 20
    with pytest.raises(ValueError, match="draw alike"):
        ahead.adopt_truck(0, direct, 0)


LOOP_CONFIGS = {
    "default": {},
    "four struts, many shocks, few slots, fixed b and c": {
        "independent_struts": True,
        "shock_rate_per_h": 0.05,
        "max_pending_shocks": 2,
        "b": {"value": B},
        "c": {"value": C},
    },
    "relative SM, renewing CM": {
        "sm": {"mode": "relative", "amount": {"value": 0.9, "dist": "lognormal", "spread": 0.1}},
        "cm": {"mode": "renew"},
        "shock_rate_per_h": 0.02,
    },
    "large SM, better than new (the floor)": {
        "sm": {"amount": {"value": 0.05, "dist": "lognormal", "spread": 0.2}},
        "pi_max": 1.3,
        "shock_rate_per_h": 0.02,
    },
    "renewing SM, relative CM, fixed a and d": {
        "sm": {"mode": "renew"},
        "cm": {"mode": "relative", "amount": {"value": 0.8}},
        "a": {"value": A},
        "d": {"value": D},
        "shock_rate_per_h": 0.02,
    },
    "no shocks": {"shock_rate_per_h": 0.0},
}


@pytest.mark.parametrize("name", list(LOOP_CONFIGS))
@pytest.mark.parametrize("block", [64, 2])
def test_compiled_per_compiled_process_follow_the_numpy_process(
    name: str, block: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A per-truck process stepped in the compiled loops follows the numpy one: the same
    shocks, slots, counters and draws, and the same losses, PI paths and parameters, bit for
    bit where numpy's ``**`` and ``exp`` are the C library's (else to 1e-12), under random
    actions, hours per truck or one number for all, and injected shocks. Blocks of 2 draws
    with no reserve make the loops stop for refills and wider blocks again and again; the
    numpy process keeps blocks of 64, so the stops leave no trace."""
    cfg = AgeingConfig.model_validate(LOOP_CONFIGS[name])
    n = 12
    rngs = [np.random.default_rng(s) for s in range(n)]
    reference = AgeingProcess(cfg, rngs, loops="numpy")
    monkeypatch.setattr("hislo.sims.ageing.streams.BLOCK", block)
    monkeypatch.setattr("hislo.sims.ageing.process._RESERVE", 8 if block == 64 else 0)
    compiled = AgeingProcess(cfg, [np.random.default_rng(s) for s in range(n)])
    assert compiled.compiled and not reference.compiled
    states = (reference.new_state(n), compiled.new_state(n))
    exact = numpy_is_the_c_librarys()
    rng = np.random.default_rng(1)

    def same(x: np.ndarray, y: np.ndarray, what: str) -> None:
        if exact or not np.issubdtype(x.dtype, np.floating):
            np.testing.assert_array_equal(x, y, err_msg=what)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-15, err_msg=what)

    processes = (reference, compiled)
    slots_full = floor_reached = False
    for step in range(150):
        hours: np.ndarray | int = 8 if step % 5 == 4 else rng.integers(0, 30, size=n)
        actions = rng.choice(4, size=n, p=[0.55, 0.25, 0.15, 0.05])
        path = step % 2 == 0
        pis = [p.advance(s, hours, path=path) for p, s in zip(processes, states, strict=True)]
        for p, s in zip(processes, states, strict=True):
            p.apply(s, actions)
            if step % 7 == 3:
                p.inject_shock(s, np.array([0, 5]))
        for f in fields(AgeingState):
            same(getattr(states[0], f.name), getattr(states[1], f.name), f"{f.name}, {step}")
        if path:
            assert pis[0] is not None and pis[1] is not None
            for i in range(n):
                h = int(np.broadcast_to(hours, (n,))[i])
                same(pis[0][:h, i], pis[1][:h, i], f"PI path, {step}, {i}")
        slots_full |= bool((states[1].shock_age_h != -1).all(axis=-1).any())
        floor_reached |= bool((states[1].loss_ageing == 1.0 - cfg.pi_max).any())
    assert states[1].n_sm.sum() > 100 and states[1].n_rebuild.sum() > 10
    if cfg.shock_rate_per_h > 0.0:
        assert states[1].n_shocks.sum() > 20 and states[1].n_cm.sum() > 50
    if name.startswith("four"):
        assert slots_full  # every slot of a strut taken, and more shocks arriving
    if cfg.pi_max > 1.0:
        assert floor_reached  # an SM's restoration cut off at better than new
    if block == 2:
        assert compiled._draws is not None and compiled._draws.block.shape[1] > 2


def test_compiled_loops_refuse_a_state_of_another_shape_and_fractional_actions() -> None:
    """numba checks no bounds: a state with more trucks, struts or slots than the process
    would read and write past its streams and scratch, so it is refused first."""
    process = AgeingProcess(AgeingConfig(), [np.random.default_rng(s) for s in range(2)])
    assert process.compiled
    six = AgeingProcess(AgeingConfig(), [np.random.default_rng(s) for s in range(6)])
    for other in (six.new_state(6), process.new_state(2).select(np.array([0, 1, 1]))):
        with pytest.raises(ValueError, match=r"the state has \(trucks, struts, slots\)"):
            process.advance(other, 8)
        with pytest.raises(ValueError, match=r"the state has \(trucks, struts, slots\)"):
            process.apply(other, np.ones(len(other.age_h), dtype=int))
    state = process.new_state(2)
    with pytest.raises(ValueError, match=r"actions must be 0\.\.3"):
        process.apply(state, np.array([1.5, 0.0]))
    process.apply(state, np.array([1.0, 2.0]))  # whole numbers as floats are actions
    assert state.n_sm.tolist() == [1, 0] and state.n_cm.tolist() == [0, 1]


def test_loops_keyword_is_checked_and_uniform_draws_stay_in_numpy() -> None:
    with pytest.raises(ValueError, match="`loops`"):
        AgeingProcess(AgeingConfig(), [np.random.default_rng(0)], loops="fast")  # type: ignore[arg-type]
    uniform = AgeingConfig.model_validate({"b": {"value": 1.6, "dist": "uniform", "spread": 0.05}})
    assert not AgeingProcess(uniform, [np.random.default_rng(0)]).compiled
    assert not AgeingProcess(AgeingConfig(), np.random.default_rng(0)).compiled  # shared


def test_every_copy_of_the_pi_formula_is_the_reference() -> None:
    """The compiled loops keep their own copy of PI = max(1 - loss_ageing - loss_shock, 0)
    (numba's cache sees only a loop's own file): each gives the reference's bits."""
    from hislo.envs import reward
    from hislo.sims.ageing import compiled_process
    from hislo.sims.ageing.pi import performance_index

    rng = np.random.default_rng(11)
    losses = np.concatenate([rng.uniform(-0.2, 1.2, (500, 2)), [[0.0, 0.0], [1.0, 0.0]]])
    expected = performance_index(losses[:, 0], losses[:, 1])
    assert (expected == 0).any() and (expected > 1).any()
    for copy in (compiled_process._performance_index, reward._performance_index):
        got = np.array([copy(a, b) for a, b in losses])
        assert got.tobytes() == expected.tobytes(), copy
