# Keyword arguments of hislo/FleetMaintenance-v0: the default fleet shape and the workshop. Every
# per-truck argument of hislo/StrutMaintenance-v0 (configs/env.yaml) applies to each truck too.
# Money in US dollars; the plan's price and the workshop's hours are ASSUMPTIONS of the right
# order, not data. Use: hislo evaluate --env-id hislo/FleetMaintenance-v0 --env-config
# configs/fleet.yaml; hislo dp --env-id hislo/FleetMaintenance-v0 --env-config ...
n_trucks: 16                 # a mid-sized mine's haul fleet
n_bays: 1                    # with a 16-hour workshop day, fixed-sm-40 keeps it ~89 % busy
workshop_hours_per_day: 16   # two mechanics' shifts; the trucks work 15 hours a day
trucks_required: null        # the plan: null = the mean hauling under fixed-sm-40, rounded down
shortfall_cost_per_h: 1000.0 # $ per truck-hour below the plan (haulage nobody moves)
n_priorities: 2              # a request is normal (0) or urgent (1)
horizon_h: 4950              # one year of the fleet's working hours
start_age_max_h: 34649       # trucks' ages spread over the strut life
