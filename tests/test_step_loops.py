"""The compiled loops of a maintenance step (``sims/epoch.py``, ``envs/reward.py``,
``DailyExposure.score_days``) against the numpy they stand for, bit for bit (the VDV's powers
where numpy's ``**`` is the C library's, else to 1e-12)."""

from __future__ import annotations

import numpy as np
import pytest

from hislo.envs.core import INT_INFO_KEYS, StrutMaintenanceCore, info_row, info_rows
from hislo.envs.observation import encode, measure
from hislo.envs.reward import FINISH_ROWS, finish_epoch
from hislo.sims import epoch
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.maintenance import (
    EXPOSURE_METRICS,
    MAINTENANCE_LABELS,
    Costs,
    MaintenanceSim,
    StepTotals,
)
from hislo.sims.struts import STRUT_MODELS
from hislo.sims.truck.config import TruckConfig
from hislo.sims.wbv.daily import TALLIES, DailyExposure, OpenDays, tally_days
from tests.conftest import numpy_is_the_c_librarys


@pytest.mark.parametrize("name", sorted(STRUT_MODELS))
def test_a_declared_first_axis_is_the_models_state(name: str) -> None:
    """The line look-up reads a model's state from its ``first_axis``: the first axis must be
    ``clip(pi + gain * shock, low, high)`` exactly, and the other axes the shock's alone."""
    model = STRUT_MODELS[name]
    axis = model.first_axis
    assert axis is not None, f"{name} declares no first axis: the envs read it point by point"
    rng = np.random.default_rng(3)
    pi = rng.uniform(0.3, 1.0, 5000)
    shock = np.where(rng.uniform(size=5000) < 0.3, 0.0, rng.uniform(0.0, 0.8, 5000))
    states = model.state(pi, shock)
    first = np.clip(pi + axis.shock_gain * shock, axis.low, axis.high)
    assert states[:, 0].tobytes() == first.tobytes()
    assert states[:, 1:].tobytes() == model.state(np.ones(5000), shock)[:, 1:].tobytes()
    # Both clips bind somewhere in the sample where the model has them.
    if np.isfinite(axis.high):
        assert (first == axis.high).any() and (first < axis.high).any()


def _sims(strut_model: str, n: int, background: float) -> tuple[MaintenanceSim, MaintenanceSim]:
    """Two simulations of the same trucks: the line look-up, and point by point."""
    sims = []
    for _ in range(2):
        sim = MaintenanceSim(
            AgeingConfig(shock_rate_per_h=0.02, independent_struts=strut_model == "linear"),
            TruckConfig(strut_model=strut_model),
            "surrogate",
            Costs(),
            0.5,
            n,
            background_aw_m_s2=background,
        )
        sim.reset([np.random.default_rng(100 + i) for i in range(n)], age_h=np.arange(n) * 900)
        sims.append(sim)
    sims[1]._on_lines = False
    return sims[0], sims[1]


@pytest.mark.parametrize(
    ("strut_model", "metric", "background"),
    [
        ("hydropneumatic", "rms", 0.2),
        ("linear", "a8_excess", 0.5),
        ("hydropneumatic", "vdv_excess", 2.0),
    ],
)
def test_the_line_look_up_gives_the_point_by_point_numbers(
    strut_model: str, metric: str, background: float
) -> None:
    n = 12
    on_lines, by_points = _sims(strut_model, n, background)
    assert on_lines._on_lines and not by_points._on_lines
    rng = np.random.default_rng(5)
    fields = [*TALLIES, "hours", "exposure", "rms_sum", "aw_sum", "shocks", "failed"]
    for _ in range(120):
        actions = np.where(rng.uniform(size=n) < 0.8, 0, rng.integers(0, 4, n))
        hours = rng.integers(0, 12, n)
        totals = []
        for sim in (on_lines, by_points):
            out = StepTotals(n)
            sim.maintain(actions, out)
            sim.work(hours, out, metric)  # type: ignore[arg-type]
            totals.append(out)
        for name in [*fields, "last_rms_m_s2", "downtime_h"]:
            a, b = (getattr(t, name) for t in totals)
            assert a.tobytes() == b.tobytes(), name
        assert totals[0].cost_by_label.tobytes() == totals[1].cost_by_label.tobytes()
    assert on_lines.state is not None
    assert on_lines.state.n_shocks.sum() > 0  # shocks changed lines on the way
    assert (totals[0].exposure > 0).any(), "an exposure to compare"


