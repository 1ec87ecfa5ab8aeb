# Scenario "default": today's costs, the env's defaults written out (configs/env.yaml explains
# each). Money in US dollars of a large surface mine; every figure is an ASSUMPTION of the right
# order, not data. Use: hislo evaluate --env-config configs/scenarios/default.yaml ...;
# hislo dp --env-config ...; env_config: in a PPO config.
w_wbv: 0.02                  # reward per (m/s^2 x HISLO event) of seat RMS: a mild comfort price
exposure_metric: rms         # the source's metric, one HISLO event per working hour
background_aw_m_s2: 0.0      # HISLO alone
cost_scale: 1000.0           # dollars per reward unit
costs:
  cost_sm: 1500.0            # nitrogen and oil service of four struts, parts and labour
  cost_cm: 15000.0           # corrective repair (seals, valves, bushings)
  cost_rebuild: 120000.0     # four struts rebuilt
  downtime_h_sm: 2.0
  downtime_h_cm: 12.0
  downtime_h_rebuild: 48.0
  downtime_cost_per_h: 600.0 # lost haulage of one truck, per hour, with spare trucks in the fleet
  failure_cost: 250000.0     # strut failure in service: damage, recovery, lost production
  failure_cost_per_remaining_h: 500.0  # the failed truck's remaining hours, bought elsewhere
