"""Strut ageing: the performance index (PI) process, its configuration, and its fit to logs.

- :mod:`.process`: :class:`AgeingProcess` (power-law ageing per SM cycle, Poisson shocks, CM,
  rebuild), vectorised over trucks; :func:`simulate_fleet`; the fixed schedule.
- :mod:`.config`: :class:`AgeingConfig`, validated at load, and the maintenance-quality presets.
- :mod:`.strut_log`: strut logs (PI measured at SMs, CMs, rebuilds).
- :mod:`.fit`: least-squares and NSGA-II fits of the process to a strut log.
"""
