# Keyword arguments of hislo/StrutMaintenance-v0 and hislo/StrutMaintenanceInterval-v0 (their
# defaults), for gym.make(..., **yaml) and for env_kwargs in configs/ppo.yaml. Money is in US
# dollars of a large surface mine; every cost and weight is an ASSUMPTION chosen to be of the
# right order, not data: re-weight offline from the step `info`, which carries every term.

decision_hours: 8            # one shift per decision epoch
horizon_h: 34650             # 7-year strut life (330 days x 15 h x 7)
strut_model: hydropneumatic  # the linear one-to-one mapping lowers seat RMS with age
                             # (docs/truck.md): maintenance would only ever avoid failures
physics: surrogate           # or exact: MuJoCo every working hour (about 20 ms each)
observe_pi: false
observe_trend: false         # per-shift env only: append the oldest pending shock's age and the
                             # mean RMS since the last service, kept from the observations
rms_noise_m_s2: 0.05         # seat sensor noise, standard deviation
w_wbv: 0.02                  # reward per (m/s^2 x HISLO event): 1,000 events at 3 m/s^2 = -60
exposure_metric: rms         # rms (the source's metric) | aw (ISO 2631-1) | a8_excess | vdv_excess
                             # (per operator day, above the EU action value: sims/wbv/daily.py)
background_aw_m_s2: 0.0      # haul-road aw between HISLO events, for the daily A(8) and VDV
cost_scale: 1000.0           # dollars per reward unit
pi_floor: 0.5                # strut failure below this PI (terminates the episode)
start_age_max_h: 0           # > 0: each episode starts at an age drawn from 0..this (training
                             # coverage of late life; evaluate with 0)
costs:
  cost_sm: 1500.0            # nitrogen and oil service of four struts, parts and labour
  cost_cm: 15000.0           # corrective repair (seals, valves, bushings)
  cost_rebuild: 120000.0     # four struts rebuilt
  downtime_h_sm: 2.0
  downtime_h_cm: 12.0
  downtime_h_rebuild: 48.0
  downtime_cost_per_h: 600.0 # lost haulage of one truck, per hour
  failure_cost: 250000.0     # strut failure in service: damage, recovery, lost production
  failure_cost_per_remaining_h: 500.0  # the failed truck's remaining hours, bought elsewhere
                             # (above the ~$190/h a maintained truck costs: failing never pays)
