"""Physics and stochastic processes of hislo-gym; no RL, no gymnasium or torch needed.

The data flow of one HISLO event starts here: config -> ageing state (:mod:`.ageing`) -> strut
parameters (:mod:`.struts`) -> truck -> seat acceleration -> whole-body vibration metric.
"""

from hislo.sims.ageing.config import AgeingConfig, ParamDist, Restoration, load_ageing_config
from hislo.sims.ageing.process import (
    BASELINE_POLICY,
    HOURS_PER_YEAR,
    STRUT_LIFE_H,
    AgeingProcess,
    AgeingState,
    FixedSchedule,
    FleetHistory,
    Maintenance,
    simulate_fleet,
)
from hislo.sims.errors import HisloInputError
from hislo.sims.struts.linear import STRUT_NAMES, StrutParameters, one_to_one

__all__ = [
    "BASELINE_POLICY",
    "HOURS_PER_YEAR",
    "STRUT_LIFE_H",
    "STRUT_NAMES",
    "AgeingConfig",
    "AgeingProcess",
    "AgeingState",
    "FixedSchedule",
    "FleetHistory",
    "HisloInputError",
    "Maintenance",
    "ParamDist",
    "Restoration",
    "StrutParameters",
    "load_ageing_config",
    "one_to_one",
    "simulate_fleet",
]
