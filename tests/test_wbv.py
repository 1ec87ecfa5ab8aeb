"""ISO 2631-1 metrics, validated against the standard's published numbers, not this code."""

from __future__ import annotations

import numpy as np
import pytest

from hislo.sims.wbv import iso2631 as wbv

# ISO 2631-1:1997 Table 3 (principal weightings, factor x 1000), a selection of 1/3-octave bands.
TABLE_3_HZ = [0.5, 1.0, 2.0, 4.0, 6.3, 8.0, 12.5, 16.0, 31.5, 50.0, 80.0]
TABLE_3_WK = [418, 482, 531, 967, 1054, 1036, 902, 768, 405, 246, 132]
TABLE_3_WD = [853, 1011, 890, 512, 323, 253, 161, 125, 63.2, 38.8, 21.1]


@pytest.mark.parametrize(("name", "table"), [("Wk", TABLE_3_WK), ("Wd", TABLE_3_WD)])
def test_analog_weighting_matches_table_3(name, table) -> None:
    gain = wbv.weighting_gain(name, np.array(TABLE_3_HZ))
    np.testing.assert_allclose(gain, np.array(table) / 1000, rtol=0.02)


def test_wk_at_the_values_quoted_in_the_brief() -> None:
    assert wbv.weighting_gain("Wk", 1.0) == pytest.approx(0.4825, rel=0.02)
    assert wbv.weighting_gain("Wk", 6.31) == pytest.approx(1.054, rel=0.02)


def sine(
    f_hz: float, fs: float, seconds: float, amplitude: float = 1.0, offset: float = 0.0
) -> np.ndarray:
    t = np.arange(int(seconds * fs)) / fs
    return offset + amplitude * np.sin(2 * np.pi * f_hz * t)


