# Scenario "production-first": trucks are the bottleneck (no spare in the fleet), so every hour
# a truck stands costs the haulage it would have moved. Only the time-priced figures differ
# from configs/scenarios/default.yaml; all are ASSUMPTIONS of the right order, not data.
w_wbv: 0.02                  # as default
exposure_metric: rms         # as default
background_aw_m_s2: 0.0      # as default
cost_scale: 1000.0           # as default
costs:
  cost_sm: 1500.0            # as default
  cost_cm: 15000.0           # as default
  cost_rebuild: 120000.0     # as default
  downtime_h_sm: 2.0         # as default
  downtime_h_cm: 12.0        # as default
  downtime_h_rebuild: 48.0   # as default
  downtime_cost_per_h: 2000.0  # ~220 t/h of ore at ~$9/t margin that no other truck carries
  failure_cost: 250000.0     # as default
  failure_cost_per_remaining_h: 2000.0  # the failed truck's remaining hours lost at the same
                             # rate as downtime (above what a maintained truck costs an hour,
                             # so failing early never pays)
