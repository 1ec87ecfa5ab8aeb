"""From a strut log to a maintenance plan: the closed loop's model, the DP on it, and the price
of planning on the declared model (``hislo plan``).

1. The closed loop on the log (:func:`~hislo.sims.loop.log.run_log_loop`): the declared ageing
   model fitted, every effect the log supports admitted.
2. Both models as env configs (:func:`~hislo.sims.loop.log_config.loop_ageing_config`): the
   *discovered* one (the loop's final model) and the *declared* one (its fit before any effect).
3. The per-shift DP on each (:func:`~hislo.agents.dp.solve`).
4. On paired episodes of the env of the discovered model: its DP policy, the DP policy of the
   declared model (what a planner who ignores the loop would run), fixed-sm-40, and the
   certainty-equivalent policy where the model has no effect beyond the source's (it reads the
   observation only, and its estimate follows the source's ageing path).

What it cannot say: whether the discovered model is the truth. The cost of planning on the
declared model is measured in the discovered model's env; ``docs/plan.md`` measures, on logs
drawn from known truths, how much of the real cost of model error that recovers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: hislo report reads the schema without the DP or loop
    from hislo.agents.dp import DPGrid, ShiftSolution
    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.ageing.strut_log import StrutLog
    from hislo.sims.loop.log import LogLoopResult

PLAN_SCHEMA = "hislo-plan"
PLAN_SCHEMA_VERSION = 2
"""plan.json's schema and version (2: ``schema_version`` as every report's; 1 wrote
``version``)."""

DP_DISCOVERED = "dp-policy"
DP_DECLARED = "dp-policy-declared-model"
"""The DP policy of the model without the loop's effects, run in the discovered model's env."""
CE = "certainty-equivalent"


@dataclass
class Plan:
    """What :func:`make_plan` gives."""

    loop: LogLoopResult
    discovered: AgeingConfig
    declared: AgeingConfig
    env_kwargs: dict[str, Any]
    """The discovered model's env (the base env's arguments with its ``ageing``)."""
    solution: ShiftSolution
    evaluation: dict[str, Any]
    notes: list[str]


def declared_config(loop: LogLoopResult, log_name: str) -> AgeingConfig:
    """The loop's declared fit (before any effect) as an ageing config."""
    from hislo.sims.ageing.config import FittedFrom
    from hislo.sims.ageing.fitted import fitted_config
    from hislo.sims.loop.log_config import declared_ci95

    before = loop.report["before"]["params"]
    return fitted_config(
        before,
        before["shock_rate_per_h"],
        FittedFrom(
            log=log_name,
            by="hislo loop --kind log: the declared model's fit, before any effect",
            ci95=declared_ci95(loop),
        ),
    )


def _lives_note(env: Any, grid: DPGrid | None) -> str:
    """What a power law's lives will cost the solve (approximation 9), for the progress line."""
    from hislo.agents.dp import DPGrid
    from hislo.agents.dp.shift import rebuild_life_starts

    config = env.unwrapped.config
    if config.ageing.shock_rate_age_exponent == 1.0:
        return ""
    grid = DPGrid() if grid is None else grid
    h = config.decision_hours
    _, starts, _ = rebuild_life_starts(-(-config.horizon_h // h), h, grid)
    return (
        f" (a shock rate rising with age: {len(starts)} lives of {grid.rebuild_block_h} h, "
        f"about {max(len(starts) / 2, 1):.0f} times a plain solve; --grid rebuild_block_h=H "
        "for fewer)"
    )


def make_plan(
    log: StrutLog,
    log_name: str,
    base_env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    grid: DPGrid | None = None,
    say: Callable[[str], None] = lambda _: None,
) -> Plan:
    """The plan of a strut log (see the module docstring).

    :param base_env_kwargs: the env's other arguments (costs, horizon...); its ``ageing`` is
        replaced by the log's.
    :param say: progress lines, one per stage.
    """
    from hislo.agents.dp import DPPolicy, ShiftSolution, solve
    from hislo.agents.evaluate import ENV_ID, evaluate, make_env
    from hislo.agents.policies import baselines_for
    from hislo.sims.loop.log import run_log_loop
    from hislo.sims.loop.log_config import loop_ageing_config

    if "ageing" in base_env_kwargs:
        raise ValueError(
            "the env arguments hold `ageing`: the plan's ageing comes from the log; leave it out"
        )
    say("1/4 the closed loop on the log (fit, effects)")
    loop = run_log_loop(log)
    discovered = loop_ageing_config(loop, log_name)
    declared = declared_config(loop, log_name)
    env_kwargs = base_env_kwargs | {"ageing": discovered.model_dump(mode="json")}
    declared_kwargs = base_env_kwargs | {"ageing": declared.model_dump(mode="json")}
    env = make_env(env_kwargs, ENV_ID)
    env.reset(seed=seed)
    say("2/4 the DP on the discovered model" + _lives_note(env, grid))
    solution = solve(env, grid)
    assert isinstance(solution, ShiftSolution)
    policies: dict[str, Any] = {DP_DISCOVERED: DPPolicy(solution, env)}
    notes = []
    if discovered.effects:
        say("3/4 the DP on the declared model (the plan without the loop's effects)")
        declared_solution = solve(make_env(declared_kwargs, ENV_ID), grid)
        policies[DP_DECLARED] = DPPolicy(declared_solution, env, DP_DECLARED)
        notes.append(
            f"{CE} left out: it reads the observation and follows the source's ageing path, "
            f"which this model's effects ({', '.join(discovered.effects)}) change"
        )
    else:
        say("3/4 the certainty-equivalent policy (no effect admitted: one model)")
        from hislo.agents.dp.policies import certainty_equivalent_policy

        policies[CE] = certainty_equivalent_policy(env)
    policies["fixed-sm-40"] = baselines_for(ENV_ID, env_kwargs)["fixed-sm-40"]
    say(f"4/4 {episodes} paired episodes of the discovered model's env")
    evaluation, _ = evaluate(policies, episodes, seed, env_kwargs, ENV_ID, progress=True)
    return Plan(loop, discovered, declared, env_kwargs, solution, evaluation, notes)
