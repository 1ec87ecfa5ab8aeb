"""Whole-body vibration at the seat: the source's metric and ISO 2631-1's (numpy/scipy only).

- :func:`source_rms`: the source's metric, the unweighted RMS of the 10 s after an event starts.
- :func:`frequency_weight`: ISO 2631-1 weightings Wk (vertical seat), Wd (horizontal seat) and, for
  reference, Wb (ISO 2631-4 / BS 6841 vertical), built from the ISO 8041 filter constants (band
  limiting, acceleration-velocity transition, upward step) and applied in the time domain with
  scipy.signal for any sampling rate of at least 4x the 100 Hz band limit.
- :func:`axis_metrics`: weighted RMS ``aw``, running RMS (linear, 1 s) and MTVV, VDV, crest
  factor and the standard's test of whether RMS alone is enough.
- Daily exposure: :func:`a8`, :func:`vdv_daily`, the EU 2002/44/EC action and limit values, the
  ISO 2631-1 Annex B health guidance caution zone in both forms, the Annex C comfort bands.

**Filter start.** The weighting filters start in the steady state of the record's first sample
(the filters block DC, so the first sample is subtracted and the filters start from rest), so a
constant offset such as gravity passes without a step transient. A record that does not start
at rest still rings through the 0.4 Hz band-limiting high-pass for a few seconds; metrics over a
window (``window_s``) are computed after filtering the whole record, so whatever precedes the
window settles the filter.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
from scipy import signal

Weighting = Literal["Wk", "Wd", "Wb"]
Axis = Literal["x", "y", "z"]

BAND_LIMIT_HZ = 100.0
MIN_FS_HZ = 4 * BAND_LIMIT_HZ  # lowest sampling rate accepted
FILTER_FS_HZ = 2000.0  # records sampled slower are filtered at an integer multiple of their rate

# Seat multiplying factors for health (ISO 2631-1 7.2.3; EU 2002/44/EC): 1.4 horizontal, 1 vertical.
SEAT_HEALTH_FACTORS: dict[str, float] = {"x": 1.4, "y": 1.4, "z": 1.0}
# The weighting each seat axis uses.
SEAT_WEIGHTING: dict[str, Weighting] = {"x": "Wd", "y": "Wd", "z": "Wk"}

# EU directive 2002/44/EC, whole-body vibration.
A8_ACTION_M_S2 = 0.5
A8_LIMIT_M_S2 = 1.15
VDV_ACTION_M_S175 = 9.1
VDV_LIMIT_M_S175 = 21.0

# ISO 2631-1 6.3: RMS alone may underestimate shocks above these ratios.
CREST_FACTOR_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75

RUNNING_RMS_TAU_S = 1.0


@dataclass(frozen=True)
class WeightingConstants:
    """Corner frequencies (Hz), quality factors and gain of one ISO 8041 weighting."""

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None
    k: float = 1.0
    q1: float = 1.0 / np.sqrt(2.0)


WEIGHTINGS: dict[str, WeightingConstants] = {
    # ISO 2631-1:1997 Table A.2 (also ISO 8041).
    "Wk": WeightingConstants(
        f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91
    ),
    "Wd": WeightingConstants(f1=0.4, f2=100.0, f3=2.0, f4=2.0, q4=0.63),
    # ISO 2631-4:2001 / BS 6841:1987 (vertical, for reference).
    "Wb": WeightingConstants(
        f1=0.4, f2=100.0, f3=16.0, f4=16.0, q4=0.55, f5=2.5, q5=0.9, f6=4.0, q6=0.95, k=1.024
    ),
}


def _sections(name: str) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analog second-order sections ``(b(s), a(s), natural angular frequency)`` of a weighting."""
    try:
        w = WEIGHTINGS[name]
    except KeyError:
        known = ", ".join(WEIGHTINGS)
        raise ValueError(f"unknown weighting {name!r}; use one of {known}") from None
    two_pi = 2 * np.pi
    w1, w2, w3, w4 = (two_pi * f for f in (w.f1, w.f2, w.f3, w.f4))
    sections = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / w.q1, w1**2]), w1),  # high-pass
        (np.array([0.0, 0.0, w2**2]), np.array([1.0, w2 / w.q1, w2**2]), w2),  # low-pass
        # acceleration-velocity transition: (1 + s/w3) / (1 + s/(q4 w4) + s^2/w4^2)
        (np.array([0.0, w4**2 / w3, w4**2]), np.array([1.0, w4 / w.q4, w4**2]), w4),
    ]
    if w.f5 is not None and w.f6 is not None and w.q5 is not None and w.q6 is not None:
        # Upward step: (s^2 + s w5/q5 + w5^2) / (s^2 + s w6/q6 + w6^2), i.e. (f5/f6)^2 at low
        # frequencies rising to 1 at high ones (Wk: 0.50 below 2 Hz, 1 above 5 Hz, as tabled).
        w5, w6 = two_pi * w.f5, two_pi * w.f6
        sections.append((np.array([1.0, w5 / w.q5, w5**2]), np.array([1.0, w6 / w.q6, w6**2]), w6))
    sections[0] = (sections[0][0] * w.k, sections[0][1], sections[0][2])
    return sections