@pytest.mark.parametrize("fs", [400.0, 610.35, 1000.0])
@pytest.mark.parametrize(("name", "table"), [("Wk", TABLE_3_WK), ("Wd", TABLE_3_WD)])
def test_time_domain_weighting_of_steady_sines_matches_table_3(fs, name, table) -> None:
    for f, w in zip(TABLE_3_HZ, table, strict=True):
        seconds = max(20.0, 40.0 / f)
        weighted = wbv.frequency_weight(sine(f, fs, seconds, 2.0, offset=9.81), fs, name)
        steady = weighted[len(weighted) // 2 :]  # past the 0.4 Hz high-pass transient
        assert wbv.rms(steady) == pytest.approx(2.0 / np.sqrt(2) * w / 1000, rel=0.02), (f, fs)


def test_steady_sine_metrics() -> None:
    fs, f, amp, seconds = 1000.0, 5.0, 1.5, 30.0
    x = sine(f, fs, seconds, amp)
    m = wbv.axis_metrics(x, fs, "z", window_s=(10.0, 30.0))
    w = float(wbv.weighting_gain("Wk", f))
    assert m.aw == pytest.approx(w * amp / np.sqrt(2), rel=0.005)
    assert m.rms == pytest.approx(amp / np.sqrt(2), rel=0.005)
    assert m.mtvv == pytest.approx(m.aw, rel=0.01)  # steady: every second alike
    assert m.crest_factor == pytest.approx(np.sqrt(2), rel=0.01)
    # VDV of a sine of amplitude A over T: (3/8 A^4 T)^(1/4).
    assert m.vdv == pytest.approx((3 / 8 * (w * amp) ** 4 * 20.0) ** 0.25, rel=0.005)
    assert not m.needs_additional_methods


def test_burst_rms_and_vdv_unweighted() -> None:
    """A 2 s, 3 m/s^2 sine burst in a 10 s window: RMS and VDV by hand."""
    fs = 1000.0
    x = np.zeros(int(10 * fs))
    x[: int(2 * fs)] = sine(4.0, fs, 2.0, 3.0)
    assert wbv.source_rms(x, fs, 0.0, 10.0) == pytest.approx(
        3 / np.sqrt(2) * np.sqrt(2 / 10), rel=0.01
    )
    assert wbv.vdv(x, fs) == pytest.approx((3 / 8 * 3.0**4 * 2.0) ** 0.25, rel=1e-3)


def test_shock_needs_more_than_rms() -> None:
    fs = 1000.0
    x = 0.05 * np.random.default_rng(0).normal(size=int(20 * fs))
    x[int(10 * fs) : int(10 * fs) + 40] += 30.0  # a 40 ms jolt
    m = wbv.axis_metrics(x, fs, "z")
    assert m.crest_factor > wbv.CREST_FACTOR_LIMIT
    assert m.needs_additional_methods
    assert any("crest factor" in r for r in m.reasons)


def test_gravity_offset_does_not_change_weighted_values() -> None:
    fs = 500.0
    x = sine(3.0, fs, 20.0, 1.0)
    a = wbv.axis_metrics(x, fs, "z")
    b = wbv.axis_metrics(x + 9.81, fs, "z")
    assert b.aw == pytest.approx(a.aw, rel=1e-9) and b.rms == pytest.approx(a.rms, rel=1e-9)


def test_vector_sum_uses_seat_factors() -> None:
    assert wbv.vector_sum({"x": 1.0, "y": 1.0, "z": 1.0}) == pytest.approx(np.sqrt(1.96 * 2 + 1))


def test_a8_energy_equivalent_and_hse_points() -> None:
    # Control of Vibration at Work Regulations 2005 Schedule 2: A(8) = sqrt(sum aw_i^2 T_i / 8 h).
    assert wbv.a8([(0.8, 3.0), (0.4, 4.0)]) == pytest.approx(np.sqrt((0.64 * 3 + 0.16 * 4) / 8))
    assert wbv.a8([(1.0, 2.0)], k=1.4) == pytest.approx(0.7)
    # HSE's published points: 100 at the action value 0.5, 529 at the limit 1.15, and its
    # calculator's example A(8) 0.594 m/s^2 = 141 points.
    assert wbv.exposure_points(0.5) == pytest.approx(100)
    assert round(wbv.exposure_points(1.15)) == 529
    assert round(wbv.exposure_points(0.594)) == 141
    assert wbv.eu_verdict(0.6, "a8") == "above action value"
    assert wbv.eu_verdict(22.0, "vdv") == "above limit value"


def test_daily_vdv() -> None:
    assert wbv.vdv_daily([2.0, 2.0]) == pytest.approx(2.0 * 2**0.25)
    assert wbv.vdv_for_exposure(1.0, 10.0, 160.0) == pytest.approx(2.0)


def test_caution_zone_forms() -> None:
    assert wbv.caution_zone(8.0, "B.1") == pytest.approx((0.45, 0.90))
    assert wbv.caution_zone(2.0, "B.1") == pytest.approx((0.90, 1.80))
    assert wbv.caution_zone(0.5, "B.2") == pytest.approx((0.90, 1.80))
    assert wbv.caution_zone_verdict(1.0, 8.0) == "above"
    with pytest.raises(ValueError, match="10 min to 24 h"):
        wbv.caution_zone(30.0)


def test_comfort_bands_overlap_as_in_annex_c() -> None:
    assert wbv.comfort_bands(0.2) == ["not uncomfortable"]
    assert wbv.comfort_bands(0.55) == ["a little uncomfortable", "fairly uncomfortable"]
    assert wbv.comfort_bands(3.29) == ["extremely uncomfortable"]


def test_too_low_sampling_rate_is_rejected() -> None:
    with pytest.raises(ValueError, match="below 400 Hz"):
        wbv.frequency_weight(np.zeros(1000), 200.0, "Wk")


def test_wb_is_a_band_pass_for_reference() -> None:
    g = wbv.weighting_gain("Wb", np.array([0.1, 8.0, 400.0]))
    assert g[1] > 0.9 and g[0] < 0.1 and g[2] < 0.1


# -- an operator's day of HISLO events ---------------------------------------------------------
def test_daily_exposure_agrees_with_the_period_formulas() -> None:
    """DailyExposure's sums give the A(8) and VDV of iso2631's period and event formulas."""
    from hislo.sims.wbv.daily import DailyExposure

    day = DailyExposure(event_s=10.0, shift_h=8, background_aw_m_s2=0.4)
    aw = np.array([1.6, 1.5, 1.4, 1.6, 1.3, 1.2, 1.5, 1.4])
    vdv = np.array([4.4, 4.2, 4.0, 4.3, 3.9, 3.7, 4.1, 4.0])
    rest_h = (3600.0 - 10.0) / 3600.0
    periods = [(a, 10.0 / 3600.0) for a in aw] + [(0.4, rest_h)] * 8
    assert day.a8(day.hour_energy(aw).sum()) == pytest.approx(wbv.a8(periods), rel=1e-12)
    background_vdv = 1.4 * 0.4 * (3600.0 - 10.0) ** 0.25  # ISO 2631-1 eVDV of the rest
    expected = wbv.vdv_daily([*vdv, *[background_vdv] * 8])
    assert day.vdv(day.hour_vdv4(vdv).sum()) == pytest.approx(expected, rel=1e-12)
    # HISLO alone, 8 events of the hydro-pneumatic truck at PI 0.5 (aw 1.725, VDV 4.687): far
    # below the A(8) action value, nearer the VDV one: the shock metric is the one that can bind.
    alone = DailyExposure()
    assert alone.a8(8 * alone.hour_energy(1.725)) == pytest.approx(1.725 * (80 / 28800) ** 0.5)
    assert alone.vdv(8 * alone.hour_vdv4(4.687)) == pytest.approx(4.687 * 8**0.25)
    with pytest.raises(ValueError, match="background_aw_m_s2"):
        DailyExposure(background_aw_m_s2=-1.0)


def test_operator_days_do_not_depend_on_how_the_hours_are_stepped() -> None:
    """Days closed over uneven epochs (the interval env's) equal days closed hour by hour, and
    each is the day formula applied to its own eight hours."""
    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.maintenance import Costs, MaintenanceSim, StepTotals
    from hislo.sims.truck.config import TruckConfig

    def run(chunks: list[int]) -> StepTotals:
        sim = MaintenanceSim(
            AgeingConfig(),
            TruckConfig(strut_model="linear"),
            "surrogate",
            Costs(),
            0.5,
            background_aw_m_s2=0.5,
        )
        sim.reset(np.random.default_rng(4))
        out = StepTotals(1)
        for hours in chunks:
            sim.work(hours, out, "vdv_excess")
        return out

    uneven = run([3, 11, 5, 8, 13, 1, 7, 40, 2])  # 90 hours: 11 days and 2 hours
    hourly = run([1] * 90)
    assert uneven.days[0] == hourly.days[0] == 11
    for name in ("a8_sum", "vdv_sum", "a8_excess", "vdv_excess", "exposure"):
        np.testing.assert_allclose(getattr(uneven, name), getattr(hourly, name), rtol=1e-12)
    assert uneven.days_vdv_above_action[0] == hourly.days_vdv_above_action[0] > 0
    assert uneven.vdv_excess[0] == pytest.approx(uneven.exposure[0])


@pytest.mark.parametrize("shift_h", [8, 3])
def test_closed_days_are_differences_of_running_totals_bit_for_bit(shift_h: int) -> None:
    """Each truck's hours are summed from its first hour, the open day's sum added at each
    close, and a day is the difference of two such totals (a Python-float reference); the
    hours after the last close stay open."""
    from hislo.sims.wbv.daily import DailyExposure, OpenDays, tally_days

    rng = np.random.default_rng(11)
    day = DailyExposure(shift_h=shift_h, background_aw_m_s2=0.3)
    n, width = 6, 20
    trucks = np.array([5, 0, 3, 1, 4, 2])
    n_hours = np.array([20, 0, 7, 8, 1, 17])
    # Hours loud enough that some days exceed each action value and some do not.
    aw, vdv = rng.uniform(1.0, 25.0, (n, width)), rng.uniform(2.0, 9.0, (n, width))
    open_days = OpenDays(6)
    open_days.hours[:] = rng.integers(0, shift_h, 6)
    open_days.energy[:] = rng.uniform(0, 50, 6)
    open_days.vdv4[:] = rng.uniform(0, 900, 6)
    before = (open_days.hours.copy(), open_days.energy.copy(), open_days.vdv4.copy())

    expected: list[tuple[int, float, float]] = []
    still_open: dict[int, tuple[int, float, float]] = {}
    energy, vdv4 = day.hour_energy(aw), day.hour_vdv4(vdv)
    for row, truck in enumerate(trucks):
        hours0, e0, v0 = (float(b[truck]) for b in before)
        run_e = run_v = closed_e = closed_v = 0.0
        for k in range(n_hours[row]):
            run_e = float(energy[row, 0]) if k == 0 else run_e + float(energy[row, k])
            run_v = float(vdv4[row, 0]) if k == 0 else run_v + float(vdv4[row, k])
            if (int(hours0) + k + 1) % shift_h == 0:
                expected.append((int(truck), (run_e + e0) - closed_e, (run_v + v0) - closed_v))
                closed_e, closed_v = run_e + e0, run_v + v0
        if n_hours[row]:
            hours = (int(hours0) + int(n_hours[row])) % shift_h
            still_open[int(truck)] = (hours, (run_e + e0) - closed_e, (run_v + v0) - closed_v)
        else:
            still_open[int(truck)] = (int(hours0), e0, v0)

    closed, a8, vdv_day = day.close_days(trucks, n_hours, aw, vdv, open_days)
    assert 0 < (a8 > 0.5).sum() < len(a8) and 0 < (vdv_day > 9.1).sum() < len(vdv_day)
    assert closed.tolist() == [t for t, _, _ in expected]
    assert a8.tolist() == day.a8(np.array([e for _, e, _ in expected])).tolist()
    assert vdv_day.tolist() == day.vdv(np.array([v for _, _, v in expected])).tolist()
    for truck, state in still_open.items():
        assert (open_days.hours[truck], open_days.energy[truck], open_days.vdv4[truck]) == state

    # Tallied per truck, each truck's days added in order, as numpy's bincount and add.at do.
    totals = [np.zeros(6, dtype=np.int64) for _ in range(3)] + [np.zeros(6) for _ in range(4)]
    tally_days(closed, a8, vdv_day, *totals)
    assert totals[0].tolist() == np.bincount(closed, minlength=6).tolist()
    assert totals[1].tolist() == np.bincount(closed[a8 > 0.5], minlength=6).tolist()
    assert totals[2].tolist() == np.bincount(closed[vdv_day > 9.1], minlength=6).tolist()
    sums = (a8, vdv_day, np.maximum(a8 - 0.5, 0.0), np.maximum(vdv_day - 9.1, 0.0))
    for total, values in zip(totals[3:], sums, strict=True):
        reference = np.zeros(6)
        np.add.at(reference, closed, values)
        assert total.tolist() == reference.tolist()

    # The loop trusts its indices; the wrapper refuses what would read past the arrays.
    with pytest.raises(ValueError, match="hours worked"):
        day.close_days(trucks, n_hours + width, aw, vdv, OpenDays(6))
    with pytest.raises(ValueError, match="trucks must lie"):
        day.close_days(trucks + 1, n_hours, aw, vdv, OpenDays(6))