def test_score_days_is_close_days_then_tally_days() -> None:
    rng = np.random.default_rng(11)
    day = DailyExposure(shift_h=8, background_aw_m_s2=0.3)
    n, width = 7, 20
    trucks = np.array([5, 0, 3, 1, 4, 2, 6])
    n_hours = np.array([20, 0, 7, 8, 1, 17, 16])
    hourly = rng.uniform(1.0, 25.0, (n, width, 3))
    results = []
    for scored in (False, True):
        open_days = OpenDays(n)
        open_days.hours[:] = np.arange(n) % 8
        open_days.energy[:] = np.linspace(0, 50, n)
        open_days.vdv4[:] = np.linspace(0, 900, n)
        totals = [np.zeros(n, dtype=np.int64) for _ in range(3)] + [np.zeros(n) for _ in range(4)]
        if scored:
            day.score_days(trucks, n_hours, hourly, (1, 2), open_days, *totals)
        else:
            closed = day.close_days(
                trucks, n_hours, hourly[:, :, 1].copy(), hourly[:, :, 2].copy(), open_days
            )
            tally_days(*closed, *totals)
        results.append([*totals, open_days.hours, open_days.energy, open_days.vdv4])
    assert results[0][0].sum() > 5  # days closed
    # The loop's powers of the VDV are the C library's; numpy's are its own on AVX-512.
    exact = numpy_is_the_c_librarys()
    for a, b in zip(*results, strict=True):
        if exact or not np.issubdtype(a.dtype, np.floating):
            assert a.tobytes() == b.tobytes()
        else:
            np.testing.assert_allclose(a, b, rtol=1e-12)


def test_hour_sums_and_prices_are_numpys() -> None:
    rng = np.random.default_rng(2)
    n, h, s = 9, 8, 4
    hours = rng.integers(0, h + 1, n)
    rows = np.flatnonzero(hours > 0)
    pi_path = rng.uniform(0.4, 1.0, (h, n, s))
    failed = np.zeros(n, dtype=bool)
    mean = epoch.hour_pi(pi_path, hours, rows, 0.5, failed)
    valid = np.arange(h)[None, :] < hours[rows, None]
    by_rows = np.moveaxis(pi_path[:, rows], 0, 1)
    assert mean.tobytes() == np.where(valid, by_rows.mean(axis=2), 1.0).tobytes()
    below = (np.where(valid, by_rows.min(axis=2), np.inf) < 0.5).any(axis=1)
    assert 0 < below.sum() < len(rows) and failed[rows].tolist() == below.tolist()

    hourly = rng.uniform(0.1, 3.0, (len(rows), h, 3))
    n_shocks = rng.integers(0, 5, (n, s))
    before = n_shocks.sum(axis=1) - rng.integers(0, 2, n)
    for code, metric in enumerate(EXPOSURE_METRICS):
        # hours, rms, aw, exposure, A(8) and VDV excesses (each its own start), shocks, last
        out = [np.zeros(n, dtype=np.int64), *(np.full(n, 0.5) for _ in range(3))]
        out += [np.full(n, 0.25), np.full(n, 0.75), np.zeros(n, dtype=np.int64), np.full(n, np.nan)]
        epoch.add_hours(rows, hours, hourly, 0, 1, code, n_shocks, before, *out)
        last = hours[rows] - 1
        at = (np.arange(len(rows)), last)
        rms_sum = np.cumsum(hourly[:, :, 0], axis=1)[at]
        aw_sum = np.cumsum(hourly[:, :, 1], axis=1)[at]
        assert out[0][rows].tolist() == hours[rows].tolist()
        assert out[1][rows].tobytes() == (0.5 + rms_sum).tobytes()
        assert out[2][rows].tobytes() == (0.5 + aw_sum).tobytes()
        exposure = {
            "rms": 0.5 + rms_sum,
            "aw": 0.5 + aw_sum,
            "a8_excess": np.full(len(rows), 0.25),
            "vdv_excess": np.full(len(rows), 0.75),
        }[metric]
        assert out[3][rows].tobytes() == exposure.tobytes(), metric
        assert (out[3][np.setdiff1d(np.arange(n), rows)] == 0.5).all()
        assert out[6][rows].tolist() == (n_shocks.sum(axis=1) - before)[rows].tolist()
        assert out[7][rows].tobytes() == hourly[:, :, 0][at].tobytes()
        assert np.isnan(np.delete(out[7], rows)).all()

    actions = rng.integers(0, 4, n)
    money, downtime = np.array([0.0, 1500.0, 15000.0, 120000.0]), np.array([0.0, 2.0, 12.0, 48.0])
    labelled = np.array([1, 2, 3])
    cost, count, down = np.zeros((3, n)), np.zeros((3, n), dtype=np.int64), np.full(n, 1.0)
    epoch.price_actions(actions, money, downtime, labelled, down, cost, count)
    assert down.tobytes() == (1.0 + downtime[actions]).tobytes()
    for row, act in enumerate(labelled):
        assert cost[row].tobytes() == np.where(actions == act, money[act], 0.0).tobytes()
        assert count[row].tolist() == (actions == act).astype(int).tolist()


