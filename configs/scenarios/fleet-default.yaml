# The "default" cost scenario (configs/scenarios/default.yaml) for hislo/FleetMaintenance-v0:
# the same money per truck, the fleet shape of configs/fleet.yaml. A failed truck's lost hours
# count as shortfall, so failure_cost_per_remaining_h is 0 in a fleet.
n_trucks: 16
n_bays: 1
workshop_hours_per_day: 16
shortfall_cost_per_h: 1000.0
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
  downtime_cost_per_h: 600.0
  failure_cost: 250000.0
  failure_cost_per_remaining_h: 0.0
