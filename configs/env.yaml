# Keyword arguments of hislo/StrutMaintenance-v0 (their defaults), for gym.make(..., **yaml) and
# for env_kwargs in configs/ppo.yaml. Money is in US dollars of a large surface mine; every cost
# and weight is an ASSUMPTION chosen to be of the right order, not data: re-weight offline from
# the step `info`, which carries every term. Generated from hislo.envs.config.EnvConfig:
# python -m hislo.envs.config > configs/env.yaml (tests/test_envs.py checks it).
decision_hours: 8            # working hours per step: one shift per decision epoch
horizon_h: 34650             # episode length, working hours (34,650: the 7-year strut life, 330
                             # days x 15 h x 7)
strut_model: hydropneumatic  # a registered strut model: hydropneumatic, or linear (the source's
                             # one-to-one PI -> k, c, whose seat RMS falls with age: docs/truck.md)
physics: surrogate           # seat metrics from the response table, or exact: MuJoCo every working
                             # hour (about 20 ms each)
observe_pi: false            # add the true PI of the worst strut to the observation
observe_trend: false         # per-shift env: append the oldest pending shock's age and the mean
                             # seat RMS since the last service, kept from the observations (memory,
                             # no new information)
rms_noise_m_s2: 0.05         # seat RMS sensor noise, standard deviation, m/s²
w_wbv: 0.02                  # reward per unit of exposure (rms: per m/s² x HISLO event; 1,000
                             # events at 3 m/s² = -60)
exposure_metric: rms         # what the exposure term sums: rms (the source's metric) or aw of each
                             # HISLO event, or per operator day a8_excess or vdv_excess above the EU
                             # action value
background_aw_m_s2: 0.0      # haul-road aw between HISLO events, in the daily A(8) and VDV, m/s²
cost_scale: 1000.0           # money (US$) per reward unit
pi_floor: 0.5                # a strut fails below this PI (the episode ends; a fleet's truck is
                             # rebuilt)
start_age_max_h: 0           # > 0: each reset without age_h starts at an age drawn from 0..this
                             # working hours (training coverage of late life; evaluate with 0)
costs:
  cost_sm: 1500.0            # nitrogen and oil service of four struts, parts and labour, $
  cost_cm: 15000.0           # corrective repair (seals, valves, bushings), $
  cost_rebuild: 120000.0     # four struts rebuilt, $
  downtime_h_sm: 2.0         # hours an SM keeps the truck off work
  downtime_h_cm: 12.0        # hours a CM keeps the truck off work
  downtime_h_rebuild: 48.0   # hours a rebuild keeps the truck off work
  downtime_cost_per_h: 600.0 # lost haulage of one truck, $ per hour of downtime
  failure_cost: 250000.0     # strut failure in service: damage, recovery, lost production, $
  failure_cost_per_remaining_h: 500.0 # $ per working hour left to the horizon when a strut fails:
                             # the failed truck's hours bought elsewhere (above the ~$190/h a
                             # maintained truck costs, so failing never pays: without it, every
                             # reward being a cost, ending early would)