def test_finish_is_the_documented_reward() -> None:
    """Each reward term as the env docstring states it, in numpy, against the loop."""
    rng = np.random.default_rng(4)
    n, horizon = 50, 1000
    cost = rng.choice([0.0, 1500.0, 15000.0], (3, n))
    downtime_h, failed = rng.uniform(0, 48, n), rng.uniform(size=n) < 0.3
    exposure, rms_sum, aw_sum = rng.uniform(0, 30, (3, n))
    hours, age_h = rng.integers(0, 9, n), rng.integers(900, 1100, n)
    last_epoch = np.where(hours > 0, rng.uniform(1, 3, n), np.nan)
    loss_ageing, loss_shock = rng.uniform(0, 0.6, (n, 4)), rng.uniform(0, 0.6, (n, 4))
    prices, w, scale = np.array([600.0, 250_000.0, 500.0]), 0.02, 1000.0
    last_rms = np.full(n, 9.0)
    money_rows = epoch.price_epoch(cost, downtime_h, failed, age_h, prices, horizon)
    values, terminated, truncated = finish_epoch(
        money_rows, failed, exposure, rms_sum, aw_sum, hours, last_epoch, age_h,
        loss_ageing, loss_shock, horizon, w, scale, last_rms,
    )  # fmt: skip
    got = dict(zip(FINISH_ROWS, values, strict=True))
    downtime_cost = downtime_h * 600.0
    money = ((np.zeros(n) + cost[0]) + cost[1]) + cost[2] + downtime_cost
    failure = np.where(failed, 250_000.0 + 500.0 * np.maximum(horizon - age_h, 0), 0.0)
    expected = {
        "rms": rms_sum / np.maximum(hours, 1),
        "aw": aw_sum / np.maximum(hours, 1),
        "reward_exposure": -(w * exposure),
        "reward_cost": -(money + failure) / scale,
        "cost_downtime": downtime_cost,
        "cost_failure": failure,
        "reward": -(w * exposure) - (money + failure) / scale,
        "pi": np.maximum(1.0 - loss_ageing - loss_shock, 0.0).min(axis=1),
    }
    for key, value in expected.items():
        assert got[key].tobytes() == value.tobytes(), key
    assert (got["pi"] == 0.0).any()
    assert terminated.tolist() == failed.tolist()
    assert truncated.tolist() == (~failed & (age_h >= horizon)).tolist()
    assert last_rms.tobytes() == np.where(hours > 0, last_epoch, 9.0).tobytes()


def test_observation_loops_are_numpys() -> None:
    rng = np.random.default_rng(6)
    n = 40
    columns = [rng.integers(-5, 400, n), rng.integers(0, 6000, n), rng.integers(0, 40000, n)]
    columns += [rng.integers(0, 9, n), rng.uniform(-0.5, 12.0, n), rng.integers(0, 40000, n)]
    pi, trend = rng.uniform(-0.1, 1.1, n), [rng.uniform(0, 150, n), rng.uniform(0, 12, n)]
    got = encode(*columns, horizon_h=34650, max_pending_shocks=8, pi=pi, trend=trend)
    scales = [200.0, 5000.0, 34650, 8, 10.0, 34650]
    scaled = [np.asarray(c) / sc for c, sc in zip(columns, scales, strict=True)]
    scaled += [pi, trend[0] / 100.0, trend[1] / 10.0]
    expected = np.clip(np.column_stack(scaled).astype(np.float32), 0.0, 1.0)
    assert got.dtype == np.float32 and got.tobytes() == expected.tobytes()
    assert (got == 0).any() and (got == 1).any()

    shock_age_h = np.where(rng.uniform(size=(n, 4, 8)) < 0.3, rng.integers(0, 50, (n, 4, 8)), -1)
    last_rms, noise = rng.uniform(0, 3, n), rng.standard_normal((n, 16))
    noise_at = rng.integers(0, 16, n)
    trucks = np.array([3, 0, 17, 39])
    z = noise[trucks, noise_at[trucks]]
    at_before = noise_at.copy()
    measured, pending = measure(trucks, shock_age_h, last_rms, noise, noise_at, 2.0)
    assert measured.tobytes() == np.maximum(0.0, last_rms[trucks] + 2.0 * z).tobytes()
    assert pending.tolist() == (shock_age_h != -1).sum(axis=-1).max(axis=1)[trucks].tolist()
    assert (noise_at - at_before).tolist() == np.isin(np.arange(n), trucks).astype(int).tolist()


