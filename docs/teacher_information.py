"""Which part of what the certainty-equivalent teacher does not know costs it: its estimate of
the loss ``L``, or its count of the pending shocks' ages.

    python docs/teacher_information.py configs/scenarios/production-first.yaml

On the comparison's 30 paired episodes (seeds 1000-1029) the per-shift DP acts on four states:
the teacher's estimate (the certainty-equivalent policy), the estimate with the true ``L`` put
in, with the true pending ages put in, and with both (the DP policy on the true state, the
optimum of docs/results.md). Each line: the mean cost a life and the paired difference from the
teacher with its 95 % interval (docs/results.md, "What made PPO learn", belief entries).

    python docs/teacher_information.py configs/scenarios/production-first.yaml --spread 0.005 0.01

``--spread S``: the teacher weighing its uncertainty instead (QMDP): each action's expected cost
averaged over three Gauss-Hermite nodes of ``L`` around the estimate, with a standard deviation
of ``S / sqrt(readings in the cycle)`` PI, the argmin taken (solves the DP with its action costs
kept, 1 GB more).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from hislo.agents.dp.policies import (
    Belief,
    CertaintyEquivalentPolicy,
    certainty_equivalent_policy,
)
from hislo.agents.evaluate import ci95, make_env
from hislo.envs.core import StrutMaintenanceCore
from hislo.sims.ageing.process import Maintenance
from hislo.sims.errors import HisloInputError
from hislo.sims.io import read_yaml_mapping

Chooser = Callable[[tuple[np.ndarray, ...], Belief, Any], np.ndarray]
"""The actions of the trucks, from the teacher's estimate, its belief and the core (whose true
state a chooser may read)."""


def episode_costs(
    teacher: CertaintyEquivalentPolicy, env_kwargs: dict, seeds: list[int], choose: Chooser
) -> np.ndarray:
    """Cost a life per episode (seeds ``seeds``, all trucks in one batched core) of ``choose``
    acting on the teacher's estimate, belief and the core."""
    n = len(seeds)
    core = StrutMaintenanceCore.from_kwargs(n, framing="shift", **env_kwargs)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(s)[0] for s in seeds])
    live, start, belief = np.ones(n, dtype=bool), np.ones(n, dtype=bool), None
    cost = np.zeros(n)
    while live.any():
        estimate, belief = teacher.estimate(obs, belief, start)
        start[:] = False
        actions = choose(estimate, belief, core)
        obs, reward, term, trunc, _ = core.step(np.where(live, actions, 0))
        cost -= np.where(live, reward, 0.0) * core.config.cost_scale
        live &= ~(term | trunc)
    return cost


def with_truth(teacher: CertaintyEquivalentPolicy, true_loss: bool, true_ages: bool) -> Chooser:
    """The DP's action at the teacher's estimate with the true loss and/or the true pending
    shocks' ages put in."""
    sol = teacher.solution
    h = sol.decision_hours

    def choose(estimate: tuple[np.ndarray, ...], belief: Belief, core: Any) -> np.ndarray:
        age, loss, since_sm, oldest, second = estimate
        state = core.sim.state
        n = len(age)
        if true_loss:  # the DP's L: ageing loss plus what earlier CMs left (worst strut)
            residual = state.loss_shock - state.cycle_loss_shock
            loss = (state.loss_ageing + residual).reshape(n, -1).max(axis=1)
        if true_ages:  # the two oldest pending shocks, in whole shifts (-1: none)
            ages = -np.sort(-state.shock_age_h.reshape(n, -1), axis=1)
            oldest, second = (np.where(a >= 0, a // h, -1).astype(np.int64) for a in ages.T[:2])
        actions = sol.actions(age, loss, since_sm, oldest, second).astype(np.int64)
        # As the teacher: a CM with nothing pending (masked by the env) is an SM.
        cm = (actions == int(Maintenance.CM)) & (belief.trend.pending == 0)
        actions[cm] = int(Maintenance.SM)
        return actions

    return choose


def weighing(teacher: CertaintyEquivalentPolicy, spread: float) -> Chooser:
    """The argmin of the expected action costs averaged over the teacher's uncertainty in
    ``L`` (``spread / sqrt(readings)``, three Gauss-Hermite nodes)."""
    sol = teacher.solution
    nodes, weights = np.polynomial.hermite_e.hermegauss(3)
    weights = weights / weights.sum()

    def choose(estimate: tuple[np.ndarray, ...], belief: Belief, core: Any) -> np.ndarray:
        age, loss, since_sm, oldest, second = estimate
        sd = spread / np.sqrt(np.maximum(belief.readings, 1))
        expected = sum(
            w * sol.action_costs(age, np.clip(loss + z * sd, 0.0, None), since_sm, oldest, second)
            for z, w in zip(nodes, weights, strict=True)
        )
        expected[belief.trend.pending == 0, int(Maintenance.CM)] = np.inf  # masked by the env
        return np.argmin(np.nan_to_num(expected, nan=np.inf), axis=1)

    return choose


def _line(name: str, c: np.ndarray, base: np.ndarray) -> str:
    lo, hi = ci95(c - base)
    return (
        f"{name}: ${c.mean():,.0f} a life, {c.mean() - base.mean():+,.0f} "
        f"[{lo:+,.0f}, {hi:+,.0f}] against the teacher"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("env_config", type=Path, help="a cost scenario (configs/scenarios/*.yaml)")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--spread", type=float, nargs="+", metavar="S", help="PI, one reading's")
    args = p.parse_args()
    if args.spread and min(args.spread) <= 0:
        p.error(f"--spread must be positive, got {args.spread}")
    if args.episodes < 2:
        p.error(f"--episodes must be at least 2 (a paired interval), got {args.episodes}")
    try:  # a bad file or env kwarg: its message and exit status 2, before the DP solve
        env_kwargs = read_yaml_mapping(args.env_config, "env config")
        env = make_env(env_kwargs)
    except (HisloInputError, TypeError, ValueError) as e:
        p.error(str(e) if isinstance(e, HisloInputError) else f"{args.env_config}: {e}")
    teacher = certainty_equivalent_policy(env, keep_action_costs=bool(args.spread))
    assert isinstance(teacher, CertaintyEquivalentPolicy)
    seeds = list(range(args.seed, args.seed + args.episodes))
    base = episode_costs(teacher, env_kwargs, seeds, with_truth(teacher, False, False))
    print(f"teacher's estimate: ${base.mean():,.0f} a life")
    if args.spread:
        for spread in args.spread:
            c = episode_costs(teacher, env_kwargs, seeds, weighing(teacher, spread))
            print(_line(f"weighing L +- {spread:g} / sqrt(readings)", c, base))
        return
    for name, loss, ages in (("true L", 1, 0), ("true pending ages", 0, 1), ("both", 1, 1)):
        c = episode_costs(teacher, env_kwargs, seeds, with_truth(teacher, bool(loss), bool(ages)))
        print(_line(name, c, base))


if __name__ == "__main__":
    main()