def weighting_gain(name: Weighting, f_hz: np.ndarray | float) -> np.ndarray:
    """|W(j 2 pi f)| of the analog weighting (the standard's definition)."""
    s = 1j * 2 * np.pi * np.asarray(f_hz, dtype=np.float64)
    h = np.ones_like(s)
    for b, a, _ in _sections(name):
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def weighting_sos(name: Weighting, fs_hz: float) -> np.ndarray:
    """Digital second-order sections of a weighting at sampling rate ``fs_hz``.

    Each analog section goes through the bilinear transform with its own natural frequency
    pre-warped, so every corner lands where the standard puts it. Designs are cached: scoring
    thousands of events at one rate designs each filter once.
    """
    check_sampling_rate(fs_hz)
    return _weighting_sos_cached(name, float(fs_hz)).copy()


@functools.lru_cache(maxsize=64)
def _weighting_sos_cached(name: str, fs_hz: float) -> np.ndarray:
    sos = []
    for b, a, w0 in _sections(name):
        # Pre-warping: choose the transform's constant so w0 maps onto itself exactly.
        k = w0 / np.tan(w0 / (2 * fs_hz))
        bz, az = signal.bilinear(b, a, fs=k / 2)
        sos.append(np.concatenate([np.pad(bz, (3 - len(bz), 0)), np.pad(az, (3 - len(az), 0))]))
    return np.array(sos)


def check_sampling_rate(fs_hz: float) -> None:
    """Raise ``ValueError`` if ``fs_hz`` is too low for the weightings."""
    if not np.isfinite(fs_hz) or fs_hz < MIN_FS_HZ:
        raise ValueError(
            f"sampling rate {fs_hz:g} Hz is below {MIN_FS_HZ:g} Hz (4x the {BAND_LIMIT_HZ:g} Hz "
            "band limit of the ISO 2631-1 weightings); resample the record or give --fs"
        )


def frequency_weight(accel_m_s2: np.ndarray, fs_hz: float, name: Weighting) -> np.ndarray:
    """The frequency-weighted acceleration, at the record's rate (see the module note).

    Works along the last axis, so a batch of records (runs x samples) is weighted at once.
    Below :data:`FILTER_FS_HZ` the records are first upsampled by an integer factor
    (``scipy.signal.resample_poly``): the bilinear transform bends the response near the
    Nyquist frequency (21 % low at 100 Hz when sampled at 400 Hz); at 2 kHz, with the pre-warping,
    steady sines come out within 0.9 % of the standard up to 100 Hz (0.4 % to 80 Hz).
    The weighted signal is then taken back at the record's own samples.
    """
    check_sampling_rate(fs_hz)
    x = np.asarray(accel_m_s2, dtype=np.float64)
    # The weightings block DC, so removing the first sample changes nothing but lets the filter
    # and the resampler start from rest (no step at the start; see the module note).
    x = x - x[..., :1]
    factor = max(1, int(np.ceil(FILTER_FS_HZ / fs_hz)))
    if factor > 1:
        x = signal.resample_poly(x, factor, 1, axis=-1, padtype="line")
    weighted = signal.sosfilt(weighting_sos(name, fs_hz * factor), x, axis=-1)
    return weighted[..., ::factor]


