"""When ``hislo loop`` admits an effect: the information criterion and every threshold.

All choices are made on the fit part. An effect is admitted when it lowers the Bayesian
information criterion by more than the kind's margin (and passes the kind's extra test). A BIC
change of -2 ln K approximates a Bayes factor K for the extended model; Kass and Raftery (1995)
call a fall of more than 6 strong evidence and of more than 10 very strong. Series take the
stricter margin: their residuals are tens of thousands of autocorrelated samples, on which a
term that does not carry over to the free-run simulation still gains a few BIC units.
"""

from __future__ import annotations

import numpy as np

# -- series (time series, thousands of samples) --------------------------------------------------
SERIES_BIC_MARGIN = 10.0
"""A named effect must lower BIC by more than this (Kass and Raftery: "very strong" evidence)."""
SERIES_GENERIC_PENALTY = 10.0
"""Added to the generic search's BIC change before it is compared with ``SERIES_BIC_MARGIN``:
the generic terms must beat the named effects by this much more (20 in all), so that a named
physical effect wins when it explains as much."""
T_MIN = 4.0
"""The largest |t| of an effect's terms must exceed this, not the usual 2: the equation-error
residuals of a misspecified model are autocorrelated, so least-squares standard errors are too
small."""
SERIES_DIAGNOSTIC_ALPHA = 1e-3
"""A residual test of a series reports "structure" below this p-value: with thousands of
samples, p < 0.01 finds structure of no practical size."""

# -- runs (tables of tens of HISLO runs) ---------------------------------------------------------
RUNS_BIC_MARGIN = 6.0
"""An effect must lower BIC on the fit rows by more than this ("strong" evidence)."""

# -- log (strut logs, tens to hundreds of measured points) ---------------------------------------
LOG_BIC_MARGIN = 6.0
"""An effect must lower BIC by more than this ("strong" evidence), as for runs."""
LOG_SHOCK_RATE_P_MAX = 0.01
"""The age-dependent shock rate also needs its likelihood-ratio test against a constant rate
(chi-squared, one degree of freedom) below this p-value, the conventional test its evidence
states. With three or more CM times (the fewest it is tried on) ``LOG_BIC_MARGIN`` already
implies p < 0.008, so this test does not decide on its own; it guards a smaller margin."""

# -- every kind -----------------------------------------------------------------------------------
DIAGNOSTIC_ALPHA = 0.01
"""A residual test of runs or a log reports "structure" below this p-value."""


def bic(rss: float, n: int, p: int) -> float:
    """Bayesian information criterion of a least-squares fit with Gaussian errors.

    :param rss: residual sum of squares (floored at 1e-300 so a perfect fit stays finite).
    :param n: number of residuals.
    :param p: number of fitted parameters.
    :return: ``n log(rss / n) + p log(n)``; lower is better.
    """
    return float(n * np.log(max(rss, 1e-300) / n) + p * np.log(n))


def likelihood_ratio_delta_bic(statistic: float, n: int, extra_params: int = 1) -> float:
    """BIC change of a nested model from its likelihood-ratio statistic.

    :param statistic: ``2 (log L_extended - log L_declared)``.
    :param n: number of observations the likelihood counts.
    :param extra_params: parameters the extended model adds.
    :return: ``-statistic + extra_params log(n)``; negative favours the extended model.
    """
    return float(-statistic + extra_params * np.log(n))
