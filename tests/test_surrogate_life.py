"""Surrogate error bound and the whole strut life."""

from __future__ import annotations

import numpy as np
import pytest

from hislo.sims.ageing.process import HOURS_PER_YEAR
from hislo.sims.life import strut_life
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import SeatSurrogate


@pytest.fixture(scope="module")
def truck() -> Truck:
    return Truck()


def test_linear_surrogate_within_0_05_percent(truck) -> None:
    table = SeatSurrogate.build(truck)
    assert table.validate(truck, n_states=60, seed=1) < 5e-4


@pytest.mark.slow
def test_hydropneumatic_surrogate_within_0_05_percent() -> None:
    truck = Truck(TruckConfig(strut_model="hydropneumatic"))
    table = SeatSurrogate.build(truck)
    assert table.validate(truck, n_states=30, seed=2) < 5e-4


def test_surrogate_refuses_states_outside_the_table(truck) -> None:
    table = SeatSurrogate.build(truck, axes=(np.linspace(0.6, 1.0, 9),))
    with pytest.raises(ValueError, match="outside the table"):
        table(np.array([0.5]))


def test_life_exact_and_surrogate_agree(truck) -> None:
    exact = strut_life(truck, 120, rng=3, exact=True)
    approx = strut_life(truck, 120, rng=3)
    np.testing.assert_allclose(approx.table["rms_vertical"], exact.table["rms_vertical"], rtol=5e-4)
    assert exact.table["sm"].sum() >= 2  # 40-hour SM (a CM restarts the clock)


def test_life_over_a_year_records_every_hour(truck) -> None:
    life = strut_life(truck, HOURS_PER_YEAR, rng=0)
    assert len(life.table) == HOURS_PER_YEAR + 1
    s = life.summary()
    assert s["pi_end"] < 1.0 and s["n_sm"] > 100
    assert np.all(np.isfinite(life.table["aw_z"]))


def test_a_stale_cached_table_is_checked_and_rebuilt(tmp_path, monkeypatch) -> None:
    from hislo.sims.truck.surrogate import cached_surrogate, forget_cached_tables

    monkeypatch.setenv("HISLO_CACHE_DIR", str(tmp_path))
    forget_cached_tables()
    truck = Truck(TruckConfig(strut_model="linear"))
    good = cached_surrogate(truck).values["rms_vertical"].copy()
    (path,) = tmp_path.glob("surrogate-*.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["value_rms_vertical"] = arrays["value_rms_vertical"] * 1.01  # a table gone stale
    np.savez(path, **arrays)
    forget_cached_tables()
    rebuilt = cached_surrogate(truck).values["rms_vertical"]
    np.testing.assert_array_equal(rebuilt, good)
    forget_cached_tables()
