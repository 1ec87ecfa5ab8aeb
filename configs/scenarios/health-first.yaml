# Scenario "health-first": the operator's whole-body vibration is priced as a health cost of
# exposure above the EU action value (Directive 2002/44/EC). Each operator day (8 working hours)
# is composed as ISO 2631-1 does (sims/wbv/daily.py): VDV, the metric for shocks, from the HISLO
# events plus haul-road driving. Money as in configs/scenarios/default.yaml; the exposure figures
# are ASSUMPTIONS of the right order, not data.
exposure_metric: vdv_excess  # per operator day: max(VDV - 9.1 m/s^1.75, 0)
background_aw_m_s2: 0.5      # haul-road aw between HISLO events: its own daily VDV (9.11) is
                             # already above the 9.1 action value, so every day exceeds it;
                             # with HISLO the day's VDV is 9.6 (new struts) to 10.2 m/s^1.75
                             # (PI 0.5), so strut condition moves the excess (0.5-1.1). HISLO
                             # alone stays below it (6.2-7.9) and would price nothing
w_wbv: 2.0                   # x cost_scale = $2,000 per m/s^1.75 above the action value per
                             # operator day: health surveillance, controls and claims, priced
                             # to weigh as much as maintenance (about $1,500 a day at 0.75)
cost_scale: 1000.0           # as default
costs:
  cost_sm: 1500.0            # as default
  cost_cm: 15000.0           # as default
  cost_rebuild: 120000.0     # as default
  downtime_h_sm: 2.0         # as default
  downtime_h_cm: 12.0        # as default
  downtime_h_rebuild: 48.0   # as default
  downtime_cost_per_h: 600.0 # as default
  failure_cost: 250000.0     # as default
  failure_cost_per_remaining_h: 500.0  # as default
