"""When ``hislo loop`` admits an effect: the information criterion and every threshold.

All choices are made on the fit part. Every kind fits a candidate on the fit part's estimation
part and admits it only when its **validation part** (the rest of the fit part, see
:data:`VALIDATION_FRACTION`) shows a lower error at the Bonferroni level of
:func:`per_test_alpha`: series and runs by :func:`validation_gain_p`, a log by its PI replayed
at the validation points (or, for the shock rate, the predictive likelihood of the validation
part's CM times). Before that, a candidate must lower the Bayesian information criterion on the
estimation part by more than the kind's margin (a log's shock rate: pass a likelihood-ratio
screen, :data:`LOG_SHOCK_RATE_SCREEN_P`). A BIC change of -2 ln K approximates a Bayes factor K
for the extended model; Kass and Raftery (1995) call a fall of more than 6 strong evidence and of
more than 10 very strong. Series take the stricter margin: their residuals are tens of thousands
of autocorrelated samples, on which a term that does not carry over to the free-run simulation
still gains a few BIC units.
"""

from __future__ import annotations

import numpy as np

# -- series (time series, thousands of samples) --------------------------------------------------
SERIES_BIC_MARGIN = 10.0
"""A candidate must lower BIC (equation error, estimation part) by more than this to be weighed
on the validation part (Kass and Raftery: "very strong" evidence)."""
SERIES_GENERIC_PENALTY = 10.0
"""Added to the generic search's BIC change before it is compared with ``SERIES_BIC_MARGIN``:
the generic terms must beat the named effects by this much more (20 in all), so that a named
physical effect wins when it explains as much."""
SERIES_DIAGNOSTIC_ALPHA = 1e-3
"""A residual test of a series reports "structure" below this p-value: with thousands of
samples, p < 0.01 finds structure of no practical size."""

# -- runs (tables of tens of HISLO runs) ---------------------------------------------------------
RUNS_BIC_MARGIN = 6.0
"""An effect must lower BIC on the estimation rows by more than this ("strong" evidence), besides
lowering the validation rows' error: a few tens of rows give the validation t-test few blocks,
and this keeps an effect the estimation rows do not favour out."""

# -- log (strut logs, tens to hundreds of measured points) ---------------------------------------
LOG_BIC_MARGIN = 6.0
"""A maintenance-quality drift or a covariate correction must lower BIC on the estimation
part by more than this ("strong" evidence), as for runs, besides the validation part's test."""
LOG_SHOCK_RATE_SCREEN_P = 0.05
"""The age-dependent shock rate goes to the validation part when its likelihood-ratio test
against a constant rate on the estimation part's CM times (chi-squared, one degree of freedom)
is below this p-value. It is a screen, not the evidence: the estimation part holds a few tens
of CM times, and the admission rests on the validation part's CM times (predictive likelihood
against the constant rate, at the Bonferroni level)."""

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


# -- out-of-sample admission (every kind) ---------------------------------------------------------
VALIDATION_FRACTION = 0.25
"""The share of the fit part held back as its validation part (the last quarter in time for
series and logs, whole groups for runs). Candidates are fitted on the rest; the test part is
never seen until the reported error."""
FAMILY_ALPHA = 0.05
"""Family-wise error rate of one loop run: the chance that any admitted effect (over every
candidate and every round) owes its validation gain to chance. Bonferroni: each validation test
runs at ``FAMILY_ALPHA / (candidates per round x rounds)``; the family is every test the run could
make, counted before it starts, so stopping early does not change the level."""


def per_test_alpha(n_candidates: int, n_rounds: int) -> float:
    """The Bonferroni level of one validation test (see :data:`FAMILY_ALPHA`).

    :param n_candidates: candidates tried per round (the generic search counts as one).
    :param n_rounds: the most rounds the loop may run.
    """
    return FAMILY_ALPHA / max(1, n_candidates * n_rounds)


VALIDATION_BLOCKS = 10
"""The validation part is cut into this many contiguous blocks (or groups) for the test."""


def validation_gain_p(
    err_current: np.ndarray, err_candidate: np.ndarray, n_blocks: int | None = None
) -> float:
    """One-sided p-value that the candidate's error on the validation part is lower.

    The validation samples are cut into contiguous blocks (by default :data:`VALIDATION_BLOCKS`,
    fewer when there are under two samples a block); in each the
    log ratio of the current model's mean squared error to the candidate's is one observation,
    and a one-sided t-test asks whether their mean exceeds 0. Blocks, not samples: a free-run
    simulation's errors stay correlated over hundreds of samples, so a per-sample test would
    overstate the evidence (as BIC on those residuals does); block means are close to
    independent. The log ratio makes a block with large errors count as much as a quiet one.

    :param err_current: the current model's errors on the validation part (in time order).
    :param err_candidate: the candidate's errors on the same samples.
    :param n_blocks: the number of blocks, used as given (at most one sample a block); None:
        :data:`VALIDATION_BLOCKS`, or ``len // 2`` when that is fewer. Runs, independent
        simulations, pass their number: one run a block.
    :return: the p-value; 1.0 when there are too few samples for three blocks.
    """
    from scipy import stats

    cur = np.asarray(err_current, dtype=np.float64) ** 2
    cand = np.asarray(err_candidate, dtype=np.float64) ** 2
    if n_blocks is None:
        n_blocks = min(VALIDATION_BLOCKS, len(cur) // 2)
    n_blocks = min(n_blocks, len(cur))
    if n_blocks < 3 or not (np.all(np.isfinite(cur)) and np.all(np.isfinite(cand))):
        return 1.0
    ratio = np.array(
        [
            np.log((a.mean() + 1e-300) / (b.mean() + 1e-300))
            for a, b in zip(
                np.array_split(cur, n_blocks), np.array_split(cand, n_blocks), strict=True
            )
        ]
    )
    if np.ptp(ratio) == 0:
        return 0.0 if ratio[0] > 0 else 1.0
    return float(stats.ttest_1samp(ratio, 0.0, alternative="greater").pvalue)
