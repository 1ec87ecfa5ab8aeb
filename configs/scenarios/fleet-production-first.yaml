# The "production-first" scenario (configs/scenarios/production-first.yaml) for
# hislo/FleetMaintenance-v0: trucks are the bottleneck, so a truck's idle hour costs the haulage
# it would have moved and the plan's shortfall is dear. ASSUMPTIONS of the right order.
n_trucks: 16
n_bays: 1
workshop_hours_per_day: 16
shortfall_cost_per_h: 3000.0 # haulage the plan needs, with no spare truck to move it
w_wbv: 0.02
exposure_metric: rms
background_aw_m_s2: 0.0
cost_scale: 1000.0
costs:
  cost_sm: 1500.0
  cost_cm: 15000.0
  cost_rebuild: 120000.0
  downtime_h_sm: 2.0
  downtime_h_cm: 12.0
  downtime_h_rebuild: 48.0
  downtime_cost_per_h: 2000.0
  failure_cost: 250000.0
  failure_cost_per_remaining_h: 0.0