def rms(x: np.ndarray) -> float:
    """Root mean square."""
    return float(np.sqrt(np.mean(np.square(x))))


def running_rms(aw: np.ndarray, fs_hz: float, tau_s: float = RUNNING_RMS_TAU_S) -> np.ndarray:
    """Linear running RMS (ISO 2631-1 6.3.1): RMS of the last ``tau_s`` at each full window end.

    Along the last axis (batches work too).
    """
    n = int(round(tau_s * fs_hz))
    if n < 1 or aw.shape[-1] < n:
        raise ValueError(
            f"need at least {tau_s:g} s of samples ({n}) for the running RMS, got {aw.shape[-1]}"
        )
    zero = np.zeros((*aw.shape[:-1], 1))
    c = np.concatenate([zero, np.cumsum(np.square(aw), axis=-1)], axis=-1)
    return np.sqrt(np.maximum(c[..., n:] - c[..., :-n], 0.0) / n)


def vdv_along(aw: np.ndarray, fs_hz: float) -> np.ndarray:
    """Vibration dose value along the last axis (a batch of records at once), m/s^1.75."""
    # Two squarings: np.power(x, 4) calls pow() per element, about ten times slower.
    fourth = np.square(np.square(np.asarray(aw, dtype=np.float64)))
    return np.asarray((np.sum(fourth, axis=-1) / fs_hz) ** 0.25)


def vdv(aw: np.ndarray, fs_hz: float) -> float:
    """Vibration dose value, m/s^1.75: (integral of aw^4 dt)^(1/4)."""
    return float(vdv_along(np.ravel(aw), fs_hz))


def source_rms(
    accel_m_s2: np.ndarray, fs_hz: float, start_s: float = 0.0, window_s: float = 10.0
) -> float:
    """The source's metric: unweighted RMS over ``window_s`` from ``start_s``, about its mean.

    The mean is removed so a static offset (gravity, sensor bias) does not count; for the
    10 s after a HISLO pass the mean is near zero anyway.
    """
    i0 = int(round(start_s * fs_hz))
    i1 = min(len(accel_m_s2), i0 + int(round(window_s * fs_hz)))
    seg = np.asarray(accel_m_s2[i0:i1], dtype=np.float64)
    if len(seg) == 0:
        raise ValueError(f"the window from {start_s:g} s is outside the record")
    return rms(seg - seg.mean())


@dataclass(frozen=True)
class AxisMetrics:
    """Whole-body vibration of one axis over one window (SI units).

    ``rms`` is unweighted (the source's metric), every other value is frequency weighted.
    ``needs_additional_methods`` is ISO 2631-1's test that RMS alone may understate shocks.
    """

    axis: str
    weighting: str
    duration_s: float
    rms: float
    aw: float
    mtvv: float
    mtvv_time_s: float
    vdv: float
    peak: float
    crest_factor: float
    mtvv_ratio: float
    vdv_ratio: float
    needs_additional_methods: bool
    reasons: tuple[str, ...]

    def to_json(self) -> dict[str, object]:
        """A JSON-ready dict (an undefined ratio, NaN, as null)."""
        d = asdict(self)
        d["reasons"] = list(self.reasons)
        return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in d.items()}


