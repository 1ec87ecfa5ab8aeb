"""Figures for the CLI reports (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hislo.sims.ageing.fit import AgeingFit
    from hislo.sims.ageing.strut_log import StrutLog


def _figure(nrows: int = 1, height: float = 4.0) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(8, height * nrows), squeeze=False)


def fit_ageing_figure(fit: AgeingFit, log: StrutLog) -> Any:
    """Fitted PI path (before and after each event) with the measured points."""
    from hislo.sims.ageing.fit import pi_path

    fig, ax = _figure()
    axis = ax[0, 0]
    t, pi = pi_path(fit.params, log)
    axis.plot(t, pi, lw=1.0, color="C0", label=f"model ({fit.method})")
    axis.plot(log.t_h[fit.fit_rows], log.pi[fit.fit_rows], "s", color="C3", label="measured, fit")
    if len(fit.holdout_rows):
        axis.plot(
            log.t_h[fit.holdout_rows],
            log.pi[fit.holdout_rows],
            "D",
            mfc="none",
            color="C3",
            label="measured, held out",
        )
    for ev, style in (("sm", ":"), ("cm", "--"), ("rebuild", "-")):
        for x in log.t_h[log.event == ev]:
            axis.axvline(x, ls=style, lw=0.5, color="0.6")
    axis.set_xlabel("working hours")
    axis.set_ylabel("performance index PI")
    axis.set_title(f"{log.source}: fitted ageing (dotted SM, dashed CM)")
    axis.legend(loc="best")
    axis.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def wbv_figure(record: Any, metrics: dict[str, Any], window_s: tuple[float, float] | None) -> Any:
    """Weighted acceleration, running RMS with MTVV marked, spectrum under the weighting."""
    from scipy import signal

    from hislo.sims.wbv import iso2631 as wbv

    fig, ax = _figure(3, height=3.0)
    fs = record.fs_hz
    for i, (axis, m) in enumerate(metrics.items()):
        color = f"C{i}"
        raw = record.axes[axis]
        weighted = wbv.frequency_weight(raw, fs, m.weighting)
        t = np.arange(len(raw)) / fs
        ax[0, 0].plot(t, weighted, lw=0.6, color=color, label=f"{axis} ({m.weighting})")
        run = wbv.running_rms(weighted, fs)
        t_run = (np.arange(len(run)) + int(round(wbv.RUNNING_RMS_TAU_S * fs))) / fs
        ax[1, 0].plot(t_run, run, lw=0.8, color=color, label=f"{axis} running RMS")
        ax[1, 0].plot(
            [m.mtvv_time_s], [m.mtvv], "v", color=color, label=f"{axis} MTVV {m.mtvv:.2f}"
        )
        f, pxx = signal.welch(raw - raw.mean(), fs=fs, nperseg=min(len(raw), int(8 * fs)))
        keep = f > 0
        ax[2, 0].loglog(f[keep], np.sqrt(pxx[keep]), lw=0.8, color=color, label=f"{axis} spectrum")
        twin = ax[2, 0].twinx() if i == 0 else ax[2, 0].figure.axes[-1]
        twin.semilogx(
            f[keep],
            wbv.weighting_gain(m.weighting, f[keep]),
            ls="--",
            color=color,
            lw=0.8,
            label=f"{m.weighting} gain",
        )
        twin.set_ylabel("weighting gain")
    if window_s is not None:
        for a in (ax[0, 0], ax[1, 0]):
            a.axvspan(*window_s, color="0.9", zorder=0)
    ax[0, 0].set_ylabel("weighted accel. m/s²")
    ax[1, 0].set_ylabel("running RMS (1 s) m/s²")
    ax[1, 0].set_xlabel("time s")
    ax[2, 0].set_xlabel("frequency Hz")
    ax[2, 0].set_ylabel("ASD m/s²/√Hz")
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=7)
    ax[0, 0].set_title(f"{record.source}: ISO 2631-1 weighted seat acceleration")
    fig.tight_layout()
    return fig


def seat_figure(response: Any, report: dict[str, Any]) -> Any:
    """Seat acceleration of one HISLO event, vertical and fore-aft."""
    fig, ax = _figure(2, height=2.8)
    t = response.t_s
    for row, (k, label) in enumerate(((2, "vertical z"), (0, "fore-aft x"))):
        ax[row, 0].plot(t, response.accel[0, :, k], lw=0.7)
        ax[row, 0].set_ylabel(f"{label} m/s²")
        ax[row, 0].grid(alpha=0.3)
    ax[0, 0].set_title(
        f"seat acceleration, one HISLO event ({report['strut_model']} struts): "
        f"RMS {report['rms_vertical']:.2f} / {report['rms_fore_aft']:.3f} m/s²"
    )
    ax[1, 0].set_xlabel("time from the first pass s")
    fig.tight_layout()
    return fig


def life_figure(table: Any, summary: dict[str, Any]) -> Any:
    """PI and seat RMS against working hours over a strut life (cf. the source's Figure 7.7)."""
    fig, ax = _figure(2, height=3.0)
    # A fleet (a `truck` column) is drawn truck by truck, thinner and paler.
    trucks = [t for _, t in table.groupby("truck")] if "truck" in table else [table]
    lw, alpha = (0.6, 1.0) if len(trucks) == 1 else (0.4, 0.5)
    for i, one in enumerate(trucks):
        ax[0, 0].plot(one["t_h"], one["pi"], lw=lw, alpha=alpha, color="C0")
        label = "this model" if len(trucks) == 1 else ("this model, each truck" if i == 0 else None)
        ax[1, 0].plot(one["t_h"], one["rms_vertical"], lw=lw, alpha=alpha, color="C3", label=label)
    ax[0, 0].set_ylabel("PI")
    ax[1, 0].plot(
        [0, 35_000],
        [3.29, 4.2575],
        ls="--",
        color="0.4",
        label="source, extrapolated from 600 h (Fig. 7.7)",
    )
    ax[1, 0].set_ylabel("seat RMS vertical m/s²")
    ax[1, 0].set_xlabel("working hours")
    ax[1, 0].legend(loc="best", fontsize=8)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    kind = "exact" if summary.get("exact") else "surrogate"
    ax[0, 0].set_title(
        f"strut life under {summary.get('policy')}: {summary.get('strut_model')} struts, {kind}"
    )
    fig.tight_layout()
    return fig
