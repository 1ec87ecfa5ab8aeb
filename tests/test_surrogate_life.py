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
    return Truck(TruckConfig(strut_model="linear"))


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


def test_an_exact_life_names_the_hour_without_a_static_equilibrium(monkeypatch) -> None:
    """Hydro-pneumatic struts at PI 0.2 cannot carry the truck: the error names the truck and
    hour of that event among all of the life's, across chunks (two events a chunk here)."""
    import pandas as pd

    from hislo.sims import life
    from hislo.sims.errors import HisloInputError

    monkeypatch.setattr(life, "EXACT_CHUNK", 2)
    hydro = Truck(TruckConfig(strut_model="hydropneumatic"))

    def frame(pi: list[float]) -> pd.DataFrame:
        return pd.DataFrame({"t_h": np.arange(len(pi)), "pi": pi, "loss_shock": 0.0})

    with pytest.raises(HisloInputError, match=r"at hour 3 \(PI 0\.200\): no static equilibrium"):
        life._score([frame([1.0, 0.95, 0.9, 0.2])], hydro, True, None, False)
    with pytest.raises(HisloInputError, match=r"at truck 1, hour 0 \(PI 0\.200\)"):
        life._score([frame([1.0, 0.9]), frame([0.2])], hydro, True, None, False)


def test_a_diverged_life_names_its_first_three_events_and_counts_the_rest() -> None:
    """Runs numbered over all trucks' events map back to truck and hour; after three, a count."""
    import pandas as pd

    from hislo.sims import life
    from hislo.sims.errors import SimulationDivergedError

    frames = [
        pd.DataFrame({"t_h": np.arange(3), "pi": [1.0, 0.9, 0.8], "loss_shock": 0.0}),
        pd.DataFrame({"t_h": np.arange(10, 14), "pi": [0.7, 0.6, 0.5, 0.4], "loss_shock": 0.0}),
    ]
    where = life._event_hours(frames, SimulationDivergedError([2, 3, 5, 6], 0.002))
    assert where == (
        "the exact HISLO event at truck 0, hour 2 (PI 0.800), truck 1, hour 10 (PI 0.700), "
        "truck 1, hour 12 (PI 0.500) and 1 more"
    )
    one = life._event_hours(frames[1:], SimulationDivergedError([1], 0.002))
    assert one == "the exact HISLO event at hour 11 (PI 0.600)"


def test_one_truck_ages_in_the_compiled_loops_as_in_numpy(monkeypatch) -> None:
    """``age_one_truck`` runs a per-truck process (compiled): the frame of a shared-generator
    numpy process from the same seed, bit for bit where numpy's ``pow`` and ``exp`` are the C
    library's."""
    from hislo.sims import life
    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.ageing.process import BASELINE_POLICY, AgeingProcess
    from tests.conftest import numpy_is_the_c_librarys

    config = AgeingConfig(independent_struts=True, shock_rate_per_h=0.01)
    compiled = life.age_one_truck(3000, BASELINE_POLICY, np.random.default_rng(3), config)
    monkeypatch.setattr(
        life, "AgeingProcess", lambda c, rngs: AgeingProcess(c, rngs[0], loops="numpy")
    )
    reference = life.age_one_truck(3000, BASELINE_POLICY, np.random.default_rng(3), config)
    assert compiled["cm"].sum() > 0 and compiled["sm"].sum() > 0
    assert compiled[["sm", "cm", "rebuild"]].equals(reference[["sm", "cm", "rebuild"]])
    if numpy_is_the_c_librarys():
        assert compiled.equals(reference)
    else:
        np.testing.assert_allclose(compiled["pi"], reference["pi"], rtol=1e-12)
