# Strut ageing process: the default calibration (hislo.sims.ageing_config.AgeingConfig defaults).
# Loaded with `hislo fleet --config configs/ageing.yaml`; every key is validated, unknown keys fail.
# Units: PI is dimensionless (1 = new); times are working hours (15 h/day, 330 days/year).
# Derivation and the numbers behind each choice: docs/ageing.md.
#
# Centre values are the source's solution No. 36 (Table 5.3) except CSM; spreads turn the source's
# 95 % intervals (Table 5.6) into per-cycle draws: normal sd = width / (2 * 1.96), lognormal
# sigma = ln(high / low) / (2 * 1.96). Note: solution No. 36's d = 2.1928 lies outside the
# source's own interval for d [2.3086, 2.4244]; only the width is taken from it.

# Type I ageing over a cycle of t hours: a * t**b (eq 4.1); a, b drawn per ageing cycle.
a: {value: 2.20401e-07, dist: lognormal, spread: 0.023208}
b: {value: 2.425427407, dist: normal, spread: 0.015917}
# Shock damage s hours after a shock: c * s**d (eq 4.3); c, d drawn per shock.
c: {value: 4.61505e-06, dist: lognormal, spread: 0.10213}
d: {value: 2.192802, dist: normal, spread: 0.029546}

# SM gives back CSM of type I loss (eq 4.5). 0.00144 instead of No. 36's 0.001352: chosen (inside
# Table 5.6's [0.001281, 0.001467]) with virtual_age_factor so that the fleet-mean PI under
# 40-hour SM passes Table 6.4 (0.923 / 0.817 / 0.682 at 3 / 5 / 7 years; reached: about
# 0.914 / 0.814 / 0.680, docs/ageing.md).
sm:
  mode: absolute
  amount: {value: 0.00144, dist: lognormal, spread: 0.034587}
# CM gives back CCM (eq 4.6), first from shock damage, the rest from type I loss.
cm:
  mode: absolute
  amount: {value: 0.0023, dist: lognormal, spread: 0.35332}

# Kijima type I virtual age: each SM/CM leaves q x (cycle hours) on the ageing clock, so later
# cycles lose more (b > 1). 0 = the source's model, which ages linearly under periodic SM and
# cannot follow Table 6.4's accelerating loss. 1.3e-4 raises the per-cycle type I loss by about
# 29 % over 7 years (virtual age about 4.5 h at 34,650 h).
virtual_age_factor: 1.3e-4

# Shocks per working hour: Table 5.1's log has 2 CMs in 581 h (Poisson 95 % interval for 2
# events: 0.24-7.2 per 581 h, so this is known within a factor of about 3).
shock_rate_per_h: 0.0034423

# Highest PI maintenance can reach (above 1 only for better-than-new maintenance).
pi_max: 1.0
# false: one PI per truck, all four struts alike (the source); true: four independent processes.
independent_struts: false
# Unrepaired shock cycles tracked per strut (later ones count, add no damage).
max_pending_shocks: 8

# Instead of sm/cm, a named maintenance-quality case of the source's section 4.1.2 can be given:
# preset: better_than_old   # as_good_as_new | as_bad_as_old | better_than_old | worse_than_old
#                           # | better_than_new
# preset_ratio: 1.5         # how far better/worse than the cycle's own loss (relative cases)
