"""Solving an env's DP (either framing), with the last solutions kept in memory."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import Any

from hislo.agents.dp.interval import IntervalSolution, solve_interval
from hislo.agents.dp.problem import DPGrid, StrutProblem
from hislo.agents.dp.shift import ShiftSolution, solve_shift


def is_interval(env: Any) -> bool:
    """Whether ``env`` is the SM-interval framing."""
    from hislo.envs.strut_maintenance import StrutMaintenanceIntervalEnv

    return isinstance(env.unwrapped, StrutMaintenanceIntervalEnv)


_SOLVED: OrderedDict[tuple[Any, ...], ShiftSolution | IntervalSolution] = OrderedDict()
_SOLVED_KEPT = 2
"""Solutions kept in memory (about 250 MB each per shift, 1.25 GB with action costs): a
training run solves its teacher's DP for the warm start and the comparison, an evaluation its
DP policy's and its CE's."""


def solve(
    env: Any, grid: DPGrid | None = None, keep_action_costs: bool = False
) -> ShiftSolution | IntervalSolution:
    """Solve the env's MDP by backward induction (either framing).

    The last solutions are kept: an env whose model, framing and grid equal an earlier one's
    (its :meth:`StrutProblem.fingerprint`) gets that solution back instead of another
    0.5-1 minute solve. Solutions are read, never changed, by the policies built on them.

    :param env: a ``hislo/StrutMaintenance-v0`` or ``-Interval-v0`` env.
    :param grid: the resolution; default :class:`DPGrid` ().
    :param keep_action_costs: per shift, keep every action's expected cost
        (:meth:`ShiftSolution.action_costs`, about 1 GB more); the interval solution always
        has them (:meth:`IntervalSolution.expected_costs`).
    """
    grid = grid or DPGrid()
    problem = StrutProblem.from_env(env)
    config = env.unwrapped.config
    framing: tuple[Any, ...]
    run: Callable[[], ShiftSolution | IntervalSolution]
    if is_interval(env):
        problem.check_effects("the interval DP (hislo/StrutMaintenanceInterval-v0)")
        framing = (
            "interval",
            tuple(config.sm_intervals_h),
            int(config.cm_delay_h),
            float(config.rebuild_pi),
        )
        run = partial(solve_interval, problem, *framing[1:], grid=grid)
    else:
        framing = ("shift", int(config.decision_hours))
        run = partial(
            solve_shift, problem, *framing[1:], grid=grid, keep_action_costs=keep_action_costs
        )
    key = (problem.fingerprint(), framing, grid)
    kept = _SOLVED.get(key)
    lacks_costs = isinstance(kept, ShiftSolution) and keep_action_costs and kept.post_value is None
    if kept is not None and not lacks_costs:
        _SOLVED.move_to_end(key)
        return kept
    solution = run()
    _SOLVED[key] = solution
    _SOLVED.move_to_end(key)  # a re-solve with action costs replaces the kept one in place
    while len(_SOLVED) > _SOLVED_KEPT:
        _SOLVED.popitem(last=False)
    return solution


def forget_action_costs() -> None:
    """Drop the action costs of the kept per-shift solutions (1 GB each at the default grid),
    keeping their policies: a training run needs them for its warm start only."""
    for key, solution in list(_SOLVED.items()):
        if isinstance(solution, ShiftSolution) and solution.post_value is not None:
            _SOLVED[key] = replace(solution, decision=None, post_value=None)


def clear_solutions() -> None:
    """Forget every kept solution (the next :func:`solve` solves again)."""
    _SOLVED.clear()