def axis_metrics(
    accel_m_s2: np.ndarray,
    fs_hz: float,
    axis: Axis = "z",
    window_s: tuple[float, float] | None = None,
    weighting: Weighting | None = None,
) -> AxisMetrics:
    """All ISO 2631-1 metrics of one axis.

    :param accel_m_s2: acceleration samples of the axis, m/s^2.
    :param fs_hz: sampling rate, Hz (>= 400).
    :param axis: ``x``, ``y`` or ``z``: picks the seat weighting (Wd, Wd, Wk) unless given.
    :param window_s: ``(start, end)`` seconds to evaluate (the whole record by default); the
        filter runs over the whole record first.
    :param weighting: override the axis's weighting.
    """
    x = np.asarray(accel_m_s2, dtype=np.float64)
    name: Weighting = weighting or SEAT_WEIGHTING[axis]
    weighted = frequency_weight(x, fs_hz, name)
    i0, i1 = 0, len(x)
    if window_s is not None:
        i0 = max(0, int(round(window_s[0] * fs_hz)))
        i1 = min(len(x), int(round(window_s[1] * fs_hz)))
    seg = weighted[i0:i1]
    duration = len(seg) / fs_hz
    run = running_rms(seg, fs_hz)
    aw = rms(seg)
    raw = x[i0:i1]
    peak = float(np.max(np.abs(seg)))
    k_mtvv = int(np.argmax(run))
    v = vdv(seg, fs_hz)
    # Ratios to aw are undefined for a record without weighted vibration (NaN, null in JSON):
    # no ratio then says RMS is not enough.
    crest = peak / aw if aw > 0 else float("nan")
    mtvv_ratio = float(run[k_mtvv] / aw) if aw > 0 else float("nan")
    vdv_ratio = v / (aw * duration**0.25) if aw > 0 else float("nan")
    reasons = []
    if crest > CREST_FACTOR_LIMIT:
        reasons.append(f"crest factor {crest:.1f} > {CREST_FACTOR_LIMIT:g}")
    if mtvv_ratio > MTVV_RATIO_LIMIT:
        reasons.append(f"MTVV/aw {mtvv_ratio:.2f} > {MTVV_RATIO_LIMIT:g}")
    if vdv_ratio > VDV_RATIO_LIMIT:
        reasons.append(f"VDV/(aw T^1/4) {vdv_ratio:.2f} > {VDV_RATIO_LIMIT:g}")
    return AxisMetrics(
        axis=axis,
        weighting=name,
        duration_s=duration,
        rms=rms(raw - raw.mean()),
        aw=aw,
        mtvv=float(run[k_mtvv]),
        mtvv_time_s=(i0 + k_mtvv + int(round(RUNNING_RMS_TAU_S * fs_hz))) / fs_hz,
        vdv=v,
        peak=peak,
        crest_factor=crest,
        mtvv_ratio=mtvv_ratio,
        vdv_ratio=vdv_ratio,
        needs_additional_methods=bool(reasons),
        reasons=tuple(reasons),
    )


def vector_sum(
    aw_by_axis: dict[str, float], factors: dict[str, float] = SEAT_HEALTH_FACTORS
) -> float:
    """Vibration total value sqrt(sum (k_i aw_i)^2) with the seat factors (1.4, 1.4, 1)."""
    return float(np.sqrt(sum((factors[a] * v) ** 2 for a, v in aw_by_axis.items())))


# -- daily exposure ---------------------------------------------------------------------------
def a8(periods: Iterable[tuple[float, float]], k: float = 1.0) -> float:
    """Daily exposure A(8), m/s^2, from ``(aw m/s^2, hours)`` exposure periods (energy sum).

    ``A(8) = k sqrt(sum aw_i^2 T_i / 8 h)``; ``k`` is the axis factor (1.4 for x, y on a seat).
    """
    total = 0.0
    for aw, hours in periods:
        if aw < 0 or hours < 0 or not np.isfinite(aw) or not np.isfinite(hours):
            raise ValueError(
                f"an exposure period needs aw >= 0 and hours >= 0, got ({aw}, {hours})"
            )
        total += aw**2 * hours
    return float(k * np.sqrt(total / 8.0))


