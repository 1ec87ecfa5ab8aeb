"""What a student's disagreements with its certainty-equivalent teacher cost, by the teacher's
own DP costs, on a run's paired comparison episodes.

    python docs/clone_regret.py runs/ppo3-default-s0 bc_model.zip best_model.zip

The teacher (``certainty-equivalent``, solved with every action's expected cost kept) labels
each state the student reaches and prices every action there
(:meth:`~hislo.agents.dp.policies.CertaintyEquivalentPolicy.label`). Per model: its
mean cost against the teacher's on the same episodes, the teacher's regret of the student's
actions summed over a life (all, and each capped at ``--cap``: the teacher prices a state it
believes at the failure floor at millions, and a student that knows better does not pay
them), how often they disagree, and how the regrets of the disagreements spread. Where the
summed regret matches the cost difference, the teacher's prices explain the student's excess
cost (docs/results.md, "What made PPO learn", cost-sensitive cloning).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from gymnasium.utils import seeding

from hislo.agents.dp import CertaintyEquivalentPolicy, certainty_equivalent_policy
from hislo.agents.evaluate import make_env
from hislo.agents.ppo_config import load_ppo_config
from hislo.agents.sb3_policy import load_sb3_policy
from hislo.envs.core import StrutMaintenanceCore
from hislo.envs.ids import framing_of
from hislo.sims.errors import HisloInputError


def audit(
    teacher: CertaintyEquivalentPolicy,
    student: object | None,
    env_kwargs: dict,
    seeds: list[int],
    cap: float,
) -> dict[str, float]:
    """Episodes from ``seeds`` with ``student`` acting (None: the teacher) and the teacher
    labelling; per life: cost, summed regret, disagreements; regret quantiles (money)."""
    n = len(seeds)
    core = StrutMaintenanceCore.from_kwargs(n, framing="shift", **env_kwargs)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(s)[0] for s in seeds])
    live, start, belief = np.ones(n, dtype=bool), np.ones(n, dtype=bool), None
    memory = None  # the student's own (a model trained with observe_belief has one)
    cost, regret, capped, disagree, unpriced = (np.zeros(n) for _ in range(5))
    regrets = []
    while live.any():
        label, priced, belief = teacher.label(obs, belief, start)
        acted = label
        if student is not None:
            action, memory = student.predict(obs, memory, start)  # type: ignore[attr-defined]
            acted = np.asarray(action).reshape(n)
        start[:] = False
        # nan: masked by the env (MaskablePPO never takes it); inf: the DP does not price it
        # (operate on a shock as old as its pending axis), at the cap in the capped sum.
        r = np.nan_to_num(priced[np.arange(n), acted], nan=0.0)
        differs = live & (acted != label)
        regret += np.where(live & np.isfinite(r), r, 0.0)
        unpriced += live & np.isinf(r)
        capped += np.where(live, np.minimum(r, cap), 0.0)
        disagree += differs
        regrets.append(r[differs & np.isfinite(r)])
        obs, reward, term, trunc, _ = core.step(np.where(live, acted, 0))
        cost -= np.where(live, reward, 0.0) * core.config.cost_scale
        live &= ~(term | trunc)
    spread = np.concatenate(regrets)
    q = np.percentile(spread, [50, 90, 99]) if len(spread) else np.zeros(3)
    return {
        "cost": float(cost.mean()),
        "regret_per_life": float(regret.mean()),
        "capped_regret_per_life": float(capped.mean()),
        "unpriced_per_life": float(unpriced.mean()),
        "disagreements_per_life": float(disagree.mean()),
        "regret_p50": float(q[0]),
        "regret_p90": float(q[1]),
        "regret_p99": float(q[2]),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a train.py run directory (per-shift env)")
    p.add_argument("models", nargs="+", help="model files in it, e.g. bc_model.zip")
    p.add_argument("--cap", type=float, default=10_000.0, help="regret cap, money (10000)")
    args = p.parse_args()
    # Every input is read before the DP solve (a minute): a bad path fails at once, exit 2.
    try:
        cfg = load_ppo_config(args.run / "config.yaml")
        students = {name: load_sb3_policy(args.run / name)[1] for name in args.models}
    except HisloInputError as e:
        p.error(str(e))
    if framing_of(cfg.env_id) != "shift":
        p.error(f"{args.run}: a per-shift run is needed (its env is {cfg.env_id})")
    if not 0 < args.cap < np.inf:
        p.error(f"--cap must be positive and finite, got {args.cap}")
    teacher = certainty_equivalent_policy(
        make_env(cfg.env_kwargs, cfg.env_id), keep_action_costs=True
    )
    assert isinstance(teacher, CertaintyEquivalentPolicy)
    seeds = list(range(cfg.compare_seed, cfg.compare_seed + cfg.compare_episodes))
    base = audit(teacher, None, cfg.env_kwargs, seeds, args.cap)
    print(f"teacher: cost ${base['cost']:,.0f} a life on {len(seeds)} episodes")
    for name, student in students.items():
        row = audit(teacher, student, cfg.env_kwargs, seeds, args.cap)
        print(
            f"{name}: cost {row['cost'] - base['cost']:+,.0f} against the teacher; teacher's "
            f"regret of its actions ${row['regret_per_life']:,.0f} a life (each capped at "
            f"${args.cap:,.0f}: ${row['capped_regret_per_life']:,.0f}) over "
            f"{row['disagreements_per_life']:.1f} disagreements ({row['unpriced_per_life']:.1f} "
            "of them actions the DP does not price); regret of a disagreement: "
            f"median ${row['regret_p50']:,.0f}, 90 % ${row['regret_p90']:,.0f}, "
            f"99 % ${row['regret_p99']:,.0f}"
        )


if __name__ == "__main__":
    main()
