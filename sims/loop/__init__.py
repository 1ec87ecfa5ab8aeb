"""The closed loop with measured data: fit a declared model, read its residual, add the effect
the residual points to, refit, and report the error before and after.

- :mod:`.series`: time series (input -> output), e.g. Silverbox: the loop; its model in
  :mod:`.series_model`, its candidate effects in :mod:`.series_effects`.
- :mod:`.runs`: tables of HISLO runs, the truck re-simulated per candidate effect.
- :mod:`.log`: strut logs, the ageing process refitted per candidate effect.
- :mod:`.effects`: the ``Effect`` protocol every kind's candidates follow, the column names.
- :mod:`.criteria`: the information criterion and every admission threshold.
- :mod:`.common`, :mod:`.data`, :mod:`.report`: shared diagnostics, readers, the one reporter.
"""