def vdv_daily(event_vdvs: Iterable[float]) -> float:
    """VDV of a day made of events: (sum VDV_i^4)^(1/4)."""
    return float(sum(v**4 for v in event_vdvs) ** 0.25)


def vdv_for_exposure(measured_vdv: float, measured_s: float, exposure_s: float) -> float:
    """Scale a VDV measured over ``measured_s`` to an exposure of ``exposure_s`` (the 1/4 power)."""
    if measured_s <= 0 or exposure_s < 0:
        raise ValueError(f"durations must be positive, got {measured_s}, {exposure_s}")
    return float(measured_vdv * (exposure_s / measured_s) ** 0.25)


def exposure_points(a8_m_s2: float) -> float:
    """The UK HSE's exposure points: 100 points at the action value, ``100 (A(8)/0.5)^2``."""
    return float(100.0 * (a8_m_s2 / A8_ACTION_M_S2) ** 2)


def eu_verdict(value: float, kind: Literal["a8", "vdv"]) -> str:
    """``below action value``, ``above action value`` or ``above limit value`` (2002/44/EC)."""
    action, limit = (
        (A8_ACTION_M_S2, A8_LIMIT_M_S2) if kind == "a8" else (VDV_ACTION_M_S175, VDV_LIMIT_M_S175)
    )
    if value > limit:
        return "above limit value"
    if value > action:
        return "above action value"
    return "below action value"


# Annex B health guidance caution zone, anchored at 8 h: 0.45-0.90 m/s^2 (the bounds commonly
# quoted for both forms) and VDV 8.5-17 m/s^1.75. Valid from 10 min to 24 h.
CAUTION_ZONE_8H_M_S2 = (0.45, 0.90)
CAUTION_ZONE_VDV_M_S175 = (8.5, 17.0)
CAUTION_ZONE_HOURS = (10.0 / 60.0, 24.0)


def caution_zone(duration_h: float, form: Literal["B.1", "B.2"] = "B.1") -> tuple[float, float]:
    """Lower and upper bound of the health guidance caution zone (m/s^2) for an exposure time.

    B.1 keeps ``aw T^(1/2)`` constant (energy), B.2 keeps ``aw T^(1/4)`` constant (dose).
    """
    lo_h, hi_h = CAUTION_ZONE_HOURS
    if not lo_h <= duration_h <= hi_h:
        raise ValueError(f"the caution zone is defined from 10 min to 24 h, got {duration_h:g} h")
    power = 0.5 if form == "B.1" else 0.25
    scale = (8.0 / duration_h) ** power
    return CAUTION_ZONE_8H_M_S2[0] * scale, CAUTION_ZONE_8H_M_S2[1] * scale


def caution_zone_verdict(aw: float, duration_h: float, form: Literal["B.1", "B.2"] = "B.1") -> str:
    """``below``, ``in`` or ``above`` the caution zone."""
    lo, hi = caution_zone(duration_h, form)
    return "above" if aw > hi else ("in" if aw >= lo else "below")


# Annex C, likely reactions in public transport (the bands overlap on purpose). The standard
# puts "extremely uncomfortable" above 2 m/s^2; the source's Table 7.4 prints 2.5.
COMFORT_BANDS: tuple[tuple[float, float, str], ...] = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, float("inf"), "extremely uncomfortable"),
)


def comfort_bands(a_m_s2: float) -> list[str]:
    """Every Annex C band that contains ``a_m_s2`` (overlapping bands give two)."""
    return [
        label
        for lo, hi, label in COMFORT_BANDS
        if lo <= a_m_s2 < hi or (hi == float("inf") and a_m_s2 >= lo)
    ]
