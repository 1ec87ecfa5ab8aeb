# The ageing model hislo plan fitted to data/logs/temperature-ageing.csv (the closed loop's, with every effect it admitted), in the env of --env-config.
#
# Use it as it is: gymnasium.make('hislo.envs:hislo/StrutMaintenance-v0', **yaml),
# hislo evaluate / hislo dp --env-config, train.py --env-config. Draws are fixed at the
# point estimates; ageing.fitted_from holds the intervals and what was not carried.
# Effects beyond the source's model: covariate (the DP does not take them yet).
ageing:
  a:
    value: 1.235859410786682e-07
    dist: fixed
    spread: 0.0
  b:
    value: 2.584716125091708
    dist: fixed
    spread: 0.0
  c:
    value: 4.509806527407887e-06
    dist: fixed
    spread: 0.0
  d:
    value: 2.198189971512424
    dist: fixed
    spread: 0.0
  sm:
    mode: absolute
    amount:
      value: 0.0013225075859889905
      dist: fixed
      spread: 0.0
  cm:
    mode: absolute
    amount:
      value: 0.0022789225044281655
      dist: fixed
      spread: 0.0
  virtual_age_factor: 0.0
  shock_rate_per_h: 0.007282415630550622
  pi_max: 1.0
  independent_struts: false
  max_pending_shocks: 8
  covariate:
    name: ambient_temp_c
    mean: 15.605738276265855
    amplitude: 11.21028696378237
    period_h: 6109.645233773677
    phase_h: 76.6267941782629
    centre: 15.706659574468084
    scale: 8.583185558767685
    ageing_rate_per_sd: 0.26284477158324765
    sm_quality_per_sd: 0.0
  fitted_from:
    log: data/logs/temperature-ageing.csv
    by: hislo loop --kind log
    ci95:
      covariate.ageing_rate_per_sd:
      - 0.258140466792948
      - 0.2675490763735473
    effects_admitted:
    - 'covariate_ageing_rate: ambient_temp_c'
    not_carried: []
    notes:
    - 'the declared parameters were refitted with the effects: no intervals for them'