def test_info_rows_hold_ints_and_floats_as_documented() -> None:
    core = StrutMaintenanceCore.from_kwargs(2, horizon_h=200)
    core.reset([0, 1], [np.random.default_rng(0), np.random.default_rng(1)])
    *_, info = core.step(np.array([1, 0]))
    row = info_row(info, 1)
    assert list(row) == list(info)
    for key, value in row.items():
        assert type(value) is (int if key in INT_INFO_KEYS else float), key
    assert {f"cost_{label}" for label in MAINTENANCE_LABELS.values()} <= set(row)
    assert row["hours"] == 8 and row["n_sm"] == 0
    assert info_rows(info) == [info_row(info, 0), row]
    assert [type(v) for v in info_rows(info)[1].values()] == [type(v) for v in row.values()]


SIGNATURES = """
import numpy as np
from hislo.envs.core import StrutMaintenanceCore
from hislo.envs.observation import encode_columns, measure
from hislo.envs.reward import finish_epoch
from hislo.sims import epoch
from hislo.sims.maintenance import StepTotals
from hislo.sims.wbv import daily
cores = [
    StrutMaintenanceCore.from_kwargs(3, horizon_h=300, w_wbv=1, rms_noise_m_s2=0, cost_scale=1000,
                         costs={"downtime_cost_per_h": 600, "failure_cost": 1}),
    StrutMaintenanceCore.from_kwargs(2, framing="interval", strut_model="linear", observe_pi=True,
                         horizon_h=300),
    StrutMaintenanceCore.from_kwargs(2, strut_model="linear", observe_trend=True, horizon_h=300,
                         exposure_metric="vdv_excess", background_aw_m_s2=1),
]
for core in cores:
    core.reset(np.arange(core.n), [np.random.default_rng(i) for i in range(core.n)])
    for step in range(4):
        core.step(np.arange(core.n) % core.n_actions)
    frozen = np.zeros(core.n, dtype=np.int64)
    frozen.flags.writeable = False
    core.sim.maintain(frozen + 1, StepTotals(core.n))
    core.sim.maintain(np.broadcast_to(np.int64(1), (core.n,)), StepTotals(core.n))
    core.sim.maintain(1, StepTotals(core.n))
loops = [epoch.line_points, epoch.add_hours,
         epoch.price_actions, epoch.price_epoch, finish_epoch, measure,
         encode_columns, daily._score_days]
print(*(len(loop.dispatcher.signatures) for loop in loops))
"""


def test_the_step_loops_compile_one_signature_whatever_the_arguments() -> None:
    """Ints for float settings, read-only or broadcast actions, both framings, the trend and
    the PI observed: a second signature would cost another compile (seconds on a first run).
    (``hour_pi`` runs only for exact physics or a model without a first axis.)"""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", SIGNATURES], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["1"] * 8


def test_step_totals_are_distinct_rows_of_their_blocks() -> None:
    out = StepTotals(3)
    names = [*TALLIES, "hours", "exposure", "rms_sum", "aw_sum", "downtime_h", "shocks"]
    for value, name in enumerate(names, start=1):
        getattr(out, name)[:] = value
    for value, name in enumerate(names, start=1):
        assert (getattr(out, name) == value).all(), name
        assert getattr(out, name).flags.c_contiguous and getattr(out, name).flags.writeable
    assert (out.cost_by_label == 0).all() and (out.count_by_label == 0).all()
    assert np.isnan(out.last_rms_m_s2).all() and not out.failed.any()
    for row, label in enumerate(MAINTENANCE_LABELS.values()):
        out.cost_by_label[row] = row + 10.0
        out.count_by_label[row] = row + 20
        assert (out.cost[label] == row + 10.0).all() and (out.count[label] == row + 20).all()
    assert (out.downtime_h == names.index("downtime_h") + 1).all()  # the labels' rows apart
