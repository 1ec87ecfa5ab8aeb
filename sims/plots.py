"""Figures for the CLI reports (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hislo.sims.fit_ageing import AgeingFit
    from hislo.sims.strut_log import StrutLog


def _figure(nrows: int = 1, height: float = 4.0) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(8, height * nrows), squeeze=False)


def fit_ageing_figure(fit: AgeingFit, log: StrutLog) -> Any:
    """Fitted PI path (before and after each event) with the measured points."""
    from hislo.sims.fit_ageing import pi_path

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


__all__ = ["fit_ageing_figure", "np"]
