"""Dynamic programming on a discretised model of the strut envs, and the policies that act on it.

Read it bottom up: :mod:`.problem` (the discretised model and its grid), :mod:`.shift` and
:mod:`.interval` (backward induction for each framing), :mod:`.solver` (one env to its
solution, kept in memory), :mod:`.policies` (the DP's action at the true state, and at the state
the observations tell: the certainty-equivalent policies).
"""

from hislo.agents.dp.interval import IntervalSolution, solve_interval
from hislo.agents.dp.policies import (
    CARRIED,
    NAMES,
    CertaintyEquivalentPolicy,
    DPPolicy,
    IntervalCertaintyEquivalentPolicy,
    certainty_equivalent_policy,
)
from hislo.agents.dp.problem import DPGrid, StrutProblem
from hislo.agents.dp.shift import ShiftSolution, StageOperator, backward_induction, solve_shift
from hislo.agents.dp.solver import forget_action_costs, is_interval, solve

__all__ = [
    "CARRIED",
    "NAMES",
    "CertaintyEquivalentPolicy",
    "DPGrid",
    "DPPolicy",
    "IntervalCertaintyEquivalentPolicy",
    "IntervalSolution",
    "ShiftSolution",
    "StageOperator",
    "StrutProblem",
    "backward_induction",
    "certainty_equivalent_policy",
    "forget_action_costs",
    "is_interval",
    "solve",
    "solve_interval",
    "solve_shift",
]
